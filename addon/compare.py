"""rtcore checked against Cycles: open a .blend safely, render it with both, compare.

Cycles is rendered with the hard recipe of ../shared/CYCLES.md: CPU, 1 sample,
no adaptive sampling, no denoising, seed 0 (not animated), a BOX filter 0.01 px
wide, and the Depth, IndexOB and Normal passes saved to a multilayer EXR that
:func:`rtcore.io.images.read_exr` reads back. rtcore renders the same camera
through the add-on's exporter with its rays at Cycles' first sample position
(:data:`rtcore.camera.CYCLES_SAMPLE_OFFSET`) and clipped at ``clip_start`` as
Cycles clips.

Pixels are compared by object (the pass index), then, where both engines see
the same object, by planar depth and by the angle between the normals. A
differing pixel is either *nearer* (rtcore sees a nearer surface than Cycles
there: an analytic surface covering more than Cycles' inscribed mesh) or
*farther*; a *tie* is a differing pixel where both see an object at the same
depth (within :data:`TIE_RELATIVE_DEPTH`): a ray through an edge two objects share.

Everything touching ``bpy`` is imported lazily, so that :func:`compare_passes`
and :func:`picture` work (and are testable) without Blender. The user's .blend
is never saved: every change made for a render (render settings, pass indices
of objects that had none) lives only in memory.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

#: Two objects seen at relative depths closer than this in a differing pixel are
#: a tie on a shared edge, not a wrong object.
TIE_RELATIVE_DEPTH = 1e-4

#: Normals on flat faces must agree with Cycles' within this angle (degrees).
NORMAL_LIMIT_DEG = 0.1

#: Depth Cycles writes where nothing is hit.
CYCLES_BACKGROUND_DEPTH = 1e10

#: Blender object types that can be rendered (the others never show in IndexOB).
GEOMETRY_TYPES = ("MESH", "CURVE", "SURFACE", "META", "FONT", "CURVES", "POINTCLOUD", "VOLUME", "GREASEPENCIL")


class CompareError(Exception):
    """A user-facing error: one line, no traceback (a missing file, a corrupt .blend, no camera)."""


# -- quiet Blender ------------------------------------------------------------------------


@contextlib.contextmanager
def quiet_stdout():
    """Silence what Blender's C code prints (``Read blend``, Cycles' progress) on
    stdout and stderr for the duration, so that stdout stays clean for ``--json``
    and errors stay one line. ``RTCORE_BLENDER_VERBOSE=1`` keeps it."""
    if os.environ.get("RTCORE_BLENDER_VERBOSE"):
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    libc = ctypes.CDLL(None)
    saved = os.dup(1), os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        with contextlib.suppress(Exception):
            libc.fflush(None)
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


# -- opening a .blend ---------------------------------------------------------------------


def open_blend(path) -> None:
    """Open ``path`` in the running bpy with embedded scripts NOT run.

    Auto-run is switched off in the preferences first and the file is opened
    with ``use_scripts=False``, whatever the file or the preferences say.

    Raises
    ------
    CompareError
        The file is missing, unreadable, or not a .blend Blender can read.
    """
    import bpy

    path = Path(path)
    if not path.is_file():
        raise CompareError(f"{path}: no such file")
    with open(path, "rb") as f:
        head = f.read(12)
    # Plain, gzip and zstd .blend files
    if not (head.startswith(b"BLENDER") or head.startswith(b"\x1f\x8b") or head.startswith(b"\x28\xb5\x2f\xfd")):
        raise CompareError(f"{path}: not a .blend file (it does not start with a Blender header)")
    bpy.context.preferences.filepaths.use_scripts_auto_execute = False
    try:
        with quiet_stdout():
            result = bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False, use_scripts=False)
    except RuntimeError as exc:
        reason = " ".join(str(exc).split()).removeprefix("Error: ") or "unknown error"
        raise CompareError(f"{path}: cannot read the .blend: {reason}") from None
    if "FINISHED" not in result:
        raise CompareError(f"{path}: cannot read the .blend")
    if bpy.data.filepath and Path(bpy.data.filepath).resolve() != path.resolve():
        raise CompareError(f"{path}: Blender opened {bpy.data.filepath} instead")
    # A truncated file may open partially: it must still have a scene
    if bpy.context.scene is None or not bpy.data.scenes:
        raise CompareError(f"{path}: the .blend holds no scene (truncated or damaged)")


def scene_camera(camera_name: str | None = None):
    """The camera object to render: ``camera_name`` or the scene's camera."""
    import bpy

    scene = bpy.context.scene
    if camera_name is not None:
        obj = bpy.data.objects.get(camera_name)
        if obj is None:
            cameras = ", ".join(o.name for o in bpy.data.objects if o.type == "CAMERA") or "none"
            raise CompareError(f"{bpy.data.filepath}: no object named {camera_name!r} (cameras: {cameras})")
        if obj.type != "CAMERA":
            raise CompareError(f"{bpy.data.filepath}: object {camera_name!r} is a {obj.type.lower()}, not a camera")
        return obj
    if scene.camera is None:
        raise CompareError(f"{bpy.data.filepath}: scene {scene.name!r} has no camera (set one, or pass --camera NAME)")
    if scene.camera.type != "CAMERA":
        raise CompareError(f"{bpy.data.filepath}: the scene camera {scene.camera.name!r} is not a camera object")
    return scene.camera


def ensure_pass_indices() -> list[str]:
    """Give every renderable object whose pass index is 0 (the background's)
    an unused index, in memory only; returns the names changed."""
    import bpy

    objects = [o for o in bpy.data.objects if o.type in GEOMETRY_TYPES]
    used = {o.pass_index for o in objects}
    changed = []
    nxt = max(used | {0}) + 1
    for obj in sorted(objects, key=lambda o: o.name):
        if obj.pass_index == 0:
            obj.pass_index = nxt
            nxt += 1
            changed.append(obj.name)
    return changed


# -- the two engines ----------------------------------------------------------------------


@dataclass
class Rendered:
    """The data passes of one engine, in rtcore's conventions.

    ``depth`` (H, W) float64 planar depth, inf for the background; ``index``
    (H, W) int64 pass index, 0 for the background; ``normal`` (H, W, 3)
    float64; ``seconds`` the wall time; ``detail`` more times by name.
    """

    depth: NDArray
    index: NDArray
    normal: NDArray
    seconds: float
    detail: dict = field(default_factory=dict)


def configure_cycles(scene, camera_obj, threads: int = 1) -> None:
    """Set ``scene`` (in memory) to the exact, deterministic Cycles recipe."""
    scene.camera = camera_obj
    r = scene.render
    r.engine = "CYCLES"
    r.threads_mode = "FIXED"
    r.threads = max(1, int(threads))
    r.use_border = False
    r.use_persistent_data = False
    c = scene.cycles
    c.device = "CPU"
    c.samples = 1
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.seed = 0
    c.use_animated_seed = False
    c.pixel_filter_type = "BOX"
    c.filter_width = 0.01
    for layer in scene.view_layers:
        layer.use = layer == bpy_view_layer(scene)
        layer.use_pass_z = layer.use_pass_object_index = layer.use_pass_normal = True
        layer.use_pass_position = True
    im = r.image_settings
    # bpy 5 rejects the multilayer format unless the media type is set first
    if hasattr(im, "media_type"):
        im.media_type = "MULTI_LAYER_IMAGE"
    im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"
    im.exr_codec = "ZIP"


def bpy_view_layer(scene):
    import bpy

    layer = bpy.context.view_layer
    return layer if layer in scene.view_layers.values() else scene.view_layers[0]


def render_cycles(camera_obj, threads: int = 1, workdir=None) -> Rendered:
    """Render the current scene's data passes with Cycles and read them back."""
    import bpy

    from rtcore.io.images import read_exr

    scene = bpy.context.scene
    configure_cycles(scene, camera_obj, threads)
    with tempfile.TemporaryDirectory(dir=workdir, prefix="rtcore-cycles-") as tmp:
        path = Path(tmp) / "cycles.exr"
        start = time.perf_counter()
        with quiet_stdout():
            bpy.ops.render.render(write_still=False)
            rendered = time.perf_counter()
            bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
        seconds = time.perf_counter() - start
        passes = read_exr(path)
    missing = [p for p in ("depth", "index", "normal") if p not in passes]
    if missing:
        raise CompareError(f"Cycles' EXR lacks the pass(es) {', '.join(missing)} (found {', '.join(passes)})")
    depth = passes["depth"].astype(np.float64)
    depth = np.where(depth >= CYCLES_BACKGROUND_DEPTH * 0.5, np.inf, depth)
    return Rendered(
        depth=depth,
        index=np.rint(passes["index"]).astype(np.int64),
        normal=passes["normal"].astype(np.float64),
        seconds=seconds,
        detail={"render_s": rendered - start, "save_s": seconds - (rendered - start)},
    )


def export_rtcore(camera_obj, cycles_samples: bool = True):
    """Export the evaluated scene through the add-on's exporter; returns
    ``(scene, camera, report, seconds)``. With ``cycles_samples`` the camera's rays
    go through Cycles' first sample position instead of the pixel centre."""
    import bpy

    from rtcore.camera import CYCLES_SAMPLE_OFFSET

    import inspect

    export_scene = exporter()
    # Follow render visibility (hide_render, as F12 and Cycles do), not the viewport's
    kwargs = {"visibility": "RENDER"} if "visibility" in inspect.signature(export_scene).parameters else {}
    start = time.perf_counter()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    scene, camera, report = export_scene(depsgraph, camera_object=camera_obj, **kwargs)
    if camera is None:
        raise CompareError(f"{bpy.data.filepath}: the exporter made no camera ({'; '.join(_report_lines(report))})")
    if cycles_samples:
        camera.sample_offset = tuple(float(s) for s in CYCLES_SAMPLE_OFFSET)
    return scene, camera, report, time.perf_counter() - start


def exporter():
    """The add-on's ``export_scene`` (the same code F12 uses)."""
    try:
        from addon.rtcore_blender.exporter import export_scene
    except ImportError:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from rtcore_blender.exporter import export_scene
    return export_scene


def render_rtcore_passes(scene, camera, passes, *, options=None, mode="cast", workers=1, progress=None,
                         cancel=None) -> dict:
    """``rtcore.render`` of ``passes`` (``cancel`` checked between tiles)."""
    from rtcore.render import render

    return render(scene, camera, passes, options=options, workers=workers, progress=progress, mode=mode,
                  cancel=cancel)


def render_rtcore(scene, camera, *, accel=None, workers: int = 1) -> tuple[dict, float]:
    """Render the data passes (depth, index, normal) with rtcore; returns ``(passes, seconds)``."""
    from rtcore.rays import TraceOptions

    options = TraceOptions(accel=accel) if accel else TraceOptions()
    start = time.perf_counter()
    passes = render_rtcore_passes(scene, camera, ("depth", "index", "normal"), options=options, workers=workers)
    return passes, time.perf_counter() - start


# -- comparison ---------------------------------------------------------------------------


def _stats(values: NDArray) -> dict:
    if not len(values):
        return {"median": None, "p99": None, "max": None}
    return {
        "median": float(np.median(values)),
        "p99": float(np.percentile(values, 99)),
        "max": float(values.max()),
    }


def _angles_deg(a: NDArray, b: NDArray) -> NDArray:
    """(N,) angle in degrees between the rows of ``a`` and ``b`` (N, 3)."""
    na = np.sqrt((a * a).sum(axis=1))
    nb = np.sqrt((b * b).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = (a * b).sum(axis=1) / (na * nb)
        # atan2 of |a x b| and a.b is accurate at small angles, where arccos is not
        cross = np.cross(a, b)
        sine = np.sqrt((cross * cross).sum(axis=1)) / (na * nb)
    good = (na > 0) & (nb > 0)
    return np.degrees(np.arctan2(sine[good], cosine[good]))


def compare_passes(rt: Rendered, cy: Rendered, objects: dict[int, dict] | None = None) -> dict:
    """Compare rtcore's passes with Cycles', overall and per pass index.

    Every pixel whose object differs is a *tie* (both see an object, at relative
    depths within :data:`TIE_RELATIVE_DEPTH`), or is blamed on the object seen
    nearer: ``nearer`` when that is rtcore's object (rtcore's surface covers
    more than Cycles' there), ``farther`` when it is Cycles' (rtcore's surface
    covers less: it lets Cycles' object through, or misses it).

    Parameters
    ----------
    rt, cy : Rendered
        The passes (row 0 at the top) of rtcore and Cycles, same shape.
    objects : dict, optional
        Pass index -> facts about the object (``names``, ``kind``, ``flat``),
        copied into the per-object results.

    Returns
    -------
    dict
        ``overall`` and ``objects`` (pass index as a string -> metrics): IoU,
        pixel counts (``differing``: the object's pixels in one engine only;
        ``nearer``, ``farther``: pixels blamed on it; ``ties``), depth errors
        (absolute and relative: median, p99, max) and normal errors in degrees
        where both see the object.
    """
    if rt.index.shape != cy.index.shape:
        raise CompareError(f"rtcore rendered {rt.index.shape[::-1]} pixels, Cycles {cy.index.shape[::-1]}")
    objects = objects or {}
    a, b = rt.index, cy.index
    total = a.size
    # Kinds of pixels: same object, tie, rtcore nearer, rtcore farther
    same = (a == b) & (a > 0)
    differ = a != b
    with np.errstate(invalid="ignore"):
        rt_nearer = differ & (rt.depth < cy.depth)
        rel_gap = np.abs(rt.depth - cy.depth) / np.minimum(rt.depth, cy.depth)
    ties = differ & (a > 0) & (b > 0) & (rel_gap <= TIE_RELATIVE_DEPTH)
    nearer = rt_nearer & ~ties
    farther = differ & ~rt_nearer & ~ties

    interior = face_interior(cy)

    def metrics(mask_rt, mask_cy, same_mask):
        union = mask_rt | mask_cy
        inter = mask_rt & mask_cy
        abs_err = np.abs(rt.depth[same_mask] - cy.depth[same_mask])
        rel_err = abs_err / cy.depth[same_mask]
        angles = _angles_deg(rt.normal[same_mask], cy.normal[same_mask])
        inside = same_mask & interior
        return {
            "pixels_rtcore": int(mask_rt.sum()),
            "pixels_cycles": int(mask_cy.sum()),
            "iou": float(inter.sum() / union.sum()) if union.any() else None,
            "differing": int((mask_rt ^ mask_cy).sum()),
            # Blame: the nearer object of the two
            "nearer": int((nearer & mask_rt).sum()),
            "farther": int((farther & mask_cy).sum()),
            "ties": int((ties & (mask_rt | mask_cy)).sum()),
            "depth_abs": _stats(abs_err),
            "depth_rel": _stats(rel_err),
            "normal_deg": _stats(angles),
            "normal_deg_faces": _stats(_angles_deg(rt.normal[inside], cy.normal[inside])),
            "normal_over_limit": int((angles > NORMAL_LIMIT_DEG).sum()),
        }

    overall = metrics(a > 0, b > 0, same)
    overall.update(
        pixels=total,
        differing=int(differ.sum()),
        nearer=int(nearer.sum()),
        farther=int(farther.sum()),
        ties=int(ties.sum()),
        ties_fraction=float(ties.sum() / total),
    )
    per_object = {}
    for k in sorted((set(np.unique(a)) | set(np.unique(b))) - {0}):
        k = int(k)
        entry = dict(objects.get(k, {}))
        entry.update(metrics(a == k, b == k, same & (a == k)))
        per_object[str(k)] = entry
    return {"overall": overall, "objects": per_object}


def face_interior(r: Rendered) -> NDArray:
    """(H, W) bool: pixels inside a face as ``r`` shows it: the four neighbours see
    the same object with a normal within :data:`NORMAL_LIMIT_DEG` (so a ray through
    an edge between two faces, where either face's normal is right, is left out)."""
    H, W = r.index.shape
    inside = np.zeros((H, W), dtype=bool)
    if H < 3 or W < 3:
        return inside
    n = r.normal
    norm = np.sqrt((n * n).sum(axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = n / norm[..., None]
    cos_limit = np.cos(np.radians(NORMAL_LIMIT_DEG))
    core = (r.index[1:-1, 1:-1] > 0) & (norm[1:-1, 1:-1] > 0)
    centre = unit[1:-1, 1:-1]
    # Same object and the same normal in the four neighbours
    for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        idx = r.index[1 + dy:H - 1 + dy, 1 + dx:W - 1 + dx]
        nb = unit[1 + dy:H - 1 + dy, 1 + dx:W - 1 + dx]
        with np.errstate(invalid="ignore"):
            core &= (idx == r.index[1:-1, 1:-1]) & ((centre * nb).sum(axis=-1) >= cos_limit)
    inside[1:-1, 1:-1] = core
    return inside


# -- what the exported objects are -------------------------------------------------------


def leaf_kinds(shape) -> set[str]:
    """Kinds of the leaf shapes under ``shape`` (through instances), plus ``csg``."""
    kinds, stack = set(), [shape]
    while stack:
        s = stack.pop()
        children = tuple(s.children())
        kind = getattr(s, "kind", type(s).__name__.lower())
        if kind == "csg":
            kinds.add("csg")
        if not children and kind != "instance":
            kinds.add(kind)
        stack.extend(children)
    return kinds


def object_facts(scene) -> dict[int, dict]:
    """Pass index -> ``names``, ``kind`` (``triangles`` when everything with that
    index is a triangle mesh, else ``analytic``), ``shapes`` and ``flat`` (every
    Blender mesh with that index is flat shaded)."""
    import bpy

    facts: dict[int, dict] = {}
    for obj in scene.objects:
        entry = facts.setdefault(obj.index, {"names": [], "shapes": set()})
        if obj.name not in entry["names"]:
            entry["names"].append(obj.name)
        entry["shapes"] |= leaf_kinds(obj.shape)
    for entry in facts.values():
        entry["kind"] = "triangles" if entry["shapes"] <= {"mesh", "triangles"} else "analytic"
        entry["shapes"] = sorted(entry["shapes"])
    depsgraph = bpy.context.evaluated_depsgraph_get()
    flat: dict[int, bool] = {}
    inscribed: dict[int, float] = {}
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type != "MESH":
            continue
        mesh = ob.data
        k = ob.pass_index
        smooth = np.zeros(len(mesh.polygons), dtype=bool)
        mesh.polygons.foreach_get("use_smooth", smooth)
        flat[k] = flat.get(k, True) and not smooth.any()
        if "sphere" in facts.get(k, {}).get("shapes", ()) and "csg" not in facts[k]["shapes"]:
            inscribed[k] = min(inscribed.get(k, 1.0), inscribed_ratio(mesh))
    for k, entry in facts.items():
        entry["flat"] = bool(flat.get(k, False))
        if k in inscribed:
            # The mesh holds the sphere shrunk by this ratio: its silhouette at least ratio² of the area
            entry["inscribed_ratio"] = inscribed[k]
            entry["iou_bound"] = inscribed[k] ** 2
    return facts


def inscribed_ratio(mesh) -> float:
    """Radius of the largest ball about the vertices' centre inside every face
    plane, over the farthest vertex's distance (1 for a true sphere): the
    tessellation gap of a mesh inscribed in a sphere."""
    mesh.calc_loop_triangles()
    n = len(mesh.vertices)
    co = np.zeros(3 * n)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(n, 3)
    tri = np.zeros(3 * len(mesh.loop_triangles), dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tri)
    if not len(tri) or not n:
        return 1.0
    tri = tri.reshape(-1, 3)
    centre = co.mean(axis=0)
    R = np.sqrt(((co - centre) ** 2).sum(axis=1)).max()
    # Distance of every triangle's plane from the centre
    v0, v1, v2 = co[tri[:, 0]], co[tri[:, 1]], co[tri[:, 2]]
    normal = np.cross(v1 - v0, v2 - v0)
    length = np.sqrt((normal * normal).sum(axis=1))
    good = length > 0
    d = np.abs((normal[good] * (v0[good] - centre)).sum(axis=1)) / length[good]
    return float(d.min() / R) if R > 0 and len(d) else 1.0


# -- the whole check ----------------------------------------------------------------------


def compare_blend(path, *, camera_name=None, accel=None, threads: int = 1, out_dir=None, log=None) -> dict:
    """Open ``path`` (scripts off), render with rtcore and Cycles, compare.

    Returns the result dict that ``compare --json`` prints.
    """
    import bpy

    log = log or (lambda message: None)
    path = Path(path)
    before = _hash(path)
    open_blend(path)
    camera_obj = scene_camera(camera_name)
    changed = ensure_pass_indices()
    if changed:
        log(f"pass index 0 is the background's: gave {', '.join(changed)} unused indices (in memory only)")
    scene, camera, report, export_s = export_rtcore(camera_obj)
    facts = object_facts(scene)
    rt_passes, render_s = render_rtcore(scene, camera, accel=accel, workers=threads)
    rt = Rendered(
        depth=rt_passes["depth"], index=rt_passes["index"], normal=rt_passes["normal"],
        seconds=export_s + render_s, detail={"export_s": export_s, "render_s": render_s},
    )
    cy = render_cycles(camera_obj, threads=threads)
    result = compare_passes(rt, cy, facts)
    bscene = bpy.context.scene
    result.update(
        file=str(path),
        scene=bscene.name,
        camera=camera_obj.name,
        resolution=[int(camera.width), int(camera.height)],
        triangles=int(sum(_triangles(o.shape) for o in scene.objects)),
        threads=int(threads),
        blender=bpy.app.version_string,
        load_average=list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        times={
            "rtcore_s": rt.seconds,
            "rtcore_export_s": export_s,
            "rtcore_render_s": render_s,
            "cycles_s": cy.seconds,
            "cycles_render_s": cy.detail["render_s"],
            "ratio": rt.seconds / cy.seconds if cy.seconds > 0 else None,
            "render_ratio": render_s / cy.seconds if cy.seconds > 0 else None,
        },
        report=[str(line) for line in _report_lines(report)],
        pass_index_assigned=changed,
    )
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        result["picture"] = str(picture(rt, cy, out_dir / f"{path.stem}_compare.png"))
    if _hash(path) != before:
        raise CompareError(f"{path}: the file changed during the comparison (it must never be written)")
    return result


def _triangles(shape) -> int:
    total, stack = 0, [shape]
    while stack:
        s = stack.pop()
        faces = getattr(s, "faces", None)
        if faces is not None and getattr(s, "kind", "") == "mesh":
            total += len(faces)
        stack.extend(s.children())
    return total


def _report_lines(report) -> list[str]:
    if report is None:
        return []
    if isinstance(report, str):
        return [line for line in report.splitlines() if line.strip()]
    lines = getattr(report, "lines", None)
    if callable(lines):
        return [line.removeprefix("rtcore export: ") for line in lines()]
    skipped = getattr(report, "skipped", None)
    if skipped is not None:
        report = skipped
    out = []
    for item in report:
        if isinstance(item, (tuple, list)) and len(item) == 2:
            out.append(f"{item[0]}: {item[1]}")
        else:
            out.append(str(item))
    return out


def _hash(path: Path) -> str | None:
    import hashlib

    if not path.is_file():
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()


# -- the picture: rtcore | Cycles | differences -------------------------------------------


def _palette(index: NDArray) -> NDArray:
    """(H, W, 3) float colours of pass indices (a fixed hash; black background)."""
    k = index.astype(np.uint64)
    h = (k * np.uint64(2654435761)) & np.uint64(0xFFFFFFFF)
    rgb = np.stack([(h >> np.uint64(s)) & np.uint64(0xFF) for s in (0, 8, 16)], axis=-1).astype(np.float64) / 255.0
    rgb = 0.25 + 0.75 * rgb
    return np.where((index > 0)[..., None], rgb, 0.0)


def _shaded(r: Rendered) -> NDArray:
    """Object colours shaded by the normal's facing (a headlight-like look)."""
    n = np.linalg.norm(r.normal, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        facing = np.where(n > 0, np.abs(r.normal).max(axis=-1, keepdims=True) / n, 1.0)
    return _palette(r.index) * (0.4 + 0.6 * facing)


def heat_map(rt: Rendered, cy: Rendered) -> NDArray:
    """(H, W, 3) float: red where rtcore sees a nearer object, blue where farther,
    yellow for ties; where both see the same object, the relative depth error on
    a log scale from black (1e-7 or less) to white (1e-2 or more)."""
    a, b = rt.index, cy.index
    out = np.zeros(a.shape + (3,))
    same = (a == b) & (a > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(rt.depth - cy.depth) / np.minimum(rt.depth, cy.depth)
        level = np.clip((np.log10(np.maximum(rel, 1e-12)) + 7.0) / 5.0, 0.0, 1.0)
    out[same] = np.where(same, level, 0.0)[same][:, None] * 0.8
    differ = a != b
    with np.errstate(invalid="ignore"):
        nearer = differ & (rt.depth < cy.depth)
    tie = differ & (a > 0) & (b > 0) & (rel <= TIE_RELATIVE_DEPTH)
    out[differ & ~nearer] = (0.1, 0.3, 1.0)
    out[nearer] = (1.0, 0.1, 0.1)
    out[tie] = (1.0, 0.9, 0.1)
    return out


def picture(rt: Rendered, cy: Rendered, path) -> Path:
    """Write ``rtcore | Cycles | heat map`` side by side to the PNG ``path`` (atomically)."""
    import OpenImageIO as oiio

    from rtcore.io.atomic import atomic_path

    gap = np.ones(rt.index.shape[:1] + (4, 3))
    image = np.concatenate((_shaded(rt), gap, _shaded(cy), gap, heat_map(rt, cy)), axis=1)
    pixels = np.ascontiguousarray(np.clip(image * 255.0 + 0.5, 0, 255).astype(np.uint8))
    path = Path(path)
    with atomic_path(path) as tmp:
        spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, "uint8")
        out = oiio.ImageOutput.create(str(tmp))
        if out is None or not out.open(str(tmp), spec):
            raise CompareError(f"{path}: cannot write the picture: {oiio.geterror()}")
        try:
            out.write_image(pixels)
        finally:
            out.close()
    return path


def summary_lines(result: dict) -> list[str]:
    """The human-readable report of :func:`compare_blend`: one line per object, then overall."""

    def num(v, fmt):
        return "-" if v is None else format(v, fmt)

    lines = [f"{result['file']}: camera {result['camera']}, {result['resolution'][0]}x{result['resolution'][1]}, "
             f"{result['triangles']:,} triangles traced as triangles"]
    header = f"{'index':>5} {'object':<24} {'kind':<9} {'IoU':>8} {'differ':>6} {'nearer':>6} {'farther':>7} " \
             f"{'ties':>4} {'depth rel med':>13} {'p99':>9} {'max':>9} {'normal°face':>10}"
    lines.append(header)
    rows = list(result["objects"].items()) + [("all", result["overall"])]
    for key, m in rows:
        names = ",".join(m.get("names", [])) if key != "all" else "(every object)"
        lines.append(
            f"{key:>5} {names[:24]:<24} {m.get('kind', ''):<9} {num(m['iou'], '.5f'):>8} {m['differing']:>6} "
            f"{m['nearer']:>6} {m['farther']:>7} {m['ties']:>4} {num(m['depth_rel']['median'], '.2e'):>13} "
            f"{num(m['depth_rel']['p99'], '.2e'):>9} {num(m['depth_rel']['max'], '.2e'):>9} "
            f"{num(m['normal_deg_faces']['max'], '.4f'):>10}"
        )
    t = result["times"]
    lines.append(f"wall time: rtcore {t['rtcore_s']:.3f} s (export {t['rtcore_export_s']:.3f} s, render "
                 f"{t['rtcore_render_s']:.3f} s), Cycles {t['cycles_s']:.3f} s, ratio rtcore/Cycles "
                 f"{num(t['ratio'], '.2f')} ({result['threads']} thread(s) each)")
    o = result["overall"]
    lines.append(f"{o['differing']} of {o['pixels']} pixels see a different object ({o['nearer']} where rtcore "
                 f"sees nearer, {o['farther']} farther, {o['ties']} ties on shared edges)")
    if "picture" in result:
        lines.append(f"picture: {result['picture']}")
    return lines


def dumps(result: dict) -> str:
    """One JSON object on one line (NaN and inf as null)."""
    def clean(v):
        if isinstance(v, float) and not np.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple, set)):
            return [clean(x) for x in v]
        if isinstance(v, np.generic):
            return clean(v.item())
        return v
    return json.dumps(clean(result), sort_keys=True)
