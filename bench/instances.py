"""Many instances of one mesh: the grouped top level against one call per object (issue 13).

A geometry-nodes-like scatter: ``n`` instances (240 and 10,000) of one icosphere of 5,120
triangles, each randomly turned, scaled (slightly non-uniformly, some mirrored) and placed on a
square field, on a ground plane (an ordinary object), seen by a 640x480 pinhole camera from
above at an angle (320x240 with ``quick``). Per case, side by side in one run (the two
variants alternate, medians of ``repeat``):

* **grouped**: ``Scene.intersect`` (instances traced a group at a time, :mod:`rtcore.shapes.instances`);
* **per object**: ``Scene.intersect(per_object=True)``, one call per object (the slow twin);
* the same two for shadow rays (``Scene.occluded``) from the primary hits to a point;
* **Embree** (embreex): its Python API has no instancing (only ``TriangleMesh`` and
  ``ElementMesh``), so Embree traces the *flattened* scene (every instance's triangles moved
  to the world, one mesh); only for 240 instances (10,000 would be 51M triangles).

Primary rays are traced inside ``accel.coherent()``, as ``render()`` traces them.

Each row (dict) of :func:`measure`:

``case`` (str), ``instances`` (int), ``triangles_per_mesh`` (int), ``rays`` (int),
``pairs_per_ray`` (float: (ray, object) pairs the top level hands out, per ray),
``grouped_s``, ``per_object_s`` (float: median seconds of the primary-ray trace),
``speedup`` (``per_object_s / grouped_s``), ``same_hits`` (bool: object id, t, primitive,
uv and normals identical), ``shadow_grouped_s``, ``shadow_per_object_s``,
``shadow_speedup``, ``same_shadow`` (bool), ``embree_build_s``, ``embree_s`` (float: the
flattened scene), ``vs_embree`` (``embree_s / grouped_s``: rtcore's throughput relative
to Embree's). Values that were not measured are None: Embree at 10,000 instances, and the
per-object twin at 10,000 with ``quick`` (it costs about 12 ms an object, two minutes a
query; without ``quick`` it runs once, not ``repeat`` times).

**Scatters in .blend files, whole processes** (:func:`measure_scatter`, ``--scatter``; issue 18):
``blend/scatter_100k.blend`` and ``blend/scatter_1m.blend`` (``blend/build_scatter.py``: Distribute
Points on Faces, Instance on Points of a ten-mesh collection, random pick, rotation and scale) at
320x240, mask and depth, 2 threads each: ``rtcore render X.blend --passes index,depth`` against
Cycles through bpy (:mod:`bench.cycles_blend`'s referee recipe), alternated run by run. Each run is
one whole process (start, bpy, open, evaluation, export, trace, EXR), timed from outside with its
peak memory (the largest single process of its tree, ``ru_maxrss`` of ``os.wait4``). Row fields:
``instances``, ``rtcore_s``, ``cycles_s`` (wall medians), ``ratio`` (their ratio), ``ratio_pairs``
(run by run), ``rtcore_peak_mb``, ``cycles_peak_mb``, ``index_agree`` (fraction of pixels of equal
Object Index), ``iou`` (pass index -> IoU of the two masks), ``depth_rel_median``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rtcore import Camera, Instance, Mesh, Rays, Scene, TraceOptions, accel

#: Icosphere subdivisions of the instanced mesh (Blender's count: 5 gives 5,120 triangles).
SUBDIVISIONS = 5
#: Embree gets the flattened scene up to this many triangles.
EMBREE_MAX_TRIANGLES = 3_000_000


def scatter_scene(n: int, width: int = 640, height: int = 480, seed: int = 20261216) -> tuple[Scene, Camera, Mesh]:
    """``n`` instances of one icosphere scattered on a square field (spacing 1), a ground
    plane under them, and a camera that frames the field from above at an angle."""
    rng = np.random.default_rng(seed)
    mesh = Mesh.icosphere(SUBDIVISIONS, radius=0.5)
    side = int(np.ceil(np.sqrt(n)))
    cells = rng.permutation(side * side)[:n]
    xy = np.stack((cells % side, cells // side), axis=1) - (side - 1) / 2 + rng.uniform(-0.3, 0.3, (n, 2))
    scene = Scene()
    ground = Mesh.grid_plane(1, 1, size=side + 2.0)
    scene.add(ground, name="ground", index=1)
    for k in range(n):
        # A turn about z and a tilt, a random scale (a few mirrored), placed on the field
        a, tilt = rng.uniform(0, 2 * np.pi), rng.uniform(-0.3, 0.3)
        Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        Rx = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
        S = np.diag(rng.uniform(0.6, 1.0) * rng.uniform(0.85, 1.15, 3) * np.where(rng.uniform() < 0.1, -1, 1))
        M = np.eye(4)
        M[:3, :3] = Rz @ Rx @ S
        M[:3, 3] = (xy[k, 0], xy[k, 1], 0.35)
        scene.add(Instance(mesh, M), name=f"rock{k}", index=2 + k)
    reach = 0.75 * side
    camera = Camera.look_at((0.0, -1.3 * reach, 0.9 * reach), (0.0, -0.1 * reach, 0.0), fov_deg=50.0,
                            width=width, height=height)
    return scene, camera, mesh


def flattened_triangles(scene: Scene) -> np.ndarray:
    """(F, 3, 3) float32: every object's triangles in world space (for Embree)."""
    out = []
    for obj in scene.objects:
        shape, M = obj.shape, np.eye(4)
        if isinstance(shape, Instance):
            shape, M = shape.shape, shape.matrix
        corners = shape.vertices[shape.faces]
        out.append((corners @ M[:3, :3].T + M[:3, 3]).astype(np.float32))
    return np.concatenate(out)


def _embree(scene: Scene, rays: Rays):
    """(build s, trace s) of Embree on the flattened scene, or (None, None) when too big."""
    if sum(len(o.shape.shape.faces) if isinstance(o.shape, Instance) else len(o.shape.faces)
           for o in scene.objects) > EMBREE_MAX_TRIANGLES:
        return None, None
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    t0 = time.perf_counter()
    embree = rtcore_scene.EmbreeScene()
    TriangleMesh(embree, flattened_triangles(scene))
    o, d = rays.origins.astype(np.float32), rays.directions.astype(np.float32)
    embree.run(o[:1], d[:1], output=1)  # the first call commits (builds) the BVH
    build = time.perf_counter() - t0
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        embree.run(o, d, output=1)
        times.append(time.perf_counter() - t0)
    return build, float(np.median(times))


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("obj", "t", "prim", "uv", "normal",
                                                                       "shading_normal"))


def _alternate(variants: dict, repeat: int, slow: tuple = (), slow_repeat: int | None = None) -> dict:
    """Median seconds of each variant, the variants run alternately ``repeat`` times (those
    named in ``slow`` only in the first ``slow_repeat`` rounds; 0: never, then None)."""
    slow_repeat = repeat if slow_repeat is None else slow_repeat
    times = {key: [] for key in variants}
    for round_ in range(repeat):
        for key, fn in variants.items():
            if key in slow and round_ >= slow_repeat:
                continue
            t0 = time.perf_counter()
            fn()
            times[key].append(time.perf_counter() - t0)
    return {key: float(np.median(v)) if v else None for key, v in times.items()}


def _ratio(a, b):
    return None if a is None or b is None else a / b


def measure(log, quick: bool = False, repeat: int | None = None) -> list[dict]:
    """Grouped against per-object tracing (and Embree) for 240 and 10,000 instances."""
    width, height = (320, 240) if quick else (640, 480)
    repeat = repeat or (1 if quick else 3)
    options = TraceOptions()
    out = []
    for n in (240, 10_000):
        scene, camera, mesh = scatter_scene(n, width, height)
        scene.prepare(options)
        rays = camera.rays()

        def primary(per_object):
            with accel.coherent():
                return scene.intersect(rays, options, per_object=per_object)

        # The slow twin costs about 12 ms an object: at 10,000 once (skipped with quick)
        slow_repeat = (0 if quick else 1) if n > 1000 else None
        grouped = primary(False)  # (warm: the top-level structure is built here)
        alone = primary(True) if slow_repeat != 0 else None
        # Shadow rays from the primary hits towards a point light
        hit = np.flatnonzero(grouped.hit)
        P = rays.point(np.where(grouped.hit, grouped.t, 0.0))[hit]
        P = P + 1e-6 * grouped.normal[hit]
        to_light = np.array([3.0, -4.0, 0.6 * np.sqrt(n) + 4.0]) - P
        dist = np.linalg.norm(to_light, axis=1)
        shadow = Rays(P, to_light / dist[:, None], tmin=1e-6, tmax=dist)

        def shadowed(per_object):
            with accel.coherent():
                return scene.occluded(shadow, options, per_object=per_object)

        timed = _alternate({"grouped": lambda: primary(False), "alone": lambda: primary(True),
                            "shadow_grouped": lambda: shadowed(False), "shadow_alone": lambda: shadowed(True)},
                           repeat, slow=("alone", "shadow_alone"), slow_repeat=slow_repeat)
        pairs = len(scene._pairs(rays, options)[0])
        e_build, e_trace = _embree(scene, rays)
        row = {
            "case": f"{n} instances of ico-{len(mesh.faces)} on a ground plane, {width}x{height}",
            "instances": n, "triangles_per_mesh": len(mesh.faces), "rays": len(rays),
            "pairs_per_ray": pairs / len(rays),
            "grouped_s": timed["grouped"], "per_object_s": timed["alone"],
            "speedup": _ratio(timed["alone"], timed["grouped"]),
            "same_hits": None if alone is None else _same(grouped, alone),
            "shadow_grouped_s": timed["shadow_grouped"], "shadow_per_object_s": timed["shadow_alone"],
            "shadow_speedup": _ratio(timed["shadow_alone"], timed["shadow_grouped"]),
            "same_shadow": None if alone is None else bool(np.array_equal(shadowed(False), shadowed(True))),
            "embree_build_s": e_build, "embree_s": e_trace, "vs_embree": _ratio(e_trace, timed["grouped"]),
        }
        embree = "" if e_trace is None else f", Embree (flattened) {e_trace:.3f} s: rtcore at {row['vs_embree']:.3f}"
        if alone is None:
            twin = "per object skipped (quick)"
        else:
            twin = (f"per object {row['per_object_s']:.3f} s (x{row['speedup']:.2f}, same: {row['same_hits']}); "
                    f"shadows {row['shadow_grouped_s']:.3f} s vs {row['shadow_per_object_s']:.3f} s "
                    f"(x{row['shadow_speedup']:.2f}, same: {row['same_shadow']})")
        log(f"instances {n}: grouped {row['grouped_s']:.3f} s, {twin}; {row['pairs_per_ray']:.2f} pairs a ray{embree}")
        out.append(row)
    return out


# -- whole .blend processes against Cycles -------------------------------------------------

ROOT = Path(__file__).resolve().parent.parent
#: Instances -> the scatter file (blend/build_scatter.py).
SCATTERS = {100_000: ROOT / "blend" / "scatter_100k.blend", 1_000_000: ROOT / "blend" / "scatter_1m.blend"}
SCATTER_SIZE, SCATTER_THREADS = (320, 240), 2


def whole_process(command: list[str]) -> dict:
    """Wall and CPU seconds and peak memory (MB, the largest single process of its tree) of one run."""
    from bench.cycles_blend import BenchError, _every_cpu

    with tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=err, preexec_fn=_every_cpu)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - start
        if status != 0:
            err.seek(0)
            raise BenchError(f"{' '.join(command)} failed: {err.read().decode(errors='replace')[-300:]}")
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "peak_mb": usage.ru_maxrss / 1024}


def masks_iou(folder: Path) -> dict:
    """Pass index -> IoU of rtcore's and Cycles' masks of it (``rtcore.exr``, ``cycles.exr`` in ``folder``)."""
    from rtcore.io.images import read_exr
    from rtcore.passes import PASSES

    ours, theirs = (PASSES["index"].from_file(read_exr(folder / f)["index"]) for f in ("rtcore.exr", "cycles.exr"))
    iou = {}
    for k in np.union1d(np.unique(ours), np.unique(theirs)):
        a, b = ours == k, theirs == k
        iou[int(k)] = float((a & b).sum() / (a | b).sum())
    return iou


def measure_scatter(log, runs: int = 3, counts=(100_000, 1_000_000)) -> list[dict]:
    """rtcore against Cycles on each scatter, ``runs`` alternated pairs (one for a million)."""
    from bench.cycles_blend import agreement, commands

    rows = []
    for n in counts:
        with tempfile.TemporaryDirectory(prefix="rtcore-scatter-") as tmp:
            folder = Path(tmp)
            cmd = commands(SCATTERS[n], folder, *SCATTER_SIZE, SCATTER_THREADS)
            times = {"rtcore": [], "cycles": []}
            for _ in range(runs if n <= 100_000 else 1):
                for engine in ("rtcore", "cycles"):
                    times[engine].append(whole_process(cmd[engine]))
            row = {"instances": n, "file": SCATTERS[n].name, "width": SCATTER_SIZE[0], "height": SCATTER_SIZE[1],
                   "threads": SCATTER_THREADS, "runs": len(times["rtcore"]), **agreement(folder),
                   "iou": masks_iou(folder)}
        for engine, values in times.items():
            row[f"{engine}_s"] = float(np.median([v["wall_s"] for v in values]))
            row[f"{engine}_cpu_s"] = float(np.median([v["cpu_s"] for v in values]))
            row[f"{engine}_peak_mb"] = float(max(v["peak_mb"] for v in values))
        row["ratio"] = row["rtcore_s"] / row["cycles_s"]
        row["ratio_pairs"] = [round(a["wall_s"] / b["wall_s"], 3) for a, b in zip(times["rtcore"], times["cycles"])]
        log(f"scatter {n:,} instances: rtcore {row['rtcore_s']:.2f} s ({row['rtcore_peak_mb']:.0f} MB peak), Cycles "
            f"{row['cycles_s']:.2f} s ({row['cycles_peak_mb']:.0f} MB): ratio {row['ratio']:.2f}; index agrees on "
            f"{row['index_agree']:.5f} of the pixels, least IoU {min(row['iou'].values()):.4f}")
        rows.append(row)
    return rows


if __name__ == "__main__":
    if "--scatter" in sys.argv:
        sys.path.insert(0, str(ROOT))
        found = measure_scatter(print, runs=1 if "--quick" in sys.argv else 3)
        from rtcore.io.atomic import atomic_open

        with atomic_open(ROOT / "bench" / "results" / "instances_scatter.json", "w") as f:
            f.write(json.dumps({"machine": f"{os.uname().machine}, {os.cpu_count()} CPUs", "rows": found}, indent=1))
    else:
        for r in measure(print, quick="--quick" in sys.argv):
            print(r)
