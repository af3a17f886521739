"""``render()`` against tracing the same primary rays in one call (issue 13: the render path
must cost at most 10% more than the benchmark path).

One scene (a benchmark mesh in front of the benchmark camera), a 640x480 depth pass:

* ``one call``: the frame's rays through ``Scene.intersect`` at once, in packets
  (``accel.coherent``, as ``render()`` traces primary rays), plus the planar depth;
* ``render()``: the public call, tile by tile at the default tile size, one process.

Both are timed alternately in one run (medians of ``repeat``), so their ratio holds on a
busy machine.
"""

from __future__ import annotations

import time

import numpy as np

from bench.scenes import make_mesh
from rtcore import Camera, Scene, TraceOptions, accel, tolerances
from rtcore.render import render


def _scene_and_camera(name: str, width: int, height: int):
    scene = Scene()
    scene.add(make_mesh(name), name=name, index=1)
    camera = Camera.look_at((0.0, -3.0, 0.3), (0.0, 0.0, 0.0), fov_deg=54.2, width=width, height=height)
    return scene, camera


def measure(log, quick: bool = False, repeat: int = 3) -> list[dict]:
    """Seconds of ``render()`` and of the one-call trace, and their ratio, per case."""
    out = []
    cases = ["ico-80k"] if quick else ["ico-80k", "rock-330k"]
    options = TraceOptions()
    for name in cases:
        scene, camera = _scene_and_camera(name, 640, 480)
        scene.prepare(options)

        def one_call():
            rays = camera.rays()
            with accel.coherent():
                hits = scene.intersect(rays, options)
            return np.where(hits.hit, camera.planar_depth(rays, np.where(hits.hit, hits.t, 0.0)), np.inf)

        def rendered():
            return render(scene, camera, ("depth",), workers=1)["depth"]

        times = {"one": [], "render": []}
        for _ in range(repeat):
            for key, fn in (("one", one_call), ("render", rendered)):
                t0 = time.perf_counter()
                image = fn()
                times[key].append(time.perf_counter() - t0)
        same = bool(np.array_equal(one_call().reshape(camera.shape), rendered()))
        one, ren = float(np.median(times["one"])), float(np.median(times["render"]))
        row = {"case": f"{name} 640x480 depth, tiles of {tolerances.TILE_SIZE} px", "one_call_s": one,
               "render_s": ren, "ratio": ren / one, "same_depth": same}
        log(f"render path {name}: one call {one:.3f} s, render() {ren:.3f} s, ratio {ren / one:.2f}, "
            f"same depth: {same}")
        out.append(row)
    return out
