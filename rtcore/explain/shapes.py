"""One ray against one shape, with the lecture's numbers (§6-§14).

:func:`explain_shape` runs the shape's own query on a one-ray
:class:`~rtcore.rays.Rays` (the renderer's code path: its ``t`` decides) and
adds the numbers the test is made of, computed by the same functions the
shape calls (``sphere_roots_algebraic``, ``plane_t``, ``slab``,
``Quadric.ray_coefficients``, ``lecture_plane_uv``, ...). Instances and CSG
nodes explain their children on the rays they hand them; a mesh lists the
nodes its structure visited and every triangle it tested.

Every explanation is a plain dict: ``kind``, the numbers, ``t`` (``inf`` for
a miss) and ``outcome`` (a code of :data:`rtcore.explain.outcome.OUTCOMES`).
"""

from __future__ import annotations

import math

import numpy as np

from ..shapes.csg import CSG
from ..shapes.instance import Instance
from ..rays import Rays, TraceOptions, dot
from ..shapes import triangles
from ..shapes.box import Box, slab
from ..shapes.mesh import Mesh
from ..shapes.plane import Plane, Rectangle, plane_t
from ..shapes.quadric import Quadric
from ..shapes.sphere import Sphere, sphere_roots_algebraic, sphere_roots_geometric
from .outcome import classify

#: Triangles listed per mesh besides those hit (the count of tests is always given).
MAX_TRIANGLES_LISTED = 64


def _f(x) -> float:
    return float(np.asarray(x).reshape(-1)[0])


def _v(x) -> list[float]:
    return [float(c) for c in np.asarray(x, dtype=np.float64).reshape(-1)[:3]]


def _ray_numbers(rays: Rays) -> tuple[float, float]:
    return _f(rays.tmin), _f(rays.tmax)


def explain_shape(shape, rays: Rays, options: TraceOptions) -> dict:
    """The explanation of one ray (``rays`` holds exactly one) against ``shape``."""
    for cls, explainer in EXPLAINERS:
        if isinstance(shape, cls):
            return explainer(shape, rays, options)
    return _generic(shape, rays, options)


def _generic(shape, rays, options) -> dict:
    t = _f(shape.intersect(rays, options).t)
    return {"kind": shape.kind, "t": t, "outcome": "hit" if math.isfinite(t) else "missed"}


# -- analytic primitives ----------------------------------------------------------------


def _sphere(shape: Sphere, rays: Rays, options: TraceOptions) -> dict:
    O, D, C, R = rays.origins, rays.directions, shape.center, shape.radius
    tmin, tmax = _ray_numbers(rays)
    out = {"kind": "sphere", "center": _v(C), "radius": float(R), "method": options.sphere}
    with np.errstate(invalid="ignore", over="ignore"):
        if options.sphere == "geometric":
            # §8: OC = C - O, OK = OC·D, h² = R² - (OC² - OK²)
            OK, h2, near, far = sphere_roots_geometric(O, D, C, R)
            OC = C - O
            S = O + D * rays.tmin[:, None]
            starts_inside = _f(dot(C - S, C - S)) < R * R
            step = 1 if starts_inside else 2 if _f(OK) < tmin else 3 if _f(h2) < 0 else 4
            out.update(OC=_v(OC), OC2=_f(dot(OC, OC)), OK=_f(OK), h2=_f(h2), step=step)
        else:
            # §7: t = -D·(O - C) ± sqrt((D·(O - C))² - (O - C)² + R²)
            near, far = sphere_roots_algebraic(O, D, C, R)
            OmC = O - C
            DOmC = dot(D, OmC)
            out.update(O_minus_C=_v(OmC), D_dot_O_minus_C=_f(DOmC),
                       discriminant=_f(DOmC * DOmC - dot(OmC, OmC) + R * R))
    out["roots"] = [_f(near), _f(far)]
    out["t"] = _f(shape.intersect(rays, options).t)
    out["outcome"] = "behind" if out.get("step") == 2 and not math.isfinite(out["t"]) else classify(
        out["roots"], out["t"], tmin, tmax)
    return out


def _plane(shape: Plane, rays: Rays, options: TraceOptions) -> dict:
    tmin, tmax = _ray_numbers(rays)
    # §6: t = -(N·O + D) / (N·D_ray)
    with np.errstate(invalid="ignore", over="ignore"):
        t_plane, NO_D, ND = plane_t(rays.origins, rays.directions, shape.N, shape.D, options.threshold)
    out = {"kind": "plane", "N": _v(shape.N), "D": float(shape.D), "N_dot_O_plus_D": _f(NO_D),
           "N_dot_D": _f(ND), "t_plane": _f(t_plane)}
    out["t"] = _f(shape.intersect(rays, options).t)
    parallel = not abs(out["N_dot_D"]) >= options.threshold
    out["outcome"] = "parallel" if parallel else classify([out["t_plane"]], out["t"], tmin, tmax)
    return out


def _rectangle(shape: Rectangle, rays: Rays, options: TraceOptions) -> dict:
    tmin, tmax = _ray_numbers(rays)
    with np.errstate(invalid="ignore", over="ignore"):
        t_plane, _, ND = plane_t(rays.origins, rays.directions, shape.N, shape.D, options.threshold)
        P = rays.point(np.where(np.isfinite(t_plane), t_plane, 0.0))
        a = dot(P, shape.U1) - shape.u0
        b = dot(P, shape.V1) - shape.v0
    out = {"kind": "rectangle", "N": _v(shape.N), "N_dot_D": _f(ND), "t_plane": _f(t_plane),
           "a": _f(a), "b": _f(b)}
    out["t"] = _f(shape.intersect(rays, options).t)
    if not abs(out["N_dot_D"]) >= options.threshold:
        out["outcome"] = "parallel"
    elif math.isfinite(out["t"]) or not (0 <= out["a"] <= 1 and 0 <= out["b"] <= 1):
        out["outcome"] = "hit" if math.isfinite(out["t"]) else "outside_rectangle"
        out["decided_by"] = _first_failed([("a = P·U1 - u0 < 0", out["a"] < 0), ("a > 1", out["a"] > 1),
                                           ("b = P·V1 - v0 < 0", out["b"] < 0), ("b > 1", out["b"] > 1)])
    else:
        out["outcome"] = classify([out["t_plane"]], out["t"], tmin, tmax)
    return out


def _box(shape: Box, rays: Rays, options: TraceOptions) -> dict:
    out = slab_numbers(rays, shape.lo, shape.hi)
    out.update(kind="box", lo=_v(shape.lo), hi=_v(shape.hi))
    out["t"] = _f(shape.intersect(rays, options).t)
    tmin, tmax = _ray_numbers(rays)
    out["outcome"] = "missed_box" if out["miss"] else classify([out["tnear"], out["tfar"]], out["t"], tmin, tmax)
    return out


def slab_numbers(rays: Rays, lo, hi) -> dict:
    """§10's ``tnear, tfar`` (and the axes that gave them) of one ray and one box."""
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        tnear, tfar, near_axis, far_axis, miss = slab(rays.origins, rays.directions,
                                                      np.asarray(lo, np.float64), np.asarray(hi, np.float64))
    return {"tnear": _f(tnear), "tfar": _f(tfar), "near_axis": "xyz-"[int(near_axis[0])],
            "far_axis": "xyz-"[int(far_axis[0])], "miss": bool(miss[0])}


def _quadric(shape: Quadric, rays: Rays, options: TraceOptions) -> dict:
    tmin, tmax = _ray_numbers(rays)
    # §9: F(O + D·t) = a·t² + b·t + c
    a, b, c = shape.ray_coefficients(rays)
    with np.errstate(invalid="ignore", over="ignore"):
        discriminant = b * b - 4 * a * c
    lo, hi, _, _ = shape.spans(rays, options)
    spans = [[float(x), float(y)] for x, y in zip(lo[0], hi[0]) if x <= y]
    out = {"kind": "quadric", "a": _f(a), "b": _f(b), "c": _f(c), "discriminant": _f(discriminant),
           "linear": not abs(_f(a)) >= options.threshold, "spans": spans}
    if shape.clip is not None:
        out["clip"] = slab_numbers(rays, shape.clip_lo, shape.clip_hi)
    out["t"] = _f(shape.intersect(rays, options).t)
    ends = [e for span in spans for e in span]
    if out.get("clip", {}).get("miss") and not math.isfinite(out["t"]):
        out["outcome"] = "missed_box"
    else:
        out["outcome"] = classify(ends, out["t"], tmin, tmax)
    return out


def _first_failed(conditions) -> str | None:
    for name, failed in conditions:
        if failed:
            return name
    return None


# -- meshes: the structure's visits and every triangle tested ---------------------------------


def _mesh(shape: Mesh, rays: Rays, options: TraceOptions) -> dict:
    structure = shape.structure(options.accel)
    pair_test = shape.pair_test(options, rays)
    leaves = []

    # The structure's own traversal, its pair test wrapped to see each leaf's triangles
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
    out["tested"] = _triangles(shape, tested[listed[: max(MAX_TRIANGLES_LISTED, int(hit.sum()))]], rays, options)
    out["t"] = _f(shape.intersect(rays, options).t)
    out["triangle"] = int(np.asarray(prim)[0])
    if math.isfinite(out["t"]):
        out["outcome"] = "hit"
    elif not len(tested):
        out["outcome"] = "missed_box"
    else:
        codes = {entry["outcome"] for entry in out["tested"]}
        out["outcome"] = "outside_triangle" if codes == {"outside_triangle"} else classify(
            [e["t_plane"] for e in out["tested"] if e["outcome"] != "outside_triangle"], out["t"],
            *_ray_numbers(rays))
    return out


def _triangles(shape: Mesh, ks: np.ndarray, rays: Rays, options: TraceOptions) -> list[dict]:
    """The numbers of triangles ``ks`` (K,), all computed at once by the kernel's own helpers:
    §11 (``u``, ``v`` and the deciding comparison) or the watertight test's edge functions."""
    tmin, tmax = _ray_numbers(rays)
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
        decided = _first_failed([(name, bool(mask[j])) for name, mask in failed])
        if hit[j]:
            entry["outcome"] = "hit"
        elif parallel[j]:
            entry["outcome"] = "parallel"
        elif decided is not None:
            entry.update(outcome="outside_triangle", decided_by=decided)
        else:
            entry["outcome"] = classify([entry["t_plane"]], entry["t"], tmin, tmax)
        listed.append(entry)
    return listed


# -- transformed objects and CSG -------------------------------------------------------------


def _instance(shape: Instance, rays: Rays, options: TraceOptions) -> dict:
    out = {"kind": "instance", "singular": bool(shape.singular)}
    if not shape.singular:
        # §13: O' = M⁻¹·O, D' = Normalize(M⁻¹·D), t = t' / |M⁻¹·D|
        local, scale = shape.to_object(rays)
        out.update(O_object=_v(local.origins), D_object=_v(local.directions), scale=_f(scale),
                   child=explain_shape(shape.shape, local, options))
    out["t"] = _f(shape.intersect(rays, options).t)
    out["outcome"] = "hit" if math.isfinite(out["t"]) else out.get("child", {}).get("outcome", "missed")
    return out


def _events(events) -> list[dict]:
    return [{"t": float(t), "entering": bool(e)} for t, e in zip(events.t[0], events.entering[0]) if np.isfinite(t)]


def _csg(shape: CSG, rays: Rays, options: TraceOptions) -> dict:
    # §14: every crossing of both operands, merged; the kept ones change the result's inside-ness
    a_events = shape.a.all_hits(rays, options)
    b_events = shape.b.all_hits(rays, options)
    kept = shape.all_hits(rays, options)
    out = {"kind": "csg", "op": shape.op,
           "a_events": _events(a_events), "a_inside_at_start": bool(a_events.inside0[0]),
           "b_events": _events(b_events), "b_inside_at_start": bool(b_events.inside0[0]),
           "kept_events": _events(kept),
           "operand_a": explain_shape(shape.a, rays, options), "operand_b": explain_shape(shape.b, rays, options)}
    out["t"] = _f(shape.intersect(rays, options).t)
    out["outcome"] = "hit" if math.isfinite(out["t"]) else "missed"
    return out


EXPLAINERS = (
    (Sphere, _sphere),
    (Plane, _plane),
    (Rectangle, _rectangle),
    (Box, _box),
    (Quadric, _quadric),
    (Mesh, _mesh),
    (Instance, _instance),
    (CSG, _csg),
)

__all__ = ["explain_shape", "slab_numbers", "MAX_TRIANGLES_LISTED"]
