"""Path mode against Cycles on the demo and the shared real files (issue 20's path goal on real files).

Usage (from the repository root)::

    python bench/path_realworld.py [--files demo bp_callab ...] [--width 32] [--json FILE] [--md docs/benchmarks.md]

Each file through :func:`bench.path_goals.measure_file` (``rtcore compare --combined``'s
library call: one Blender child per file, one core each, rtcore's path mode and Cycles
each as two seeded halves, Cycles once more at rtcore's sample count for the speed), at
``--width`` pixels and the samples of :data:`SAMPLES` (chosen by each file's cost on a
shared 2-core machine; Cycles at four times rtcore's, at least 1024). Files absent from
``../shared/realworld`` (or ``$RTCORE_REALWORLD``) are skipped with a line. Writes the JSON
(``bench/results/path_realworld.json``, rows of earlier runs kept for the files and widths
not run now), ``rtcore | Cycles | blurred error`` per file in
``docs/pictures/combined/``, and the table between the ``path-realworld`` markers of each ``--md``
page (docs/benchmarks.md and docs/side-by-side.md, where it sits in the notes below the pictures).
``measure(log, quick)`` is ``bench/run.py``'s extra case ``path_realworld`` (quick: gltf_37_lamp_Cycles
at 64 against 256 samples).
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

from bench.path_goals import measure_file, percent, write_between  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REALWORLD = Path(os.environ.get("RTCORE_REALWORLD", ROOT.parent / "shared" / "realworld"))
PICTURES = ROOT / "docs" / "pictures" / "combined"
BEGIN, END = "<!-- path-realworld: begin (bench/path_realworld.py) -->", "<!-- path-realworld: end -->"
#: rtcore's samples per file (the cheap files get more; the costly ones what a loaded machine affords),
#: cheapest first: the demo and every file of ../shared/realworld.
SAMPLES = {"gltf_37_lamp_Cycles": 1024, "lux_particles": 1024, "gltf_38_pointcloud_GN": 1024, "bp_callab": 1024,
           "as_particle_emitter": 256, "gd_player": 1024, "demo": 256, "lux_studio": 128, "lux_full_export_nofluid": 64}


def cycles_samples(samples: int) -> int:
    """Cycles' samples against rtcore's ``samples``: four times as many, at least 1024."""
    return max(4 * samples, 1024)


def blend_path(name: str) -> Path:
    """The .blend of ``name``: ``blend/demo.blend`` or the shared real file."""
    return ROOT / "blend" / "demo.blend" if name == "demo" else REALWORLD / f"{name}.blend"


def measure_one(name: str, width: int, log, samples: int | None = None) -> dict | None:
    """One file's row (None, with a line, when the file is absent)."""
    path = blend_path(name)
    if not path.is_file():
        log(f"{name}: skipped ({path} is absent)")
        return None
    samples, started = samples or SAMPLES[name], head()  # the code the file's child will import
    log(f"{name}: rtcore {samples}, Cycles {cycles_samples(samples)} samples, {width} px wide")
    picture = PICTURES / (f"{name}.png" if width == 32 else f"{name}_{width}.png")
    row = measure_file(path, samples, cycles_samples(samples), log, picture=picture, width=width)
    row.update(width=width, picture=str(picture.relative_to(ROOT / "docs")), commit=started)
    return row


def head() -> str:
    """The checked-out commit's short hash (``+``: rtcore/ or addon/ had changes; the bench's own
    pages and JSON do not count)."""
    import subprocess

    run = lambda *a: subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True).stdout.strip()  # noqa: E731
    changed = run("status", "--porcelain", "--untracked-files=no", "--", "rtcore", "addon")
    return run("rev-parse", "--short", "HEAD") + ("+" if changed else "")


def measure(log, quick: bool = False) -> list[dict]:
    """``bench/run.py``'s extra case: quick, gltf_37_lamp_Cycles at 32 px, 64 against 256 samples."""
    if quick:
        row = measure_one("gltf_37_lamp_Cycles", 32, log, samples=64)
        return [row] if row else []
    return [row for name in SAMPLES if (row := measure_one(name, 32, log)) is not None]


def markdown(report: dict) -> str:
    """docs/benchmarks.md's real-files table: one row per file, then every object that differs."""
    rows = report["rows"]
    out = [f"rtcore path against Cycles (`rtcore compare --combined`'s verdict) on the demo and the files of "
           f"../shared/realworld at the sizes shown, each renderer as two seeded halves, one core each, "
           f"{report['date']}, Blender {rows[0]['blender'] if rows else '?'}, load average {report['load']:.1f} "
           "(a shared 2-core machine: the sizes and samples are what it affords; Cycles at 4× rtcore's samples, "
           "at least 1024). Objects: those with at least 16 interior pixels at this size, each mean within 2% plus "
           "three standard errors of both renders' noise. Pixels: within 5% after a 5×5 blur (goal 95%), beside what "
           "noise alone allows at these samples. Speed: rtcore's two halves against one Cycles render at the same "
           "total samples, wall seconds (mostly waiting on this machine) and the ratio of CPU seconds where "
           "measured; at 32 px both are dominated by per-call overheads, not a figure of path mode's speed.", "",
           "| file | size | samples rtcore / Cycles | objects within | worst mean | pixels within 5% | noise alone "
           "| verdict | rtcore s | Cycles s (same samples) | ratio (wall) | ratio (CPU) | commit |",
           "|---|---|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---|"]
    ratio = lambda r: f"{r:.0f}×" if r else "–"  # noqa: E731
    for row in rows:
        t = row["times"]
        verdict = "pass" if row["passed"] else "fails: " + ", ".join(row["failures"])
        out.append(f"| {row['scene']} | {row['resolution'][0]}×{row['resolution'][1]} | {row['samples'][0]} / "
                   f"{row['samples'][1]} | {row['objects_within']} | {percent(row['worst_mean']).lstrip('+')} | {row['within']:.1%} | "
                   f"{row['within_noise']:.1%} | {verdict} | {t['rtcore_s']:.0f} | {t.get('cycles_at_s') or 0:.1f} "
                   f"| {ratio(row.get('speed_ratio'))} | {ratio(row.get('cpu_ratio'))} | {row.get('commit', '?')} |")
    differs = [(row["scene"], o) for row in rows for o in row["objects"] if o["passed"] is False]
    if differs:
        out += ["", "Objects whose mean differs (rtcore's and Cycles' linear RGB means of the object's interior):", "",
                "| file | object | pixels | mean error | ± | rtcore | Cycles |", "|---|---|---:|---:|---:|---|---|"]
        rgb = lambda v: " ".join(f"{c:.3f}" for c in v)  # noqa: E731
        for scene, o in differs:
            out.append(f"| {scene} | {o['name']} | {o['pixels']} | {percent(o['error'])} | "
                       f"{percent(o['confidence']).lstrip('+')} | {rgb(o['rtcore'])} | {rgb(o['cycles'])} |")
    return "\n".join(out) + "\n"


def write_markdown(path: Path, table: str) -> None:
    """``table`` between the real files' markers of ``path``."""
    write_between(path, BEGIN, END, table,
                  "Path mode against Cycles on the demo and the real files (issue 20, `bench/path_realworld.py`)")


def merged(path: Path, rows: list[dict]) -> list[dict]:
    """``rows`` and those of ``path``'s earlier runs for the files and widths not run now, in
    :data:`SAMPLES` order, then by width (files and sizes can be measured in separate runs)."""
    try:
        earlier = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        earlier = {}
    key = lambda r: (r["scene"], r.get("width", earlier.get("width")))  # noqa: E731 (early rows: the run's width)
    by_file = {key(r): r for r in earlier.get("rows", [])} | {key(r): r for r in rows}
    order = lambda k: (list(SAMPLES).index(k[0]) if k[0] in SAMPLES else 99, k[1] or 0)  # noqa: E731
    return [by_file[k] for k in sorted(by_file, key=order)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", nargs="*", default=list(SAMPLES), choices=list(SAMPLES))
    parser.add_argument("--width", type=int, default=32)
    parser.add_argument("--samples", type=int, default=None, help="rtcore's samples (default: each file's, SAMPLES)")
    parser.add_argument("--json", type=Path, default=ROOT / "bench" / "results" / "path_realworld.json")
    parser.add_argument("--md", type=Path, nargs="+", default=[ROOT / "docs" / "benchmarks.md",
                                                             ROOT / "docs" / "side-by-side.md"],
                        help="pages whose table to write (default docs/benchmarks.md and docs/side-by-side.md)")
    parser.add_argument("--table", action="store_true", help="only write --md's table from --json (no renders)")
    args = parser.parse_args(argv)
    if args.table:
        for md in args.md:
            write_markdown(md, markdown(json.loads(args.json.read_text(encoding="utf-8"))))
        return 0

    def log(message):
        print(message, flush=True)

    for name in args.files:  # each file's row written as soon as it is measured (runs can be stopped)
        row = measure_one(name, args.width, log, samples=args.samples)
        if row is None:
            continue
        report = {"width": args.width, "rows": merged(args.json, [row]),
                  "date": time.strftime("%d %b %Y %H:%M UTC", time.gmtime()), "load": os.getloadavg()[0]}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        partial = args.json.with_suffix(".partial")
        partial.write_text(json.dumps(report, indent=1, default=float) + "\n", encoding="utf-8")
        os.replace(partial, args.json)
        for md in args.md:
            write_markdown(md, markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
