"""Point-cloud benchmark: a million points as spheres, rtcore against Cycles on the same .blend.

Usage::

    python bench/points.py [--points N ...] [--width W] [--json FILE]

For each point count a .blend is built by ``tests/blender/make_points_curves.py
million`` (a plane whose geometry nodes distribute N points of radius 0.004,
seeded), then ``rtcore compare``'s library call renders it with both engines,
one thread each, at W pixels wide (Blender in a child process): rtcore's time
is the export (the point cloud read with ``foreach_get``, no per-point Python)
plus the render (the Spheres' BVH build included); Cycles' its whole render
(scene sync and BVH included). The comparison's verdict and the points
object's IoU come with the figures; then rtcore alone in this process splits its
time into export, the structures' build and the trace. JSON to
``bench/results/points.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MAKE = ROOT / "tests" / "blender" / "make_points_curves.py"
sys.path.insert(0, str(ROOT / "addon"))


def build_blend(count: int, folder: Path) -> Path:
    """The benchmark scene with ``count`` points, built in its own Blender process."""
    path = folder / f"points_{count}.blend"
    done = subprocess.run([sys.executable, str(MAKE), "million", str(path), str(count), "RIBBONS"],
                          capture_output=True, text=True)
    if done.returncode != 0 or not path.is_file():
        raise SystemExit(f"bench/points.py: building the scene failed: {done.stderr[-500:]}")
    return path


def rtcore_split(path: Path, width: int) -> dict:
    """rtcore alone on the .blend, in this process: export, the structures' build, the trace."""
    import time

    from rtcore_blender.headless.blendfile import open_blend, scene_camera, set_resolution
    from rtcore_blender.headless.bridge import export_rtcore
    from rtcore.render import render
    from rtcore.scene import walk

    open_blend(path)
    camera_obj = scene_camera(None)
    set_resolution(width, None, None)
    scene, camera, _, export_s = export_rtcore(camera_obj)
    start = time.perf_counter()
    scene.prepare()
    built = time.perf_counter()
    render(scene, camera, ("depth", "index"), workers=1)
    traced = time.perf_counter() - built
    spheres = sum(len(s) for s in walk(*(o.shape for o in scene.objects)) if s.kind == "spheres")
    return {"spheres": spheres, "export_s": export_s, "build_s": built - start, "trace_s": traced}


def measure(count: int, width: int, folder: Path) -> dict:
    """One point count: both engines' times, the verdict and the points' IoU."""
    from rtcore_blender.headless.compare import compare_with_cycles

    path = build_blend(count, folder)
    verdict = compare_with_cycles(path, width=width, threads=1)
    result = verdict.result
    points = result["objects"].get("2", {})
    times = result["times"]
    return {
        "points": count,
        "resolution": result["resolution"],
        "rtcore_s": times["rtcore_s"],
        "rtcore_export_s": times["rtcore_export_s"],
        "rtcore_render_s": times["rtcore_render_s"],
        "cycles_s": times["cycles_s"],
        "ratio": times["ratio"],
        "iou": points.get("iou"),
        "verdict": "pass" if verdict.passed else "FAIL",
        "rtcore_alone": rtcore_split(path, width),
        "load_average": result.get("load_average"),
        "blender": result.get("blender"),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, nargs="+", default=[100_000, 1_000_000])
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--json", type=Path, default=ROOT / "bench" / "results" / "points.json")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="rtcore-points-") as tmp:
        runs = [measure(n, args.width, Path(tmp)) for n in args.points]
    out = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
           "python": platform.python_version(), "runs": runs}
    text = json.dumps(out, indent=2)
    from rtcore.io.atomic import atomic_open

    args.json.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(args.json, "w") as f:
        f.write(text + "\n")
    for r in runs:
        print(f"{r['points']:>9,} points {r['resolution'][0]}x{r['resolution'][1]}: rtcore {r['rtcore_s']:.2f} s "
              f"(export {r['rtcore_export_s']:.2f}, render {r['rtcore_render_s']:.2f}), Cycles {r['cycles_s']:.2f} s, "
              f"ratio {r['ratio']:.2f}, IoU {r['iou']:.5f}, verdict {r['verdict']}; rtcore alone: "
              + ", ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v:,}" for k, v in r["rtcore_alone"].items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
