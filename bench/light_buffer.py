"""Shadow rays through the light buffer against the BVH traversal and Embree (issue 18).

The demo scene (``blend/demo.blend``, exported with ``rtcore export``; needs bpy), its camera at
``width × height``: the shadow rays from its visible points to one point light (the scene's
first point or spot light, to its centre), spawned as trace mode spawns them. Side by side in
one process, CPU seconds (``time.process_time``: the machine is shared; Embree's threads count):

* ``light buffer``: :func:`rtcore.lightbuffer.occluded` on a kept buffer (its build, per light
  and scene, reported beside: ``light_buffer_build_s``, and the frame with it);
* ``traverse``: ``Scene.occluded`` in packets, as trace mode calls it (BVH built beforehand);
* ``Embree``: embreex's occlusion query (float32) over the scene's mesh triangles.

Also the rays' classes (empty, covered, mixed), the pairs made, looked at past the edges and
re-tested exactly, ``same`` (blocked / not blocked equal per ray, light buffer against
traversal); the demo's sun through its orthographic grid (one sample of its cone a ray); and
the demo in trace mode (``combined``) with ``shadow_rays="traverse"`` and ``"auto"``.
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


def _timed(fn, repeat: int):
    """``(result, median CPU seconds, median wall seconds)`` of ``repeat`` calls of ``fn``."""
    cpu, wall = [], []
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        result = fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return result, float(np.median(cpu)), float(np.median(wall))


def case(scene, camera, repeat: int, log) -> dict:
    """The three side by side on the shadow rays of ``camera``'s visible points."""
    from rtcore.lightbuffer import pairs

    options = TraceOptions()
    light = next(lt for lt in scene.lights if lt.kind in ("point", "spot"))
    point = np.asarray(light.matrix)[:3, 3]
    scene.prepare(options)
    rays = shadow_rays(scene, camera, point, options)
    embree_build, embree = _embree(scene, rays)

    def frame():
        lightbuffer._KEPT.clear()
        return lightbuffer.occluded(scene, rays, options, point)

    def traverse():
        with accel.coherent():
            return scene.occluded(rays, options)

    _, frame_s, _ = _timed(frame, repeat)
    for k in lightbuffer.CLASSES:
        lightbuffer.CLASSES[k] = 0
    pairs.COUNTS.update(pairs=0, looked=0, unsure=0)
    # The query: its plan (items, lines, cells) and tests, on the buffer kept from the frame
    got, lb_s, lb_wall = _timed(lambda: lightbuffer.occluded(scene, rays, options, point), repeat)
    build_s = max(frame_s - lb_s, 0.0)
    plan = lightbuffer.Plan.of(scene, rays, point)
    classes = {k: v // repeat for k, v in lightbuffer.CLASSES.items()}
    counts = {k: pairs.COUNTS[k] // repeat for k in ("pairs", "looked", "unsure")}
    want, tr_s, tr_wall = _timed(traverse, repeat)
    hit, em_s, em_wall = _timed(embree, repeat)
    row = {"scene": "demo", "width": camera.width, "height": camera.height, "rays": len(rays),
           "light": light.name, "blocked": float(want.mean()), "clock": "CPU s",
           "light_buffer_s": lb_s, "light_buffer_build_s": build_s, "traverse_s": tr_s, "embree_s": em_s,
           "wall_s": {"light_buffer": lb_wall, "traverse": tr_wall, "embree": em_wall},
           "light_buffer_vs_embree": em_s / lb_s, "light_buffer_vs_traverse": tr_s / lb_s,
           "frame_vs_embree": em_s / (lb_s + build_s), "frame_vs_traverse": tr_s / (lb_s + build_s),
           "embree_build_s": embree_build, "pairs_per_ray": plan.pairs_per_ray, "cells": 6 * plan.buffer.n ** 2,
           "classes": classes, **counts,
           "same": bool(np.array_equal(got, want)), "embree_agrees": float((hit == want).mean())}
    log(f"light buffer demo {camera.width}x{camera.height}, {len(rays)} shadow rays, CPU s: query {lb_s:.3f} "
        f"(build {build_s:.3f}), traverse {tr_s:.3f}, Embree {em_s:.4f}: light buffer / Embree "
        f"{row['light_buffer_vs_embree']:.3f} (with the build {row['frame_vs_embree']:.3f}), "
        f"x{row['light_buffer_vs_traverse']:.2f} the traversal (x{row['frame_vs_traverse']:.2f}); classes {classes}, "
        f"pairs {counts}, same {row['same']}")
    return row


def sun_case(scene, camera, repeat: int, log) -> dict:
    """The demo's sun: one shadow ray per visible point (a sample of the sun's cone, as trace mode
    makes it) through the orthographic grid, against the traversal and Embree."""
    from rtcore import lights
    from rtcore.lightbuffer import sun

    options = TraceOptions(shadow_rays="light-buffer")
    light = next(lt for lt in scene.lights if lt.kind == "sun")
    rays = camera.rays()
    hits = scene.intersect(rays, options)
    seen = np.flatnonzero(hits.hit)
    P = rays.origins[seen] + rays.directions[seen] * hits.t[seen, None]
    L, _, _ = lights.sample(light, P, np.random.default_rng(0).uniform(size=(len(P), 2)))
    rays = spawn_rays(P, L, hits.normal[seen], rule=options.spawn, threshold=options.threshold)
    embree_build, embree = _embree(scene, rays)

    def built():
        sun._KEPT.clear()
        return lightbuffer.shadowed(scene, rays, options, light)

    def traverse():
        with accel.coherent():
            return scene.occluded(rays, options)

    _, frame_s, _ = _timed(built, repeat)
    got, grid_s, _ = _timed(lambda: lightbuffer.shadowed(scene, rays, options, light), repeat)
    want, tr_s, _ = _timed(traverse, repeat)
    hit, em_s, _ = _timed(embree, repeat)
    row = {"scene": "demo", "light": light.name, "kind": "sun", "angle": float(getattr(light, "angle", 0.0)),
           "width": camera.width, "height": camera.height, "rays": len(rays), "clock": "CPU s",
           "sun_grid_s": grid_s, "sun_frame_s": frame_s, "traverse_s": tr_s, "embree_s": em_s,
           "sun_vs_traverse": tr_s / grid_s, "sun_vs_embree": em_s / grid_s, "same": bool(np.array_equal(got, want))}
    log(f"sun grid demo {camera.width}x{camera.height}, {len(rays)} rays (angle {row['angle']:.4f}), CPU s: "
        f"grid {grid_s:.3f} (with its build {frame_s:.3f}), traverse {tr_s:.3f}, Embree {em_s:.4f}: "
        f"x{row['sun_vs_traverse']:.2f} the traversal, {row['sun_vs_embree']:.3f} of Embree, same {row['same']}")
    return row


def trace_mode(scene, camera, log) -> dict:
    """The demo in trace mode (combined), shadow rays by the traversal, then by ``auto`` (CPU s)."""
    from rtcore.render import render

    seconds, wall, images = {}, {}, {}
    for way in ("traverse", "auto"):
        c0, w0 = time.process_time(), time.perf_counter()
        images[way] = render(scene, camera, ("combined",), mode="trace", options=TraceOptions(shadow_rays=way),
                             workers=1)["combined"]
        seconds[way], wall[way] = time.process_time() - c0, time.perf_counter() - w0
    row = {"scene": "demo", "width": camera.width, "height": camera.height, "clock": "CPU s",
           "trace_traverse_s": seconds["traverse"], "trace_auto_s": seconds["auto"], "wall_s": wall,
           "speedup": seconds["traverse"] / seconds["auto"], "chosen": dict(lightbuffer.CHOSEN),
           "same": bool(np.array_equal(images["traverse"], images["auto"]))}
    log(f"demo trace mode {camera.width}x{camera.height}, CPU s: shadows by traversal {seconds['traverse']:.1f}, "
        f"auto {seconds['auto']:.1f} (x{row['speedup']:.2f}), same image {row['same']}")
    return row


def measure(log, quick: bool = False, sizes=((640, 480), (1280, 720)), trace: bool = True) -> list[dict]:
    """The rows (see the module docstring): shadow rays at each of ``sizes`` (the point light and
    the sun), and trace mode at the last size."""
    from rtcore import scenefile

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        load_scene(ROOT / "blend" / "demo.blend", Path(tmp))  # (exported once, loaded at each size)
        for width, height in sizes[:1] if quick else sizes:
            scene, camera, _ = scenefile.load(Path(tmp) / "scene.json", width=width, height=height)
            rows.append(case(scene, camera, 1 if quick else 3, log))
            rows.append(sun_case(scene, camera, 1 if quick else 3, log))
        if trace and not quick:
            rows.append(trace_mode(scene, camera, log))
    return rows


if __name__ == "__main__":
    import argparse
    import json

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", action="append", help="W x H (default: 640x480 and 1280x720)")
    parser.add_argument("--no-trace", action="store_true", help="skip the trace-mode renders")
    parser.add_argument("--json", help="write the rows here")
    args = parser.parse_args()
    sizes = tuple(tuple(int(x) for x in s.lower().split("x")) for s in args.size) if args.size else ((640, 480),
                                                                                                   (1280, 720))
    out = measure(print, sizes=sizes, trace=not args.no_trace)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
