"""The exporter bridge: the evaluated .blend through the add-on's exporter (the
code F12 uses) into an rtcore scene, rendered with rtcore; what each exported
object is (for compare's per-object verdict)."""

from __future__ import annotations

import time

import numpy as np

from . import BlendError


def export_rtcore(camera_obj, cycles_samples: bool = True, view_layer=None, motion: bool = False):
    """Export the scene (``view_layer``, default the active one) as F12 does
    (:func:`..render_export.export_as_render`: a render-mode depsgraph, render
    visibility); returns ``(scene, camera, report, seconds)``. With
    ``cycles_samples`` the camera's rays go through Cycles' first sample
    position (:data:`rtcore.camera.CYCLES_SAMPLE_OFFSET`) instead of the pixel centre. With
    ``motion`` the neighbouring frames are read for the Vector pass."""
    import bpy

    from rtcore.camera import CYCLES_SAMPLE_OFFSET

    from ..render_export import export_as_render
    from .blendfile import READ_ERRORS, quiet_stdout

    start = time.perf_counter()
    # Evaluated as F12 evaluates (render levels, every particle, instancers hidden for renders)
    with quiet_stdout():
        scene, camera, report = export_as_render(camera_obj, view_layer=view_layer, motion=motion)
    if camera is None:
        raise BlendError(f"{bpy.data.filepath}: the exporter made no camera ({'; '.join(report.lines())})")
    for library in bpy.data.libraries:  # what Blender could not link is not in the depsgraph at all
        if getattr(library, "is_missing", False):
            users = [block.name for collection in ("collections", "objects", "meshes", "materials")
                     for block in getattr(bpy.data, collection) if block.library == library]
            report.add(f"library {library.filepath}", "skipped", "the file is missing: what the .blend links from "
                                                               f"it ({', '.join(users) or 'nothing found'}) is not rendered")
    for error in READ_ERRORS:  # read on, as Blender reads on (open_blend)
        report.add(f"file {bpy.data.filepath}", "approximated", f"Blender reported while reading it: {error}")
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


#: How far (px) from its sample point a ray may move and still stand for the pixel: the agreement of
#: rtcore's camera rays with Cycles' (../shared/CYCLES.md; tests/blender/test_panoramic.py: 4e-4 px).
SAMPLE_PRECISION_PX = 0.0015
#: Relative depth within which a moved ray's hit on Cycles' object is the one Cycles saw (a ray
#: 0.0015 px inside a sphere's outline at 40 px meets it 0.2 % nearer than at the tangent).
GRAZE_DEPTH = 1e-2
#: Differing pixels looked at again by :func:`grazing_pixels` at most (more: none is).
MAX_GRAZE_CHECKS = 4096


def grazing_pixels(scene, camera, rt, cy, options) -> np.ndarray:
    """(H, W) bool: the differing pixels where a ray moved :data:`SAMPLE_PRECISION_PX` from the
    sample point (eight directions) sees what Cycles sees: its object at its depth (within
    :data:`GRAZE_DEPTH`: near a tangent the depth changes fast), or nothing where Cycles sees nothing. A silhouette passing that close to the sample is
    on either side of it by the two engines' float precisions (measured: bp_coco at 1920 px, a ray
    missing a box's edge by 2.3e-6 of 33 units, which Cycles' float32 test hits)."""
    from rtcore import see_through

    differ = rt.index != cy.index
    out = np.zeros(differ.shape, dtype=bool)
    ys, xs = np.nonzero(differ)
    if not len(ys) or len(ys) > MAX_GRAZE_CHECKS:
        return out
    want, want_depth = cy.index[ys, xs], cy.depth[ys, xs]
    found = np.zeros(len(ys), dtype=bool)
    d = SAMPLE_PRECISION_PX
    # Eight rays around each sample point
    for dx, dy in ((d, 0), (-d, 0), (0, d), (0, -d), (d, d), (d, -d), (-d, d), (-d, -d)):
        rays = camera.rays(xs + dx, ys + dy)
        hits = see_through.data_intersect(scene, rays, options)  # as the data passes see
        index = np.where(hits.hit, scene.pass_index(hits.obj), 0)
        depth = np.where(hits.hit, camera.planar_depth(rays, np.where(hits.hit, hits.t, 0.0)), np.inf)
        with np.errstate(invalid="ignore"):
            same = (index == want) & ((want == 0) | (np.abs(depth - want_depth) <= GRAZE_DEPTH * want_depth))
        found |= same
    out[ys[found], xs[found]] = True
    return out


#: World boxes kept per pass index in :func:`object_facts` (for compare's coincident objects).
MAX_BOXES = 64


def object_facts(scene) -> dict[int, dict]:
    """Pass index -> ``names``, ``kind`` (``triangles`` when everything with that
    index is a triangle mesh, else ``analytic``; of the objects the data passes see), ``shapes``, ``boxes`` (the world box
    ``[lo, hi]`` of each of its objects, the first :data:`MAX_BOXES`) and ``flat`` (every
    Blender mesh with that index is flat shaded)."""
    import bpy

    facts: dict[int, dict] = {}
    for obj in scene.objects:
        if obj.data_faces == "none":  # below the alpha threshold: the data passes see through it
            continue
        entry = facts.setdefault(obj.index, {"names": [], "shapes": set()})
        if obj.name not in entry["names"]:
            entry["names"].append(obj.name)
        entry["shapes"] |= leaf_kinds(obj.shape)
        boxes = entry.setdefault("boxes", [])
        if len(boxes) < MAX_BOXES:
            boxes.append([np.asarray(v, dtype=np.float64).tolist() for v in obj.shape.bounds()])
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
