"""Heatmaps of the work each acceleration structure does, on the demo scene (issue 3).

    python bench/heatmaps.py [SCENE.blend|SCENE.json] [--out docs/heatmaps] [--width W]

Renders the ``visits`` (nodes and top-level objects visited) and ``tests``
(ray-primitive tests) passes with every structure, writes one PNG per structure
and pass (the accelerated structures share one colour scale per pass; ``none``
has its own, its counts being hundreds of times larger) and a markdown table of
the per-pixel means and maxima. A ``.blend`` is first exported with
``rtcore export`` (needs bpy).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def load_scene(path: Path, workdir: Path, width=None):
    from rtcore import scenefile

    if path.suffix == ".blend":
        target = workdir / "scene.json"
        subprocess.run([sys.executable, "-m", "rtcore", "export", str(path), "-o", str(target)], check=True)
        path = target
    scene, camera, _ = scenefile.load(path, width=width)
    return scene, camera


def main(argv=None) -> int:
    from rtcore import render
    from rtcore.io.images import write_heatmap
    from rtcore.accel import available
    from rtcore.rays import TraceOptions

    ACCELERATORS = available()

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", default=str(REPO / "blend" / "demo.blend"))
    parser.add_argument("--out", default=str(REPO / "docs" / "heatmaps"))
    parser.add_argument("--width", type=int, help="image width (default: the scene's; the height follows)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        scene, camera = load_scene(Path(args.scene), Path(tmp), args.width)
    counts = {accel: render(scene, camera, passes=("visits", "tests"), options=TraceOptions(accel=accel)) for accel in ACCELERATORS}
    scale = {name: max(np.percentile(counts[a][name], 99.5) for a in ACCELERATORS if a != "none")
             for name in ("visits", "tests")}
    rows = ["| structure | visits mean | visits max | tests mean | tests max |", "|---|---|---|---|---|"]
    for accel, images in counts.items():
        for name, image in images.items():
            write_heatmap(out / f"{accel}_{name}.png", image, None if accel == "none" else scale[name])
        v, t = images["visits"], images["tests"]
        rows.append(f"| {accel} | {v.mean():.1f} | {v.max()} | {t.mean():.1f} | {t.max()} |")
    table = "\n".join(rows)
    (out / "README.md").write_text(
        f"# Work per pixel on `{Path(args.scene).name}`\n\n"
        "Made by `bench/heatmaps.py`: per pixel, the nodes (and top-level objects) visited and the "
        "ray-primitive tests made by the primary ray. The accelerated structures share one colour "
        "scale per pass; `none` has its own.\n\n"
        f"{table}\n\n"
        + "\n".join(f"| {a} | ![]({a}_visits.png) | ![]({a}_tests.png) |" if i else
                    f"| structure | visits | tests |\n|---|---|---|\n| {a} | ![]({a}_visits.png) | ![]({a}_tests.png) |"
                    for i, a in enumerate(ACCELERATORS))
        + "\n"
    )
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
