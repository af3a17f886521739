"""Distributed benchmark: 8 frames on a ``local:2`` Dask cluster against one process.

Usage::

    python bench/distributed.py [--frames 8] [--workers 2] [--size 640x480] [--json FILE]

The animation is a sequence of scene files (a subdivided icosphere of about
20k triangles moving over a floor, a sphere, Whitted ray tracing off: primary
rays and headlight shading), written to a temporary folder. Serial: every
frame loaded, rendered with one process and written, in this process, as
``rtcore render s_000N.json`` does. Distributed: the same frames through
``rtcore.distributed.render_frames`` on a new ``LocalCluster`` (its start-up
and shut-down included in ``wall_seconds``; ``render_seconds`` is the run
alone). Each is run once; ``speedup`` is serial wall time over distributed
wall time. The load average at the start is recorded: on a busy machine the
figures are what the machine gave, not what two idle cores would.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    # Run as a script, its folder would come first on sys.path and this file would shadow Dask's
    # ``distributed`` (here and in the spawned workers): the repository's root takes its place
    here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != here]
    sys.path.insert(0, str(here.parent))

from rtcore import Camera, Mesh, Plane, Scene, Sphere, render, scenefile  # noqa: E402
from rtcore.io.images import passes_for, write_passes  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
#: The moving mesh: an icosphere of 20,480 triangles.
ICOSPHERE_SUBDIVISIONS = 6


def write_animation(folder: Path, frames: int, width: int, height: int) -> Path:
    """Scene files ``s_0001.json`` ... one per frame; returns the pattern."""
    ico = Mesh.icosphere(ICOSPHERE_SUBDIVISIONS)
    for frame in range(1, frames + 1):
        scene = Scene()
        shift = np.array([-1.5 + 3.0 * frame / frames, 0.0, 1.0])
        scene.add(Mesh(ico.vertices + shift, ico.faces), name="ico", index=1)
        scene.add(Sphere(center=(1.5 - 3.0 * frame / frames, 1.5, 0.8), radius=0.8), name="ball", index=2)
        scene.add(Plane(normal=(0, 0, 1), d=0), name="floor", index=3)
        camera = Camera.look_at(eye=(0, -7, 2.5), target=(0, 0, 0.8), up=(0, 0, 1), fov_deg=45, width=width,
                                height=height)
        scenefile.save(scene, folder / f"s_{frame:04d}.json", camera=camera)
    return folder / "s_####.json"


def serial(pattern: Path, frames: int, out: Path) -> float:
    """Wall seconds of the frames rendered here, one process, one after the other."""
    start = time.perf_counter()
    for frame in range(1, frames + 1):
        scene, camera, options = scenefile.load(str(pattern).replace("####", f"{frame:04d}"))
        target = out / f"f_{frame:04d}.exr"
        write_passes(target, render(scene, camera, passes_for(target, options.get("passes")), workers=1))
    return time.perf_counter() - start


def distributed(pattern: Path, frames: int, workers: int, out: Path) -> dict:
    """Wall seconds of the frames on a new local cluster (start-up included), and of the run alone."""
    from rtcore.distributed import connect, render_frames

    start = time.perf_counter()
    with connect(cluster=f"local:{workers}") as client:
        ready = time.perf_counter()
        report = render_frames(pattern, f"1-{frames}", out / "f_####.exr", client)
    wall = time.perf_counter() - start
    if report.failed:
        raise SystemExit(f"bench: frames failed: {report.failure()}")
    return {"wall_seconds": wall, "render_seconds": report.seconds, "startup_seconds": ready - start,
            "retries": report.retries}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--size", default="640x480", help="WxH of each frame")
    parser.add_argument("--json", type=Path, default=RESULTS / "distributed.json")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    load = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="rtcore-bench-distributed-") as folder:
        folder = Path(folder)
        pattern = write_animation(folder, args.frames, width, height)
        (folder / "serial").mkdir()
        (folder / "cluster").mkdir()
        serial_seconds = serial(pattern, args.frames, folder / "serial")
        cluster = distributed(pattern, args.frames, args.workers, folder / "cluster")
    result = {
        "what": f"{args.frames} frames {width}x{height} (icosphere 20,480 triangles, sphere, floor; "
                "EXR passes), serial in one process vs rtcore.distributed on a new LocalCluster",
        "frames": args.frames, "workers": args.workers, "size": [width, height],
        "serial_seconds": serial_seconds, **{f"local_{k}": v for k, v in cluster.items()},
        "speedup": serial_seconds / cluster["wall_seconds"],
        "speedup_without_startup": serial_seconds / cluster["render_seconds"],
        "cpu_count": os.cpu_count(), "load_average_at_start": load, "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(f"serial {serial_seconds:.2f} s; local:{args.workers} {cluster['wall_seconds']:.2f} s "
          f"(start-up {cluster['startup_seconds']:.2f} s, run {cluster['render_seconds']:.2f} s); "
          f"speed-up {result['speedup']:.2f}x ({result['speedup_without_startup']:.2f}x without start-up); "
          f"load average at start {load[0]:.1f} -> {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
