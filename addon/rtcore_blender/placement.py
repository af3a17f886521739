"""Shapes into the scene: the shape cache, and placing a shape by its object's matrix (zero scale included).

Every exporter of geometry (meshes in :mod:`.exporter`, point clouds and strands in
:mod:`.points_curves`) reads a geometry once into the :class:`ShapeCache` and places
it with :meth:`Placement.place`: an :class:`rtcore.Instance` of the cached shape, or
the shape itself under the identity. A matrix with a zero scale flattens what it
places; Cycles traces a mesh with one user flat in world space and shows nothing of
a mesh several objects use, which is known once every object is counted
(:meth:`Placement.add_flattened`, at the end of an export).

Instances by the hundred thousand (a geometry-nodes scatter) are placed as arrays: the first
instance of each (instancer, object, mesh) goes the whole way, deciding what it becomes, and is
collected (:attr:`Placement.collecting`) rather than added; the others only add their matrix
rows (:class:`Rows`), and :meth:`Placement.add_rows` adds one :class:`rtcore.InstanceArray` per
shape placed, never a Python object per instance.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from . import recognize
from .core import rtcore

#: A transform whose linear part has a condition number this large (or a zero or
#: non-finite one) flattens what it places (a zero scale): see Placement.place.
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
    named = bool(mesh.uv_layers)
    flat = rtcore.Mesh(vertices, mesh.faces, uvs=None if named else mesh.uvs, colors=mesh.colors,
                       default_color=mesh.default_color, uv_layers=mesh.uv_layers if named else None,
                       default_uv=mesh.default_uv)
    if not np.abs(flat.face_normals).any():
        return None
    return flat


class ShapeCache:
    """Shapes by geometry key, kept across exports (the viewport re-exports only
    what changed). ``owner`` remembers which object names each key came from."""

    def __init__(self):
        self.shapes: dict[tuple, tuple[str, object]] = {}
        self.owners: dict[tuple, set[str]] = {}
        self.notes: dict[tuple, list[str]] = {}  # what reading the geometry left out, and why
        self.facets: dict[int, tuple] = {}  # id of a recognised sphere -> (it, its mesh's deviation, the mesh)
        self.built = 0  # shapes made from Blender data so far (meshes read, CSG trees)
        #: id -> (shape, the faces the data passes see: "none" below the alpha threshold, "front" or "back"
        #: of a single-sided material), for ``rtcore.SceneObject.data_faces``
        self.data_faces: dict[int, tuple] = {}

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
        self.data_faces.clear()


class Rows:
    """Instances of one (instancer, object, mesh) as arrays: what the first placed
    (``name``, ``placed`` ``[(shape, material, index), ...]``, the shapes' ``users_key``, its Object
    Info ``info``) and the world matrices of all, the first's included (rows of 12 numbers: the top
    three rows), with each one's depsgraph ``random_id`` (Object Info Random, as Cycles reads it)."""

    def __init__(self, name, placed, users_key, matrix, info=None):
        self.name, self.placed, self.users_key, self.info = name, placed, users_key, info
        self.rows = [tuple(np.asarray(matrix, dtype=np.float64)[:3].ravel())]
        self.random_ids = []  # the iterator's instances after the first: their random_id
        self.arrays = []  # (G, 4, 4) blocks read at once (a geometry set's instances)
        #: ``(instancer name, positions (G,), its instances)`` of the geometry set's instances these rows
        #: are, in order (the first's included): their random ids are the iterator's at those positions
        self.picks = []

    def add(self, matrix, random_id=None) -> None:
        """One more instance's ``matrix`` (a ``mathutils.Matrix``: its rows read, no NumPy call) and ``random_id``."""
        self.rows.append(matrix[0][:] + matrix[1][:] + matrix[2][:])
        self.random_ids.append(random_id)

    def matrices(self) -> np.ndarray:
        """(G, 4, 4) float64: every instance's world matrix."""
        top = np.array(self.rows, dtype=np.float64).reshape(-1, 3, 4)
        last = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), (len(top), 1, 4))
        return np.concatenate([np.concatenate((top, last), axis=1), *self.arrays])

    def random(self, random_ids: dict) -> np.ndarray | None:
        """(G,) every instance's Object Info Random (:func:`instance_random`), the geometry set's from
        ``random_ids`` (instancer name -> the iterator's random ids of its instances, in order); None
        when they are not known (the instancer's count differs: then the first's value for all)."""
        if self.picks:
            ids = []
            for parent, positions, total in self.picks:
                found = random_ids.get(parent, ())
                if len(found) != total:  # (the iterator did not yield each of the geometry's instances once)
                    return None
                ids.append(np.asarray(found, dtype=np.int64)[positions])
            return instance_random(np.concatenate(ids))
        if any(r is None for r in self.random_ids) or self.info is None:
            return None
        return np.concatenate(([self.info[1]], instance_random(np.array(self.random_ids, dtype=np.int64))))


def instance_random(random_ids: np.ndarray) -> np.ndarray:
    """(G,) float64 Cycles' Object Info Random of depsgraph ``random_id`` values (G,) int (signed or
    not): :func:`rtcore.procedural.object_random` of each, at once."""
    return rtcore.procedural.uint_to_float((np.asarray(random_ids, dtype=np.int64) & 0xFFFFFFFF).astype(np.uint32))


class Placement:
    """One export's shapes into ``scene``: read through ``cache``, placed by matrix, reported in ``report``."""

    def __init__(self, scene, report, cache: ShapeCache):
        self.scene = scene
        self.report = report
        self.cache = cache
        #: Whether instances of one kind are gathered as rows (off when each one's motion is read)
        self.gather = True
        #: The key of the instance being placed when its like are gathered as rows (None: placed alone)
        self.collecting = None
        self.rows: dict[tuple, Rows] = {}
        self.users: dict[tuple, int] = {}  # geometry key -> objects placing it (see place)
        self.flattened: list[tuple] = []  # objects under a singular matrix, placed by add_flattened
        self.flat_meshes: dict[tuple, list] = {}  # shape key -> triangle meshes of its shapes (see place)
        self.faceless: dict[str, str] = {}  # scene object name -> why it has nothing to trace
        #: ``(color, random)`` of the instance being placed, for Object Info nodes (None: the defaults)
        self.info = None
        #: Instancer name -> the depsgraph ``random_id`` of each of its instances read as arrays, in
        #: the iterator's order (filled while the iterator skips them: :func:`read_separately`)
        self.random_ids: dict[str, list] = {}

    def rows_key(self, inst):
        """What instances gathered as arrays share (:class:`Rows`): instancer, object and mesh;
        None (each placed alone) when :attr:`gather` is off, for hair and for what is not a mesh."""
        obj = inst.object
        if not self.gather or inst.show_particles or obj.type != "MESH":
            return None
        return inst.parent.name, obj.name, obj.data.name, obj.data.as_pointer()  # (two meshes may share a name)

    def gathered(self, inst, instanced_by: set) -> bool:
        """Whether the depsgraph instance ``inst`` is one more of a kind gathered as rows (then its
        matrix is added to them); if not, the next :meth:`place` collects it when it can be. Its
        instancer's name goes into ``instanced_by``."""
        instanced_by.add(inst.parent.name)
        key = self.rows_key(inst)
        if key in self.rows:
            self.rows[key].add(inst.matrix_world, inst.random_id)
            return True
        self.collecting = key
        return False

    def cached(self, key, owners, make):
        """``(kind, shape)`` of ``key``, made by ``make(notes)`` the first time; the notes reading it
        left are reported for ``owners[0]``, and ``owners`` (object names) hold the key in the cache."""
        cache = self.cache
        if key not in cache.shapes:
            notes = cache.notes[key] = []
            cache.shapes[key] = make(notes)
        for note in cache.notes.get(key, ()):
            self.report.add(owners[0], "approximated", note)
        cache.owners.setdefault(key, set()).update(owners)
        return cache.shapes[key]

    def place(self, name, matrix, users_key, placed, key, sources):
        """Add ``placed`` ``[(shape, material, index), ...]``, the shapes of one object, at ``matrix``.

        A singular matrix (a zero scale) flattens them: rtcore's :class:`~rtcore.Instance`
        is never hit then, while Cycles applies the transform of a mesh only one object
        uses to its vertices and traces it flat (measured: a sphere of scale (1, 1, 0)
        seen from above is a disc); a mesh several objects use it instances, and shows
        nothing. Which of the two is known once every object is counted (``users_key``,
        its geometry: :meth:`add_flattened`); the triangles (``sources()``: a triangle
        mesh or None per shape) are read now, once per ``key`` (the shape's cache key),
        while the depsgraph's instance is alive.
        """
        self.users[users_key] = self.users.get(users_key, 0) + 1
        if self.collecting is not None and not flattening(matrix):
            self.rows[self.collecting] = Rows(name, placed, users_key, matrix, self.info)
            return
        if flattening(matrix):
            if key not in self.flat_meshes:
                self.flat_meshes[key] = sources()
            self.flattened.append((users_key, name, matrix, placed, self.flat_meshes[key], self.info))
            return
        for shape, material, index in placed:
            shape = shape if np.array_equal(matrix, np.eye(4)) else rtcore.Instance(shape, matrix)
            self.add(shape, name, index, material, self.info)

    def add(self, shape, name, index, material, info):
        """Add one scene object, with its Object Info values ``info`` ``(color, random)`` (None: defaults)."""
        obj = self.scene.add(shape, name=name, index=index, material=material)
        if info is not None:
            obj.color, obj.random = info

    def add_rows(self, camera=None):
        """The gathered instances: one :class:`rtcore.InstanceArray` per shape placed (one
        instance: placed as :meth:`place` places it). A recognised sphere's rows whose facets
        show through ``camera`` place its mesh instead, row by row as for one instance."""
        for group in self.rows.values():
            M = group.matrices()
            random = group.random(self.random_ids)
            self.users[group.users_key] += len(M) - 1
            if len(M) == 1:
                info = group.info if random is None or group.info is None else (group.info[0], float(random[0]))
                self.collecting, self.info = None, info
                self.place(group.name, M[0], group.users_key, group.placed, None, lambda: None)
                self.users[group.users_key] -= 1
                continue
            self.report.count("instances placed as arrays", len(M))
            if random is None:
                self.report.add(group.name, "approximated", "Object Info Random of its instances: the first "
                                "instance's for all (the depsgraph's instances of it were not all read)")
            # A zero scale (a singular row) hides an instance of a mesh several objects use, as in Cycles
            singular = 0
            for shape, material, index in group.placed:
                for part, rows in self.sphere_rows(shape, M, camera):
                    array = rtcore.InstanceArray(part, M[rows], None if random is None else random[rows])
                    singular += int(array.singular.sum())
                    if not array.singular.all():
                        self.add(array, group.name, index, material, group.info)
            if singular:
                self.report.add(group.name, "skipped", f"a zero scale flattens {singular} of its instances, and its "
                                f"mesh is used by {self.users[group.users_key]} objects: not seen (as in Cycles, "
                                "which applies only a single user's transform)")

    def sphere_rows(self, shape, M, camera):
        """``[(shape, rows), ...]``: ``shape`` for every row of ``M`` (G, 4, 4), or, for a recognised sphere
        (or its facets' mesh), the sphere for the rows whose facets do not show and the mesh for the others."""
        entry = next((e for e in self.cache.facets.values() if shape is e[0] or shape is e[2]), None)
        if entry is None or camera is None:
            return [(shape, np.arange(len(M)))]
        sphere, deviation, mesh = entry
        scale = np.linalg.norm(M[:, :3, :3], axis=1).max(axis=1)
        centers = M[:, :3, :3] @ np.asarray(sphere.center, dtype=np.float64) + M[:, :3, 3]
        radii = float(sphere.radius) * scale
        if camera.panoramic:
            distance = np.linalg.norm(centers - camera.Loc, axis=1) - radii
        else:
            distance = (centers - camera.Loc) @ camera.Dir - radii
        near = camera.clip_start if camera.clip_start else 1e-6
        footprint = recognize.pixel_footprint(camera, None, np.maximum(distance, near))
        facets = deviation * scale >= recognize.FACET_PIXELS * footprint
        return [(part, rows) for part, rows in ((sphere, np.flatnonzero(~facets)), (mesh, np.flatnonzero(facets)))
                if len(rows)]

    def add_flattened(self):
        """The objects under a singular matrix: traced flat in world space when their mesh has one user."""
        for users_key, name, matrix, placed, sources, info in self.flattened:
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
                self.add(shape, name, index, material, info)


# -- geometry-nodes instances read as arrays (bpy 4.5+: Object.evaluated_geometry) ------------


def geometry_instances(depsgraph) -> dict[str, tuple]:
    """Instancer name -> ``(instancer, [(object, (G, 4, 4) world matrices, (G,) positions), ...])`` for every evaluated object
    whose geometry-nodes instances can all be read as arrays: each instance one of a mesh object
    (Object references only, none with instances of its own). Their matrices come from the
    instances' ``instance_transform`` attribute in one ``foreach_get``, times the instancer's world
    matrix, as the depsgraph's instances have them. Empty where Blender has no
    ``evaluated_geometry`` (before 4.5): there the instances are read one by one."""
    found = {}
    for obj in depsgraph.objects:
        if not hasattr(obj, "evaluated_geometry") or not any(m.type == "NODES" for m in obj.modifiers):
            continue
        read = _instance_arrays(obj, depsgraph)
        if read:
            found[obj.name] = (obj, read)
    return found


def add_geometry_instances(exporter) -> set[str]:
    """The geometry-nodes instances read as arrays (:func:`geometry_instances`) into ``exporter``'s
    scene: the first of each object placed as an instance of the iterator would be
    (:meth:`.Exporter.add_instance`), deciding what all become, the others' matrices added to its
    :class:`Rows`. Returns the instancers' names (none when the exporter places each instance alone)."""
    if not exporter.placement.gather:
        return set()
    found = geometry_instances(exporter.depsgraph)
    rows = exporter.placement.rows
    for parent_name, (parent, parts) in found.items():
        exporter.instanced_by.add(parent_name)
        total = sum(len(part[2]) for part in parts)
        for k, (obj, matrices, positions) in enumerate(parts):
            first = SimpleNamespace(object=obj, parent=parent, is_instance=True, show_self=True,
                                    show_particles=False, matrix_world=matrices[0], persistent_id=(k,) * 8)
            key = exporter.placement.rows_key(first)
            exporter.placement.collecting = key
            if exporter.seen.shows_self(first) and not exporter.seen.hidden(first):
                exporter.add_instance(first)
            exporter.placement.collecting = None
            if key in rows:
                rows[key].arrays.append(matrices[1:])
                rows[key].picks.append((parent_name, positions, total))
    return set(found)


def read_separately(depsgraph, read: set[str], convertible, random_ids: dict | None = None):
    """``skip(inst)``: whether a depsgraph instance (one with a parent) was read as arrays
    (its instancer in ``read``); every such one when no other object may have instances in the
    iterator (an instancer, a particle system, geometry nodes, a ``convertible`` type presented as
    a mesh), so that the iterator then costs one attribute read per instance (one instancer; its
    name too for several): each skipped one's ``random_id`` goes into ``random_ids`` (instancer
    name -> list, in the iterator's order: the instances' order in the instancer's geometry)."""
    if not read:
        return lambda inst: False
    random_ids = random_ids if random_ids is not None else {}
    # (an instance without a parent is never skipped)
    others = any(obj.name not in read and (obj.is_instancer or len(obj.particle_systems) or obj.type in convertible
                                            or any(m.type == "NODES" for m in obj.modifiers))
                 for obj in depsgraph.objects)
    if others or len(read) > 1:
        def skip(inst):
            parent = inst.parent
            if parent is None or parent.name not in read:
                return False
            random_ids.setdefault(parent.name, []).append(inst.random_id)
            return True
        return skip
    found = random_ids.setdefault(next(iter(read)), [])

    def skip_one(inst):  # (every instance with a parent is the one instancer's)
        if inst.parent is None:
            return False
        found.append(inst.random_id)
        return True
    return skip_one


def _instance_arrays(obj, depsgraph):
    """``[(object, matrices, positions), ...]`` of ``obj``'s instances (see :func:`geometry_instances`;
    ``positions`` (G,) each one's in the geometry's instances), or None."""
    geometry = obj.evaluated_geometry()
    points = geometry.instances_pointcloud()
    if points is None:
        return None
    references = list(geometry.instance_references())
    if not references or not all(_mesh_object(r) for r in references):
        return None  # collections, geometry, nothing: the depsgraph's iterator walks them
    objects = [r.original for r in references]
    objects = [r.evaluated_get(depsgraph) for r in objects]
    if any(r.evaluated_geometry().instances_pointcloud() is not None for r in objects):
        return None  # instances of instances: the depsgraph's iterator walks them
    if "instance_transform" not in points.attributes:
        return None
    n = len(points.points)
    transforms, which = np.zeros(16 * n, dtype=np.float32), np.zeros(n, dtype=np.int32)
    points.attributes["instance_transform"].data.foreach_get("value", transforms)
    if ".reference_index" in points.attributes:
        points.attributes[".reference_index"].data.foreach_get("value", which)
    elif len(objects) > 1:  # (a Blender that names it otherwise: the iterator tells them apart)
        return None
    # The attribute holds each matrix column by column; the instancer's world matrix first
    local = transforms.reshape(n, 4, 4).transpose(0, 2, 1)
    world = float32_product(np.array(obj.matrix_world, dtype=np.float32), local).astype(np.float64)
    return [(r, world[which == k], np.flatnonzero(which == k)) for k, r in enumerate(objects) if (which == k).any()]


def float32_product(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(G, 4, 4) float32 ``A @ B[g]`` rounded as Blender multiplies an instancer's matrix ``A``
    (4, 4) by an instance's ``B`` (G, 4, 4): in float32, the four products summed in order (the
    depsgraph's instance matrices to the bit)."""
    total = A[None, :, 0, None] * B[:, None, 0, :]
    for k in range(1, 4):
        total = total + A[None, :, k, None] * B[:, None, k, :]
    return total


def _mesh_object(reference) -> bool:
    """Whether an instance reference of a geometry set is a mesh object."""
    rna = getattr(reference, "bl_rna", None)
    return rna is not None and rna.identifier == "Object" and reference.type == "MESH"
