"""Compare rtcore with Cycles on every scene of blend/ and table the results.

Run from the repository root::

    .venv/bin/python blend/compare_all.py                 # every scene, table to docs/cycles-checks.md
    .venv/bin/python blend/compare_all.py --jsonl r.jsonl spheres_uv booleans
    .venv/bin/python blend/compare_all.py --from-jsonl r.jsonl --md docs/cycles-checks.md
    .venv/bin/python blend/compare_all.py --in-process --realworld ../shared/realworld

Each scene goes through ``rtcore compare SCENE.blend --json`` in its own
process (``--in-process`` runs them all in this one, as the tests do, to pay
for ``import bpy`` once). The JSON objects are written one per line with
``--jsonl``, and the Markdown table with ``--md``. ``--realworld DIR`` also
compares every .blend of DIR (real files from other projects, never committed)
at :data:`REALWORLD_WIDTH` pixels wide, and the table ends with one line naming
them and their figures (``--realworld-jsonl`` keeps their results).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

#: Scenes that are not compared: they are error cases.
ERROR_SCENES = ("no_camera",)

#: Width the real files of ``--realworld`` are compared at (their height follows their aspect).
REALWORLD_WIDTH = 160

#: Issue 10's IoU for every object of MIN_PIXELS or more (an analytic sphere: its bound if lower).
REALWORLD_IOU, MIN_PIXELS = 0.98, 60


def scene_names() -> list[str]:
    """Every .blend of blend/ (by name) that compare can run on."""
    return sorted(p.stem for p in HERE.glob("*.blend") if p.stem not in ERROR_SCENES)


def compare_subprocess(name, threads: int = 1, width=None) -> dict:
    """``rtcore compare blend/NAME.blend --json`` (or of the path ``name``) in a fresh process."""
    path = name if isinstance(name, Path) else HERE / f"{name}.blend"
    cmd = [sys.executable, "-m", "rtcore", "compare", str(path), "--json", "--threads", str(threads)]
    cmd += ["--width", str(width)] if width else []
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    # Exit status 1 is a verdict naming the objects that differ: the result is still printed
    if done.returncode not in (0, 1) or not done.stdout.strip():
        raise RuntimeError(f"{path.stem}: rtcore compare failed ({done.returncode}): {done.stderr.strip()}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def compare_in_process(names, threads: int = 1, out_dir=None, width=None):
    """Yield the result of :func:`rtcore_blender.headless.compare.compare_blend` for each scene (or path)."""
    from rtcore_blender.headless.compare import compare_blend

    for name in names:
        path = name if isinstance(name, Path) else HERE / f"{name}.blend"
        yield compare_blend(path, threads=threads, out_dir=out_dir, width=width)


def realworld_line(results: list[dict], folder: str = "../shared/realworld") -> str:
    """One line on the real files: their names, the smallest IoU of an object of MIN_PIXELS or
    more, the differing pixels, the verdicts (issue 10's figures)."""
    worst, failing, shares = None, [], []
    for r in results:
        stem = Path(r["file"]).stem
        o = r["overall"]
        shares.append((o["differing"] / max(o["pixels"], 1), stem))
        for m in r["objects"].values():
            if max(m["pixels_rtcore"], m["pixels_cycles"]) < MIN_PIXELS:
                continue
            need = min(REALWORLD_IOU, m["iou_bound"]) if "iou_bound" in m else REALWORLD_IOU
            label = f"{stem}/{','.join(m['names'])}"
            if worst is None or m["iou"] < worst[0]:
                worst = (m["iou"], label)
            if m["iou"] < need or not m["shapes"]:
                failing.append(label)
            if m["pixels_rtcore"] and not m["pixels_cycles"]:
                failing.append(f"{label} (not in Cycles)")
    verdicts = sum(1 for r in results if r["verdict"]["passed"])
    share, most = max(shares)
    names = ", ".join(f"`{Path(r['file']).name}`" for r in results)
    smallest = f"smallest IoU {worst[0]:.5f} ({worst[1]})" if worst else "none"
    line = (f"Real files from other projects (not in the repository: `{folder}/`, "
            f"{REALWORLD_WIDTH} px wide): {names}. Objects of {MIN_PIXELS} px or more: {smallest}")
    line += (f"; at most {share:.2%} of a file's pixels see another object ({most}); "
             f"compare's verdict passes {verdicts} of {len(results)}")
    return line + (f"; below issue 10's figures: {', '.join(failing)}." if failing else
                   f"; every one meets issue 10's figures (IoU >= {REALWORLD_IOU}, or a sphere's bound).")


def _f(value, fmt: str) -> str:
    return "–" if value is None else format(value, fmt)


def _exact(m: dict) -> bool:
    return set(m.get("shapes") or []) <= EXACT_SHAPES


def markdown(results: list[dict], realworld: tuple[list[dict], str] | None = None) -> str:
    """The table of docs/cycles-checks.md (and the line on ``realworld``: its results and folder)."""
    versions = sorted({r.get("blender", "?") for r in results})
    loads = [r["load_average"][0] for r in results if r.get("load_average")]
    threads = sorted({r["threads"] for r in results})
    lines = [
        "# rtcore against Cycles on the blend/ scenes",
        "",
        "Generated by `blend/compare_all.py` from `rtcore compare SCENE.blend --json` (Cycles: CPU, 1 sample,",
        "no denoising, seed 0, BOX filter 0.01, no motion blur, depth of field or stereoscopy; rtcore: the",
        "add-on's exporter, rays at Cycles' first sample",
        f"position). Blender {', '.join(versions)}; {', '.join(map(str, threads))} thread(s) for each engine;",
        "a 2-core machine shared with other work"
        + (f" (1-minute load average {min(loads):.1f}–{max(loads):.1f} during the runs)" if loads else "")
        + ", so wall times vary by a factor of about 2 between runs.",
        "",
        "Columns:",
        "",
        "- *exact* / *analytic*: objects (pass indices) traced exactly as Cycles traces them (triangle meshes,",
        "  and boxes and planes: the same surfaces as Blender's cube and plane) / against Cycles' tessellated",
        "  mesh (spheres, CSG with spheres). *triangles*: triangles rtcore traced as triangles.",
        "- *differ*: pixels whose object differs, split into *nearer* (rtcore sees a nearer surface: the",
        "  analytic surface covers more than the inscribed mesh), *farther* (rtcore sees a farther surface)",
        "  and *ties* (both see objects at the same depth: a ray through an edge two objects share).",
        "  *on exact*: differing pixels blamed on exact objects (the nearer object of the two is blamed).",
        "- *IoU analytic*: the smallest IoU of an analytic object, and its bound `rho²` from the mesh's",
        "  inscribed ratio (tests/blender/test_compare.py explains it).",
        "- *depth rel*, exact objects: the largest per-object median and 99th percentile of the relative",
        "  planar-depth error where both see the object, and the largest error.",
        "- *normal*: the largest normal error (degrees) inside the faces of flat exact objects; *edge px*:",
        "  pixels of those objects over 0.1° (rays through an edge between two faces).",
        "- *rtcore*: export + render wall time (depth, index, normal); *Cycles*: render + EXR write wall",
        "  time (sync included); *ratio*: rtcore / Cycles.",
        "",
        "| scene | px | triangles | exact | analytic | differ | nearer | farther | ties | on exact | IoU analytic "
        "(bound) | depth rel median | p99 | max | normal ° | edge px | rtcore s | Cycles s | ratio |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        o = r["overall"]
        objs = list(r["objects"].values())
        exact = [m for m in objs if _exact(m)]
        analytic = [m for m in objs if not _exact(m)]
        worst = min(analytic, key=lambda m: m["iou"], default=None)
        iou = "–" if worst is None else f"{worst['iou']:.5f}" + (
            f" ({worst['iou_bound']:.5f})" if "iou_bound" in worst else "")
        blamed = sum(m["nearer"] + m["farther"] for m in exact)

        def worst_of(key, stat):
            values = [m[key][stat] for m in exact if m[key][stat] is not None]
            return max(values, default=None)

        flat = [m for m in exact if m.get("flat")]
        normal = max((m["normal_deg_faces"]["max"] for m in flat if m["normal_deg_faces"]["max"] is not None),
                     default=None)
        edges = sum(m["normal_over_limit"] for m in flat)
        t = r["times"]
        w, h = r["resolution"]
        lines.append(
            f"| {Path(r['file']).stem} | {w}×{h} | {r['triangles']:,} | {len(exact)} | {len(analytic)} "
            f"| {o['differing']} | {o['nearer']} | {o['farther']} | {o['ties']} | {blamed} | {iou} "
            f"| {_f(worst_of('depth_rel', 'median'), '.1e')} | {_f(worst_of('depth_rel', 'p99'), '.1e')} "
            f"| {_f(worst_of('depth_rel', 'max'), '.1e')} | {_f(normal, '.4f')} | {edges} "
            f"| {t['rtcore_s']:.3f} | {t['cycles_s']:.3f} | {_f(t['ratio'], '.2f')} |"
        )
    lines += ["", "Per-object figures: `rtcore compare blend/SCENE.blend` (a table) or `--json`."]
    if any(Path(r["file"]).stem == "cutout_linear" for r in results):
        lines += ["", "*cutout_linear*: its differing pixels are the fringe between texels where the Linear "
                      "alpha is fractional, which Cycles' one sample crosses at random (the card's pixels "
                      "change by 42-49 between Cycles seeds 0-3); the Closest cut-out matches pixel for pixel."]
    if realworld:
        lines += ["", realworld_line(*realworld)]
    return "\n".join(lines + [""])


#: Shapes traced exactly like Cycles' mesh (no tessellation gap).
EXACT_SHAPES = {"mesh", "triangles", "box", "plane", "rectangle"}


def run_all(names, args, jsonl=None, width=None) -> list[dict]:
    """compare on every scene name (or path), each result printed in one line and written to ``jsonl``."""
    if args.in_process:
        runs = compare_in_process(names, args.threads, args.out, width)
    else:
        runs = (compare_subprocess(n, args.threads, width) for n in names)
    results = []
    sink = open(jsonl, "w") if jsonl else None
    try:
        for result in runs:
            results.append(result)
            if sink:
                from rtcore_blender.headless.summary import dumps

                sink.write(dumps(result) + "\n")
                sink.flush()
            o, t = result["overall"], result["times"]
            print(f"{Path(result['file']).stem}: differ {o['differing']} (nearer {o['nearer']}, farther "
                  f"{o['farther']}, ties {o['ties']}), ratio {_f(t['ratio'], '.2f')}", file=sys.stderr)
    finally:
        if sink:
            sink.close()
    return results


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="compare_all.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("scenes", nargs="*", help="scene names (default: every .blend but the error cases)")
    parser.add_argument("--md", default=None, help="write the Markdown table here (default docs/cycles-checks.md "
                                                    "when every scene runs)")
    parser.add_argument("--jsonl", help="write the JSON results, one per line")
    parser.add_argument("--from-jsonl", help="read results from this file instead of running compare")
    parser.add_argument("--in-process", action="store_true", help="run every scene in this process")
    parser.add_argument("--threads", type=int, default=1, help="threads for each engine (default 1)")
    parser.add_argument("--out", help="directory for the comparison pictures (in-process only)")
    parser.add_argument("--realworld", metavar="DIR", help="also compare every .blend of DIR (real files, "
                                                          f"{REALWORLD_WIDTH} px wide): one line in the table")
    parser.add_argument("--realworld-jsonl", help="write the real files' JSON results, one per line")
    args = parser.parse_args(argv)

    if args.from_jsonl:
        results = [json.loads(line) for line in Path(args.from_jsonl).read_text().splitlines() if line.strip()]
    else:
        results = run_all(args.scenes or scene_names(), args, args.jsonl)
    realworld = None
    if args.realworld:
        files = sorted(Path(args.realworld).glob("*.blend"))
        if not files:
            parser.error(f"--realworld {args.realworld}: no .blend files there")
        realworld = run_all(files, args, args.realworld_jsonl, width=REALWORLD_WIDTH)
        folder = os.path.relpath(Path(args.realworld).resolve(), ROOT)
        print(realworld_line(realworld, folder), file=sys.stderr)
    md = args.md or (str(ROOT / "docs" / "cycles-checks.md") if not args.scenes or args.from_jsonl else None)
    if md:
        Path(md).write_text(markdown(results, realworld and (realworld, folder)))
        print(f"wrote {md}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    status = main(sys.argv[1:])
    if "--in-process" in sys.argv:
        # bpy ran in this process: skip its exit-time clean-up, which can hang (a Python-expression
        # driver) or abort (a fluid cache) after every result is written
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)
