"""Path mode against Cycles on issue 20's goal scenes (blend/goal_*.blend): the picture and the speed.

Usage (from the repository root)::

    python bench/path_goals.py [--samples 1024] [--cycles-samples 4096] [--scale 50]
                               [--scenes goal_cornell ...] [--json FILE] [--md docs/benchmarks.md]

Each scene through :func:`rtcore_blender.headless.combined_render.compare_combined`
(one Blender child per scene, one core each: rtcore one process, Cycles one thread):
rtcore's path mode at ``--samples`` and Cycles at ``--cycles-samples``, each as two
seeded halves; the verdict's figures per object (mean error, its confidence) and the
share of pixels within 5% after a 5 x 5 blur (with what noise alone allows). In the
same run Cycles renders once more at rtcore's sample count: the speed at equal samples.
Cycles' halves are cached in ``bench/results/cache/`` (keyed by the file's hash, the size,
the samples and Blender's version; not committed). Writes the JSON
(``bench/results/path_goals.json``) and the table between the ``path-goals`` markers of
``--md``. ``measure(log, quick)`` is ``bench/run.py``'s extra case ``path_goals``
(quick: the Cornell box at 32 px, 64 against 256 samples).

``--noise N`` measures instead where the noise is: each renderer's per-pixel variance at ``N``
samples from ``--renders`` renders at different seeds (rtcore's path mode with each of
:data:`rtcore.path.SAMPLING_PATTERNS`, and Cycles), by quarter of the pixels' brightness in the
cached Cycles reference; the standard deviations' ratios go to ``bench/results/path_noise.json``
and between the ``path-noise`` markers of ``--md``. In this process (bpy imported), one core.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

ROOT = Path(__file__).resolve().parents[1]
SCENES = ["goal_cornell", "goal_spheres", "goal_glass", "goal_interior"]
CACHE = ROOT / "bench" / "results" / "cache"
BEGIN, END = "<!-- path-goals: begin (bench/path_goals.py) -->", "<!-- path-goals: end -->"
NOISE_BEGIN, NOISE_END = "<!-- path-noise: begin (bench/path_goals.py --noise) -->", "<!-- path-noise: end -->"
QUARTERS = ("darkest", "second", "third", "brightest")


def measure_scene(name: str, samples: int, cycles_samples: int, scale: int, log) -> dict:
    """One goal scene's verdict figures and times (a dict, JSON-ready)."""
    return measure_file(ROOT / "blend" / f"{name}.blend", samples, cycles_samples, log, percentage=scale)


def measure_file(path: Path, samples: int, cycles_samples: int, log, picture: Path | None = None, **size) -> dict:
    """The verdict figures and times of the .blend at ``path`` (a dict, JSON-ready), rendered at
    ``size`` (compare's ``percentage`` or ``width``); ``picture``: also write ``rtcore | Cycles |
    blurred error`` there."""
    from rtcore_blender.headless.combined_render import compare_combined, write_picture

    start = time.perf_counter()
    verdict = compare_combined(path, samples=samples, cycles_samples=cycles_samples, threads=1, cycles_cache=CACHE,
                               time_cycles_at=samples, **size)
    if picture is not None:
        write_picture(verdict, picture)
    row = {"scene": Path(path).stem, **verdict.to_json(), "resolution": verdict.result["resolution"],
           "times": verdict.result["times"], "wall_s": time.perf_counter() - start,
           "blender": verdict.result["blender"], "bounces": verdict.result["bounces"]}
    times = row["times"]
    row["speed_ratio"] = times["rtcore_s"] / times["cycles_at_s"] if times.get("cycles_at_s") else None
    # CPU seconds (one process each way): what a loaded machine's wall time hides
    row["cpu_ratio"] = (times["rtcore_cpu_s"] / times["cycles_at_cpu_s"]
                        if times.get("rtcore_cpu_s") and times.get("cycles_at_cpu_s") else None)
    judged = [o for o in row["objects"] if o["passed"] is not None]
    row.update(rtcore_s=times["rtcore_s"], cycles_at_s=times.get("cycles_at_s"),
               worst_mean=max((abs(o["error"]) for o in judged), default=None),
               objects_within=f"{sum(o['passed'] for o in judged)} of {len(judged)}")
    for line in verdict.lines():
        log(line)
    log(f"  rtcore {times['rtcore_s']:.1f} s, Cycles at {samples} samples {times.get('cycles_at_s', 0):.1f} s "
        f"(x{row['speed_ratio']:.1f}), load {os.getloadavg()[0]:.1f}")
    return row


def _cycles_renders(camera_obj, layer, samples: int, seeds) -> list:
    """Cycles' Combined (H, W, 3) at ``samples`` for each of ``seeds``, one thread."""
    import tempfile

    import bpy
    import numpy as np
    from rtcore_blender.headless.blendfile import quiet_stdout
    from rtcore_blender.headless.combined_render import configure

    from rtcore.io.images import read_exr

    c = configure(camera_obj, samples, 1, layer)
    out = []
    with tempfile.TemporaryDirectory(prefix="rtcore-noise-") as tmp:
        for seed in seeds:
            c.seed, path = seed, Path(tmp) / f"cycles{seed}.exr"
            with quiet_stdout():
                bpy.ops.render.render(write_still=False)
            bpy.data.images["Render Result"].save_render(filepath=str(path), scene=bpy.context.scene)
            out.append(np.asarray(read_exr(path, layer=layer.name)["combined"], np.float64)[..., :3])
    return out


def measure_noise(name: str, samples: int, renders: int, cycles_samples: int, scale: int, log) -> dict:
    """Per-pixel noise of rtcore (each sampling pattern) and Cycles on goal scene ``name`` at ``samples``:
    the ratio of their standard deviations (from ``renders`` seeds each) by quarter of brightness."""
    import bpy
    import numpy as np
    from rtcore_blender.headless.combined_render import cached, cycles_halves
    from rtcore_blender.headless.compare import open_and_export
    from rtcore_blender.settings import cycles_bounces

    from rtcore import path as path_mode
    from rtcore.render import render

    before, camera_obj, layer, _, exported = open_and_export(ROOT / "blend" / f"{name}.blend", None, None, None, None,
                                                             scale, lambda key, text: None)
    scene, camera = exported[:2]
    scene.world.clamp_direct = scene.world.clamp_indirect = 0.0  # as compare --combined renders
    scene.world.pixel_filter, scene.world.filter_width = "BOX", 1.0
    bounces = cycles_bounces(bpy.context.scene)
    key = f"{before[:16]}-{camera.width}x{camera.height}-{cycles_samples}-{bpy.app.version_string}".replace(" ", "")
    reference = cached(CACHE, key, lambda: cycles_halves(camera_obj, cycles_samples, 1, layer))[0]
    seeds = range(10, 10 + renders)
    pictures = {"cycles": _cycles_renders(camera_obj, layer, samples, seeds)}
    kept = path_mode.SAMPLING_PATTERN
    try:
        for pattern in path_mode.SAMPLING_PATTERNS:
            path_mode.SAMPLING_PATTERN = pattern
            pictures[pattern] = [np.asarray(render(scene, camera, ("combined",), mode="path", samples=samples,
                                                   bounces=bounces, seed=seed, workers=1)["combined"])[..., :3]
                                 for seed in seeds]
            log(f"  {name}: rtcore {pattern} {renders} renders done")
    finally:
        path_mode.SAMPLING_PATTERN = kept
    # Each pixel's variance over the seeds (grey level), pooled by quarter of the reference's brightness
    brightness = ((reference[0] + reference[1]) / 2).mean(axis=-1).ravel()
    variance = {k: np.stack(v).mean(axis=-1).reshape(renders, -1).var(axis=0, ddof=1) for k, v in pictures.items()}
    quarters = np.array_split(np.argsort(brightness), 4)
    row = {"scene": name, "samples": samples, "renders": renders, "resolution": [camera.width, camera.height],
           "quarters": {}}
    for label, rows in zip(QUARTERS + ("all",), quarters + [np.arange(len(brightness))]):
        cycles = variance["cycles"][rows].mean()
        row["quarters"][label] = {"brightness": float(brightness[rows].mean()),
                                  **{p: float(np.sqrt(variance[p][rows].mean() / cycles))
                                     for p in path_mode.SAMPLING_PATTERNS}}
        log(f"  {label}: " + ", ".join(f"{p} {row['quarters'][label][p]:.2f}x Cycles' noise"
                                        for p in path_mode.SAMPLING_PATTERNS))
    return row


def noise_markdown(report: dict) -> str:
    """The noise table docs/benchmarks.md shows: rtcore's standard deviation over Cycles' by quarter."""
    out = [f"Per-pixel noise at equal samples, rtcore's path mode over Cycles' (ratio of standard deviations, each "
           f"from {report['rows'][0]['renders']} renders at different seeds, pooled over a quarter of the pixels "
           f"ranked by the Cycles reference's brightness), {report['date']}, load average {report['load']:.1f}.", "",
           "| scene | samples | pattern | " + " | ".join(QUARTERS) + " | all |", "|---|---:|---|" + "---:|" * 5]
    for row in report["rows"]:
        for pattern in ("random", "sobol_burley"):
            out.append(f"| {row['scene']} | {row['samples']} | {pattern} | "
                       + " | ".join(f"{row['quarters'][q][pattern]:.2f}×" for q in QUARTERS + ("all",)) + " |")
    return "\n".join(out) + "\n"


def measure(log, quick: bool = False) -> list[dict]:
    """``bench/run.py``'s extra case: quick, the Cornell box at 32 px, 64 against 256 samples."""
    if quick:
        return [measure_scene("goal_cornell", 64, 256, 50, log)]
    return [measure_scene(name, 1024, 4096, 50, log) for name in SCENES]


def percent(value) -> str:
    """A signed percentage, or – for none (None or NaN)."""
    return "–" if value is None or value != value else f"{value:+.2%}"


def markdown(report: dict) -> str:
    """The table docs/benchmarks.md shows: one row per object, the pixels and speed per scene."""
    rows = report["rows"]
    out = [f"rtcore path {report['samples']} samples against Cycles {report['cycles_samples']}, each as two seeded "
           f"halves, at {report['scale']}% of the scenes' size; one core each (rtcore one process, Cycles "
           f"`--threads 1`), {report['date']}, load average {report['load']:.1f} (the machine shared). Mean: the "
           "worst channel's relative error of the object's interior pixels, ± three standard errors of both "
           "renders' noise. Goal: every mean within 2%, 95% of pixels within 5% after a 5×5 blur.", "",
           "| scene | object | pixels | mean error | ± | ok |", "|---|---|---:|---:|---:|---|"]
    for row in rows:
        for o in row["objects"]:
            ok = {True: "yes", False: "**no**", None: "too small"}[o["passed"]]
            out.append(f"| {row['scene']} | {o['name']} | {o['pixels']} | {percent(o['error'])} | "
                       f"{percent(o['confidence']).lstrip('+')} | {ok} |")
    out += ["", "| scene | size | within 5% after blur | noise alone | verdict | rtcore s | Cycles s (same samples) "
                "| rtcore / Cycles |", "|---|---|---:|---:|---|---:|---:|---:|"]
    for row in rows:
        t = row["times"]
        out.append(f"| {row['scene']} | {row['resolution'][0]}×{row['resolution'][1]} | {row['within']:.1%} | "
                   f"{row['within_noise']:.1%} | {'pass' if row['passed'] else 'fails: ' + ', '.join(row['failures'])} "
                   f"| {t['rtcore_s']:.0f} | {t.get('cycles_at_s', float('nan')):.1f} | {row['speed_ratio']:.0f}× |")
    return "\n".join(out) + "\n"


def write_between(path: Path, begin: str, end: str, table: str, heading: str) -> None:
    """``table`` between the markers ``begin`` and ``end`` of ``path`` (appended under a new
    section ``heading`` the first time)."""
    text = path.read_text(encoding="utf-8")
    block = f"{begin}\n{table}{end}"
    if begin in text:
        text = text[:text.index(begin)] + block + text[text.index(end) + len(end):]
    else:
        text += f"\n## {heading}\n\n" + block + "\n"
    path.write_text(text, encoding="utf-8")


def write_markdown(path: Path, table: str) -> None:
    """``table`` between the goal scenes' markers of ``path``."""
    write_between(path, BEGIN, END, table, "Path mode against Cycles on the goal scenes (issue 20, `bench/path_goals.py`)")


def _with_earlier_rows(path: Path, rows: list[dict], settings: tuple) -> list[dict]:
    """``rows`` and those of ``path``'s earlier run at the same settings for scenes not run now, in
    :data:`SCENES` order (scenes can be measured in separate runs)."""
    try:
        earlier = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return rows
    if (earlier.get("samples"), earlier.get("cycles_samples"), earlier.get("scale")) != settings:
        return rows
    by_scene = {r["scene"]: r for r in earlier.get("rows", [])} | {r["scene"]: r for r in rows}
    return [by_scene[name] for name in SCENES if name in by_scene]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1024)
    parser.add_argument("--cycles-samples", type=int, default=4096)
    parser.add_argument("--scale", type=int, default=50, help="render at this percentage of each scene's size")
    parser.add_argument("--scenes", nargs="*", default=SCENES, choices=SCENES)
    parser.add_argument("--json", type=Path, default=ROOT / "bench" / "results" / "path_goals.json")
    parser.add_argument("--md", type=Path, default=ROOT / "docs" / "benchmarks.md")
    parser.add_argument("--noise", type=int, metavar="N", help="measure the per-pixel noise at N samples instead")
    parser.add_argument("--renders", type=int, default=4, help="--noise: renders (seeds) per renderer")
    args = parser.parse_args(argv)

    def log(message):
        print(message, flush=True)

    if args.noise:
        rows = [measure_noise(name, args.noise, args.renders, args.cycles_samples, args.scale, log)
                for name in args.scenes]
        report = {"rows": rows, "date": time.strftime("%d %b %Y", time.gmtime()), "load": os.getloadavg()[0]}
        target = args.json.with_name("path_noise.json")
        target.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
        write_between(args.md, NOISE_BEGIN, NOISE_END, noise_markdown(report), "Path mode's noise against Cycles'")
        return 0

    settings = (args.samples, args.cycles_samples, args.scale)
    for name in args.scenes:  # each scene's row written as soon as it is measured (runs can be stopped)
        rows = _with_earlier_rows(args.json, [measure_scene(name, *settings, log)], settings)
        report = {"samples": args.samples, "cycles_samples": args.cycles_samples, "scale": args.scale, "rows": rows,
                  "date": time.strftime("%d %b %Y", time.gmtime()), "load": os.getloadavg()[0]}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        partial = args.json.with_suffix(".partial")
        partial.write_text(json.dumps(report, indent=1, default=float) + "\n", encoding="utf-8")
        os.replace(partial, args.json)
        write_markdown(args.md, markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
