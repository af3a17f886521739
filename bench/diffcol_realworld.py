"""DiffCol against Cycles' on real .blend files (issue 20's goal): the fraction of
same-object pixels within 0.01 and 0.02 (linear, every channel) per file.

Run with bpy: ``.venv/bin/python -m bench.diffcol_realworld FILE.blend... [--width 160]
[--json out.json]``. Each file is measured in its own process (a crash or a hang in one file
is that file's line); the .blend is opened in memory and never saved. Files whose
materials hold no Principled BSDF are marked ``principled: false``; a file without a scene
camera gets one framing its objects (:func:`rtcore_blender.headless.blendfile.framing_camera`).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path


def measure(path: str, width: int) -> dict:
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
    scene, camera, _, _ = export_rtcore(camera_obj, view_layer=layer)
    ours = render(scene, camera, ("diffcol", "index"))
    configure_cycles(bscene, camera_obj, threads=1, view_layer=layer)
    layer.use_pass_diffuse_color = True
    with tempfile.TemporaryDirectory() as tmp, blendfile.quiet_stdout():
        bpy.ops.render.render(write_still=False)
        exr = Path(tmp) / "c.exr"
        bpy.data.images["Render Result"].save_render(filepath=str(exr), scene=bscene)
        cy = read_exr(exr, layer=layer.name)
    index = np.rint(cy["index"]).astype(int)
    same = (index == ours["index"]) & (index > 0)
    error = np.abs(ours["diffcol"] - cy["diffcol"][..., :3]).max(axis=-1)[same]
    return {"file": Path(path).name, "principled": principled, "pixels": int(same.sum()),
            "within_0.01": float((error <= 0.01).mean()) if error.size else None,
            "within_0.02": float((error <= 0.02).mean()) if error.size else None,
            "ratio": float(cy["diffcol"][..., :3][same].sum() / max(ours["diffcol"][same].sum(), 1e-12))}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+")
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--json")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print("RESULT " + json.dumps(measure(args.files[0], args.width)))
        return 0
    rows = []
    for path in args.files:
        try:
            done = subprocess.run([sys.executable, "-m", "bench.diffcol_realworld", "--one", path,
                                   "--width", str(args.width)], capture_output=True, text=True, timeout=600)
            line = next((s for s in done.stdout.splitlines() if s.startswith("RESULT ")), None)
            row = json.loads(line[7:]) if line else {"file": Path(path).name, "error": (done.stderr.strip().splitlines()
                                                                                        or ["no result"])[-1]}
        except subprocess.TimeoutExpired:
            row = {"file": Path(path).name, "error": "timed out after 600 s"}
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
