"""Shadow rays through the light buffer against the BVH traversal and Embree (issue 18).

The demo scene (``blend/demo.blend``, exported with ``rtcore export``; needs bpy), its camera at
``width × height``: the shadow rays from its visible points to one point light (the scene's
first point or spot light), spawned as trace mode spawns them. Side by side in one process:

* ``light buffer``: :func:`rtcore.lightbuffer.occluded` with its :class:`~rtcore.lightbuffer.Plan`
  (the buffer's build included: it is made per light and frame);
* ``traverse``: ``Scene.occluded`` in packets, as trace mode calls it (BVH built beforehand);
* ``Embree``: embreex's occlusion query (float32) over the scene's mesh triangles.

Also ``same`` (blocked / not blocked equal per ray, light buffer against traversal) and the demo
in trace mode (``combined``) with ``shadow_rays="traverse"`` and ``"auto"``, one render each.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from bench.heatmaps import load_scene
from rtcore import TraceOptions, accel, lightbuffer
from rtcore.itembuffer import items
from rtcore.spawn import spawn_rays

ROOT = Path(__file__).resolve().parents[1]


def shadow_rays(scene, camera, point, options):
    """Trace mode's shadow rays from the camera's visible points towards ``point`` (3,)."""
    rays = camera.rays()
    hits = scene.intersect(rays, options)
    seen = np.flatnonzero(hits.hit)
    P = rays.origins[seen] + rays.directions[seen] * hits.t[seen, None]
    to = point - P
    distance = np.sqrt((to * to).sum(axis=1))
    L = to / distance[:, None]
    shadow = spawn_rays(P, L, hits.normal[seen], rule=options.spawn, threshold=options.threshold)
    shadow.tmax = np.minimum(shadow.tmax, distance * (1 - 1e-9))
    return shadow


def _embree(scene, rays):
    """``(build seconds, occlusion query)`` of embreex over the scene's mesh triangles."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    start = time.perf_counter()
    corners = []
    for batch in items.gather(scene.objects)[0]:
        world = np.einsum("gij,vj->gvi", batch.world_from_object[:, :, :3], batch.mesh.vertices)
        world += batch.world_from_object[:, None, :, 3]
        corners.append(world[:, batch.mesh.faces].reshape(-1, 3, 3))
    embree = rtcore_scene.EmbreeScene()
    TriangleMesh(embree, np.concatenate(corners).astype(np.float32))
    o = (rays.origins + rays.directions * rays.tmin[:, None]).astype(np.float32)
    d = rays.directions.astype(np.float32)
    far = (rays.tmax - rays.tmin).astype(np.float32)
    embree.run(o[:1], d[:1], query="OCCLUDED", dists=far[:1])
    return time.perf_counter() - start, lambda: np.asarray(embree.run(o, d, query="OCCLUDED", dists=far)) >= 0


def case(scene, camera, repeat: int, log) -> dict:
    """The three side by side on the shadow rays of ``camera``'s visible points."""
    options = TraceOptions()
    light = next(lt for lt in scene.lights if lt.kind in ("point", "spot"))
    point = np.asarray(light.matrix)[:3, 3]
    scene.prepare(options)
    rays = shadow_rays(scene, camera, point, options)
    embree_build, embree = _embree(scene, rays)

    def buffered():
        lightbuffer._KEPT.clear()  # (the buffer is built per light and frame: its build counts)
        return lightbuffer.occluded(scene, rays, options, point, lightbuffer.Plan.of(scene, rays, point))

    def traverse():
        with accel.coherent():
            return scene.occluded(rays, options)

    times = {"light_buffer": [], "traverse": [], "embree": []}
    results = {}
    for k in range(repeat):
        for what, fn in (("embree", embree), ("light_buffer", buffered), ("traverse", traverse)):
            t0 = time.perf_counter()
            results[what] = fn()
            times[what].append(time.perf_counter() - t0)
    s = {k: float(np.median(v)) for k, v in times.items()}
    plan = lightbuffer.Plan.of(scene, rays, point)
    row = {"scene": "demo", "width": camera.width, "height": camera.height, "rays": len(rays),
           "light": light.name, "blocked": float(results["traverse"].mean()),
           "light_buffer_s": s["light_buffer"], "traverse_s": s["traverse"], "embree_s": s["embree"],
           "light_buffer_vs_embree": s["embree"] / s["light_buffer"],
           "light_buffer_vs_traverse": s["traverse"] / s["light_buffer"], "embree_build_s": embree_build,
           "pairs_per_ray": plan.pairs_per_ray, "cells": 6 * plan.buffer.n ** 2,
           "same": bool(np.array_equal(results["light_buffer"], results["traverse"])),
           "embree_agrees": float((results["embree"] == results["traverse"]).mean())}
    log(f"light buffer demo {camera.width}x{camera.height}, {len(rays)} shadow rays: {s['light_buffer']:.3f} s, "
        f"traverse {s['traverse']:.3f} s, Embree {s['embree']:.3f} s (light buffer / Embree "
        f"{row['light_buffer_vs_embree']:.2f}, x{row['light_buffer_vs_traverse']:.1f} the traversal), "
        f"{plan.pairs_per_ray:.1f} pairs/ray listed, same {row['same']}")
    return row


def trace_mode(scene, camera, log) -> dict:
    """The demo in trace mode (combined), shadow rays by the traversal, then by ``auto``."""
    from rtcore.render import render

    seconds, images = {}, {}
    for way in ("traverse", "auto"):
        t0 = time.perf_counter()
        images[way] = render(scene, camera, ("combined",), mode="trace", options=TraceOptions(shadow_rays=way),
                             workers=1)["combined"]
        seconds[way] = time.perf_counter() - t0
    row = {"scene": "demo", "width": camera.width, "height": camera.height, "trace_traverse_s": seconds["traverse"],
           "trace_auto_s": seconds["auto"], "speedup": seconds["traverse"] / seconds["auto"],
           "same": bool(np.array_equal(images["traverse"], images["auto"]))}
    log(f"demo trace mode {camera.width}x{camera.height}: shadows by traversal {seconds['traverse']:.1f} s, "
        f"auto {seconds['auto']:.1f} s (x{row['speedup']:.2f}), same image {row['same']}")
    return row


def measure(log, quick: bool = False) -> list[dict]:
    """The rows (see the module docstring): shadow rays at 640x480 (and 1280x720), trace mode."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for width, height in ((640, 480),) if quick else ((640, 480), (1280, 720)):
            scene, camera = load_scene(ROOT / "blend" / "demo.blend", Path(tmp), width)
            camera = camera.with_size(width, height) if hasattr(camera, "with_size") else camera
            rows.append(case(scene, camera, 1 if quick else 3, log))
        if not quick:
            rows.append(trace_mode(scene, camera, log))
    return rows
