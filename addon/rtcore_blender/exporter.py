"""Gather Blender's evaluated depsgraph into an rtcore scene and camera.

This module walks the depsgraph and hands each instance to what it becomes;
the collaborators have a module each: which instances camera rays see
(:mod:`.visibility`), the shape cache and placement by matrix, zero scale
included (:mod:`.placement`), Booleans (:mod:`.booleans`), lights
(:mod:`.lights`), point clouds and strands (:mod:`.points_curves`), materials
(:mod:`.material`), meshes (:mod:`.meshes`, :mod:`.mesh_shapes`), the camera
(:mod:`.camera`) and cut-outs (:mod:`.cutout`); the decisions that need no
Blender (is this mesh a sphere?) live in :mod:`.recognize`. Entry point:
:func:`export_scene` (F12 and the viewport); :mod:`.render_export` exports as
F12 from a script.

Everything is read from evaluated copies (``depsgraph.object_instances``), so
modifiers, constraints, parenting, collection instances, geometry-nodes
instances and linked duplicates come out as Blender shows them. Each
geometry is read once (``loop_triangles`` + ``foreach_get`` into NumPy) and
every instance of it is an :class:`rtcore.Instance` of the same shape, sharing
its acceleration structure. Nothing is written to ``bpy.data``: meshes made
with ``to_mesh`` are freed with ``to_mesh_clear`` before the next object.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from . import data_faces, motion, points_curves, recognize
from .booleans import boolean_shape
from .camera import export_camera
from .core import rtcore
from .errors import ExportSkip
from .lights import add_light, world_light
from .material import AlphaMask, Invisible, Materials, default_color_name, first_material, uv_layer
from .material.attributes import file_attribute_names
from .material.volume import NOT_DRAWN as VOLUME_NOT_DRAWN
from .material.volume import WORLD_NOT_DRAWN as WORLD_VOLUME_NOT_DRAWN, world_volume
from .material.procedural_nodes import object_values, with_undeformed
from .mesh_shapes import (content_digest, cutout_shape, mesh_shape, part_arrays, primitive_from_arrays,
                          primitive_settings, sphere_or_facets)
from .meshes import mesh_arrays, needs_to_mesh
from .placement import Placement, ShapeCache, add_geometry_instances, read_separately
from .report import ExportReport
from .visibility import Culling, Visibility

#: Object types whose evaluated geometry is a mesh Blender presents as a separate MESH
#: instance (parent: the object itself), which is what is traced, as Cycles does.
CONVERTIBLE = {"CURVE", "SURFACE", "META", "FONT"}
#: Object types that carry no surface rtcore can trace, and why.
NOT_GEOMETRY = {
    "VOLUME": VOLUME_NOT_DRAWN,
    "ARMATURE": "an armature has no surface",
    "LATTICE": "a lattice has no surface",
    "SPEAKER": "a speaker has no surface",
    "LIGHT_PROBE": "light probes are not used by rtcore",
    "GPENCIL": "grease pencil is not supported",
    "GREASEPENCIL": "grease pencil is not supported",
}


def object_mesh_arrays(obj, mesh, notes: list[str], mask, attributes: frozenset, tangents) -> dict:
    """:func:`.meshes.mesh_arrays` of ``obj``'s evaluated ``mesh``: its UVs from the alpha ``mask``'s UV
    map if any (else Cycles' render map), the ``attributes`` shader nodes name, the ``tangents`` of the
    UV maps its Normal Maps read, its default colour attribute and its undeformed positions."""
    image_mask = isinstance(mask, AlphaMask)
    layer = uv_layer(mesh, mask.uv_map if image_mask else "")
    if image_mask and layer is None:
        notes.append(f"alpha mask of {mask.material}: no UV map {mask.uv_map or ''}: traced opaque")
    arrays = mesh_arrays(mesh, notes, uv_layer=layer, attributes=attributes, tangents=tangents)
    arrays["default_color"] = default_color_name(mesh)
    return with_undeformed(obj, arrays)  # Generated coordinates follow the undeformed positions


class Exporter:
    """One export of an evaluated depsgraph (see :func:`export_scene`)."""

    def __init__(self, depsgraph, visibility=None, cache=None):
        self.depsgraph = depsgraph
        self.mode = depsgraph.mode  # 'VIEWPORT' or 'RENDER'
        self.visibility = (visibility or self.mode).upper()
        self.scene = rtcore.Scene()
        self.report = ExportReport()
        self.cache = cache if cache is not None else ShapeCache()
        self.instanced_by: set[str] = set()
        # Each material read once (graph, cut-out mask, holdout, notes), keyed by its datablock
        self.materials = Materials(
            self.report, lambda: float(depsgraph.view_layer_eval.pass_alpha_threshold))
        self.seen = Visibility(depsgraph, self.visibility, self.report, self.materials)
        self.placement = Placement(self.scene, self.report, self.cache)
        self.convertibles: dict[str, tuple] = {}  # see add_unpresented
        self.camera = None  # the render's camera, for recognize.facets_visible (export_scene sets it)
        self.attribute_names = file_attribute_names()  # what shader nodes read of a mesh (mesh_arrays)

    # -- walking the depsgraph ----------------------------------------------------------

    def run(self):
        self.seen.instance_parents = self.seen.find_instance_parents()
        skip = read_separately(self.depsgraph, add_geometry_instances(self), CONVERTIBLE, self.placement.random_ids)
        for inst in self.depsgraph.object_instances:
            if inst.is_instance and (skip(inst) or inst.parent is not None and self.placement.gathered(inst, self.instanced_by)):
                continue  # read as arrays, or one more of a kind gathered as rows (only its matrix is read)
            if inst.show_particles:
                points_curves.add_hair(self.placement, self.seen, self.material_name, inst)
            if self.seen.shows_self(inst) and not self.seen.hidden(inst):
                motion.track(self, inst)  # add_instance, remembering which instance each object is
            self.placement.collecting = None
        self.placement.add_rows(self.camera)
        self.add_unpresented()
        self.placement.add_flattened()
        # Objects without faces that only instance others are not "skipped"
        for name, reason in self.placement.faceless.items():
            if name not in self.instanced_by:
                self.report.add(name, "skipped", reason)
        data_faces.mark(self.scene, self.cache)
        self.scene.world = world_light(self.depsgraph.scene_eval.world, self.report, self.depsgraph.scene_eval)
        if world_volume(self.depsgraph.scene_eval.world):
            self.report.add("world", "approximated", WORLD_VOLUME_NOT_DRAWN)
        return self.scene, self.report

    def add_unpresented(self):
        """Curves, surfaces, text and metaballs whose mesh the depsgraph did not present as an
        instance of their own (none seen in bpy 4.2-5.x, which always do): their ``to_mesh()``."""
        for name, (obj, matrix) in self.convertibles.items():
            if name in self.instanced_by:
                continue
            stand_in = SimpleNamespace(object=obj, is_instance=False, parent=None, show_self=True)
            self.placement.info = object_values(stand_in)
            try:
                self.add_geometry(stand_in, obj, name, matrix)
            except ExportSkip as skip:
                self.report.add(name, "skipped", skip.reason)

    def add_instance(self, inst):
        """Export one instance of the depsgraph: a light, a surface, or a report line."""
        obj = inst.object
        kind = obj.type
        matrix = np.array(inst.matrix_world, dtype=np.float64)
        name = obj.name if not inst.is_instance else f"{inst.parent.name}/{obj.name}"
        self.placement.info = object_values(inst)  # what Object Info nodes read
        try:
            if kind == "LIGHT":
                add_light(self.scene, self.report, obj, name, matrix)
            elif kind == "MESH":
                self.add_geometry(inst, obj, name, matrix)
            elif kind in CONVERTIBLE:
                if not inst.is_instance:  # traced through its mesh instance (see add_unpresented)
                    self.convertibles[obj.name] = (obj, matrix)
            elif kind == "EMPTY":
                if not (obj.instance_type == "COLLECTION" and obj.instance_collection is not None):
                    self.report.add(name, "skipped", "an empty with no instances has no surface")
            elif kind in points_curves.KINDS:
                points_curves.add_instance(self.placement, self.seen, self.material_name, inst, obj, name, matrix)
            elif kind != "CAMERA":
                self.report.add(name, "skipped", NOT_GEOMETRY.get(kind, f"object type {kind} is not supported"))
        except ExportSkip as skip:
            self.report.add(name, "skipped", skip.reason)

    # -- geometry -----------------------------------------------------------------------

    def geometry_key(self, obj):
        data = obj.data
        primitive, quadric = traced_primitive(obj, self.materials)
        if obj.type == "MESH":
            # Evaluated meshes are shared by linked duplicates and geometry-nodes instances
            return ("mesh", data.as_pointer(), data.name, len(data.vertices), len(data.polygons), primitive, quadric)
        return ("to_mesh", obj.name, primitive, quadric)

    def add_geometry(self, inst, obj, name, matrix):
        if self.has_parts(obj):
            self.add_parts(inst, obj, name, matrix)
            return
        mask, faces = data_faces.sided(self.alpha_mask(obj), self.report, name)
        if isinstance(mask, Invisible) and not mask.drawn:
            self.report.add(name, "skipped", mask.reason)
            return
        index = self.seen.pass_index(inst, [slot.material for slot in obj.material_slots])
        placed, key = [], self.geometry_key(obj) + (() if mask is None else ("cutout",) + mask.key)
        # What the data passes see (all of it without a mask; none of an Invisible one)
        kind, shape = (mask.reason, None) if isinstance(mask, Invisible) else self.placement.cached(
            key, owners(inst), lambda notes: self.object_shape(obj, notes, mask))
        if shape is not None:
            kind, shape = sphere_or_facets(kind, shape, matrix, self.cache.facets, self.camera)
            self.report.count(kind)
            if faces != "both":  # a shape of its own (not shared with double-sided users)
                shape = data_faces.one_sided(self, key, owners(inst), kind, shape, faces)
            placed.append((shape, self.add_material(obj), index))
        rest = data_faces.below_threshold(self, owners(inst), name, obj, mask,  # for Combined only
                                          traced_primitive(obj, self.materials)[0] in ("AUTO", "MESH"))
        placed += [] if rest is None else [(rest, self.add_material(obj), index)]
        if not placed:
            self.placement.faceless[name] = kind  # the reason was recorded in `kind`
            return
        self.placement.place(name, matrix, self.geometry_key(obj), placed, key + (("below",) if rest else ()),
                             lambda: self.flat_sources(obj, placed))

    def object_shape(self, obj, notes: list[str], mask=None):
        """``(kind, shape)``, or ``(reason, None)`` when the object has no faces;
        ``notes`` receives what of the mesh's optional data was left out.
        With an alpha ``mask`` (and no primitive forced), the opaque part of the mesh."""
        primitive, quadric = traced_primitive(obj, self.materials)
        csg = boolean_shape(obj, self.depsgraph, self.report)
        if csg is not None:
            self.cache.built += 1
            return "csg", csg
        mask = mask if primitive in ("AUTO", "MESH") else None
        arrays = self.object_arrays(obj, notes, mask)
        if arrays is None or not len(arrays["faces"]):
            if primitive in ("PLANE", "QUADRIC"):
                return primitive_from_arrays({"vertices": np.zeros((0, 3)), "faces": np.zeros((0, 3))}, primitive, quadric)
            return "the evaluated mesh has no faces", None
        if mask is not None:
            found = cutout_shape(arrays, mask, notes, self.cache)
            if found is not None:
                return found
        # Equal evaluated geometry (duplicates with the same modifiers) shares one shape
        key = ("content", content_digest(arrays, primitive, quadric))
        if key not in self.cache.shapes:
            self.cache.shapes[key] = primitive_from_arrays(arrays, primitive, quadric)
            self.cache.built += 1
            kind, shape = self.cache.shapes[key]
            if kind == "sphere" and primitive == "AUTO":  # its facets may show (sphere_or_facets)
                deviation = recognize.sphere_deviation(arrays["vertices"], arrays["faces"], shape.center)
                self.cache.facets[id(shape)] = (shape, deviation, mesh_shape(arrays))
        self.cache.owners.setdefault(key, set()).add(obj.name)
        return self.cache.shapes[key]

    def object_arrays(self, obj, notes: list[str], mask=None):
        """The evaluated mesh arrays of ``obj`` (None: no mesh), UVs from the mask's UV map if any, the
        tangents of the UV maps its materials' Normal Maps read (computed on a copy: ``to_mesh``)."""
        maps = tangent_maps(obj, self.materials)
        read = lambda mesh: object_mesh_arrays(obj, mesh, notes, mask, self.attribute_names, maps)  # noqa: E731
        if obj.type == "MESH" and not needs_to_mesh(obj.data) and not maps:
            return read(obj.data)
        # Curves, text, metaballs; and meshes in edit mode (their evaluated arrays are empty)
        mesh = obj.to_mesh()
        try:
            arrays = read(mesh) if mesh is not None else None
        finally:
            obj.to_mesh_clear()
        if arrays is not None and obj.type != "MESH":
            self.report.add(obj.name, "mesh", f"{obj.type.lower()} converted to its evaluated mesh")
        return arrays

    # -- several materials ----------------------------------------------------------------------

    def has_parts(self, obj) -> bool:
        """Whether the object's faces use several materials (slots, object- or data-linked, or
        set by geometry nodes: the evaluated object's slots) and it is traced as its triangles."""
        materials = {slot.material.name for slot in obj.material_slots if slot.material is not None}
        if len(materials) < 2 or primitive_settings(obj)[0] not in ("AUTO", "MESH"):
            return False
        return boolean_shape(obj, self.depsgraph, self.report) is None

    def add_parts(self, inst, obj, name, matrix):
        """One scene object per material the faces use, each its triangles (same name and index)."""
        materials = [slot.material for slot in obj.material_slots]
        masks = [self.material_mask(m) for m in materials]
        key = self.geometry_key(obj) + ("parts", tuple(m.name if m is not None else None for m in materials),
                                        tuple(m.key if m is not None else None for m in masks))
        parts = self.placement.cached(key, owners(inst), lambda notes: ("parts", self.part_shapes(obj, notes, masks)))[1]
        if not parts:
            self.placement.faceless[name] = "the evaluated mesh has no faces"
            return
        self.report.count("mesh")
        placed = [(shape, self.material_name(materials[slot]), self.seen.pass_index(inst, [materials[slot]]))
                  for slot, shape in parts]
        self.placement.place(name, matrix, self.geometry_key(obj), placed, key, lambda: self.flat_sources(obj, placed))

    def flat_sources(self, obj, placed) -> list:
        """The triangle meshes of ``placed``'s shapes (an analytic shape's: the evaluated mesh), or None each
        (for :meth:`.Placement.place` under a zero scale)."""
        meshes = [shape if shape.kind == "mesh" else None for shape, _, _ in placed]
        if None in meshes:
            arrays = self.object_arrays(obj, [])
            mesh = mesh_shape(arrays) if arrays is not None and len(arrays["faces"]) else None
            meshes = [m if m is not None else mesh for m in meshes]
        return meshes

    def part_shapes(self, obj, notes: list[str], masks) -> tuple:
        """``((slot, mesh), ...)``: the triangles of each material slot the faces use
        (``material_index`` past the last slot uses the last, as Blender does)."""
        arrays = self.object_arrays(obj, notes, data_faces.image_mask(masks))  # (its UV map)
        if arrays is None or not len(arrays["faces"]):
            return ()
        slots = np.clip(arrays["material_index"], 0, len(masks) - 1)
        parts = []
        for slot in np.unique(slots):  # one pass per material
            part = part_arrays(arrays, slots == slot)
            parts.extend((int(slot), shape) for shape in data_faces.slot_shapes(self, part, masks[slot], slot, notes))
        return tuple(parts)

    # -- materials ---------------------------------------------------------------------------

    def alpha_mask(self, obj):
        """The alpha mask of the object's (first) material, or None."""
        return self.material_mask(first_material(obj))

    def material_mask(self, material):
        """The alpha mask of ``material`` at the view layer's alpha threshold, or None."""
        return None if material is None else self.materials.read(material).mask

    def add_material(self, obj):
        """The name of the object's one material (exported once), or None."""
        material = first_material(obj)
        if len({s.material.name for s in obj.material_slots if s.material is not None}) > 1:
            self.report.add(obj.name, "approximated", f"several materials: all faces use {material.name}")
        return self.material_name(material)

    def material_name(self, material):
        """``material``'s name in ``scene.materials`` (its graph exported the first time); for no
        material, the default surface of the running Blender (None: the core's default)."""
        found = self.materials.read(material) if material is not None else self.materials.default_surface()
        if found is None:
            return None
        self.scene.materials.setdefault(found.name, found.graph)
        return found.name


def traced_primitive(obj, materials: Materials) -> tuple:
    """``(primitive, quadric)`` the object is traced as: its panel's setting, except that Auto
    keeps the mesh when the material reads the mesh at the hits (a texture through the UV map, a
    colour attribute): a recognised sphere, box or rectangle has no UVs or corner colours."""
    primitive, quadric = primitive_settings(obj)
    material = first_material(obj)
    if primitive == "AUTO" and material is not None and rtcore.materials.varies(materials.read(material).graph):
        return "MESH", quadric
    return primitive, quadric


def tangent_maps(obj, materials: Materials) -> list[str]:
    """The UV maps whose tangents the object's materials' tangent-space Normal Maps read ('': the render map)."""
    return sorted({name for slot in obj.material_slots if slot.material is not None
                   for name in rtcore.normal_map.tangent_maps(materials.read(slot.material).graph)})


def owners(inst) -> list[str]:
    """The object names whose change makes an instance's shape stale: its object's, and its instancer's."""
    return [inst.object.name] + ([inst.parent.name] if inst.is_instance and inst.parent is not None else [])


def export_scene(depsgraph, camera_object=None, *, visibility=None, cache=None, resolution=None, engine=None):
    """Export an evaluated depsgraph to rtcore.

    Parameters
    ----------
    depsgraph : bpy.types.Depsgraph
        Evaluated depsgraph (``RenderEngine.render``'s, or
        ``context.evaluated_depsgraph_get()``).
    camera_object : bpy.types.Object, optional
        Camera to render through (default: the scene's camera).
    visibility : {"RENDER", "VIEWPORT"}, optional
        Whose visibility to follow (default: the depsgraph's mode). ``"RENDER"``
        with a viewport depsgraph also honours "Disable in Renders", as F12 would.
    cache : ShapeCache, optional
        Shapes kept from a previous export (viewport updates).
    resolution : (int, int), optional
        Override the render resolution × percentage.
    engine : bpy.types.RenderEngine, optional
        The engine rendering ``depsgraph``: given, the neighbouring frames are read for
        the Vector pass (:func:`.motion.add_motion`).

    Returns
    -------
    (rtcore.Scene, rtcore.Camera or None, ExportReport)
        The camera is None (with a report line) when the scene has none.
    """
    exporter = Exporter(depsgraph, visibility=visibility, cache=cache)
    scene_eval = depsgraph.scene_eval
    camera_object = camera_object if camera_object is not None else scene_eval.camera
    camera = None
    if camera_object is None:
        exporter.report.add("scene", "skipped", "no camera: set the scene camera")
    else:  # first: Auto's spheres depend on it (recognize.facets_visible)
        camera = export_camera(camera_object.evaluated_get(depsgraph), scene_eval.render, resolution,
                               exporter.report)
    exporter.camera = exporter.materials.camera = camera  # (a Texture Coordinate's Camera and Window read it)
    exporter.placement.gather = engine is None  # (each instance alone when its motion is read)
    culling = Culling(scene_eval, camera)
    if culling.used_by(depsgraph.objects):  # each instance tested alone (Cycles culls instance by instance)
        exporter.seen.culling = culling
        exporter.placement.gather = False
    exporter.motion_keys = {}  # scene object position -> (instance key, world matrix): motion.track
    scene, report = exporter.run()
    if world_volume(scene_eval.world):
        report.add("world", "approximated", WORLD_VOLUME_NOT_DRAWN)
    if engine is not None and camera is not None:
        motion.add_motion(engine, depsgraph, scene, exporter.motion_keys, camera_object, resolution, report)
        if scene_eval.render.use_motion_blur:  # measured: Cycles then writes zeros to Vector
            report.add("Vector pass", "approximated", "motion blur is on, so Cycles writes Vector as zeros; rtcore "
                       "writes the motion to the neighbouring frames (turn motion blur off to compare)")
    return scene, camera, report
