"""rtcore checked against Cycles on a .blend: open it safely, render with both, compare, judge.

rtcore renders the camera through the add-on's exporter with its rays at
Cycles' first sample position and clipped at ``clip_start`` as Cycles clips
(:mod:`.bridge`); Cycles renders with the exact recipe of :mod:`.cycles`;
:mod:`.metrics` compares and :mod:`.verdict` judges each object. Both engines
render the same view layer (``view_layer``, default the file's active one).
The user's .blend is never saved: every change made for a render (render
settings, size, pass indices of objects that had none) lives only in memory,
and the file's hash is checked afterwards.

:func:`compare_blend` is the Blender side (it runs where bpy is imported, the
headless child); :func:`compare_with_cycles` is the library call, which runs
it in a Blender child process (:mod:`.process`) and returns the
:class:`.verdict.Verdict`.

Test hook: ``RTCORE_TEST_COMPARE_WRONG="hide:NAME,opaque:NAME"`` makes the
rtcore export deliberately wrong (Cycles still renders the file as it is):
``hide`` leaves the object out of rtcore's scene, ``opaque`` exports it with
a plain opaque material instead of its own (an alpha cut-out traced solid).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from ..cutout import INTERPOLATED_EDGES, SEEN_THROUGH
from ..material.volume import world_volume
from . import BlendError
from .blendfile import GEOMETRY_TYPES, ensure_pass_indices, file_hash, open_blend, scene_camera, set_resolution
from .bridge import export_rtcore, grazing_pixels, object_facts, render_rtcore, triangle_count
from .cycles import render_cycles, render_view_layer
from .cutout_fringe import fringe_pixels
from .face_ties import coincident_faces
from .metrics import Rendered, compare_passes, normal_outliers
from .picture import picture
from .see_through_ties import see_through_footprints, see_through_ties
from .verdict import DEPTH_REL, MIN_PIXELS, Verdict, judge
from .volumes import behind_volumes, volume_triangles

#: Environment variable of the test hook that makes rtcore's export wrong on purpose.
WRONG_EXPORT_HOOK = "RTCORE_TEST_COMPARE_WRONG"

#: compare_blend's options that a job (``rtcore compare``'s command line, :func:`compare_with_cycles`) carries.
OPTIONS = ("camera", "framing_camera", "view_layer", "width", "height", "percentage", "accel", "threads", "out", "verbose")


def compare_blend(path, *, camera_name=None, framing_camera: bool = False, view_layer=None, width=None, height=None, percentage=None,
                  accel=None, threads: int = 1, out_dir=None, verbose: bool = False, log=None, stage=None) -> dict:
    """Open ``path`` (scripts off), render ``view_layer`` with rtcore and Cycles, compare.

    ``width``/``height``/``percentage`` override the render size (in memory);
    ``framing_camera``: a scene without a camera gets :func:`.blendfile.framing_camera`;
    ``log(text)`` gets notes for the user (``verbose``: every name);
    ``stage(key, text)`` is told each step before it starts (the headless
    child reports it if Blender dies). Returns the result dict that ``compare
    --json`` prints, its per-object ``verdict`` (:func:`.verdict.judge`) included.
    """
    import bpy

    log = log or (lambda text: None)
    stage = stage or (lambda key, text: None)
    path = Path(path)
    before, camera_obj, layer, changed, exported = open_and_export(path, camera_name, view_layer, width, height,
                                                                   percentage, stage, framing=framing_camera)
    scene, camera, report, export_s = exported
    _log_pass_indices(changed, log, verbose)
    with bpy.context.temp_override(view_layer=layer):  # its depsgraph: the objects of that layer
        facts = object_facts(scene)
        volumes = volume_triangles(bpy.context.evaluated_depsgraph_get())
        _name_the_unexported(facts, layer, bpy.context.evaluated_depsgraph_get())
    _add_report_facts(facts, report)
    stage("rtcore", "rendering with rtcore")
    rt_passes, render_s = render_rtcore(scene, camera, accel=accel, workers=threads)
    rt = Rendered(
        depth=rt_passes["depth"], index=rt_passes["index"], normal=rt_passes["normal"],
        seconds=export_s + render_s, detail={"export_s": export_s, "render_s": render_s},
    )
    stage("cycles", "rendering with Cycles")
    cy = render_cycles(camera_obj, threads=threads, view_layer=layer)
    from rtcore.rays import TraceOptions

    options = TraceOptions(accel=accel) if accel else TraceOptions()
    grazes = grazing_pixels(scene, camera, rt, cy, options)
    in_world_volume = world_volume(bpy.context.scene.world)
    behind = behind_volumes(camera, volumes, rt.depth, options, everywhere=in_world_volume)
    face_ties = coincident_faces(scene, camera, cy, normal_outliers(rt, cy), options)
    cutouts = {k: f["names"] for k, f in facts.items() if f.get("cutout_fringe") or f.get("cutout_band")}
    with bpy.context.temp_override(view_layer=layer):
        fringe = fringe_pixels(camera, rt, cy, cutouts, bpy.context.evaluated_depsgraph_get(),
                               float(layer.pass_alpha_threshold), options)
    named = {name for name, _ in volumes}
    volume_indices = [k for k, f in facts.items() if not f["shapes"] and named & set(f["names"])]
    coincide, partners = see_through_ties(scene, camera, rt, cy, options)
    result = compare_passes(rt, cy, facts, grazes, behind, face_ties, fringe, volume_indices, coincide)
    for k, names in partners.items():  # the see-through surfaces each object coincides with
        if str(k) in result["objects"]:
            result["objects"][str(k)]["see_through_partners"] = names
    for k, pixels in see_through_footprints(scene, camera, rt, options).items():  # where Cycles may stop on it
        if str(k) in result["objects"]:
            result["objects"][str(k)]["footprint"] = pixels
    result.update(
        file=str(path),
        scene=bpy.context.scene.name,
        view_layer=layer.name,
        camera=camera_obj.name,
        resolution=[int(camera.width), int(camera.height)],
        triangles=int(sum(triangle_count(o.shape) for o in scene.objects)),
        threads=int(threads),
        blender=bpy.app.version_string,
        load_average=list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        times=_times(rt, cy, export_s, render_s),
        report=report.lines(),
        pass_index_assigned=changed,
        volumes=[name for name, _ in volumes] + (["the world's volume"] if in_world_volume else []),
    )
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        result["picture"] = str(picture(rt, cy, out_dir / f"{path.stem}_compare.png"))
    result["verdict"] = judge(result).to_json()
    if file_hash(path) != before:
        raise BlendError(f"{path}: the file changed during the comparison (it must never be written)")
    return result


def open_and_export(path: Path, camera_name, view_layer, width, height, percentage, stage, framing: bool = False):
    """Open ``path`` (scripts off) at the asked size, give every object a pass index and export
    ``view_layer`` through the camera (compare's test hook on the export, for rtcore only;
    ``framing``: a scene without a camera gets :func:`.blendfile.framing_camera`).

    Returns ``(before, camera_obj, layer, changed, exported)``: the file's hash before it was
    opened, the Blender camera and view layer, the objects given a pass index, and
    :func:`.bridge.export_rtcore`'s ``(scene, camera, report, export_s)``.
    """
    import bpy

    before = file_hash(path)
    stage("open", "opening the file")
    open_blend(path)
    camera_obj = scene_camera(camera_name, framing=framing)
    set_resolution(width, height, percentage)
    layer = render_view_layer(bpy.context.scene, view_layer)
    changed = ensure_pass_indices()
    stage("export", "exporting the scene")
    with _wrong_export_hook(os.environ.get(WRONG_EXPORT_HOOK)):
        exported = export_rtcore(camera_obj, view_layer=layer)
    return before, camera_obj, layer, changed, exported


def _log_pass_indices(changed: list[str], log, verbose: bool) -> None:
    """One line for the objects given a pass index; with ``verbose`` a second one naming them."""
    if not changed:
        return
    log(f"pass index 0 is the background's: gave {len(changed)} object(s) unused indices (in memory only"
        + (")" if verbose else "; --verbose names them)"))
    if verbose:
        log(f"given an index: {', '.join(changed)}")


def _name_the_unexported(facts: dict[int, dict], layer, depsgraph=None) -> None:
    """Facts for the pass indices of ``layer``'s objects that rtcore did not export: their names,
    no shapes (so that the verdict names an object Cycles shows and rtcore lost). The objects
    ``depsgraph`` instances count too (a collection of a linked library, in no view layer)."""
    instanced = [inst.object.original for inst in depsgraph.object_instances if inst.is_instance] \
        if depsgraph is not None else []
    for obj in dict.fromkeys(list(layer.objects) + instanced):
        if obj.type not in GEOMETRY_TYPES:
            continue
        entry = facts.get(obj.pass_index)
        if entry is None:
            entry = facts[obj.pass_index] = {"names": [], "shapes": [], "kind": "not exported"}
        elif entry["shapes"]:  # exported (under this or another object's name)
            continue
        if obj.name not in entry["names"]:
            entry["names"].append(obj.name)


def _add_report_facts(facts: dict[int, dict], report) -> None:
    """The export report's facts the verdict reads: ``skipped`` (why rtcore left an object
    out) on the entries not exported, ``cutout_fringe`` on an object traced as an alpha
    cut-out of a Linear or Cubic texture (its edges within a texel of Cycles'), ``cutout_band``
    on the other cut-outs (a Closest texture's, a colour attribute's: exact edges, and Cycles'
    random stops where the opacity is in (0, threshold), :mod:`.cutout_fringe`)."""
    reasons = report.reasons()
    reasons.update({e.name: e.reason for e in report.entries if SEEN_THROUGH in e.reason and e.name not in reasons})
    # An instance is reported as "parent/object": its object's reason too
    reasons.update({name.rpartition("/")[2]: why for name, why in list(reasons.items())
                    if "/" in name and name.rpartition("/")[2] not in reasons})
    fringe = {e.name for e in report.entries
              if e.reason.startswith("alpha cut-out:") and INTERPOLATED_EDGES in e.reason}
    band = {e.name for e in report.entries if e.reason.startswith(("alpha cut-out:", "vertex-alpha cut-out:"))} - fringe
    for entry in facts.values():
        # An instance is named "parent/object"; the report names the object
        own = {name.rpartition("/")[2] for name in entry["names"]} | set(entry["names"])
        if not entry["shapes"]:
            why = sorted({reasons[n] for n in own if n in reasons})
            if why:
                entry["skipped"] = "; ".join(why)
        elif own & fringe:
            entry["cutout_fringe"] = True
        elif own & band:
            entry["cutout_band"] = True


@contextlib.contextmanager
def _wrong_export_hook(spec: str | None):
    """The test hook :data:`WRONG_EXPORT_HOOK`: objects hidden from, or made opaque for, rtcore's
    export only (in memory; restored before Cycles renders)."""
    if not spec:
        yield
        return
    import bpy

    restore = []
    plain = bpy.data.materials.new("rtcore test: opaque")
    try:
        for item in spec.split(","):
            what, _, name = item.strip().partition(":")
            obj = bpy.data.objects.get(name)
            if obj is None or what not in ("hide", "opaque"):
                raise BlendError(f"{WRONG_EXPORT_HOOK}={spec!r}: cannot {what} {name!r}")
            if what == "hide":
                restore.append((obj, "hide_render", obj.hide_render))
                obj.hide_render = True
            for slot in obj.material_slots if what == "opaque" else ():
                restore.append((slot, "material", slot.material))
                slot.material = plain
        yield
    finally:
        for owner, attr, value in reversed(restore):
            setattr(owner, attr, value)
        bpy.data.materials.remove(plain)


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


# -- the library call ---------------------------------------------------------------------


def compare_job(job: dict, log=None, stage=None) -> dict:
    """:func:`compare_blend` on a job dict (``scene`` and the :data:`OPTIONS` it has), as the child runs it."""
    options = {k: job.get(k) for k in OPTIONS if job.get(k) is not None}
    if "camera" in options:
        options["camera_name"] = options.pop("camera")
    if "out" in options:
        options["out_dir"] = options.pop("out")
    return compare_blend(job["scene"], **options, log=log, stage=stage)


def run_in_child(job: dict, *, log=None, debug: bool = False) -> dict:
    """The compare ``job`` in a Blender child process; its result dict (``log`` gets its notes)."""
    from .process import BlenderProcess

    log = log or (lambda text: None)
    result = None
    with BlenderProcess({**job, "command": "compare"}, debug=debug) as blender:
        for kind, value in blender.messages():
            if kind == "log":
                log(value)
            else:
                result = value
        blender.finish()
    return result


def compare_with_cycles(path, *, iou: float | None = None, depth_rel: float = DEPTH_REL,
                        min_pixels: int = MIN_PIXELS, camera: str | None = None, framing_camera: bool = False,
                        view_layer: str | None = None,
                        width: int | None = None, height: int | None = None, percentage: int | None = None,
                        out_dir=None, threads: int = 1, accel: str | None = None, log=None) -> Verdict:
    """Render the .blend at ``path`` with rtcore and with Cycles and judge each object.

    Blender runs in a child process (a hang at its exit or its death cannot
    take the caller with it); errors are :class:`.BlendError` with one line.

    Parameters
    ----------
    path : path-like
        The .blend (never modified).
    iou, depth_rel, min_pixels
        The verdict's thresholds (:func:`.verdict.judge`; default: exact
        objects no pixel blamed, analytic spheres their tessellation bound).
    camera, view_layer : str, optional
        Camera object and view layer (default the scene camera, the active layer).
    framing_camera : bool
        A scene without a camera is seen through :func:`.blendfile.framing_camera`.
    width, height, percentage : int, optional
        Render size overrides (the other side follows the file's aspect).
    out_dir : path-like, optional
        Write ``out_dir/STEM_compare.png`` (rtcore | Cycles | differences).
    threads : int
        Cycles threads and rtcore processes.

    Returns
    -------
    Verdict
        ``.passed``, ``.objects`` (one :class:`.verdict.ObjectVerdict` per pass
        index), ``.failures()``, ``.to_json()``, ``.result`` (every figure).
    """
    job = {"scene": str(path), "camera": camera, "framing_camera": framing_camera, "view_layer": view_layer, "width": width, "height": height,
           "percentage": percentage, "accel": accel, "threads": threads,
           "out": None if out_dir is None else str(Path(out_dir).resolve())}
    result = run_in_child(job, log=log)
    return judge(result, iou=iou, depth_rel=depth_rel, min_pixels=min_pixels)
