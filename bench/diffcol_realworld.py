"""DiffCol and GlossCol against Cycles' on real .blend files (issue 20's goal): the fraction of
same-object pixels within 0.01 and 0.02 (linear, every channel) per file.

Run with bpy: ``.venv/bin/python -m bench.diffcol_realworld PATH... [--list NAMES] [--width 160]
[--cycles-samples 1] [--json out.json]``. A PATH is a .blend file or a directory of them (every ``*.blend`` in it; a
directory that is absent is skipped with one line); ``--list`` keeps only the file names it lists
(one a line, ``#`` comments). Each file is measured in its own process (a crash or a hang in one
file is that file's line); the .blend is opened in memory and never saved. Files whose materials
hold no Principled BSDF are marked ``principled: false``; a file without a scene camera gets one
framing its objects (:func:`rtcore_blender.headless.blendfile.framing_camera`). GlossCol is measured where either renderer has a
glossy closure (its colour is not 0); ``worst`` names the objects (by pass index) least within
0.01 and ``notes`` the material notes of the export report, for diagnosis. Cycles renders one
sample by default (its exact recipe); where a surface is partly transparent, its one sample passes
through or stops at random and its colour passes are that sample's, while rtcore's are their
expected value (:mod:`rtcore.see_through`): ``--cycles-samples N`` averages N (the data passes,
which pick the objects compared, stay the first sample's).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

#: The colour passes compared: rtcore's pass name -> the Cycles view layer's switch
PASSES = {"diffcol": "use_pass_diffuse_color", "glosscol": "use_pass_glossy_color"}


def compared(ours, theirs, same, glossy: bool = False) -> dict:
    """The figures of one colour pass: ``ours`` and ``theirs`` (H, W, 3) on the ``same``-object
    pixels (H, W) bool (for GlossCol only where either has a glossy closure)."""
    import numpy as np

    where = same & ((ours > 0).any(axis=-1) | (theirs > 0).any(axis=-1)) if glossy else same
    error = np.abs(ours - theirs).max(axis=-1)[where]
    return {"pixels": int(where.sum()),
            "within_0.01": float((error <= 0.01).mean()) if error.size else None,
            "within_0.02": float((error <= 0.02).mean()) if error.size else None,
            "ratio": float(theirs[where].sum() / max(ours[where].sum(), 1e-12)) if error.size else None}


def worst_objects(ours, theirs, same, index, names: dict, count: int = 3) -> list:
    """The ``count`` pass indices of ``index`` (H, W) with the fewest DiffCol pixels within 0.01:
    ``[objects' names, pixels, fraction, rtcore's mean, Cycles' mean]``."""
    import numpy as np

    error = np.abs(ours - theirs).max(axis=-1)
    rows = []
    for k in np.unique(index[same]):
        at = same & (index == k)
        rows.append([names.get(int(k), str(int(k))), int(at.sum()), round(float((error[at] <= 0.01).mean()), 4),
                     [round(float(v), 4) for v in ours[at].mean(axis=0)],
                     [round(float(v), 4) for v in theirs[at].mean(axis=0)]])
    return sorted(rows, key=lambda r: r[2])[:count]


def measure(path: str, width: int, cycles_samples: int = 1) -> dict:
    """One file's figures (runs inside bpy)."""
    import bpy
    import numpy as np

    from rtcore.io.images import read_exr
    from rtcore.render import render
    from rtcore_blender.headless import blendfile
    from rtcore_blender.headless.bridge import export_rtcore
    from rtcore_blender.headless.cycles import configure_cycles, render_view_layer

    blendfile.open_blend(path)
    camera_obj = blendfile.scene_camera(None, framing=True)
    blendfile.set_resolution(width, None)
    principled = any(n.type == "BSDF_PRINCIPLED" for m in bpy.data.materials if m.node_tree
                     for n in m.node_tree.nodes)
    bscene = bpy.context.scene
    layer = render_view_layer(bscene)
    blendfile.ensure_pass_indices()
    scene, camera, report, _ = export_rtcore(camera_obj, view_layer=layer)
    ours = render(scene, camera, tuple(PASSES) + ("index",))
    configure_cycles(bscene, camera_obj, threads=1, view_layer=layer)
    bscene.cycles.samples = cycles_samples
    for switch in PASSES.values():
        setattr(layer, switch, True)
    with tempfile.TemporaryDirectory() as tmp, blendfile.quiet_stdout():
        bpy.ops.render.render(write_still=False)
        exr = Path(tmp) / "c.exr"
        bpy.data.images["Render Result"].save_render(filepath=str(exr), scene=bscene)
        cy = read_exr(exr, layer=layer.name)
    index = np.rint(cy["index"]).astype(int)
    same = (index == ours["index"]) & (index > 0)
    theirs = {name: cy[name][..., :3] for name in PASSES}
    diffcol = compared(ours["diffcol"], theirs["diffcol"], same)
    names: dict = {}
    for obj in bpy.data.objects:
        names[obj.pass_index] = names[obj.pass_index] + "," + obj.name if obj.pass_index in names else obj.name
    return {"file": Path(path).name, "principled": principled, **diffcol,
            "glosscol": compared(ours["glosscol"], theirs["glosscol"], same, glossy=True),
            "worst": worst_objects(ours["diffcol"], theirs["diffcol"], same, index, names),
            "notes": [e.line()[:300] for e in report.entries if e.name.startswith("material ")][:12]}


def blend_files(paths, names_file: str | None = None) -> list[Path]:
    """The .blend files of ``paths`` (files, or directories of them; absent ones skipped with a
    line), only those named in ``names_file`` if given (in its order)."""
    found: list[Path] = []
    for path in map(Path, paths):
        if path.is_dir():
            found.extend(sorted(path.glob("*.blend")))
        elif path.is_file():
            found.append(path)
        else:
            print(f"skipped: {path} is absent", file=sys.stderr)
    if names_file is None:
        return found
    wanted = [s.split("#")[0].strip() for s in Path(names_file).read_text().splitlines()]
    by_name = {p.name: p for p in found}
    return [by_name[name] for name in wanted if name and name in by_name]


def measured_in_child(path: Path, width: int, cycles_samples: int = 1) -> dict:
    """``measure`` of one file in its own process (an error or a hang is the file's row)."""
    try:
        done = subprocess.run([sys.executable, "-m", "bench.diffcol_realworld", "--one", str(path), "--width", str(width),
                               "--cycles-samples", str(cycles_samples)], capture_output=True, text=True, timeout=600)
    except subprocess.TimeoutExpired:
        return {"file": path.name, "error": "timed out after 600 s"}
    line = next((s for s in done.stdout.splitlines() if s.startswith("RESULT ")), None)
    if line:
        return json.loads(line[7:])
    return {"file": path.name, "error": (done.stderr.strip().splitlines() or ["no result"])[-1]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", help=".blend files or directories of them")
    parser.add_argument("--list", dest="names", help="a file of .blend names (one a line): only these")
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--cycles-samples", type=int, default=1,
                        help="Cycles' samples (1: its exact recipe; more: the colour passes' mean where surfaces "
                             "are partly transparent)")
    parser.add_argument("--json")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print("RESULT " + json.dumps(measure(args.paths[0], args.width, args.cycles_samples)))
        return 0
    files = blend_files(args.paths, args.names)
    if not files:
        print("no .blend file to measure (skipped)")
        return 0
    rows = []
    for path in files:
        rows.append(measured_in_child(path, args.width, args.cycles_samples))
        print(json.dumps(rows[-1]), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
