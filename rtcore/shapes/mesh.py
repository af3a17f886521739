"""Triangle meshes (lecture §11, §12): a :class:`~rtcore.shapes.base.Shape` over many triangles.

The per-pair ray/triangle kernels live in :mod:`rtcore.shapes.triangles`; this
module gives them a mesh: validated arrays, per-triangle records and an
acceleration structure (:mod:`rtcore.accel`), both built lazily once per mesh and
shared by every instance of it. A query runs in two phases, as pbrt's:

1. the structure finds, per ray, ``t``, the triangle and its barycentric
   ``(u, v)`` with the selected kernel (``options.triangle``);
2. only for the winning triangle of each ray, the geometric normal and the
   shading normal (barycentric interpolation of the given normals, §12) are made.

Conventions
-----------
* Geometric normal: ``normalize((P1 - P0) × (P2 - P0))``: the outward normal
  of a mesh wound counter-clockwise seen from outside (Blender's convention).
* Barycentrics ``(w, u, v)``, ``P = w·P0 + u·P1 + v·P2`` (``Hits.uv = (u, v)``).
* ``all_hits``: every crossing, sorted; ``entering = Dray·Ng < 0``. Crossings of
  the same ray closer than ``tolerances.EVENT_MERGE`` (relative) are one place reported by
  several triangles (a ray through an edge or a vertex): they become one
  crossing in their net direction (entries minus exits), or an entry and an
  exit at one ``t`` when that is zero (a ray touching the surface at a vertex
  of a non-convex fan, or an entry and an exit closer than float64 resolves,
  as for a mesh seen from ``|O| ~ 1e300``). A cluster's crossings carry its
  smallest ``t``, so ``all_hits(...).first()``, ``intersect`` and
  ``occluded`` agree on every ray, ``t`` to the last bit: all three run the
  same kernel on the same pairs (:meth:`Mesh._query`).
  ``inside0`` is True when the first crossing after ``tmin`` along the whole
  ray (ignoring ``tmax``) leaves the solid. For a closed,
  consistently wound mesh that is "the start point is inside"; for an open
  mesh it means "the ray first meets a back face".
* ``contains``: parity of the crossings along three fixed, generic directions,
  by majority (for closed meshes; a point on the surface may go either way).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import DEFAULT_OPTIONS, Events, Hits, Rays, TraceOptions, cross, dot, normalize
from . import mesh_forms, triangles
from .mesh_explain import explain_mesh
from .mesh_surface import MeshSurface, default_name, mesh_array
from .primitive_set import PrimitiveSet

#: Directions of the parity rays of :meth:`Mesh.contains` (generic: no axis, no
#: simple diagonal, so that they rarely run along an edge of a modelled mesh).
CONTAINS_DIRECTIONS = normalize(
    np.array(
        [
            [1.0, 0.3141592653589793, 0.2718281828459045],
            [-0.4142135623730951, 1.0, 0.7320508075688772],
            [0.5772156649015329, -0.6180339887498949, 1.0],
        ]
    )
)


class Mesh(MeshSurface, PrimitiveSet):
    """A triangle mesh.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
        Vertex indices of each triangle, counter-clockwise seen from outside.
    normals : (V, 3) or (F, 3, 3) float, optional
        Vertex normals or corner normals, interpolated (as given, then
        normalised) for the shading normal.
    uvs : (V, 2) or (F, 3, 2) float, optional
        Vertex or corner texture coordinates of one unnamed UV map (:meth:`interpolate_uv`).
    uv_layers : dict, optional
        Named UV maps instead: name -> (V, 2) or (F, 3, 2) float (Blender's UV maps).
    default_uv : str
        The UV map a texture without a named map reads (Blender's render UV map, Cycles'
        ``ATTR_STD_UV``; empty: the first of ``uv_layers``); it is also :attr:`uvs`.
    colors : dict, optional
        Colour attributes per triangle corner: name -> (F, 3, 4) float RGBA
        (linear), read by Color Attribute nodes (:meth:`color`).
    default_color : str
        The attribute a Color Attribute node without a name reads (Blender's
        default colour attribute; empty: the first of ``colors``).
    tangents : dict, optional
        MikkTSpace tangents per triangle corner of UV maps: name -> (F, 3, 4) float, the
        object-space tangent and the bitangent sign (Blender's ``calc_tangents``), read by a
        tangent-space Normal Map (:meth:`tangent_frame`; '' names the default UV map's).
    smooth : bool
        Without ``normals``: True interpolates area-weighted vertex normals made
        from the faces, False shades with the geometric normal. With
        ``normals`` the given normals are used either way.
    texspace : ((3,), (3,)) float, optional
        Blender's texture space ``(location, size)``, which the Generated texture coordinate
        spans (:func:`rtcore.procedural.generated`); None: Blender's automatic one, the
        vertices' box.
    orco : (V, 3) float, optional
        The undeformed positions of the vertices (Blender's ``CD_ORCO``: a mesh deformed by an
        armature or shape keys), which the Generated coordinates follow; None: the vertices.

    Attributes
    ----------
    vertices, faces, normals, uvs, uv_layers, default_uv, colors, default_color, tangents, smooth
        The parameters, validated, as read-only arrays (``uvs``: the default UV map's).
    face_normals : (F, 3) float64
        Unit geometric normals (zero for degenerate triangles).
    """

    kind = "mesh"
    FIELDS = (("vertices", "faces"), ("normals", "uvs", "smooth", "colors", "default_color", "uv_layers", "default_uv",
                                      "texspace", "orco", "tangents"))
    FIELDS_SINCE = {"colors": 2, "default_color": 2, "uv_layers": 2, "default_uv": 2, "texspace": 5, "orco": 5,
                   "tangents": 5}

    def __init__(self, vertices, faces, normals=None, uvs=None, smooth=False, colors=None, default_color="",
                 uv_layers=None, default_uv="", texspace=None, orco=None, tangents=None):
        self.vertices = mesh_array(vertices, "vertices", np.float64, ((None, 3),))
        faces_in = np.asarray(faces)
        if faces_in.size and faces_in.dtype.kind not in "iu":
            raise ValueError(f"mesh faces: expected integers, got {faces_in.dtype}")
        self.faces = mesh_array(faces_in, "faces", np.int64, ((None, 3),))
        n_vert = len(self.vertices)
        n_face = len(self.faces)
        if n_face and (self.faces.min() < 0 or self.faces.max() >= n_vert):
            raise ValueError(f"mesh faces: vertex indices must lie in [0, {n_vert}), got "
                             f"[{self.faces.min()}, {self.faces.max()}]")
        self.normals = None if normals is None else mesh_array(
            normals, "normals", np.float64, ((n_vert, 3), (n_face, 3, 3)))
        if uvs is not None and uv_layers:
            raise ValueError("mesh uvs, uv_layers: give one unnamed UV map or named ones, not both")
        self.uv_layers = named_arrays(uv_layers, "uv_layers", ((n_vert, 2), (n_face, 3, 2)))
        self.default_uv = default_name(default_uv, self.uv_layers, "default_uv", "UV maps")
        self.uvs = None if uvs is None else mesh_array(uvs, "uvs", np.float64, ((n_vert, 2), (n_face, 3, 2)))
        if self.uv_layers:
            self.uvs = self.uv_layers[self.default_uv or next(iter(self.uv_layers))]
        self.colors = named_arrays(colors, "colors", ((n_face, 3, 4),))
        self.default_color = default_name(default_color, self.colors, "default_color", "colour attributes")
        self.tangents = named_arrays(tangents, "tangents", ((n_face, 3, 4),))
        if not isinstance(smooth, (bool, np.bool_)):
            raise ValueError(f"mesh smooth: expected True or False, got {smooth!r}")
        self.smooth = bool(smooth)
        self.texspace = None if texspace is None else tuple(
            tuple(float(x) for x in mesh_array(part, f"texspace[{k}]", np.float64, ((3,),))) for k, part in
            enumerate(texspace))
        self.orco = None if orco is None else mesh_array(orco, "orco", np.float64, ((n_vert, 3),))

        # Triangle corners and unit geometric normals
        corners = np.take(self.vertices, self.faces, axis=0).reshape(n_face, 3, 3)
        self._P0 = np.ascontiguousarray(corners[:, 0])
        self._P1 = np.ascontiguousarray(corners[:, 1])
        self._P2 = np.ascontiguousarray(corners[:, 2])
        bad = triangles.degenerate(self._P0, self._P1, self._P2)
        self.face_normals = normalize(cross(self._P1 - self._P0, self._P2 - self._P0))
        self.face_normals[bad] = 0.0
        self.face_normals.setflags(write=False)
        self._records: dict[str, NDArray] = {}
        PrimitiveSet.__init__(self)
        self._corner_normals: NDArray | None = None

    def __repr__(self) -> str:
        return f"Mesh({len(self.vertices)} vertices, {len(self.faces)} faces)"

    # -- the scene file and explain ----------------------------------------------------

    def to_entry(self, out) -> dict:
        return mesh_entry(self, out)

    @classmethod
    def from_entry(cls, f: dict, read) -> "Mesh":
        return mesh_from_entry(cls, f, read)

    def explain(self, rays: Rays, options: TraceOptions, ex) -> dict:
        return explain_mesh(self, rays, options, ex)

    # -- boxes, records, structures --------------------------------------------------

    def primitive_count(self) -> int:
        return len(self.faces)

    def triangle_bounds(self) -> tuple[NDArray, NDArray]:
        """Boxes of the triangles: ``(lo, hi)``, each (F, 3) float64."""
        lo = np.minimum(np.minimum(self._P0, self._P1), self._P2)
        hi = np.maximum(np.maximum(self._P0, self._P1), self._P2)
        return lo, hi

    primitive_bounds = triangle_bounds

    def records(self, kind: str) -> NDArray:
        """The per-triangle records of kernel ``kind`` (built once, cached)."""
        if kind not in self._records:
            self._records[kind] = triangles.build_records(kind, self._P0, self._P1, self._P2)
        return self._records[kind]

    def prepare(self, options: TraceOptions = DEFAULT_OPTIONS) -> None:
        """Build the structure ``options.accel`` and the records of ``options.triangle`` now
        (see :meth:`Shape.prepare <rtcore.shapes.base.Shape.prepare>`)."""
        PrimitiveSet.prepare(self, options)
        self.records(options.triangle)

    def pair_test(self, options: TraceOptions, rays: Rays | None = None):
        """The pair test of ``options.triangle`` over this mesh's triangles
        (see :func:`rtcore.shapes.triangles.make_pair_test`)."""
        kind = options.triangle
        return triangles.make_pair_test(kind, self.records(kind), options.threshold, rays)

    # -- queries ---------------------------------------------------------------------

    def _query(self, query: str, rays: Rays, options: TraceOptions):
        """Run the structure's ``query`` (``"nearest"``, ``"any"`` or ``"all"``) for ``rays``
        with the pair test of ``options.triangle``: the one path of every query, so
        that the three see the same kernel on the same pairs and ``t`` agrees to the
        last bit (:meth:`PrimitiveSet._structure_query`, counted into :mod:`rtcore.stats`).
        """
        return self._structure_query(query, rays, options, self.pair_test(options, rays))

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        n = len(rays)
        hits = Hits.miss(n)
        valid, sub = self._valid_rays(rays)
        if sub is None:
            return hits
        # Phase 1: t, triangle and barycentrics of the nearest hit
        t, prim, u, v = self._query("nearest", sub, options)
        rows = np.flatnonzero(valid)[prim >= 0]
        prim = prim[prim >= 0]
        uv = np.stack((u, v), axis=-1)[np.isfinite(t)]
        # Phase 2: normals of the winners only
        hits.t[rows] = t[np.isfinite(t)]
        hits.prim[rows] = prim
        hits.uv[rows] = uv
        hits.normal[rows] = np.take(self.face_normals, prim, axis=0)
        hits.shading_normal = hits.normal.copy()
        hits.shading_normal[rows] = self.shading_normals(prim, uv)
        hits.obj[rows] = 0
        return hits

    def occluded(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> NDArray:
        hit = np.zeros(len(rays), dtype=bool)
        valid, sub = self._valid_rays(rays)
        if sub is None:
            return hit
        hit[valid] = self._query("any", sub, options)
        return hit

    def _crossings(self, rays: Rays, options: TraceOptions):
        """Every crossing of the valid rays with ``t > tmin`` (``tmax`` ignored), sorted
        by ray then ``t``, duplicates from shared edges merged.

        Pairs of one ray closer than ``EVENT_MERGE`` form a cluster; a cluster becomes
        one crossing in its net direction, or, when entries and exits cancel (a
        touch, or two surfaces closer than float64 can tell apart, as at
        ``|t| ~ 1e300``), an entry and an exit, ordered as the ray's state before
        it (outside: enter then leave). Every crossing of a cluster carries the
        cluster's smallest ``t``, so the first crossing of a ray is at exactly the
        ``t`` of :meth:`intersect` (same kernel, same pairs), and is its triangle
        unless that triangle's direction is outvoted in the cluster.

        Returns ``(ray, prim, t, u, v, entering)``, each (H,), ``ray`` indexing ``rays``.
        """
        empty = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), *np.zeros((3, 0)), np.zeros(0, bool)
        valid, sub = self._valid_rays(rays)
        if sub is None:
            return empty
        sub = Rays(sub.origins, sub.directions, sub.tmin, np.inf, sub.ids)
        ray, prim, t, u, v = self._query("all", sub, options)
        if len(ray) == 0:
            return empty
        ray = np.flatnonzero(valid)[ray]
        # Sort by (ray, t, triangle): the first pair of a ray is intersect's winner
        order = np.lexsort((prim, t, ray))
        ray, prim, t, u, v = ray[order], prim[order], t[order], u[order], v[order]
        entering = dot(rays.directions[ray], np.take(self.face_normals, prim, axis=0)) < 0
        return merge_clusters(ray, prim, t, u, v, entering)

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        n = len(rays)
        ray, prim, t, u, v, entering = self._crossings(rays, options)
        # inside0: the first crossing of the whole ray leaves the solid
        first = np.ones(len(ray), dtype=bool)
        first[1:] = ray[1:] != ray[:-1]
        inside0 = np.zeros(n, dtype=bool)
        inside0[ray[first]] = ~entering[first]
        # Keep the crossings before tmax, one column per crossing of a ray
        keep = t < rays.tmax[ray]
        ray, prim, t, u, v, entering = ray[keep], prim[keep], t[keep], u[keep], v[keep], entering[keep]
        if len(ray) == 0:
            return Events.none(n, inside0)
        normal = np.take(self.face_normals, prim, axis=0)
        return Events.from_crossings(n, ray, t, entering, normal, prim, np.stack([u, v], axis=-1), inside0)

    def contains(self, points: NDArray) -> NDArray:
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        n = len(points)
        if len(self.faces) == 0:
            return np.zeros(n, dtype=bool)
        options = DEFAULT_OPTIONS.with_(triangle="watertight")
        votes = np.zeros(n, dtype=np.int64)
        for direction in CONTAINS_DIRECTIONS:
            # Parity of the crossings along one direction
            rays = Rays(points, np.broadcast_to(direction, (n, 3)), tmin=0.0)
            ray = self._crossings(rays, options)[0]
            votes += np.bincount(ray, minlength=n) % 2
        return votes >= 2

    # -- constructors (Blender's primitives, :mod:`rtcore.shapes.mesh_forms`) -------------

    icosphere = classmethod(mesh_forms.icosphere)
    uv_sphere = classmethod(mesh_forms.uv_sphere)
    grid_plane = classmethod(mesh_forms.grid_plane)
    cube = classmethod(mesh_forms.cube)


# -- crossings ------------------------------------------------------------------------------


def named_arrays(values: dict | None, field: str, shapes: tuple) -> dict:
    """``{name: float64 array}`` of a mesh's named per-corner attribute ``field`` (UV maps, colours,
    tangents), each checked against ``shapes``."""
    return {str(name): mesh_array(array, f"{field}[{name!r}]", np.float64, shapes) for name, array in (values or {}).items()}


def merge_clusters(ray: NDArray, prim: NDArray, t: NDArray, u: NDArray, v: NDArray, entering: NDArray):
    """The crossings of :meth:`Mesh._crossings`, sorted by ray then ``t``, with each cluster (one
    ray's crossings closer than ``tolerances.EVENT_MERGE``) made one crossing in its net direction,
    or an entry and an exit when that is zero, every one at the cluster's smallest ``t``.

    All (H,), the same arrays out, fewer of them.
    """
    # Clusters: crossings of one ray at ~ the same t (a ray through an edge or a vertex)
    new_cluster = np.ones(len(t), dtype=bool)
    new_cluster[1:] = (ray[1:] != ray[:-1]) | (
        t[1:] - t[:-1] > tolerances.EVENT_MERGE * np.maximum(1.0, np.abs(t[1:]))
    )
    cluster = np.cumsum(new_cluster) - 1
    head = np.flatnonzero(new_cluster)
    n_c = len(head)
    ray_c, t_c = ray[head], t[head]
    # Net direction of each cluster: entries minus exits (a vertex of a non-convex
    # fan is met by front and back faces at once, yet crossed once, or touched)
    net = np.bincount(cluster, weights=np.where(entering, 1.0, -1.0), minlength=n_c)
    # First pair of each direction in each cluster (-1: none)
    first_in = np.full(n_c, -1, dtype=np.int64)
    first_out = np.full(n_c, -1, dtype=np.int64)
    for side, first in ((entering, first_in), (~entering, first_out)):
        idx = np.flatnonzero(side)
        lead = np.ones(len(idx), dtype=bool)
        lead[1:] = cluster[idx[1:]] != cluster[idx[:-1]]
        first[cluster[idx[lead]]] = idx[lead]
    # State before a cancelling cluster: outside unless the ray's next net crossing exits
    nonzero_at = np.where(net != 0, np.arange(n_c), n_c)
    next_nz = np.minimum.accumulate(nonzero_at[::-1])[::-1]
    has_next = next_nz < n_c
    nxt = np.minimum(next_nz, n_c - 1)
    outside = ~has_next | (ray_c[nxt] != ray_c) | (net[nxt] > 0)
    # One or two crossings per cluster, in order
    touch = net == 0
    a = np.where(net > 0, first_in, np.where(net < 0, first_out, np.where(outside, first_in, first_out)))
    b = np.where(touch, np.where(outside, first_out, first_in), -1)
    pick = np.stack((a, b), axis=1).reshape(-1)
    owner = np.repeat(np.arange(n_c), 2)
    keep = pick >= 0
    pick, owner = pick[keep], owner[keep]
    return ray_c[owner], prim[pick], t_c[owner], u[pick], v[pick], entering[pick]


# -- the scene-file entry ------------------------------------------------------------------


def mesh_entry(mesh: Mesh, out) -> dict:
    """:meth:`Mesh.to_entry`: the arrays in the ``.npz`` (faces as int32 below 2³¹ vertices),
    ``smooth``, the colours and the named UV maps with their defaults."""
    faces = np.asarray(mesh.faces)
    if len(mesh.vertices) < 2**31:
        faces = faces.astype(np.int32)
    entry = {"vertices": out.array("vertices", np.asarray(mesh.vertices, dtype=np.float64)),
             "faces": out.array("faces", faces)}
    if mesh.normals is not None:
        entry["normals"] = out.array("normals", np.asarray(mesh.normals, dtype=np.float64))
    if mesh.uvs is not None and not mesh.uv_layers:
        entry["uvs"] = out.array("uvs", np.asarray(mesh.uvs, dtype=np.float64))
    entry["smooth"] = bool(mesh.smooth)
    for field, default, named, prefix in (("colors", "default_color", mesh.colors, "color"),
                                          ("uv_layers", "default_uv", mesh.uv_layers, "uv")):
        if named:
            entry[field] = {name: out.array(f"{prefix}{c}", np.asarray(values, dtype=np.float64))
                            for c, (name, values) in enumerate(named.items())}
            entry[default] = getattr(mesh, default)
    if mesh.texspace is not None:
        entry["texspace"] = [list(mesh.texspace[0]), list(mesh.texspace[1])]
    if mesh.orco is not None:
        entry["orco"] = out.array("orco", np.asarray(mesh.orco, dtype=np.float64))
    if mesh.tangents:
        entry["tangents"] = {name: out.array(f"tangent{c}", np.asarray(values, dtype=np.float64))
                             for c, (name, values) in enumerate(mesh.tangents.items())}
    return entry


def mesh_from_entry(cls, f: dict, read) -> Mesh:
    """:meth:`Mesh.from_entry`: face indices checked against the vertices, each attribute
    against the faces, each default against its attributes."""
    vertices = read.array(f["vertices"], "float", ((None, 3),))
    faces = read.array(f["faces"], "int", ((None, 3),))
    V, F = len(vertices), len(faces)
    # Face indices must name existing vertices
    if F and (faces.min() < 0 or faces.max() >= V):
        bad = int(np.flatnonzero((faces < 0).any(axis=1) | (faces >= V).any(axis=1))[0])
        f["faces"].fail(f"face {bad} {faces[bad].tolist()}: vertex index out of range [0, {V})")
    given = {}
    for name, shapes in (("normals", ((V, 3), (F, 3, 3))), ("uvs", ((V, 2), (F, 3, 2)))):
        if name in f and not f[name].optional():
            given[name] = read.array(f[name], "float", shapes)
    if "uvs" in given and "uv_layers" in f:
        f["uv_layers"].fail("a mesh has 'uvs' (one unnamed UV map) or 'uv_layers', not both")
    for field, default, shapes in (("colors", "default_color", ((F, 3, 4),)),
                                   ("uv_layers", "default_uv", ((V, 2), (F, 3, 2)))):
        named = {name: read.array(value, "float", shapes) for name, value in f[field].items()} if field in f else {}
        given[field] = named
        given[default] = f[default].string() if default in f else ""
        if given[default] and given[default] not in named:
            f[default].fail(f"{given[default]!r} is not one of its {field} ({', '.join(named) or 'none'})")
    if "tangents" in f:
        given["tangents"] = {name: read.array(value, "float", ((F, 3, 4),)) for name, value in f["tangents"].items()}
    smooth = f["smooth"].boolean() if "smooth" in f else False
    if "orco" in f:
        given["orco"] = read.array(f["orco"], "float", ((V, 3),))
    if "texspace" in f:
        location, size = f["texspace"].list(2)
        given["texspace"] = (location.vector(3), size.vector(3))
    return cls(vertices, faces, smooth=smooth, **given)
