"""``render()`` against tracing the same primary rays in one call (issue 13: the render path
must cost at most 10% more than the benchmark path).

One scene (a benchmark mesh in front of the benchmark camera; the terrain through its own
grazing camera), a 640x480 depth pass, one process:

* ``one call``: the frame's rays through ``Scene.intersect`` at once, in packets
  (``accel.coherent``, as ``render()`` traces primary rays), plus the planar depth;
* ``render()``: the public call at the default tile size, its tiles cast in batches
  (:func:`rtcore.render.tile_batches`);
* ``tile by tile``: ``render()`` with one trace call per tile (``TILE_BATCH_RAYS = 1``, how
  it rendered before the batches), for the record.

The three are timed alternately in one run (medians of ``repeat``: 5, 3 with ``quick``): wall seconds and the
process's CPU seconds. The ratio the goal reads is the CPU one (one thread, so CPU time is the
work done; wall time also counts the other jobs of a shared machine); both are reported.
"""

from __future__ import annotations

import time

import numpy as np

from bench.scenes import MESHES, make_mesh, terrain_camera
from rtcore import Camera, Scene, TraceOptions, accel, tolerances
from rtcore.render import render

QUICK_CASES = ["ico-80k"]
FULL_CASES = ["ico-80k", "rock-330k", "terrain-339k", "ico-1.3M"]


def scene_and_camera(name: str, width: int, height: int):
    """Mesh ``name`` as one object (pass index 1) and its benchmark camera."""
    scene = Scene()
    scene.add(make_mesh(name), name=name, index=1)
    if MESHES[name][1] is None:
        return scene, terrain_camera(width, height)
    camera = Camera.look_at((0.0, -3.0, 0.3), (0.0, 0.0, 0.0), fov_deg=54.2, width=width, height=height)
    return scene, camera


def _tile_by_tile(fn):
    """``fn`` run with one trace call per tile (no batches)."""
    def run():
        saved = tolerances.TILE_BATCH_RAYS
        tolerances.TILE_BATCH_RAYS = 1
        try:
            return fn()
        finally:
            tolerances.TILE_BATCH_RAYS = saved
    return run


def measure(log, quick: bool = False, repeat: int | None = None, cases=None) -> list[dict]:
    """Wall and CPU seconds of the one-call trace, ``render()`` and ``render()`` tile by tile,
    and their ratios, per case (dicts with ``case``, ``one_call_s``, ``render_s``,
    ``tile_by_tile_s``, the ``*_cpu_s`` twins, ``ratio`` (CPU), ``ratio_wall``, ``same_depth``)."""
    out = []
    options = TraceOptions()
    repeat = repeat or (3 if quick else 5)
    for name in cases or (QUICK_CASES if quick else FULL_CASES):
        scene, camera = scene_and_camera(name, 640, 480)
        scene.prepare(options)

        def one_call():
            rays = camera.rays()
            with accel.coherent():
                hits = scene.intersect(rays, options)
            depth = np.where(hits.hit, camera.planar_depth(rays, np.where(hits.hit, hits.t, 0.0)), np.inf)
            return depth.reshape(camera.shape)

        def rendered():
            return render(scene, camera, ("depth",), workers=1)["depth"]

        runs = {"one_call": one_call, "render": rendered, "tile_by_tile": _tile_by_tile(rendered)}
        wall = {key: [] for key in runs}
        cpu = {key: [] for key in runs}
        images = {}
        for _ in range(repeat):
            for key, fn in runs.items():
                t0, c0 = time.perf_counter(), time.process_time()
                images[key] = fn()
                wall[key].append(time.perf_counter() - t0)
                cpu[key].append(time.process_time() - c0)
        same = all(np.array_equal(images["one_call"], images[key]) for key in ("render", "tile_by_tile"))
        row = {"case": f"{name} 640x480 depth, tiles of {tolerances.TILE_SIZE} px", "mesh": name,
               "tile_size": tolerances.TILE_SIZE, "batch_rays": tolerances.TILE_BATCH_RAYS,
               "repeat": repeat, "same_depth": same}
        for key in runs:
            row[f"{key}_s"] = float(np.median(wall[key]))
            row[f"{key}_cpu_s"] = float(np.median(cpu[key]))
        row["ratio"] = row["render_cpu_s"] / row["one_call_cpu_s"]
        row["ratio_wall"] = row["render_s"] / row["one_call_s"]
        row["ratio_tile_by_tile"] = row["tile_by_tile_cpu_s"] / row["one_call_cpu_s"]
        log(f"render path {name}: one call {row['one_call_cpu_s']:.3f} s CPU ({row['one_call_s']:.3f} wall), "
            f"render() {row['render_cpu_s']:.3f} s ({row['render_s']:.3f}), ratio {row['ratio']:.2f} "
            f"(wall {row['ratio_wall']:.2f}); tile by tile {row['ratio_tile_by_tile']:.2f}; same depth: {same}")
        out.append(row)
    return out
