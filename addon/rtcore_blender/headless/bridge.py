"""The exporter bridge: the evaluated .blend through the add-on's exporter (the
code F12 uses) into an rtcore scene, rendered with rtcore; what each exported
object is (for compare's per-object verdict)."""

from __future__ import annotations

import time

import numpy as np

from . import BlendError


def export_rtcore(camera_obj, cycles_samples: bool = True, view_layer=None):
    """Export the scene (``view_layer``, default the active one) as F12 does
    (:func:`..render_export.export_as_render`: a render-mode depsgraph, render
    visibility); returns ``(scene, camera, report, seconds)``. With
    ``cycles_samples`` the camera's rays go through Cycles' first sample
    position (:data:`rtcore.camera.CYCLES_SAMPLE_OFFSET`) instead of the pixel centre."""
    import bpy

    from rtcore.camera import CYCLES_SAMPLE_OFFSET

    from ..render_export import export_as_render
    from .blendfile import quiet_stdout

    start = time.perf_counter()
    # Evaluated as F12 evaluates (render levels, every particle, instancers hidden for renders)
    with quiet_stdout():
        scene, camera, report = export_as_render(camera_obj, view_layer=view_layer)
    if camera is None:
        raise BlendError(f"{bpy.data.filepath}: the exporter made no camera ({'; '.join(report.lines())})")
    if cycles_samples:
        camera.sample_offset = tuple(float(s) for s in CYCLES_SAMPLE_OFFSET)
    return scene, camera, report, time.perf_counter() - start


def render_rtcore(scene, camera, *, accel=None, workers: int = 1) -> tuple[dict, float]:
    """Render the data passes with rtcore; returns ``(passes, seconds)``."""
    from rtcore.options import trace_options
    from rtcore.render import render

    from .metrics import DATA_PASSES

    start = time.perf_counter()
    passes = render(scene, camera, DATA_PASSES, options=trace_options({"accel": accel}), workers=workers)
    return passes, time.perf_counter() - start


# -- what the exported objects are -------------------------------------------------------


def leaf_kinds(shape) -> set[str]:
    """Kinds of the leaf shapes under ``shape`` (through instances), plus ``csg``."""
    from rtcore.scene import walk

    kinds = set()
    for s in walk(shape):
        if s.kind == "csg":
            kinds.add("csg")
        if not s.children() and s.kind != "instance":
            kinds.add(s.kind)
    return kinds


def triangle_count(shape) -> int:
    """Triangles of the meshes under ``shape`` (each instance of a mesh counted)."""
    from rtcore.scene import walk

    return sum(len(s.faces) for s in walk(shape) if s.kind == "mesh")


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
