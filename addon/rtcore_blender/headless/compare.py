"""rtcore checked against Cycles on a .blend: open it safely, render with both, compare.

rtcore renders the camera through the add-on's exporter with its rays at
Cycles' first sample position and clipped at ``clip_start`` as Cycles clips
(:mod:`.bridge`); Cycles renders with the exact recipe of :mod:`.cycles`;
:mod:`.metrics` compares. The user's .blend is never saved: every change made
for a render (render settings, pass indices of objects that had none) lives
only in memory, and the file's hash is checked afterwards.
"""

from __future__ import annotations

import os
from pathlib import Path

from . import BlendError
from .blendfile import ensure_pass_indices, file_hash, open_blend, scene_camera
from .bridge import export_rtcore, object_facts, render_rtcore, triangle_count
from .cycles import render_cycles
from .metrics import Rendered, compare_passes
from .picture import picture


def compare_blend(path, *, camera_name=None, accel=None, threads: int = 1, out_dir=None, log=None,
                  stage=None) -> dict:
    """Open ``path`` (scripts off), render with rtcore and Cycles, compare.

    ``log(text)`` gets notes for the user; ``stage(key, text)`` is told each
    step before it starts (the headless child reports it if Blender dies).
    Returns the result dict that ``compare --json`` prints.
    """
    import bpy

    log = log or (lambda text: None)
    stage = stage or (lambda key, text: None)
    path = Path(path)
    before = file_hash(path)
    stage("open", "opening the file")
    open_blend(path)
    camera_obj = scene_camera(camera_name)
    changed = ensure_pass_indices()
    if changed:
        log(f"pass index 0 is the background's: gave {', '.join(changed)} unused indices (in memory only)")
    stage("export", "exporting the scene")
    scene, camera, report, export_s = export_rtcore(camera_obj)
    facts = object_facts(scene)
    stage("rtcore", "rendering with rtcore")
    rt_passes, render_s = render_rtcore(scene, camera, accel=accel, workers=threads)
    rt = Rendered(
        depth=rt_passes["depth"], index=rt_passes["index"], normal=rt_passes["normal"],
        seconds=export_s + render_s, detail={"export_s": export_s, "render_s": render_s},
    )
    stage("cycles", "rendering with Cycles")
    cy = render_cycles(camera_obj, threads=threads)
    result = compare_passes(rt, cy, facts)
    result.update(
        file=str(path),
        scene=bpy.context.scene.name,
        camera=camera_obj.name,
        resolution=[int(camera.width), int(camera.height)],
        triangles=int(sum(triangle_count(o.shape) for o in scene.objects)),
        threads=int(threads),
        blender=bpy.app.version_string,
        load_average=list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        times=_times(rt, cy, export_s, render_s),
        report=report.lines(),
        pass_index_assigned=changed,
    )
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        result["picture"] = str(picture(rt, cy, out_dir / f"{path.stem}_compare.png"))
    if file_hash(path) != before:
        raise BlendError(f"{path}: the file changed during the comparison (it must never be written)")
    return result


def _times(rt: Rendered, cy: Rendered, export_s: float, render_s: float) -> dict:
    """Wall times of both engines and their ratios."""
    return {
        "rtcore_s": rt.seconds,
        "rtcore_export_s": export_s,
        "rtcore_render_s": render_s,
        "cycles_s": cy.seconds,
        "cycles_render_s": cy.detail["render_s"],
        "ratio": rt.seconds / cy.seconds if cy.seconds > 0 else None,
        "render_ratio": render_s / cy.seconds if cy.seconds > 0 else None,
    }
