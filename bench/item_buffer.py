"""Camera rays (mask + depth) through the item buffer, against the BVH traversal and Embree (issue 18).

Each benchmark mesh as one object in front of its camera (:func:`bench.render_path.scene_and_camera`)
at 640x480 and 1280x720, one process, side by side in one run:

* ``item buffer``: :func:`rtcore.itembuffer.frame_hits` (projection, the clusters' culling,
  candidates, the exact re-test and the fold: the frame's whole cost), with the lean records a
  mask and a depth pass read (as ``render()`` makes them), plus the depth image (the
  planar depth of the frame's rays, ``inf`` where nothing is hit); its one camera-independent
  build, the mesh's clusters
  (:mod:`rtcore.itembuffer.clusters`), is made beforehand and reported beside Embree's build;
* ``traverse``: the frame's camera rays through ``Scene.intersect`` in packets, as ``render()``
  casts them, plus the depth (the BVH built beforehand, its build reported beside);
* ``Embree``: embreex's ``run`` on the same rays in float32 (its build reported beside).

Timed alternately, medians of ``repeat`` (3; 1 with ``quick``, the traversal once), wall clock and
CPU (``time.process_time``, the least of the repeats: the steadier on a shared machine). Also the
candidate pairs per pixel (``pairs_px``, what the re-test sees; ``tested_px`` with other
objects), peak traced memory of the item buffer's frame (tracemalloc, an untimed run), and
``same``: the item buffer's hits (an untimed frame with full records) equal the traversal's, ``t``,
triangle, object and normal, on every pixel, the lean frame finds the same pixels, and the depth
images are equal.
"""

from __future__ import annotations

import time

import numpy as np

from bench import run
from bench.render_path import scene_and_camera
from rtcore import TraceOptions, accel, itembuffer
from rtcore.itembuffer import clusters

QUICK = [("ico-80k", 640, 480)]
FULL = [(mesh, w, h) for mesh in ("ico-80k", "rock-330k", "terrain-339k", "ico-1.3M")
        for w, h in ((640, 480), (1280, 720))]


def _embree(mesh, rays):
    """``(build seconds, trace function)`` of embreex over ``mesh`` for ``rays`` (float32)."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    start = time.perf_counter()
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, mesh.vertices[mesh.faces].astype(np.float32))
    o, d = rays.origins.astype(np.float32), rays.directions.astype(np.float32)
    scene.run(o[:1], d[:1], output=1)  # commits (builds) the BVH
    return time.perf_counter() - start, lambda: scene.run(o, d, output=1)


def _item_buffer(scene, camera, options, lean: bool = True):
    """The frame's hits and its depth image (H·W,) (``inf`` where nothing is hit); ``lean``: the
    records a mask and a depth pass read (``t``, triangle, object), as ``render()`` makes them
    for those passes (:func:`rtcore.render.lean_records`)."""
    frame = itembuffer.frame_hits(scene, camera, options, lean=lean)
    t = np.full(len(frame.rows), np.inf)
    seen = frame.hit_of >= 0
    t[seen] = frame.hits.t[frame.hit_of[seen]]
    depth = np.full(camera.width * camera.height, np.inf)
    depth[frame.rows] = camera.planar_depth(frame.rays, t)
    return frame, depth


def _traverse(scene, camera, rays, options):
    with accel.coherent():
        hits = scene.intersect(rays, options)
    return hits, camera.planar_depth(rays, hits.t)


def case(name: str, width: int, height: int, repeat: int, log) -> dict:
    """One mesh at one size: the three side by side."""
    scene, camera = scene_and_camera(name, width, height)
    options = TraceOptions()
    rays = camera.rays()
    mesh = scene.objects[0].shape
    embree_build, embree = _embree(mesh, rays)
    item_buffer_build = clusters.of(mesh).seconds
    start = time.perf_counter()
    scene.prepare(options)
    bvh_build = time.perf_counter() - start
    times = {"item_buffer": [], "traverse": [], "embree": []}
    cpu = {k: [] for k in times}
    for k in range(repeat):
        for what, fn in (("embree", embree), ("item_buffer", lambda: _item_buffer(scene, camera, options)),
                         ("traverse", lambda: _traverse(scene, camera, rays, options))):
            if what == "traverse" and k:
                continue  # slow: once
            t0, c0 = time.perf_counter(), time.process_time()
            result = fn()
            times[what].append(time.perf_counter() - t0)
            cpu[what].append(time.process_time() - c0)
            if what == "item_buffer":
                frame, depth = result
            elif what == "traverse":
                reference, traversed_depth = result
    # Every field of the full records (an untimed frame), and the timed lean frame's depth
    full, _ = _item_buffer(scene, camera, options, lean=False)
    xs, ys = camera.pixel_grid()
    got = full.at(xs, ys)
    same = all(np.array_equal(getattr(got, f), getattr(reference, f)) for f in ("t", "prim", "obj", "normal"))
    same = same and np.array_equal(depth, traversed_depth) and np.array_equal(full.hit_of, frame.hit_of)
    s = {k: float(np.median(v)) for k, v in times.items()}
    c = {k: float(np.min(v)) for k, v in cpu.items()}
    pixels = width * height
    row = {"mesh": name, "width": width, "height": height, "triangles": len(mesh.faces),
           "item_buffer_s": s["item_buffer"], "traverse_s": s["traverse"], "embree_s": s["embree"],
           "item_buffer_vs_embree": s["embree"] / s["item_buffer"],
           "traverse_vs_embree": s["embree"] / s["traverse"],
           "item_buffer_vs_traverse": s["traverse"] / s["item_buffer"],
           "item_buffer_cpu_s": c["item_buffer"], "embree_cpu_s": c["embree"], "traverse_cpu_s": c["traverse"],
           "item_buffer_vs_embree_cpu": c["embree"] / c["item_buffer"],
           "item_buffer_build_s": item_buffer_build, "bvh_build_s": bvh_build, "embree_build_s": embree_build,
           "pairs_px": frame.counts["candidates"] / pixels, "tested_px": frame.counts["tested"] / pixels,
           "fallback": frame.counts["fallback"],
           "peak_mb": run.peak_mb(lambda: _item_buffer(scene, camera, options)), "same": bool(same)}
    log(f"item buffer {name} {width}x{height}: {s['item_buffer']:.3f} s, traverse {s['traverse']:.3f} s, "
        f"Embree {s['embree']:.3f} s (item buffer / Embree {row['item_buffer_vs_embree']:.2f}, "
        f"CPU {row['item_buffer_vs_embree_cpu']:.2f}, "
        f"x{row['item_buffer_vs_traverse']:.1f} the traversal), {row['pairs_px']:.2f} pairs/px, "
        f"{row['peak_mb']:.0f} MB, same {same}")
    return row


def floor(name: str, width: int, height: int, repeat: int, log) -> dict:
    """The part of an exact frame no candidate search can save, CPU seconds against Embree's in
    one process: the hit pixels' camera rays (:meth:`Screen.rays`, the bits the traversal
    traces), the winners' re-test with the mesh's own pair test (one pair a hit pixel:
    :func:`rtcore.itembuffer.exact.tested`, the traversal's kernel) and the depth image
    (``Camera.planar_depth``). ``floor_vs_embree`` is the ratio the item buffer would reach if
    projecting, searching and folding cost nothing; ``pass_ns`` what one NumPy pass over as many
    float64 numbers as hit pixels costs here (an add into a kept array), ``take_ns`` one gather."""
    from rtcore.itembuffer import exact, items
    from rtcore.itembuffer.screen import Screen

    scene, camera = scene_and_camera(name, width, height)
    options = TraceOptions()
    rays = camera.rays()
    mesh = scene.objects[0].shape
    _, embree = _embree(mesh, rays)
    frame = itembuffer.frame_hits(scene, camera, options, lean=True)
    hit = np.flatnonzero(frame.hit_of >= 0)
    pixels, face = frame.rows[hit], frame.hits.prim[frame.hit_of[hit]]
    ys, xs = np.divmod(pixels, width)
    screen, (batch,), slot = Screen.of(camera), items.gather(scene.objects)[0], np.zeros(len(hit), dtype=np.int64)
    mesh.records(options.triangle)

    def mandatory():
        hit_rays = screen.rays(xs, ys)
        t, _, _ = exact.tested(batch, hit_rays, np.arange(len(hit)), face, slot, options)
        return camera.planar_depth(hit_rays, t)

    a, b = np.ones(len(hit)), np.ones(len(hit))
    out, index = np.empty(len(hit)), np.sort(face)
    cpu = {"floor": [], "embree": [], "pass": [], "take": []}
    for _ in range(max(3, repeat)):
        for what, fn in (("embree", embree), ("floor", mandatory), ("pass", lambda: np.add(a, b, out=out)),
                         ("take", lambda: np.take(mesh.face_normals[:, 0], index))):
            c0 = time.process_time()
            fn()
            cpu[what].append(time.process_time() - c0)
    c = {k: float(np.min(v)) for k, v in cpu.items()}
    row = {"mesh": name, "width": width, "height": height, "hit_pixels": int(len(hit)),
           "floor_cpu_s": c["floor"], "embree_cpu_s": c["embree"], "floor_vs_embree": c["embree"] / c["floor"],
           "floor_ns_per_hit": c["floor"] / max(1, len(hit)) * 1e9,
           "pass_ns": c["pass"] / max(1, len(hit)) * 1e9, "take_ns": c["take"] / max(1, len(hit)) * 1e9}
    log(f"floor {name} {width}x{height}: {len(hit)} hit px, rays + re-test + depth {c['floor']:.3f} s CPU "
        f"({row['floor_ns_per_hit']:.0f} ns a hit pixel), Embree {c['embree']:.3f} s: at most "
        f"{row['floor_vs_embree']:.2f}x Embree; a pass {row['pass_ns']:.2f} ns, a gather {row['take_ns']:.2f} ns an element")
    return row


def measure(log, quick: bool = False) -> list[dict]:
    """The rows (see the module docstring)."""
    repeat = 1 if quick else 3
    return [case(name, w, h, repeat, log) for name, w, h in (QUICK if quick else FULL)]


def markdown(rows: list[dict]) -> str:
    """The rows as docs/benchmarks.md shows them."""
    lines = ["| mesh | size | item buffer s | traversal s | Embree s | item buffer / Embree | CPU: item buffer s "
             "| CPU: Embree s | CPU: item buffer / Embree | traversal / Embree "
             "| item buffer / traversal | pairs/px | peak MB | clusters build s | BVH build s | Embree build s | same |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        lines.append(f"| {r['mesh']} | {r['width']}x{r['height']} | {r['item_buffer_s']:.3f} | {r['traverse_s']:.3f} "
                     f"| {r['embree_s']:.3f} | {r['item_buffer_vs_embree']:.3f} | {r['item_buffer_cpu_s']:.3f} "
                     f"| {r['embree_cpu_s']:.3f} | {r['item_buffer_vs_embree_cpu']:.3f} | {r['traverse_vs_embree']:.3f} "
                     f"| {r['item_buffer_vs_traverse']:.1f}x | {r['pairs_px']:.2f} | {r['peak_mb']:.0f} "
                     f"| {r.get('item_buffer_build_s', 0.0):.2f} | {r['bvh_build_s']:.2f} | {r['embree_build_s']:.2f} | {'yes' if r['same'] else 'NO'} |")
    return "\n".join(lines) + "\n"


def floor_markdown(rows: list[dict]) -> str:
    """The floor rows (:func:`floor`) as docs/benchmarks.md shows them."""
    lines = ["| mesh | size | hit pixels | rays + re-test + depth, CPU s | ns a hit pixel | Embree CPU s "
             "| at most x Embree | a pass, ns an element | a gather, ns an element |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['mesh']} | {r['width']}x{r['height']} | {r['hit_pixels']:,} | {r['floor_cpu_s']:.3f} "
                     f"| {r['floor_ns_per_hit']:.0f} | {r['embree_cpu_s']:.3f} | {r['floor_vs_embree']:.2f} "
                     f"| {r['pass_ns']:.2f} | {r['take_ns']:.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # python bench/item_buffer.py REPORT.json: the tables of a run of bench/run.py
    import json
    import sys

    if sys.argv[1] == "--floor":  # python bench/item_buffer.py --floor OUT.json: the floor rows of FULL
        run.pin_one_core()
        accel.tune_malloc()
        rows = [floor(name, w, h, 3, print) for name, w, h in FULL]
        open(sys.argv[2], "w").write(json.dumps(rows, indent=1))
        print(floor_markdown(rows))
        sys.exit(0)

    report = json.loads(open(sys.argv[1]).read())
    print(markdown(report["item_buffer"]))
    print("| goal | target | measured | met |\n|---|---|---|---|")
    for g in report["goals"]:
        print(f"| {g['goal']} | {g['target']} | {g['measured']} | {'yes' if g['met'] else '**no**'} |")
