"""A mesh's explanation of one ray (lecture §11, §15): the nodes its structure visited, the leaves, and every triangle tested with the kernel's own numbers."""

from __future__ import annotations

import math

import numpy as np

from ..rays import Rays, TraceOptions
from . import triangles

#: Triangles listed per mesh besides those hit (the count of tests is always given).
MAX_TRIANGLES_LISTED = 64


def explain_mesh(shape, rays: Rays, options: TraceOptions, ex) -> dict:
    """:meth:`Mesh.explain <rtcore.shapes.mesh.Mesh.explain>`: the structure's visits (its own traversal,
    its pair test wrapped to see each leaf's triangles) and the numbers of the triangles tested."""
    structure = shape.structure(options.accel)
    pair_test = shape.pair_test(options, rays)
    leaves = []

    def recording_test(ray_idx, item_idx, origins, directions, tmin, tmax):
        t, u, v = pair_test(ray_idx, item_idx, origins, directions, tmin, tmax)
        leaves.append((np.array(item_idx), np.array(t), np.array(tmax)))
        return t, u, v

    counts: dict = {}
    t, prim, _, _ = structure.nearest(rays, recording_test, stats=counts) if rays.valid[0] else (
        [np.inf], [-1], None, None)
    out = {"kind": "mesh", "triangles": int(len(shape.faces)), "structure": structure.name,
           "nodes_visited": int(counts.get("nodes", [0])[0]), "triangle_tests": int(counts.get("tests", [0])[0]),
           "leaves": [[int(i) for i in items] for items, _, _ in leaves]}
    tested = np.concatenate([items for items, _, _ in leaves]) if leaves else np.zeros(0, np.int64)
    tested_t = np.concatenate([t for _, t, _ in leaves]) if leaves else np.zeros(0)
    # Listed: every triangle the pair test hit, then the others in test order
    hit = np.isfinite(tested_t)
    listed = np.concatenate((np.flatnonzero(hit), np.flatnonzero(~hit)))
    out["tested"] = _triangles(shape, tested[listed[: max(MAX_TRIANGLES_LISTED, int(hit.sum()))]], rays, options, ex)
    out["t"] = ex.number(shape.intersect(rays, options).t)
    out["triangle"] = int(np.asarray(prim)[0])
    if math.isfinite(out["t"]):
        out["outcome"] = "hit"
    elif not len(tested):
        out["outcome"] = "missed_box"
    else:
        codes = {entry["outcome"] for entry in out["tested"]}
        out["outcome"] = "outside_triangle" if codes == {"outside_triangle"} else ex.classify(
            [e["t_plane"] for e in out["tested"] if e["outcome"] != "outside_triangle"], out["t"],
            *ex.ray_range(rays))
    return out


def _triangles(shape, ks: np.ndarray, rays: Rays, options: TraceOptions, ex) -> list[dict]:
    """The numbers of triangles ``ks`` (K,), all computed at once by the kernel's own helpers:
    §11 (``u``, ``v`` and the deciding comparison) or the watertight test's edge functions."""
    tmin, tmax = ex.ray_range(rays)
    m = len(ks)
    records = np.take(shape.records(options.triangle), ks, axis=0)
    O = np.repeat(rays.origins, m, axis=0)
    D = np.repeat(rays.directions, m, axis=0)
    lo, hi = np.repeat(rays.tmin, m), np.repeat(rays.tmax, m)
    if options.triangle == "lecture":
        NDray, t_plane, u, v = triangles.lecture_plane_uv(records, O, D)
        t_hit, _, _ = triangles.lecture_test(records, O, D, lo, hi, options.threshold)
        numbers = {"N_dot_D": NDray, "t_plane": t_plane, "u": u, "v": v}
        with np.errstate(invalid="ignore"):
            failed = [("u = P·U1 - u0 < 0", u < 0), ("u = P·U1 - u0 > 1", u > 1), ("v = P·V1 - v0 < 0", v < 0),
                      ("v = P·V1 - v0 > 1", v > 1), ("u + v > 1", u + v > 1)]
        parallel = ~(np.abs(NDray) >= options.threshold)
    else:
        U, V, W, inside, det, t_plane, u, v = triangles.watertight_edges(records, O, D)
        t_hit, _, _ = triangles.watertight_test(records, O, D, lo, hi)
        numbers = {"U": U, "V": V, "W": W, "det": det, "t_plane": t_plane, "u": u, "v": v}
        failed = [("the signs of U, V, W differ", ~inside)]
        parallel = det == 0
    hit = np.isfinite(t_hit)
    listed = []
    for j in range(m):
        entry = {"triangle": int(ks[j]), **{name: float(values[j]) for name, values in numbers.items()},
                 "t": float(t_hit[j])}
        decided = ex.first_failed([(name, bool(mask[j])) for name, mask in failed])
        if hit[j]:
            entry["outcome"] = "hit"
        elif parallel[j]:
            entry["outcome"] = "parallel"
        elif decided is not None:
            entry.update(outcome="outside_triangle", decided_by=decided)
        else:
            entry["outcome"] = ex.classify([entry["t_plane"]], entry["t"], tmin, tmax)
        listed.append(entry)
    return listed
