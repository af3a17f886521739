"""``rtcore compare`` over a folder of real .blend files: one row per file, pass or fail.

Usage::

    python bench/unseen_compare.py DIR [DIR ...] [--files NAME ...] [--width 160] [--timeout 600]
                                   [--json FILE] [--markdown FILE] [--doc FILE.md [--doc-table NAME]]
                                   [--sources SOURCES.tsv]
    python bench/unseen_compare.py --table FILE.json [--markdown FILE] [--doc FILE.md [--doc-table NAME]]
                                   [--sources SOURCES.tsv]

Each file runs as its own ``python -m rtcore compare FILE --json --width W --framing-camera``
(Cycles 1 sample, 1 thread each; a file without a camera is seen through the framing camera of
:func:`rtcore_blender.headless.blendfile.framing_camera`), so a crash, a hang (``--timeout``) or
an error is that file's row. A row: the verdict, the objects that failed, the smallest IoU of a
judged object (and that object) and the smallest judged IoU (pixels blamed on others left out), the largest per-object 99th percentile of the relative depth error, the
export and render times of rtcore and Cycles' time, or the one-line error. A folder that does
not exist is skipped with a note (the probe sets are never in the repository). ``--table``
rewrites the Markdown table from a JSON written before (``--doc``: into a page, e.g.
docs/robustness.md, between two marker lines; ``--doc-table NAME``: the marker lines of the table
named NAME, one page holding several probe sets' tables); ``--sources`` (a TSV of file, repository, path)
names where each file comes from.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def compare_file(path: Path, width: int, timeout: float, out: Path | None = None) -> dict:
    """One file's row (its ``rtcore compare --json`` in a child process)."""
    command = [sys.executable, "-m", "rtcore", "compare", str(path), "--json", "--width", str(width),
               "--framing-camera"] + (["--out", str(out)] if out else [])
    start = time.perf_counter()
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                              env={**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "addon")])})
    except subprocess.TimeoutExpired:
        return {"file": path.name, "status": "error", "error": f"timed out after {timeout:.0f} s"}
    wall = time.perf_counter() - start
    line = next((s for s in done.stdout.splitlines() if s.startswith("{")), None)
    errors = [s for s in done.stderr.splitlines() if s.strip()]
    if line is None:
        return {"file": path.name, "status": "error", "wall_s": wall, "returncode": done.returncode,
                "error": errors[-1] if errors else f"no result (exit status {done.returncode})"}
    return {**row_of(json.loads(line)), "file": path.name, "wall_s": wall, "returncode": done.returncode}


def row_of(result: dict) -> dict:
    """The table's figures of one compare result."""
    verdict = result["verdict"]
    judged = [o for o in verdict["objects"] if o["judged"] and o["iou"] is not None]
    worst = min(judged, key=lambda o: o["iou"], default=None)
    worst_judged = min((o["judged_iou"] for o in judged if o["judged_iou"] is not None), default=None)
    p99 = [o["depth_rel_p99"] for o in verdict["objects"]  # exact objects' (the verdict's bound is theirs)
           if o.get("depth_rel_p99") is not None and o.get("kind") == "exact" and o["judged"]]
    times = result["times"]
    framed = result["camera"] == "rtcore framing camera"
    return {"status": "pass" if verdict["passed"] else "fail", "failures": verdict["failures"],
            "objects": len(verdict["objects"]), "judged": len(judged),
            "stochastic": sum(bool(o.get("stochastic")) for o in verdict["objects"]),
            "worst_iou": None if worst is None else worst["iou"], "worst_judged_iou": worst_judged,
            "worst_object": None if worst is None else ",".join(worst["names"]),
            "depth_rel_p99": max(p99, default=None), "camera": result["camera"], "framed": framed,
            "resolution": result["resolution"], "triangles": result["triangles"],
            "export_s": times["rtcore_export_s"], "render_s": times["rtcore_render_s"], "cycles_s": times["cycles_s"],
            "skipped": [line for line in result.get("report", []) if "skipped" in line][:3],
            "problems": {",".join(o["names"]): o["problems"] for o in verdict["objects"] if o.get("problems")},
            "blender": result["blender"]}


def sources(path: Path | None) -> dict[str, str]:
    """File name -> ``repository: path`` from a TSV of file, repository, path (empty when absent)."""
    if path is None or not path.is_file():
        return {}
    rows = [line.split("\t") for line in path.read_text().splitlines() if line.strip()]
    return {r[0]: f"{r[1]}: {r[2]}" for r in rows if len(r) >= 3}


def markdown(rows: list[dict], where: dict[str, str]) -> str:
    """The results table (Markdown) of ``rows``; ``where`` names each file's source."""
    def num(v, fmt):
        return "–" if v is None else format(v, fmt)

    passed = sum(r["status"] == "pass" for r in rows)
    lines = [f"{passed} of {len(rows)} files pass ({sum(r['status'] == 'fail' for r in rows)} fail, "
             f"{sum(r['status'] == 'error' for r in rows)} errors).", "",
             "| file | source | verdict | worst IoU (object) | worst judged IoU | depth rel p99 | export s | render s "
             "| Cycles s | note |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] == "error":
            note = r["error"].replace("|", "\\|")
        else:
            note = "; ".join(filter(None, ["framing camera" if r.get("framed") else "",
                                           f"failed: {', '.join(r['failures'])}" if r["failures"] else "",
                                           f"{r['stochastic']} stochastic" if r.get("stochastic") else ""]))
        worst = "–" if r.get("worst_iou") is None else f"{r['worst_iou']:.4f} ({r['worst_object']})"
        lines.append(f"| {Path(r['file']).stem} | {where.get(r['file'], '')} | {r['status']} | {worst} | "
                     f"{num(r.get('worst_judged_iou'), '.4f')} | {num(r.get('depth_rel_p99'), '.1e')} | {num(r.get('export_s'), '.2f')} | "
                     f"{num(r.get('render_s'), '.2f')} | {num(r.get('cycles_s'), '.2f')} | {note} |")
    return "\n".join(lines) + "\n"


#: The lines between which ``--doc`` puts the table.
BEGIN, END = "<!-- unseen_compare: begin -->", "<!-- unseen_compare: end -->"


def markers(name: str | None = None) -> tuple[str, str]:
    """The begin and end lines of the table named ``name`` (None: :data:`BEGIN`, :data:`END`), so
    that one page can hold the tables of several probe sets."""
    return (BEGIN, END) if not name else (f"<!-- unseen_compare {name}: begin -->", f"<!-- unseen_compare {name}: end -->")


def put_in_doc(doc: Path, table: str, name: str | None = None) -> None:
    """Replace what lies between the marker lines of :func:`markers` in ``doc`` with ``table``."""
    begin, end = markers(name)
    text = doc.read_text(encoding="utf-8")
    if begin not in text or end not in text:
        raise SystemExit(f"{doc}: no lines {begin!r} and {end!r} to put the table between")
    head, rest = text.split(begin, 1)
    doc.write_text(f"{head}{begin}\n{table}{end}{rest.split(end, 1)[1]}", encoding="utf-8")


def probe_files(folders, names=None) -> list[Path]:
    """The .blend files of ``folders`` (only those ``names``, if given), sorted; a folder that is not
    there is said and skipped (the probe files are never in the repository)."""
    present = [f for f in folders if f.is_dir()]
    for folder in set(folders) - set(present):
        print(f"skipped: {folder} is not a folder (the probe files are never in the repository)")
    return sorted(p for f in present for p in f.glob("*.blend") if not names or p.name in names)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="*", type=Path, help="folders of .blend files")
    parser.add_argument("--files", nargs="+", help="only these file names (in the folders)")
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--timeout", type=float, default=600.0)
    parser.add_argument("--out", type=Path, help="write each file's rtcore | Cycles | differences PNG here")
    parser.add_argument("--json", type=Path, help="write the rows as JSON (appended to as each file ends)")
    parser.add_argument("--markdown", type=Path, help="write the Markdown table")
    parser.add_argument("--sources", type=Path, help="TSV of file, repository, path (default DIR/SOURCES.tsv)")
    parser.add_argument("--table", type=Path, help="only rewrite the Markdown table from this JSON")
    parser.add_argument("--doc", type=Path, help="put the table in this Markdown file, between the lines "
                                                 f"{BEGIN!r} and {END!r}")
    parser.add_argument("--doc-table", metavar="NAME", help="--doc's table is the one between the lines "
                                                            "'<!-- unseen_compare NAME: begin -->' and '... end -->'")
    args = parser.parse_args(argv)
    if args.table:
        rows = json.loads(args.table.read_text())
    else:
        files = probe_files(args.folders, args.files)
        rows = []
        for path in files:
            rows.append(compare_file(path, args.width, args.timeout, args.out))
            print(json.dumps(rows[-1]), flush=True)
            if args.json:
                args.json.write_text(json.dumps(rows, indent=1))
        args.sources = args.sources or next((f / "SOURCES.tsv" for f in args.folders if (f / "SOURCES.tsv").is_file()), None)
    if args.markdown:
        args.markdown.write_text(markdown(rows, sources(args.sources)))
    if args.doc:
        put_in_doc(args.doc, markdown(rows, sources(args.sources)), args.doc_table)
    print(markdown(rows, sources(args.sources)).splitlines()[0] if rows else "no .blend files compared")
    return 0


if __name__ == "__main__":
    sys.exit(main())
