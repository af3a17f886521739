"""Gather Blender's evaluated depsgraph into an rtcore scene and camera.

This module walks the depsgraph and decides what each instance becomes; the
parts it reads through bpy have a module each (:mod:`.meshes`, :mod:`.materials`,
:mod:`.camera`, :mod:`.cutout`), and the decisions that need no Blender (is
this mesh a sphere?) live in :mod:`.recognize`. Entry point: :func:`export_scene`
(F12 and the viewport); :mod:`.render_export` exports as F12 from a script.

Everything is read from evaluated copies (``depsgraph.object_instances``), so
modifiers, constraints, parenting, collection instances, geometry-nodes
instances and linked duplicates come out as Blender shows them. Each
geometry is read once (``loop_triangles`` + ``foreach_get`` into NumPy) and
every instance of it is an :class:`rtcore.Instance` of the same shape, sharing
its acceleration structure. Nothing is written to ``bpy.data``: meshes made
with ``to_mesh`` are freed with ``to_mesh_clear`` before the next object.
"""

from __future__ import annotations

import hashlib
from types import SimpleNamespace

import numpy as np

from . import cutout, motion, points_curves, recognize
from .camera import export_camera
from .core import rtcore
from .errors import ExportSkip
from .material import (AlphaMask, Invisible, Materials, VertexAlphaMask, default_color_name, export_world,
                       first_material, light_emission, uv_layer)
from .light_units import light_exposure, light_notes, light_shape_extras, light_tint, unnormalized_factor
from .meshes import mesh_arrays, needs_to_mesh
from .report import ExportReport

#: Object types whose evaluated geometry is a mesh Blender presents as a separate MESH
#: instance (parent: the object itself), which is what is traced, as Cycles does.
CONVERTIBLE = {"CURVE", "SURFACE", "META", "FONT"}
#: Object types that carry no surface rtcore can trace, and why.
NOT_GEOMETRY = {
    "VOLUME": "volumes cannot be traced by rtcore",
    "ARMATURE": "an armature has no surface",
    "LATTICE": "a lattice has no surface",
    "SPEAKER": "a speaker has no surface",
    "LIGHT_PROBE": "light probes are not used by rtcore",
    "GPENCIL": "grease pencil is not supported",
    "GREASEPENCIL": "grease pencil is not supported",
}
BOOLEAN_OPS = {"DIFFERENCE": "difference", "UNION": "union", "INTERSECT": "intersection"}


# -- meshes ---------------------------------------------------------------------------


def shaded_smooth(arrays) -> bool:
    """Whether every triangle of the mesh arrays is shaded smooth."""
    smooth = arrays.get("smooth")
    return bool(len(smooth) and smooth.all()) if smooth is not None else True


def _mesh_shape(arrays):
    colors = arrays.get("colors") or {}  # for Color Attribute nodes (rtcore.shade)
    default = arrays.get("default_color") or ""
    return rtcore.Mesh(
        arrays["vertices"],
        arrays["faces"],
        normals=arrays["normals"],
        uvs=arrays["uvs"],
        smooth=arrays["normals"] is not None,
        colors=colors,
        default_color=default if default in colors else "",
    )


def part_arrays(arrays, pick) -> dict:
    """The mesh arrays of the triangles ``pick`` (F,) bool, with only the vertices they use."""
    faces = arrays["faces"][pick]
    used, faces = np.unique(faces, return_inverse=True)
    out = {"vertices": arrays["vertices"][used], "faces": faces.reshape(-1, 3)}
    for name in ("normals", "uvs", "material_index", "smooth"):
        value = arrays.get(name)
        out[name] = None if value is None else value[pick]
    out["colors"] = {k: v[pick] for k, v in (arrays.get("colors") or {}).items()}
    out["default_color"] = arrays.get("default_color", "")
    return out


def content_digest(arrays, primitive: str, quadric) -> str:
    """A hash of a mesh's arrays and its primitive setting (same hash, same shape)."""
    h = hashlib.blake2b(digest_size=20)
    h.update(repr((primitive, quadric)).encode())
    for name in ("vertices", "faces", "normals", "uvs"):
        value = arrays[name]
        h.update(name.encode() + (b"-" if value is None else np.ascontiguousarray(value).tobytes()))
    for name, value in sorted((arrays.get("colors") or {}).items()):  # colour attributes (shade reads them)
        h.update(name.encode() + np.ascontiguousarray(value).tobytes())
    h.update(b"default colour " + str(arrays.get("default_color") or "").encode())
    return h.hexdigest()


def _settings(obj):
    """(primitive, quadric coefficients) of an object's "rtcore primitive" panel,
    read from the original object (the user's choice; evaluated copies may lag)."""
    original = getattr(obj, "original", None) or obj
    settings = getattr(original, "rtcore", None)
    if settings is None:
        return "AUTO", None
    return settings.primitive, tuple(settings.quadric)


def primitive_from_arrays(arrays, primitive: str, quadric):
    """``(kind, shape)`` for an object's mesh arrays and its primitive setting."""
    if primitive in ("AUTO", "MESH") and not np.isfinite(arrays["vertices"]).all():
        raise ExportSkip("the evaluated mesh has vertex positions that are NaN or infinite")
    if primitive == "AUTO":
        found = recognize.recognize(arrays["vertices"], arrays["faces"], smooth=shaded_smooth(arrays))
        if found is not None:
            return found
        return "mesh", _mesh_shape(arrays)
    if primitive == "MESH":
        return "mesh", _mesh_shape(arrays)
    return primitive.lower(), recognize.forced_primitive(primitive, arrays["vertices"], quadric)


def _analytic_from_mesh(mesh, primitive, quadric):
    """The analytic primitive of a mesh under the object's setting, or None."""
    if primitive == "MESH":
        return None
    if primitive in ("PLANE", "QUADRIC"):
        return recognize.forced_primitive(primitive, np.zeros((0, 3)), quadric)
    arrays = mesh_arrays(mesh)
    if primitive == "AUTO":
        found = recognize.recognize(arrays["vertices"], arrays["faces"], smooth=shaded_smooth(arrays))
        return None if found is None else found[1]
    return recognize.forced_primitive(primitive, arrays["vertices"], quadric)


#: A transform whose linear part has a condition number this large (or a zero or
#: non-finite one) flattens what it places (a zero scale): see Exporter.place.
FLAT_CONDITION = 1e8


def flattening(matrix) -> bool:
    """Whether the 4x4 ``matrix`` flattens space (its 3x3 part's smallest singular value
    below 1/FLAT_CONDITION of its largest: relative to the matrix's own scale)."""
    singular = np.linalg.svd(np.asarray(matrix, dtype=np.float64)[:3, :3], compute_uv=False)
    return not (np.isfinite(singular).all() and singular[-1] > singular[0] / FLAT_CONDITION)


def world_mesh(mesh, matrix):
    """``mesh`` with ``matrix`` applied to its vertices (flat shaded, its UVs and colour
    attributes kept), or None when no triangle keeps an area (flattened to a line or point)."""
    M = np.asarray(matrix, dtype=np.float64)
    vertices = mesh.vertices @ M[:3, :3].T + M[:3, 3]
    flat = rtcore.Mesh(vertices, mesh.faces, uvs=mesh.uvs, colors=mesh.colors, default_color=mesh.default_color)
    if not np.abs(flat.face_normals).any():
        return None
    return flat


# -- the exporter ---------------------------------------------------------------------


class ShapeCache:
    """Shapes by geometry key, kept across exports (the viewport re-exports only
    what changed). ``owner`` remembers which object names each key came from."""

    def __init__(self):
        self.shapes: dict[tuple, tuple[str, object]] = {}
        self.owners: dict[tuple, set[str]] = {}
        self.notes: dict[tuple, list[str]] = {}  # what reading the geometry left out, and why
        self.facets: dict[int, tuple] = {}  # id of a recognised sphere -> (it, its mesh's deviation, the mesh)
        self.built = 0  # shapes made from Blender data so far (meshes read, CSG trees)

    def invalidate(self, names) -> int:
        """Forget the shapes of objects ``names``; returns how many were dropped."""
        names = set(names)
        stale = [k for k, owners in self.owners.items() if owners & names]
        for key in stale:
            self.shapes.pop(key, None)
            self.owners.pop(key, None)
            self.notes.pop(key, None)
        return len(stale)

    def clear(self):
        self.shapes.clear()
        self.owners.clear()
        self.notes.clear()
        self.facets.clear()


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
        self.instance_parents: set[str] = set()  # see find_instance_parents
        # Each material read once (graph, cut-out mask, holdout, notes), keyed by its datablock
        self.materials = Materials(
            self.report, lambda: float(depsgraph.view_layer_eval.pass_alpha_threshold))
        self.users: dict[tuple, int] = {}  # geometry key -> objects placing it (see place)
        self.flattened: list[tuple] = []  # objects under a singular matrix, placed by add_flattened
        self.flat_meshes: dict[tuple, list] = {}  # shape key -> triangle meshes of its shapes (flat_sources)
        self.convertibles: dict[str, tuple] = {}  # see add_unpresented
        self.faceless: dict[str, str] = {}
        self.camera = None  # the render's camera, for recognize.facets_visible (export_scene sets it)

    # -- visibility -----------------------------------------------------------------

    def modifier_enabled(self, modifier) -> bool:
        return modifier.show_render if self.mode == "RENDER" else modifier.show_viewport

    def hidden(self, inst) -> bool:
        """Whether Blender would not render this instance although the depsgraph has it."""
        obj = inst.object
        holders = self.holders(inst)
        if self.visibility == "RENDER" and self.mode == "VIEWPORT":
            # A viewport depsgraph exported as for F12: honour "Disable in Renders"
            if any(getattr(h.original, "hide_render", False) for h in holders):
                return True
        if obj.type != "LIGHT" and not all(h.visible_camera for h in holders):
            # Cycles: the object's and its instancer's ray visibility both apply
            self.report.add(obj.name, "skipped", "invisible to camera rays (Visibility > Ray Visibility > Camera): "
                            "left out, with its shadows and reflections")
            return True
        if obj.type != "LIGHT" and self.indirect_only(inst):
            # Cycles clears camera visibility of an indirect-only object, as Ray Visibility > Camera does
            if obj.type != "EMPTY":  # (an instancer's instances are named instead)
                name = f"{inst.parent.name}/{obj.name}" if inst.is_instance and inst.parent is not None else obj.name
                self.report.add(name, "skipped", "in an indirect-only collection (invisible to camera rays): "
                                "left out, with its shadows and reflections")
            return True
        if self.visibility == "VIEWPORT" and getattr(obj, "display_type", "TEXTURED") in ("BOUNDS", "WIRE"):
            # Rendered viewport does not draw objects displayed as bounds or wire (Boolean cutters)
            self.report.add(obj.name, "skipped", f"displayed as {obj.display_type.lower()} in the viewport")
            return True
        return False

    def holders(self, inst) -> list:
        """The object and, for an instance, its instancer (whose flags apply to it too)."""
        return [inst.object] + ([inst.parent] if inst.is_instance and inst.parent is not None else [])

    def held_out(self, inst) -> bool:
        """Whether the instance is a holdout object (``is_holdout``, or its own or its
        instancer's collection is a holdout in the view layer)."""
        layer = self.depsgraph.view_layer
        return any(h.is_holdout or h.original.holdout_get(view_layer=layer) for h in self.holders(inst))

    def indirect_only(self, inst) -> bool:
        """Whether the instance is in an indirect-only collection of the view layer.

        Cycles (``BlenderSync::sync_object``) asks the instancer for an instance,
        the object itself otherwise, and a holdout is never indirect-only.
        """
        holder = inst.parent if inst.is_instance and inst.parent is not None else inst.object
        test = getattr(getattr(holder, "original", holder), "indirect_only_get", None)
        if test is None or self.held_out(inst):  # (Object.indirect_only_get: bpy 2.91 and later)
            return False
        return bool(test(view_layer=self.depsgraph.view_layer))

    def pass_index(self, inst, materials=()) -> int:
        """The instance's IndexOB value: its object's pass index, 0 (the background's) for a holdout.

        Cycles writes a holdout object (``is_holdout``, or in a holdout collection of the
        view layer, its own or its instancer's) to the data passes as background while it
        hides what lies behind it (measured: IndexOB 0, Depth 1e10 there); and so a surface
        whose material is a Holdout (its Holdout weight is 1, :mod:`.material.opacity`): ``materials`` are those of
        the faces placed (every one must be a Holdout).
        """
        obj = inst.object
        if self.held_out(inst):
            self.report.add(obj.name, "approximated", "holdout: traced with pass index 0 (the background's), "
                            "hiding what is behind it; its depth and normal are written where Cycles writes the background")
            return 0
        materials = [m for m in materials if m is not None]
        if materials and all(self.holdout_material(m) for m in materials):
            names = ", ".join(sorted({m.name for m in materials}))
            self.report.add(obj.name, "approximated", f"material {names} is a Holdout: traced with pass index 0 (the "
                            "background's), hiding what is behind it; its depth and normal are written where Cycles "
                            "writes the background")
            return 0
        if any(self.holdout_material(m) for m in materials):
            self.report.add(obj.name, "approximated", "some of its materials are Holdouts, but it is traced whole "
                            f"({_settings(obj)[0].lower()} primitive or Boolean CSG): not held out")
        return int(obj.pass_index)

    def holdout_material(self, material) -> bool:
        """Whether ``material``'s surface is a Holdout everywhere (read once per material)."""
        return self.materials.read(material).holdout == 1.0

    # -- walking the depsgraph ----------------------------------------------------------

    def shows_self(self, inst) -> bool:
        """Whether the instance's own geometry is rendered (``show_self``, as Cycles reads it).

        A viewport depsgraph answers for the viewport's "Show Instancer" flag;
        exported as for F12 it must answer for the render's: an instancer (particle
        emitter, vertex/face/collection instancer, geometry with instances)
        hides itself when ``show_instancer_for_render`` is off.
        """
        if not (self.visibility == "RENDER" and self.mode == "VIEWPORT"):
            return inst.show_self
        obj = inst.object
        viewport, render = obj.show_instancer_for_viewport, obj.show_instancer_for_render
        if viewport == render:
            return inst.show_self
        # Hidden for the viewport only: shown in renders (instancer or not); the other way round: hidden if an instancer
        return render or not self.is_instancer(obj)

    def is_instancer(self, obj) -> bool:
        """Whether Blender hides ``obj`` itself under its "Show Instancer" flags
        (``BKE_object_visibility``: particle systems, instancing, instances in its geometry)."""
        return bool(len(obj.particle_systems)) or bool(obj.is_instancer) or obj.original.name in self.instance_parents

    def find_instance_parents(self) -> set[str]:
        """Original names of the objects that instance others in this depsgraph, when the
        Show Instancer flags matter (a viewport depsgraph exported as for F12), else empty."""
        if not (self.visibility == "RENDER" and self.mode == "VIEWPORT"):
            return set()
        if all(o.show_instancer_for_viewport == o.show_instancer_for_render for o in self.depsgraph.objects):
            return set()
        return {i.parent.original.name for i in self.depsgraph.object_instances if i.is_instance and i.parent is not None}

    def run(self):
        self.instance_parents = self.find_instance_parents()
        for inst in self.depsgraph.object_instances:
            if inst.is_instance and inst.parent is not None:
                self.instanced_by.add(inst.parent.name)
            if inst.show_particles:
                points_curves.add_hair(self, inst)
            if not self.shows_self(inst) or self.hidden(inst):
                continue
            motion.track(self, inst)  # add_instance, remembering which instance each object is
        self.add_unpresented()
        self.add_flattened()
        # Objects without faces that only instance others are not "skipped"
        for name, reason in self.faceless.items():
            if name not in self.instanced_by:
                self.report.add(name, "skipped", reason)
        self.add_world()
        return self.scene, self.report

    def add_unpresented(self):
        """Curves, surfaces, text and metaballs whose mesh the depsgraph did not present as an
        instance of their own (none seen in bpy 4.2-5.x, which always do): their ``to_mesh()``."""
        for name, (obj, matrix) in self.convertibles.items():
            if name in self.instanced_by:
                continue
            stand_in = SimpleNamespace(object=obj, is_instance=False, parent=None, show_self=True)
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
        try:
            if kind == "LIGHT":
                self.add_light(obj, name, matrix)
            elif kind == "MESH":
                self.add_geometry(inst, obj, name, matrix)
            elif kind in CONVERTIBLE:
                if not inst.is_instance:  # traced through its mesh instance (see add_unpresented)
                    self.convertibles[obj.name] = (obj, matrix)
            elif kind == "EMPTY":
                if not (obj.instance_type == "COLLECTION" and obj.instance_collection is not None):
                    self.report.add(name, "skipped", "an empty with no instances has no surface")
            elif kind in points_curves.KINDS:
                points_curves.add_instance(self, inst, obj, name, matrix)
            elif kind != "CAMERA":
                self.report.add(name, "skipped", NOT_GEOMETRY.get(kind, f"object type {kind} is not supported"))
        except ExportSkip as skip:
            self.report.add(name, "skipped", skip.reason)

    # -- geometry -----------------------------------------------------------------------

    def geometry_key(self, obj):
        data = obj.data
        primitive, quadric = _settings(obj)
        if obj.type == "MESH":
            # Evaluated meshes are shared by linked duplicates and geometry-nodes instances
            return ("mesh", data.as_pointer(), data.name, len(data.vertices), len(data.polygons), primitive, quadric)
        return ("to_mesh", obj.name, primitive, quadric)

    def add_geometry(self, inst, obj, name, matrix):
        if self.has_parts(obj):
            self.add_parts(inst, obj, name, matrix)
            return
        mask = self.alpha_mask(obj)
        if isinstance(mask, Invisible):
            self.report.add(name, "skipped", mask.reason)
            return
        key = self.geometry_key(obj) + (() if mask is None else ("cutout",) + mask.key)
        owner = obj.name
        if key not in self.cache.shapes:
            notes = self.cache.notes[key] = []
            self.cache.shapes[key] = self.object_shape(obj, notes, mask)
        for note in self.cache.notes.get(key, ()):
            self.report.add(owner, "approximated", note)
        self.cache.owners.setdefault(key, set()).add(owner)
        if inst.is_instance and inst.parent is not None:
            self.cache.owners[key].add(inst.parent.name)
        kind, shape = self.cache.shapes[key]
        if shape is None:
            # The reason was recorded in `kind`
            self.faceless[name] = kind
            return
        kind, shape = self.sphere_or_facets(kind, shape, matrix)
        self.report.count(kind)
        material = self.add_material(obj)
        index = self.pass_index(inst, [slot.material for slot in obj.material_slots])
        self.place(obj, name, matrix, self.geometry_key(obj), [(shape, material, index)], key)

    def sphere_or_facets(self, kind, shape, matrix):
        """A sphere Auto recognised, or its mesh where the facets show at the render's resolution
        (:func:`.recognize.facets_visible`: Cycles draws them)."""
        sphere, deviation, mesh = self.cache.facets.get(id(shape), (None, 0.0, None))
        if kind != "sphere" or sphere is not shape or self.camera is None:
            return kind, shape
        M = np.asarray(matrix, dtype=np.float64)
        scale = float(np.linalg.norm(M[:3, :3], axis=0).max())
        center = M[:3, :3] @ np.asarray(shape.center, dtype=np.float64) + M[:3, 3]
        if recognize.facets_visible(deviation * scale, center, float(shape.radius) * scale, self.camera):
            return "mesh", mesh
        return kind, shape

    def object_shape(self, obj, notes: list[str], mask=None):
        """``(kind, shape)``, or ``(reason, None)`` when the object has no faces;
        ``notes`` receives what of the mesh's optional data was left out.
        With an alpha ``mask`` (and no primitive forced), the opaque part of the mesh."""
        primitive, quadric = _settings(obj)
        csg = self.boolean_shape(obj, set())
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
            found = self.cutout_shape(arrays, mask, notes)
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
                self.cache.facets[id(shape)] = (shape, deviation, _mesh_shape(arrays))
        self.cache.owners.setdefault(key, set()).add(obj.name)
        return self.cache.shapes[key]

    def object_arrays(self, obj, notes: list[str], mask=None):
        """The evaluated mesh arrays of ``obj`` (None: no mesh), UVs from the mask's UV map if any."""
        def read(mesh):
            image_mask = isinstance(mask, AlphaMask)
            layer = uv_layer(mesh, mask.uv_map if image_mask else "")  # Cycles' render UV map by default
            if image_mask and layer is None:
                notes.append(f"alpha mask of {mask.material}: no UV map {mask.uv_map or ''}: traced opaque")
            arrays = mesh_arrays(mesh, notes, uv_layer=layer)
            arrays["default_color"] = default_color_name(mesh)
            return arrays

        if obj.type == "MESH" and not needs_to_mesh(obj.data):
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
        if len(materials) < 2 or _settings(obj)[0] not in ("AUTO", "MESH"):
            return False
        return self.boolean_shape(obj, set()) is None

    def add_parts(self, inst, obj, name, matrix):
        """One scene object per material the faces use, each its triangles (same name and index)."""
        materials = [slot.material for slot in obj.material_slots]
        masks = [self.material_mask(m) for m in materials]
        key = self.geometry_key(obj) + ("parts", tuple(m.name if m is not None else None for m in materials),
                                        tuple(m.key if m is not None else None for m in masks))
        if key not in self.cache.shapes:
            notes = self.cache.notes[key] = []
            self.cache.shapes[key] = ("parts", self.part_shapes(obj, notes, masks))
        for note in self.cache.notes.get(key, ()):
            self.report.add(obj.name, "approximated", note)
        self.cache.owners.setdefault(key, set()).add(obj.name)
        if inst.is_instance and inst.parent is not None:
            self.cache.owners[key].add(inst.parent.name)
        parts = self.cache.shapes[key][1]
        if not parts:
            self.faceless[name] = "the evaluated mesh has no faces"
            return
        self.report.count("mesh")
        placed = [(shape, self.material_name(materials[slot]), self.pass_index(inst, [materials[slot]]))
                  for slot, shape in parts]
        self.place(obj, name, matrix, self.geometry_key(obj), placed, key)

    # -- placing shapes, and transforms with a zero scale -------------------------------------

    def place(self, obj, name, matrix, users_key, placed, key):
        """Add ``placed`` ``[(shape, material, index), ...]``, the shapes of one object, at ``matrix``.

        A singular matrix (a zero scale) flattens them: rtcore's :class:`~rtcore.Instance`
        is never hit then, while Cycles applies the transform of a mesh only one object
        uses to its vertices and traces it flat (measured: a sphere of scale (1, 1, 0)
        seen from above is a disc); a mesh several objects use it instances, and shows
        nothing. Which of the two is known once every object is counted (``users_key``,
        its geometry: :meth:`add_flattened`); the triangles are read now (``key``, the
        shape's cache key), while the depsgraph's instance is alive.
        """
        self.users[users_key] = self.users.get(users_key, 0) + 1
        if flattening(matrix):
            sources = self.flat_sources(obj, key, placed)
            self.flattened.append((users_key, name, matrix, placed, sources))
            return
        for shape, material, index in placed:
            shape = shape if np.array_equal(matrix, np.eye(4)) else rtcore.Instance(shape, matrix)
            self.scene.add(shape, name=name, index=index, material=material)

    def flat_sources(self, obj, key, placed) -> list:
        """The triangle meshes of ``placed``'s shapes (an analytic shape's: the evaluated mesh), or None each."""
        if key not in self.flat_meshes:
            meshes = [shape if shape.kind == "mesh" else None for shape, _, _ in placed]
            if None in meshes:
                arrays = self.object_arrays(obj, [])
                mesh = _mesh_shape(arrays) if arrays is not None and len(arrays["faces"]) else None
                meshes = [m if m is not None else mesh for m in meshes]
            self.flat_meshes[key] = meshes
        return self.flat_meshes[key]

    def add_flattened(self):
        """The objects under a singular matrix: traced flat in world space when their mesh has one user."""
        for users_key, name, matrix, placed, sources in self.flattened:
            users = self.users[users_key]
            if users > 1:
                kept = [(rtcore.Instance(shape, matrix), material, index) for shape, material, index in placed]
                kept = [k for k in kept if not k[0].singular]
                if not kept:
                    self.report.add(name, "skipped", f"a zero scale flattens it, and its mesh is used by {users} "
                                    "objects: not seen (as in Cycles, which applies only a single user's transform)")
            else:
                kept = [(world_mesh(mesh, matrix), material, index)
                        for mesh, (_, material, index) in zip(sources, placed) if mesh is not None]
                kept = [k for k in kept if k[0] is not None]
                if kept:
                    self.report.add(name, "mesh", "a zero scale flattens it: its triangles traced in world space "
                                    "(as Cycles applies the transform of a mesh with one user)")
                else:
                    self.report.add(name, "skipped", "a zero scale flattens it to a line or a point: nothing to see")
            for shape, material, index in kept:
                self.scene.add(shape, name=name, index=index, material=material)

    def part_shapes(self, obj, notes: list[str], masks) -> tuple:
        """``((slot, mesh), ...)``: the triangles of each material slot the faces use
        (``material_index`` past the last slot uses the last, as Blender does)."""
        arrays = self.object_arrays(obj, notes, next((m for m in masks if isinstance(m, AlphaMask)), None))
        if arrays is None or not len(arrays["faces"]):
            return ()
        slots = np.clip(arrays["material_index"], 0, len(masks) - 1)
        parts = []
        for slot in np.unique(slots):  # one pass per material
            if isinstance(masks[slot], Invisible):
                notes.append(f"faces of slot {slot + 1} left out: {masks[slot].reason}")
                continue
            part = part_arrays(arrays, slots == slot)
            if masks[slot] is not None:
                found = self.cutout_shape(part, masks[slot], notes)
                if found is not None:
                    if found[1] is not None:
                        parts.append((int(slot), found[1]))
                    continue
            parts.append((int(slot), primitive_from_arrays(part, "MESH", None)[1]))
            self.cache.built += 1
        return tuple(parts)

    # -- alpha cut-outs -----------------------------------------------------------------------

    def alpha_mask(self, obj):
        """The alpha mask of the object's (first) material, or None."""
        return self.material_mask(first_material(obj))

    def material_mask(self, material):
        """The alpha mask of ``material`` at the view layer's alpha threshold, or None."""
        if material is None:
            return None
        return self.materials.read(material).mask

    def cutout_shape(self, arrays, mask, notes: list[str]):
        """``("mesh", shape)`` of the opaque texels, ``(reason, None)`` if none is; None: trace it solid."""
        if isinstance(mask, VertexAlphaMask):  # the triangles clipped by the interpolated opacity
            clipped, note = cutout.vertex_cutout(arrays, mask)
            if clipped is not None and not len(clipped["faces"]):
                return note, None
            notes.extend([note] if note else [])
            return None if clipped is None else ("mesh", _mesh_shape(clipped))
        if arrays["uvs"] is None:
            notes.append(f"alpha mask of {mask.material} needs UVs: traced opaque")
            return None
        opaque = mask.opaque()
        found = cutout.cutout_mesh(arrays["vertices"], arrays["faces"], arrays["uvs"], opaque, mask.extension)
        if found is None:
            notes.append(f"alpha mask of {mask.material}: too many texels under the faces: traced opaque")
            return None
        vertices, faces = found
        self.cache.built += 1
        if not len(faces):
            return f"its alpha ({mask.image.name}) is below {mask.threshold:g} everywhere: fully transparent", None
        exact = "" if mask.interpolation == "Closest" else f" ({mask.interpolation} {cutout.INTERPOLATED_EDGES})"
        notes.append(f"alpha cut-out: {len(faces) // 2} runs of {mask.image.name} texels with opacity >= "
                     f"{mask.threshold:g}{exact}")
        return "mesh", rtcore.Mesh(vertices, faces)

    # -- Booleans as CSG --------------------------------------------------------------------

    def boolean_shape(self, obj, visiting: set):
        """The CSG tree of an object whose modifiers are all Booleans with analytic
        operands (in the object's space), or None (then the evaluated mesh is traced)."""
        modifiers = [m for m in obj.modifiers if self.modifier_enabled(m)]
        if not modifiers or any(m.type != "BOOLEAN" for m in modifiers):
            return None
        if flattening(obj.matrix_world):
            self.report.add(obj.name, "mesh", "Boolean object with a zero scale: evaluated mesh traced")
            return None
        primitive, quadric = _settings(obj)
        # The base is the mesh before the modifiers, read (not changed) from the original
        base = _analytic_from_mesh(obj.original.data, primitive, quadric) if obj.type == "MESH" else None
        if base is None or base.kind == "rectangle":
            self.report.add(obj.name, "mesh", "Boolean base is not an analytic solid: evaluated mesh traced")
            return None
        visiting = visiting | {obj.name}
        object_from_world = np.linalg.inv(np.array(obj.matrix_world, dtype=np.float64))
        shape = base
        for modifier in modifiers:
            if modifier.operand_type == "OBJECT":
                operands = [modifier.object] if modifier.object is not None else []
            else:
                operands = list(modifier.collection.all_objects) if modifier.collection is not None else []
            for operand in operands:
                if operand.name in visiting or operand.type != "MESH":
                    self.report.add(obj.name, "mesh", f"Boolean operand {operand.name} is not a mesh: evaluated mesh traced")
                    return None
                operand_eval = operand.evaluated_get(self.depsgraph)
                sub = self.boolean_shape(operand_eval, visiting)
                if sub is None:
                    prim, quad = _settings(operand_eval)
                    sub = _analytic_from_mesh(operand_eval.data, prim, quad)
                if sub is None or sub.kind == "rectangle":
                    self.report.add(
                        obj.name, "mesh", f"Boolean operand {operand.name} is not an analytic solid: evaluated mesh traced"
                    )
                    return None
                relative = object_from_world @ np.array(operand_eval.matrix_world, dtype=np.float64)
                relative[3] = (0.0, 0.0, 0.0, 1.0)
                shape = rtcore.CSG(BOOLEAN_OPS[modifier.operation], shape, rtcore.Instance(sub, relative))
        return shape

    # -- materials, lights, world -------------------------------------------------------

    def add_material(self, obj):
        """The name of the object's one material (exported once), or None."""
        material = first_material(obj)
        if len({s.material.name for s in obj.material_slots if s.material is not None}) > 1:
            self.report.add(obj.name, "approximated", f"several materials: all faces use {material.name}")
        return self.material_name(material)

    def material_name(self, material):
        """``material``'s name in ``scene.materials`` (its graph exported the first time), or None."""
        if material is None:
            return None
        found = self.materials.read(material)
        self.scene.materials.setdefault(found.name, found.graph)
        return found.name

    def add_light(self, obj, name, matrix):
        light = obj.data
        kind = light.type.lower()
        extra = {}
        if light.type in ("POINT", "SPOT"):
            extra["size"] = float(light.shadow_soft_size)
        if light.type == "SPOT":
            extra.update(spot_size=float(light.spot_size), spot_blend=float(light.spot_blend))
        if light.type == "AREA":
            extra.update(size=float(light.size), size_y=float(light.size_y), shape=light.shape)
        if kind not in rtcore.scene.LIGHT_KINDS:
            self.report.add(name, "skipped", f"light type {light.type} is not supported")
            return
        if getattr(getattr(light, "cycles", None), "is_portal", False):
            self.report.add(name, "skipped", "a Cycles light portal emits no light")
            return
        extra.update(light_shape_extras(light))
        for note in light_notes(light):
            self.report.add(name, "approximated", note)
        color, energy = light_emission(light, self.report)
        color = tuple(c * t for c, t in zip(color, light_tint(light)))
        energy *= light_exposure(light) * unnormalized_factor(light, matrix)
        self.scene.lights.append(rtcore.Light(kind=kind, name=name, color=color, energy=energy, matrix=matrix, **extra))
        self.report.count("lights")

    def add_world(self):
        world = self.depsgraph.scene_eval.world
        if world is None:
            self.scene.world = rtcore.World(color=(0.0, 0.0, 0.0), strength=1.0)
            return
        self.scene.world = export_world(world, self.report)
        self.scene.world.lights_surfaces = True  # Cycles' background light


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
    exporter.camera = camera
    exporter.motion_keys = {}  # scene object position -> (instance key, world matrix): motion.track
    scene, report = exporter.run()
    if engine is not None and camera is not None:
        motion.add_motion(engine, depsgraph, scene, exporter.motion_keys, camera_object, resolution, report)
        if scene_eval.render.use_motion_blur:  # measured: Cycles then writes zeros to Vector
            report.add("Vector pass", "approximated", "motion blur is on, so Cycles writes Vector as zeros; rtcore "
                       "writes the motion to the neighbouring frames (turn motion blur off to compare)")
    return scene, camera, report
