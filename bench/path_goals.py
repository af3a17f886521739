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
    args = parser.parse_args(argv)

    def log(message):
        print(message, flush=True)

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
