"""rtcore benchmark: every acceleration structure against Embree, trimesh and brute force.

Usage::

    python bench/run.py [--quick] [--json FILE] [--md FILE] [--repeat N]

Side by side in one run, on one core (the process pins itself to one CPU, so
Embree's threads and NumPy share the same single core): primary rays of a
640×480 pinhole camera at generated meshes (icospheres of about 1k, 80k and
1.3M triangles and an uneven displaced "rock", see :mod:`bench.scenes`).

* rtcore with each structure (``bvh``, ``grid``, ``octree``; ``bounds`` and
  ``none`` on a ray sample, scaled): build seconds, trace seconds, Mrays/s,
  peak traced memory (tracemalloc, in a separate untimed run);
* Embree through embreex (the reference for hit distances): the fraction of
  rays whose hit agrees (both miss, or both hit with ``|t - t_embree| <=
  AGREE_REL * t``);
* trimesh's ``RayMeshIntersector`` (rtree + NumPy) on a ray sample, scaled.

Then the cases of issue 13 (each its own module, ``measure(log, quick) -> list[dict]``;
``--extras`` picks them): ``render_path`` (``render()`` against one trace call),
``instances`` (240 and 10,000 instances, grouped top level), ``secondary`` (mirror and
diffuse rays against Embree) and ``cycles_blend`` (whole ``rtcore render X.blend`` processes
against Cycles, mask + depth at 1280x720, 2 threads each; its children get every CPU). A case
whose module is absent is skipped with one line.

``--quick`` runs the two smaller icospheres and the quick extras. The JSON holds every figure;
the markdown tables and the goals are what ``docs/benchmarks.md`` shows.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.scenes import MESHES, camera_rays, make_mesh, mesh_rays  # noqa: E402
from rtcore import accel  # noqa: E402
from rtcore.rays import DEFAULT_OPTIONS, Rays  # noqa: E402

#: Relative tolerance on t for "agrees with Embree" (Embree works in float32).
AGREE_REL = 1e-4
#: Pairs (rays × triangles) the brute-force and bounds runs may test.
BRUTE_PAIRS = 4e7
#: Seconds trimesh may take (its ray sample is sized from a first small try).
TRIMESH_SECONDS = 4.0
#: Structures whose full-frame run is skipped above this many triangles (too slow).
FULL_FRAME_LIMIT = {"grid": 2_000_000, "octree": 2_000_000}

#: The cases of issue 13 after the meshes: module of bench/ -> what its rows measure.
EXTRAS = {
    "render_path": "render() against the same frame traced in one call",
    "instances": "240 and 10,000 instances: grouped top level against one call per object",
    "secondary": "secondary rays (mirror, diffuse) against Embree",
    "cycles_blend": "whole .blend renders against Cycles (mask + depth, 1280x720, 2 threads each)",
    "item_buffer": "camera rays (mask + depth) through the item buffer against the traversal and Embree",
    "path_goals": "path mode against Cycles on issue 20's goal scenes (Combined; equal samples for the speed)",
    "path_realworld": "path mode against Cycles on the demo and the shared real files (compare --combined's verdict)",
}

#: The extras of ``--quick`` (the others take minutes even in their quick form).
QUICK_EXTRAS = ["render_path"]

QUICK_MESHES = ["ico-1k", "ico-80k"]
FULL_MESHES = ["ico-1k", "ico-80k", "rock-330k", "terrain-339k", "ico-1.3M"]


def pin_one_core() -> int | None:
    """Run this process (and Embree's threads) on one CPU; returns it (None if unsupported)."""
    try:
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[-1]})
        return cpus[-1]
    except (AttributeError, OSError):
        return None


def timed(fn, repeat: int = 1):
    """(median seconds, last result) of ``repeat`` calls of ``fn``."""
    times, result = [], None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), result


def peak_mb(fn) -> float:
    """Peak memory traced by tracemalloc (NumPy arrays included) while ``fn`` runs, MB."""
    tracemalloc.start()
    tracemalloc.reset_peak()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def agreement(t: np.ndarray, t_ref: np.ndarray) -> float:
    """Fraction of rays whose nearest hit agrees with the reference (both miss, or close t)."""
    hit, hit_ref = np.isfinite(t), np.isfinite(t_ref)
    same = (hit == hit_ref)
    both = hit & hit_ref
    same[both] = np.abs(t[both] - t_ref[both]) <= AGREE_REL * t_ref[both]
    return float(same.mean())


def sample_rays(rays: Rays, count: int, seed: int = 0) -> tuple[Rays, np.ndarray]:
    """A seeded random sample of ``count`` rays (and their indices)."""
    count = max(1, min(len(rays), int(count)))
    idx = np.sort(np.random.default_rng(seed).choice(len(rays), count, replace=False))
    return rays.subset(idx), idx


def run_embree(mesh, rays: Rays):
    """Embree build and trace; returns (build_s, trace_s, t) with t = inf for misses."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    def build():
        scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene, mesh.vertices[mesh.faces].astype(np.float32))
        return scene

    build_s, scene = timed(build)
    o = rays.origins.astype(np.float32)
    d = rays.directions.astype(np.float32)
    t0 = time.perf_counter()
    result = scene.run(o, d, output=1)  # first call also commits (builds) the BVH
    first = time.perf_counter() - t0
    trace_s, result = timed(lambda: scene.run(o, d, output=1), 2)
    build_s += max(0.0, first - trace_s)
    t = np.asarray(result["tfar"], dtype=np.float64)
    t[np.asarray(result["geomID"]) < 0] = np.inf
    t[~np.isfinite(t) | (t > 1e30)] = np.inf
    return build_s, trace_s, t


def run_trimesh(mesh, rays: Rays, t_ref: np.ndarray, budget: float):
    """trimesh's RayMeshIntersector on a sample sized to ``budget`` seconds."""
    import trimesh
    from trimesh.ray.ray_triangle import RayMeshIntersector

    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    t0 = time.perf_counter()
    inter = RayMeshIntersector(tm)
    _ = inter.intersects_first(rays.origins[:1], rays.directions[:1])  # builds the rtree
    build_s = time.perf_counter() - t0
    probe, _ = sample_rays(rays, 8, seed=1)
    t_probe, _ = timed(lambda: inter.intersects_first(probe.origins, probe.directions))
    count = int(np.clip(budget / max(t_probe / len(probe), 1e-9), 8, len(rays)))
    sub, idx = sample_rays(rays, count, seed=2)
    trace_s, tri = timed(lambda: inter.intersects_first(sub.origins, sub.directions))
    # distances of the sampled hits, for agreement
    t = np.full(len(sub), np.inf)
    hit = tri >= 0
    if hit.any():
        locs, ray_i, tri_i = inter.intersects_location(sub.origins[hit], sub.directions[hit],
                                                       multiple_hits=False)
        rows = np.flatnonzero(hit)[ray_i]
        t[rows] = np.linalg.norm(locs - sub.origins[rows], axis=1)
    return build_s, trace_s, len(sub), agreement(t, t_ref[idx])


def run_rtcore(kind: str, mesh, rays: Rays, t_ref: np.ndarray, repeat: int, sample: int | None,
               structure=None, packets: bool = False):
    """Build ``kind`` over the mesh (unless given) and trace (all rays, or a seeded sample),
    per ray or in packets (``accel.coherent``; then no node counts)."""
    lo, hi = mesh.triangle_bounds()
    if structure is None:
        build_s, structure = timed(lambda: accel.build(kind, lo, hi))
    else:
        build_s = 0.0
    if sample is not None and sample < len(rays):
        sub, idx = sample_rays(rays, sample, seed=3)
    else:
        sub, idx = rays, np.arange(len(rays))
    pair_test = mesh.pair_test(DEFAULT_OPTIONS, sub)

    def trace():
        with accel.coherent(packets):
            return structure.nearest(sub, pair_test)

    trace_s, (t, item, _, _) = timed(trace, repeat)
    mem = peak_mb(trace)
    stats = {}
    if len(sub) <= 400_000 and not packets:
        structure.nearest(sub, pair_test, stats=stats)
    return {
        "build_s": build_s,
        "trace_s": trace_s,
        "rays_traced": len(sub),
        "agree": agreement(t, t_ref[idx]),
        "peak_mb": mem,
        "nodes_per_ray": float(stats["nodes"].mean()) if stats else None,
        "tests_per_ray": float(stats["tests"].mean()) if stats else None,
        "t": t if len(sub) == len(rays) else None,
        "structure": structure,
    }


def bench_mesh(name: str, rays: Rays, structures, repeat: int, log, quick: bool = False) -> dict:
    """Every engine on mesh ``name`` in one run (the BVH per ray, then in packets)."""
    mesh = make_mesh(name)
    if MESHES[name][1] is None:  # the terrain has its own (grazing) camera
        rays = mesh_rays(name, 640, 480)
    n_tri = len(mesh.faces)
    log(f"{name}: {n_tri} triangles")
    rows = []

    def add(engine, build_s, trace_s, rays_traced, agree, **extra):
        mrays = rays_traced / trace_s / 1e6 if trace_s > 0 else float("inf")
        rows.append({"engine": engine, "build_s": build_s, "trace_s_frame": len(rays) / (mrays * 1e6),
                     "mrays_s": mrays, "rays_traced": rays_traced, "sampled": rays_traced < len(rays),
                     "agree_embree": agree, **extra})
        log(f"  {engine:14s} build {build_s:8.3f} s  {mrays:9.4f} Mrays/s  agree {agree:.5f}"
            + (f"  (sample of {rays_traced})" if rays_traced < len(rays) else ""))

    # Embree: the reference
    e_build, e_trace, t_ref = run_embree(mesh, rays)
    add("embree", e_build, e_trace, len(rays), 1.0, hit_fraction=float(np.isfinite(t_ref).mean()))
    for kind in structures:
        sample = None
        if kind in ("none", "bounds"):
            sample = int(max(16, BRUTE_PAIRS / n_tri / (4 if quick else 1)))
        elif n_tri > FULL_FRAME_LIMIT.get(kind, np.inf):
            continue
        r = run_rtcore(kind, mesh, rays, t_ref, repeat if kind == "bvh" else 1, sample)
        r.pop("t")
        structure = r.pop("structure")
        add(f"rtcore-{kind}", r.pop("build_s"), r.pop("trace_s"), r.pop("rays_traced"),
            r.pop("agree"), **r)
        if kind == "bvh":
            p = run_rtcore(kind, mesh, rays, t_ref, repeat, None, structure, packets=True)
            p.pop("t"), p.pop("structure"), p.pop("build_s")
            add("rtcore-bvh-packets", rows[-1]["build_s"], p.pop("trace_s"), p.pop("rays_traced"),
                p.pop("agree"), **p)
    tb, tt, count, agree = run_trimesh(mesh, rays, t_ref, TRIMESH_SECONDS / (3 if quick else 1))
    add("trimesh", tb, tt, count, agree)
    return {"mesh": name, "triangles": n_tri, "results": rows}


def run_extra(name: str, log, quick: bool) -> list[dict] | None:
    """The rows of extra case ``name`` (module ``bench.<name>``), or None (one line) when
    its module is absent."""
    try:
        module = importlib.import_module(f"bench.{name}")
    except ModuleNotFoundError as exc:
        if exc.name not in (f"bench.{name}", "bench"):
            raise
        log(f"{name}: skipped (bench/{name}.py is not there)")
        return None
    start = time.perf_counter()
    rows = module.measure(log, quick=quick)
    log(f"{name}: {time.perf_counter() - start:.0f} s")
    return rows


def big_frame_memory(log, kind: str = "trace") -> dict:
    """The 1920×1080 memory figure of ``kind`` ("trace": nearest hits in one call; "render":
    ``render()`` of the index and depth passes), measured in a fresh process (its own peak RSS)."""
    import subprocess

    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--big-frame", kind],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        log(f"1920x1080 memory run ({kind}) failed: {proc.stderr.strip().splitlines()[-1:]}")
        return {}
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    log(f"1920x1080 {kind} at 1.3M triangles (fresh process): max RSS {result['max_rss_mb']:.0f} MB "
        f"(mesh + BVH build + {kind}), traced peak during the {kind} {result['trace_peak_mb']:.0f} MB, "
        f"{kind} {result['trace_s']:.1f} s")
    return result


def _high_water_mb() -> float:
    """This process's peak resident memory, MB (``VmHWM``; ``ru_maxrss`` survives exec on Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _big_frame(kind: str = "trace") -> dict:
    """Mesh, BVH and a 1920×1080 frame at 1.3M triangles, in this process: a nearest-hit
    trace of its rays in one call (``kind="trace"``) or ``render()`` of index and depth."""
    accel.tune_malloc()
    mesh = make_mesh("ico-1.3M")
    if kind == "render":
        from rtcore import Camera, Scene
        from rtcore.render import render

        scene = Scene()
        scene.add(mesh, index=1)
        camera = Camera.look_at((0.0, -3.0, 0.3), (0.0, 0.0, 0.0), fov_deg=54.2, width=1920, height=1080)
        scene.prepare()
        run = lambda: render(scene, camera, ("index", "depth"), workers=1)  # noqa: E731
        tree_mb = 0.0
    else:
        lo, hi = mesh.triangle_bounds()
        structure = accel.build("bvh", lo, hi)
        rays = camera_rays(1920, 1080, focal=625.0 * 3)
        pair_test = mesh.pair_test(DEFAULT_OPTIONS, rays)
        run = lambda: structure.nearest(rays, pair_test)  # noqa: E731
        tree_mb = structure.tree.nbytes / 1e6
    trace_s, _ = timed(run)
    rss = _high_water_mb()
    mem = peak_mb(run)
    return {"kind": kind, "width": 1920, "height": 1080, "triangles": len(mesh.faces), "trace_peak_mb": mem,
            "max_rss_mb": rss, "trace_s": trace_s, "tree_mb": tree_mb}


#: The extras' markdown tables: (header, row key, format) per column.
EXTRA_COLUMNS = {
    "render_path": [("case", "case", "{}"), ("one call CPU s", "one_call_cpu_s", "{:.3f}"),
                    ("render() CPU s", "render_cpu_s", "{:.3f}"), ("ratio (CPU)", "ratio", "{:.2f}"),
                    ("ratio (wall)", "ratio_wall", "{:.2f}"), ("tile by tile (CPU)", "ratio_tile_by_tile", "{:.2f}"),
                    ("same depth", "same_depth", "{}")],
    "instances": [("case", "case", "{}"), ("pairs/ray", "pairs_per_ray", "{:.2f}"), ("grouped s", "grouped_s", "{:.3f}"),
                  ("per object s", "per_object_s", "{:.3f}"), ("speed-up", "speedup", "{:.2f}"),
                  ("shadows grouped s", "shadow_grouped_s", "{:.3f}"), ("shadow speed-up", "shadow_speedup", "{:.2f}"),
                  ("vs Embree (flattened)", "vs_embree", "{:.3f}"), ("same hits", "same_hits", "{}")],
    "secondary": [("case", "case", "{}"), ("rays", "rays", "{:,}"), ("hits", "hit_fraction", "{:.2f}"),
                  ("per ray / Embree", "per_ray_vs_embree", "{:.3f}"), ("stream / Embree", "stream_vs_embree", "{:.3f}"),
                  ("auto / Embree", "auto_vs_embree", "{:.3f}"), ("stream / per ray", "stream_vs_per_ray", "{:.2f}"),
                  ("same", "same", "{}")],
    "cycles_blend": [("scene", "scene", "{}"), ("triangles", "triangles", "{:,}"), ("objects", "objects", "{}"),
                     ("rtcore s", "rtcore_s", "{:.2f}"), ("Cycles s", "cycles_s", "{:.2f}"), ("ratio", "ratio", "{:.2f}"),
                     ("rtcore CPU s", "rtcore_cpu_s", "{:.2f}"), ("Cycles CPU s", "cycles_cpu_s", "{:.2f}"),
                     ("index agrees", "index_agree", "{:.4f}")],
    "path_goals": [("scene", "scene", "{}"), ("objects within", "objects_within", "{}"),
                   ("worst mean", "worst_mean", "{:.2%}"), ("pixels within 5%", "within", "{:.1%}"),
                   ("noise alone", "within_noise", "{:.1%}"), ("rtcore s", "rtcore_s", "{:.0f}"),
                   ("Cycles s", "cycles_at_s", "{:.1f}"), ("ratio", "speed_ratio", "{:.0f}")],
    "path_realworld": [("file", "scene", "{}"), ("objects within", "objects_within", "{}"),
                       ("worst mean", "worst_mean", "{:.2%}"), ("pixels within 5%", "within", "{:.1%}"),
                       ("noise alone", "within_noise", "{:.1%}"), ("rtcore s", "rtcore_s", "{:.0f}"),
                       ("Cycles s", "cycles_at_s", "{:.1f}"), ("ratio", "speed_ratio", "{:.0f}")],
}


def _cell(value, fmt: str) -> str:
    """One table cell: ``value`` formatted, empty for None."""
    return "" if value is None else fmt.format(value)


def markdown(report: dict) -> str:
    """The benchmark table (and goals) as markdown."""
    lines = [
        f"Machine: {report['machine']}; one core (pinned CPU {report['cpu']}); "
        f"{report['rays']} primary rays ({report['width']}×{report['height']}).",
        "",
        "| mesh | triangles | engine | build s | Mrays/s | frame s | vs Embree | agree with Embree "
        "| peak MB | nodes/ray | tests/ray |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for m in report["meshes"]:
        ref = next(r for r in m["results"] if r["engine"] == "embree")["mrays_s"]
        for r in m["results"]:
            sampled = f" (sample {r['rays_traced']})" if r["sampled"] else ""
            def f(key, fmt):
                v = r.get(key)
                return fmt.format(v) if v is not None else ""
            lines.append(
                f"| {m['mesh']} | {m['triangles']:,} | {r['engine']}{sampled} | {r['build_s']:.3f} "
                f"| {r['mrays_s']:.4g} | {r['trace_s_frame']:.3g} | {r['mrays_s'] / ref:.3g} "
                f"| {r['agree_embree']:.5f} | {f('peak_mb', '{:.0f}')} | {f('nodes_per_ray', '{:.1f}')} "
                f"| {f('tests_per_ray', '{:.1f}')} |"
            )
    for name, columns in EXTRA_COLUMNS.items():
        rows = report.get(name)
        if rows:
            lines += ["", f"{EXTRAS[name]}:", "", "| " + " | ".join(c[0] for c in columns) + " |",
                      "|" + "|".join("---" if i == 0 else "---:" for i in range(len(columns))) + "|"]
            for r in rows:
                lines.append("| " + " | ".join(_cell(r.get(key), fmt) for _, key, fmt in columns) + " |")
    if report.get("goals"):
        lines += ["", "| goal | target | measured | met |", "|---|---|---|---|"]
        for g in report["goals"]:
            lines.append(f"| {g['goal']} | {g['target']} | {g['measured']} | {'yes' if g['met'] else 'no'} |")
    return "\n".join(lines) + "\n"


def goals(report: dict) -> list[dict]:
    """Issue 13's goals (and issue 3's still read), evaluated from the report; a goal whose
    case did not run is absent."""
    by = {m["mesh"]: {r["engine"]: r for r in m["results"]} for m in report["meshes"]}
    out = []

    def goal(name, target, measured, met):
        out.append({"goal": name, "target": target, "measured": measured, "met": bool(met)})

    for mesh in ("ico-80k", "rock-330k", "terrain-339k", "ico-1.3M"):
        for engine in ("rtcore-bvh", "rtcore-bvh-packets"):
            if mesh in by and engine in by[mesh]:
                ratio = by[mesh][engine]["mrays_s"] / by[mesh]["embree"]["mrays_s"]
                goal(f"primary rays, {engine} / Embree at {mesh}", ">= 0.25", f"{ratio:.3f}", ratio >= 0.25)
    for r in report.get("secondary") or []:
        if not r["case"].endswith("primary"):
            ratio = r["auto_vs_embree"]
            goal(f"secondary rays, rtcore / Embree, {r['case']}", ">= 0.125", f"{ratio:.3f}", ratio >= 0.125)
    for r in report.get("cycles_blend") or []:
        goal(f".blend mask + depth, rtcore / Cycles, {r['scene']} ({r['triangles']:,} triangles, {r['objects']} "
             f"objects), {r['width']}x{r['height']}, {r['threads']} threads each, whole processes",
             "<= 1.0", f"{r['ratio']:.2f}", r["ratio"] <= 1.0)
    for r in report.get("render_path") or []:
        goal(f"render() / one-call trace (CPU), {r['case']}", "<= 1.10", f"{r['ratio']:.2f}", r["ratio"] <= 1.10)
    _item_buffer_goals(report.get("item_buffer") or [], goal)
    _light_buffer_goals(report.get("light_buffer") or [], goal)
    if "ico-1.3M" in by:
        b = by["ico-1.3M"]["rtcore-bvh"]["build_s"]
        goal("BVH build at 1.3M triangles", "<= 1.0 s", f"{b:.2f} s", b <= 1.0)
    for kind, what in (("render", "render() of index + depth"), ("trace", "nearest hits in one call")):
        frame = report.get(f"big_frame_{kind}") or {}
        if frame.get("max_rss_mb"):
            mb = frame["max_rss_mb"]
            goal(f"peak memory, 1920x1080 at 1.3M, {what} (fresh process, peak RSS)", "< 1000 MB",
                 f"{mb:.0f} MB", mb < 1000)
    agree = [r["agree_embree"] for m in report["meshes"] for r in m["results"] if r["engine"].startswith("rtcore")]
    twins = ([r["same_depth"] for r in report.get("render_path") or []]
             + [r["same"] for r in report.get("secondary") or []]
             + [r["same_hits"] and r["same_shadow"] for r in report.get("instances") or []])
    if agree:
        goal("exactness: every rtcore row agrees with Embree on every ray (|dt| <= 1e-4 t); the fast paths "
             "equal their twins bit for bit (render path, secondary stream, grouped instances)",
             "1.00000, all same", f"{min(agree):.5f}, {sum(twins)} of {len(twins)} same",
             min(agree) == 1.0 and all(twins))
    if "ico-1.3M" in by and "ico-80k" in by:
        g = by["ico-1.3M"]["rtcore-bvh"]["trace_s_frame"] / by["ico-80k"]["rtcore-bvh"]["trace_s_frame"]
        goal("trace time 80k -> 1.3M (issue 3)", "< 1.5x", f"{g:.2f}x", g < 1.5)
    if "ico-80k" in by and "trimesh" in by["ico-80k"]:
        t = by["ico-80k"]["rtcore-bvh"]["mrays_s"] / by["ico-80k"]["trimesh"]["mrays_s"]
        goal("BVH vs trimesh at 80k (issue 3)", ">= 1000x", f"{t:.0f}x", t >= 1000)
    return out


def _item_buffer_goals(rows, goal) -> None:
    """Issue 18's goals of camera rays through the item buffer (rows of ``bench/item_buffer.py``)."""
    for r in rows:
        size = (r["width"], r["height"])
        if size == (1280, 720):
            target = 1.5 if r["mesh"] in ("ico-80k", "rock-330k") else 1.0
        elif size == (640, 480):
            target = 0.7
        else:
            continue
        ratio = r["item_buffer_vs_embree"]
        cpu = f" (CPU {r['item_buffer_vs_embree_cpu']:.2f})" if "item_buffer_vs_embree_cpu" in r else ""
        goal(f"camera rays (mask + depth), item buffer / Embree at {r['mesh']}, {size[0]}x{size[1]} "
             f"({r['pairs_px']:.2f} pairs/px, {r['peak_mb']:.0f} MB; x{r['item_buffer_vs_traverse']:.1f} "
             f"the traversal)", f">= {target}", f"{ratio:.2f}{cpu}", ratio >= target)
    if rows:
        same = sum(r["same"] and not r["fallback"] for r in rows)
        goal("exactness: the item buffer's hits equal the traversal's on every pixel (no safety-net pixel)",
             f"{len(rows)} of {len(rows)}", f"{same} of {len(rows)}", same == len(rows))


def _light_buffer_goals(rows, goal) -> None:
    """Issue 18's goals of shadow rays through the light buffer (rows of ``bench/light_buffer.py``)."""
    for r in rows:
        if "light_buffer_vs_embree" in r:
            size = f"{r['width']}x{r['height']}, {r['rays']:,} rays"
            goal(f"shadow rays to one point light, light buffer / Embree's occlusion, {r['scene']} ({size})",
                 ">= 0.5", f"{r['light_buffer_vs_embree']:.3f}", r["light_buffer_vs_embree"] >= 0.5)
            goal(f"shadow rays to one point light, light buffer / rtcore's BVH, {r['scene']} ({size}; same {r['same']})",
                 ">= 3", f"{r['light_buffer_vs_traverse']:.2f}", r["light_buffer_vs_traverse"] >= 3 and r["same"])
        elif "speedup" in r:
            goal(f"{r['scene']} in trace mode at {r['width']}x{r['height']}, shadow rays auto against traversal",
                 ">= 2", f"{r['speedup']:.2f}", r["speedup"] >= 2 and r["same"])


def main(argv=None) -> int:
    """Run the benchmark (the ``rtcore bench`` command); returns an exit code."""
    parser = argparse.ArgumentParser(prog="rtcore bench", description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small meshes only (under a minute)")
    parser.add_argument("--json", metavar="FILE", help="write every figure as JSON")
    parser.add_argument("--md", metavar="FILE", help="write the markdown table")
    parser.add_argument("--repeat", type=int, default=None, help="timed repeats of the BVH trace")
    parser.add_argument("--meshes", nargs="*", choices=sorted(MESHES), help="meshes to run (none: --meshes)")
    parser.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    parser.add_argument("--extras", nargs="*", choices=list(EXTRAS), default=None, metavar="CASE",
                        help=f"issue 13's cases to run after the meshes (default all: {', '.join(EXTRAS)}; "
                             f"with --quick: {', '.join(QUICK_EXTRAS)}; none: --extras)")
    parser.add_argument("--big-frame", nargs="?", const="trace", choices=("trace", "render"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.big_frame:  # the fresh process of big_frame_memory
        print(json.dumps(_big_frame(args.big_frame)))
        return 0

    # The outputs' folders are checked before the benchmark, not after it
    from rtcore.commandline import check_output

    for output in (args.json, args.md):
        if output:
            check_output(output, suffixes=())

    def log(msg):
        print(msg, flush=True)

    cpu = None if args.no_pin else pin_one_core()
    accel.tune_malloc()
    meshes = args.meshes if args.meshes is not None else (QUICK_MESHES if args.quick else FULL_MESHES)
    structures = ["bvh", "grid", "octree", "bounds", "none"]
    if args.quick:
        structures = ["bvh", "grid", "octree", "none"]
    repeat = args.repeat or (1 if args.quick else 3)
    width, height = 640, 480
    rays = camera_rays(width, height)
    t_start = time.perf_counter()
    report = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
                   f"Python {platform.python_version()}, numpy {np.__version__}",
        "cpu": cpu, "width": width, "height": height, "rays": len(rays),
        "quick": bool(args.quick), "agree_rel": AGREE_REL, "meshes": [],
    }
    for name in meshes:
        report["meshes"].append(bench_mesh(name, rays, structures, repeat, log, args.quick))
    for name in args.extras if args.extras is not None else (QUICK_EXTRAS if args.quick else list(EXTRAS)):
        report[name] = run_extra(name, log, args.quick)
    if not args.quick and "ico-1.3M" in meshes:
        for kind in ("trace", "render"):
            report[f"big_frame_{kind}"] = big_frame_memory(log, kind)
    report["goals"] = goals(report)
    report["seconds"] = time.perf_counter() - t_start
    table = markdown(report)
    print(table)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    if args.md:
        Path(args.md).write_text(table)
    log(f"benchmark took {report['seconds']:.1f} s")
    return 0


def command(argv: list[str], cancel) -> int:
    """``rtcore bench ARGS``: the plug-in callable of the ``rtcore.commands`` entry point (``argv[0]`` is ``bench``)."""
    return main([a for a in argv[1:] if a != "--debug"])


if __name__ == "__main__":
    sys.exit(main())
