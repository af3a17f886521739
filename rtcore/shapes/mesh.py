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
from ..validate import number
from . import triangles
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


def _array(value, name: str, dtype, shapes: tuple[tuple, ...]) -> NDArray:
    """``value`` as a read-only array of ``dtype`` whose shape matches one of ``shapes``."""
    try:
        arr = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError):
        raise ValueError(f"mesh {name}: expected numbers") from None
    if not any(arr.ndim == len(s) and all(a == b or b is None for a, b in zip(arr.shape, s)) for s in shapes):
        want = " or ".join("(" + ", ".join("?" if b is None else str(b) for b in s) + ")" for s in shapes)
        raise ValueError(f"mesh {name}: expected shape {want}, got {arr.shape}")
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        raise ValueError(f"mesh {name}: holds NaN or infinite values")
    arr.setflags(write=False)
    return arr


def interpolate_corners(values: NDArray, prim: NDArray, uv: NDArray) -> NDArray:
    """Barycentric interpolation of per-corner values (§12).

    Parameters
    ----------
    values : (F, 3, K) float64
        Values at the three corners of each triangle.
    prim : (H,) int
        Triangle per point (``-1``: no triangle, gives zeros).
    uv : (H, 2) float64
        Barycentric ``(u, v)``; ``w = 1 - u - v``.

    Returns
    -------
    (H, K) float64
        ``w·values[prim, 0] + u·values[prim, 1] + v·values[prim, 2]``.
    """
    prim = np.asarray(prim, dtype=np.int64)
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    found = prim >= 0
    corners = np.take(values, np.where(found, prim, 0), axis=0)
    u = uv[:, 0:1]
    v = uv[:, 1:2]
    w = 1.0 - u - v
    out = w * corners[:, 0] + u * corners[:, 1] + v * corners[:, 2]
    return np.where(found[:, None], out, 0.0)


class Mesh(PrimitiveSet):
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
        Vertex or corner texture coordinates (:meth:`interpolate_uv`).
    colors : dict, optional
        Colour attributes per triangle corner: name -> (F, 3, 4) float RGBA
        (linear), read by Color Attribute nodes (:meth:`color`).
    default_color : str
        The attribute a Color Attribute node without a name reads (Blender's
        default colour attribute; empty: the first of ``colors``).
    smooth : bool
        Without ``normals``: True interpolates area-weighted vertex normals made
        from the faces, False shades with the geometric normal. With
        ``normals`` the given normals are used either way.

    Attributes
    ----------
    vertices, faces, normals, uvs, colors, default_color, smooth
        The parameters, validated, as read-only arrays.
    face_normals : (F, 3) float64
        Unit geometric normals (zero for degenerate triangles).
    """

    kind = "mesh"

    def __init__(self, vertices, faces, normals=None, uvs=None, smooth=False, colors=None, default_color=""):
        self.vertices = _array(vertices, "vertices", np.float64, ((None, 3),))
        faces_in = np.asarray(faces)
        if faces_in.size and faces_in.dtype.kind not in "iu":
            raise ValueError(f"mesh faces: expected integers, got {faces_in.dtype}")
        self.faces = _array(faces_in, "faces", np.int64, ((None, 3),))
        n_vert = len(self.vertices)
        n_face = len(self.faces)
        if n_face and (self.faces.min() < 0 or self.faces.max() >= n_vert):
            raise ValueError(f"mesh faces: vertex indices must lie in [0, {n_vert}), got "
                             f"[{self.faces.min()}, {self.faces.max()}]")
        self.normals = None if normals is None else _array(
            normals, "normals", np.float64, ((n_vert, 3), (n_face, 3, 3)))
        self.uvs = None if uvs is None else _array(uvs, "uvs", np.float64, ((n_vert, 2), (n_face, 3, 2)))
        self.colors = {str(name): _array(rgba, f"colors[{name!r}]", np.float64, ((n_face, 3, 4),))
                       for name, rgba in (colors or {}).items()}
        if not isinstance(default_color, str) or (default_color and default_color not in self.colors):
            raise ValueError(f"mesh default_color: expected '' or one of the colour attributes "
                             f"{sorted(self.colors)}, got {default_color!r}")
        self.default_color = default_color
        if not isinstance(smooth, (bool, np.bool_)):
            raise ValueError(f"mesh smooth: expected True or False, got {smooth!r}")
        self.smooth = bool(smooth)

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

    # -- surface data of hits (phase 2) ----------------------------------------------

    def corner_normals(self) -> NDArray | None:
        """(F, 3, 3) normals at the triangles' corners, or None for flat shading."""
        if self._corner_normals is None:
            if self.normals is not None:
                if self.normals.ndim == 3:
                    self._corner_normals = self.normals
                else:
                    self._corner_normals = np.take(self.normals, self.faces, axis=0)
            elif self.smooth:
                # Area-weighted vertex normals: sum of the faces' raw cross products
                raw = cross(self._P1 - self._P0, self._P2 - self._P0)
                flat = self.faces.reshape(-1)
                vn = np.stack(
                    [np.bincount(flat, np.repeat(raw[:, k], 3), len(self.vertices)) for k in range(3)],
                    axis=-1,
                )
                self._corner_normals = np.take(normalize(vn), self.faces, axis=0)
        return self._corner_normals

    def shading_normals(self, prim: NDArray, uv: NDArray) -> NDArray:
        """(H, 3) unit shading normals at barycentric ``uv`` (H, 2) of triangles ``prim`` (H,).

        Interpolated corner normals, normalised; the geometric normal where there
        are none (flat mesh) or where they cancel out.
        """
        geometric = np.take(self.face_normals, prim, axis=0)
        corners = self.corner_normals()
        if corners is None or len(prim) == 0:
            return geometric
        n = normalize(interpolate_corners(corners, prim, uv))
        return np.where((dot(n, n) > 0)[:, None], n, geometric)

    def color(self, name: str) -> NDArray | None:
        """(F, 3, 4) the corner colours a Color Attribute node named ``name`` reads
        (an empty name: :attr:`default_color`, else the first), or None if the mesh has none such."""
        if not name:
            name = self.default_color or next(iter(self.colors), "")
        return self.colors.get(name)

    def interpolate_uv(self, prim: NDArray, uv: NDArray) -> NDArray:
        """(H, 2) texture coordinates at barycentric ``uv`` (H, 2) of triangles ``prim`` (H,).

        Without ``uvs`` every triangle's corners get ``(0, 0), (1, 0), (0, 1)``,
        so the result is ``uv`` itself. ``prim = -1`` gives zeros.
        """
        prim = np.asarray(prim, dtype=np.int64)
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        if self.uvs is None:
            return np.where((prim >= 0)[:, None], uv, 0.0)
        corners = self.uvs if self.uvs.ndim == 3 else np.take(self.uvs, self.faces, axis=0)
        return interpolate_corners(corners, prim, uv)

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

    # -- constructors ----------------------------------------------------------------

    @classmethod
    def icosphere(cls, subdivisions: int = 2, radius: float = 1.0, center=(0.0, 0.0, 0.0), smooth=False) -> "Mesh":
        """Blender's icosphere: an icosahedron, each level splitting every triangle in four.

        As Blender's ``subdivisions``, 1 is the icosahedron itself (20 faces) and
        each further level multiplies the faces by 4: ``F = 20·4^(subdivisions-1)``,
        ``V = 10·4^(subdivisions-1) + 2``. New vertices are edge midpoints pushed
        onto the sphere. One pole at ``+z`` as Blender's.

        Parameters
        ----------
        subdivisions : int >= 1
        radius : float > 0
        center : (3,) float
        smooth : bool
        """
        if int(subdivisions) != subdivisions or subdivisions < 1:
            raise ValueError(f"icosphere subdivisions: expected an integer >= 1, got {subdivisions!r}")
        number(radius, "icosphere radius", positive=True)
        # The icosahedron: poles and two rings of five at z = ±1/√5
        ring = 2 / np.sqrt(5)
        k = np.arange(5)
        low = np.radians(-36.0 - 72.0 * k)
        high = np.radians(-72.0 - 72.0 * k)
        verts = np.concatenate(
            (
                [[0.0, 0.0, -1.0]],
                np.stack((ring * np.cos(low), ring * np.sin(low), np.full(5, -1 / np.sqrt(5))), axis=-1),
                np.stack((ring * np.cos(high), ring * np.sin(high), np.full(5, 1 / np.sqrt(5))), axis=-1),
                [[0.0, 0.0, 1.0]],
            )
        )
        b = 1 + k  # lower ring 1..5
        h = 6 + k  # upper ring 6..10; high[k] lies between low[k] and low[k+1]
        b1 = 1 + (k + 1) % 5
        h_prev = 6 + (k - 1) % 5
        faces = np.concatenate(
            (
                np.stack((np.zeros(5, int), b, b1), axis=-1),
                np.stack((b, h, b1), axis=-1),
                np.stack((b, h_prev, h), axis=-1),
                np.stack((np.full(5, 11), h, h_prev), axis=-1),
            )
        )
        faces = _orient_outward(verts, faces, np.zeros(3))
        # Each level: one midpoint per unique edge, four triangles per triangle
        for _ in range(int(subdivisions) - 1):
            edges = np.sort(faces[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
            unique, inverse = np.unique(edges, axis=0, return_inverse=True)
            mid = normalize(verts[unique[:, 0]] + verts[unique[:, 1]])
            m = (len(verts) + inverse.reshape(-1)).reshape(-1, 3)  # midpoints of edges 01, 12, 20
            a, b_, c = faces[:, 0], faces[:, 1], faces[:, 2]
            ab, bc, ca = m[:, 0], m[:, 1], m[:, 2]
            faces = np.concatenate(
                (
                    np.stack((a, ab, ca), axis=-1),
                    np.stack((ab, b_, bc), axis=-1),
                    np.stack((ca, bc, c), axis=-1),
                    np.stack((ab, bc, ca), axis=-1),
                )
            )
            verts = np.concatenate((verts, mid))
        normals = verts.copy() if smooth else None
        return cls(verts * radius + np.asarray(center, dtype=np.float64), faces, normals=normals, smooth=smooth)

    @classmethod
    def uv_sphere(cls, segments: int = 32, rings: int = 16, radius: float = 1.0, center=(0.0, 0.0, 0.0),
                  smooth=False) -> "Mesh":
        """Blender's UV sphere: ``segments`` around ``z``, ``rings`` from pole to pole.

        Triangles fan out of the two poles; the quads between rings are split
        in two. ``F = 2·segments·(rings - 1)``, ``V = segments·(rings - 1) + 2``.
        Corner UVs: ``u`` around (0 to 1 from +x), ``v`` from the bottom (0) to the top (1).

        Parameters
        ----------
        segments : int >= 3
        rings : int >= 3
        radius : float > 0
        center : (3,) float
        smooth : bool
        """
        for name, value in (("segments", segments), ("rings", rings)):
            if int(value) != value or value < 3:
                raise ValueError(f"uv_sphere {name}: expected an integer >= 3, got {value!r}")
        number(radius, "uv_sphere radius", positive=True)
        segments, rings = int(segments), int(rings)
        # Vertices: top pole, rings - 1 rings of `segments`, bottom pole
        theta = np.pi * np.arange(1, rings) / rings  # polar angle of each ring
        phi = 2 * np.pi * np.arange(segments) / segments
        th, ph = np.meshgrid(theta, phi, indexing="ij")
        ring_verts = np.stack((np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)), axis=-1)
        verts = np.concatenate(([[0.0, 0.0, 1.0]], ring_verts.reshape(-1, 3), [[0.0, 0.0, -1.0]]))
        bottom = len(verts) - 1
        j = np.arange(segments)
        j1 = (j + 1) % segments

        def vid(i, jj):
            return 1 + i * segments + jj

        # Faces and corner UVs (u at the seam is 1, not 0)
        fan_top = np.stack((np.zeros(segments, int), vid(0, j), vid(0, j1)), axis=-1)
        fan_bottom = np.stack((np.full(segments, bottom), vid(rings - 2, j1), vid(rings - 2, j)), axis=-1)
        i = np.arange(rings - 2)[:, None]
        quad_a = np.stack(np.broadcast_arrays(vid(i, j), vid(i + 1, j), vid(i + 1, j1)), axis=-1).reshape(-1, 3)
        quad_b = np.stack(np.broadcast_arrays(vid(i, j), vid(i + 1, j1), vid(i, j1)), axis=-1).reshape(-1, 3)
        faces = np.concatenate((fan_top, quad_a, quad_b, fan_bottom))

        def uv_of(i_ring, jj):  # i_ring: -1 top pole ... rings - 1 bottom pole
            return np.stack(np.broadcast_arrays(jj / segments, 1.0 - (i_ring + 1) / rings), axis=-1)

        jm = j + 0.5
        uvs = np.concatenate(
            (
                np.stack((uv_of(-1, jm), uv_of(0, j), uv_of(0, j + 1)), axis=1),
                np.stack(
                    (uv_of(i, j), uv_of(i + 1, j), uv_of(i + 1, j + 1)), axis=-2
                ).reshape(-1, 3, 2),
                np.stack((uv_of(i, j), uv_of(i + 1, j + 1), uv_of(i, j + 1)), axis=-2).reshape(-1, 3, 2),
                np.stack((uv_of(rings - 1, jm), uv_of(rings - 2, j + 1), uv_of(rings - 2, j)), axis=1),
            )
        )
        oriented = _orient_outward(verts, faces, np.zeros(3))
        flipped = (oriented != faces).any(axis=1)
        uvs[flipped] = uvs[flipped][:, ::-1]
        normals = verts.copy() if smooth else None
        return cls(verts * radius + np.asarray(center, dtype=np.float64), oriented, normals=normals,
                   uvs=uvs, smooth=smooth)

    @classmethod
    def grid_plane(cls, x_segments: int = 1, y_segments: int = 1, size: float = 2.0,
                   center=(0.0, 0.0, 0.0)) -> "Mesh":
        """Blender's grid: a ``size × size`` square in the ``z = 0`` plane, facing +z.

        ``x_segments × y_segments`` quads, each split in two triangles; vertex
        normals ``+z`` and vertex UVs spanning ``[0, 1]²`` (``u`` along x, ``v`` along y).

        Parameters
        ----------
        x_segments, y_segments : int >= 1
        size : float > 0
        center : (3,) float
        """
        for name, value in (("x_segments", x_segments), ("y_segments", y_segments)):
            if int(value) != value or value < 1:
                raise ValueError(f"grid_plane {name}: expected an integer >= 1, got {value!r}")
        number(size, "grid_plane size", positive=True)
        nx, ny = int(x_segments), int(y_segments)
        # Vertex lattice, row-major in y then x
        gu, gv = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1), indexing="xy")
        uvs = np.stack((gu.ravel(), gv.ravel()), axis=-1)
        verts = np.concatenate(((uvs - 0.5) * size, np.zeros((len(uvs), 1))), axis=1)
        verts = verts + np.asarray(center, dtype=np.float64)
        # Two counter-clockwise triangles per quad
        i, j = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
        v00 = (i * (nx + 1) + j).ravel()
        v10 = v00 + 1
        v01 = v00 + nx + 1
        v11 = v01 + 1
        faces = np.concatenate((np.stack((v00, v10, v11), axis=-1), np.stack((v00, v11, v01), axis=-1)))
        normals = np.broadcast_to([0.0, 0.0, 1.0], verts.shape)
        return cls(verts, faces, normals=normals, uvs=uvs)

    @classmethod
    def cube(cls, size: float = 2.0, center=(0.0, 0.0, 0.0)) -> "Mesh":
        """Blender's cube: an axis-aligned cube of edge ``size``, 8 shared vertices,
        12 outward-wound triangles.

        Parameters
        ----------
        size : float > 0
        center : (3,) float
        """
        number(size, "cube size", positive=True)
        # Corners: bit k of the index chooses the high side along axis k
        idx = np.arange(8)
        verts = (np.stack(((idx >> 0) & 1, (idx >> 1) & 1, (idx >> 2) & 1), axis=-1) - 0.5) * size
        verts = verts + np.asarray(center, dtype=np.float64)
        quads = np.array(
            [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
        )
        faces = np.concatenate((quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]))
        faces = _orient_outward(verts, faces, np.asarray(center, dtype=np.float64))
        return cls(verts, faces)


def _orient_outward(verts: NDArray, faces: NDArray, center: NDArray) -> NDArray:
    """Faces of a star-shaped solid around ``center`` with their winding made outward."""
    P0, P1, P2 = (verts[faces[:, k]] for k in range(3))
    outward = dot(cross(P1 - P0, P2 - P0), (P0 + P1 + P2) / 3 - center) >= 0
    return np.where(outward[:, None], faces, faces[:, ::-1])
