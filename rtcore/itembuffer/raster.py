"""Candidate (pixel, triangle) pairs of the item buffer, conservative by construction.

Each triangle is tested only against the pixels of its screen window (its screen bounds,
clipped at the near plane first), windows grouped in size classes so that a class's pairs
are one broadcast of ``(offsets, 1)`` against ``(1, triangles)``: the triangle axis last.
A pair is a *candidate* when the pixel's line may cross the triangle: its three per-eye edge
functions (:mod:`rtcore.itembuffer.screen`) share one sign up to a margin that bounds the
rounding of this arithmetic and of the triangle tests that will re-test it
(:mod:`rtcore.itembuffer.exact`). A pair is *sure* when the signs agree by more than the
margin, the ray is far from grazing and the depth is well inside the clip range: then the
selected triangle test hits it for certain, and its depth's upper bound caps the pixel
(``zcut``): a candidate whose least possible depth lies beyond a pixel's cap can never be its
nearest hit and is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from .items import MeshBatch
from .screen import Screen, max3, min3

EPS = np.finfo(np.float64).eps
_QUIET = dict(divide="ignore", invalid="ignore", over="ignore", under="ignore")


@dataclass
class Setup:
    """Per-triangle numbers of one chunk of triangles (each array (T,) or (3, T)).

    ``F0, Fx, Fy`` (3, T): the three edge functions at the window's first pixel and their
    steps per pixel; ``m``: the sign margin; ``x0, y0, wx, wy``: the window; ``item``: the
    triangle's item number in its batch; ``zmin``: a lower bound of its depth; the depth terms
    ``NA`` (perspective) or ``Z0, Zx, Zy`` (orthographic), ``rho`` (relative, perspective) or
    ``zerr`` (absolute, orthographic) their rounding; ``steep``: least ``|s|`` of a sure pair;
    ``oriented``: the edge functions are signed so that a pixel whose ray can hit the triangle
    has all three at least ``-m`` (else, where the orientation is not certain, either sign).
    """

    F0: NDArray
    Fx: NDArray
    Fy: NDArray
    m: NDArray
    x0: NDArray
    y0: NDArray
    wx: NDArray
    wy: NDArray
    item: NDArray
    zmin: NDArray
    depth: tuple
    steep: NDArray
    oriented: NDArray

    def take(self, sel: NDArray) -> "Setup":
        cut = lambda a: a[..., sel]  # noqa: E731
        return Setup(cut(self.F0), cut(self.Fx), cut(self.Fy), cut(self.m), cut(self.x0), cut(self.y0),
                     cut(self.wx), cut(self.wy), cut(self.item), cut(self.zmin),
                     tuple(cut(a) for a in self.depth), cut(self.steep), cut(self.oriented))


@dataclass
class Pairs:
    """Candidate pairs gathered over a frame: pixel (flat, ``y·W + x``), batch, item, least depth."""

    pix: list
    batch: list
    item: list
    lower: list

    def arrays(self):
        if not self.pix:
            z = np.zeros(0, dtype=np.int64)
            return z, z, z, np.zeros(0)
        return tuple(np.concatenate(part) for part in (self.pix, self.batch, self.item, self.lower))


def camera_from_object(screen: Screen, batch: MeshBatch, members: slice) -> NDArray:
    """(G, 3, 4) the members' matrices from the mesh's space to camera coordinates."""
    W = batch.world_from_object[members]
    F = screen.frame
    out = np.empty_like(W)
    out[:, :, :3] = np.einsum("ij,gjk->gik", F[:, :3], W[:, :, :3])
    out[:, :, 3] = np.einsum("ij,gj->gi", F[:, :3], W[:, :, 3]) + F[:, 3]
    return out


def member_scales(screen: Screen, batch: MeshBatch, members: slice) -> tuple[NDArray, NDArray]:
    """``(K, scale)`` (G,) of the members: the rounding factor of each member's condition and the
    world size of its points and of the eye (the rounding bounds' ``K·eps·(R + scale)``)."""
    W = batch.world_from_object[members]
    world_r = np.sqrt((W[:, :, :3] ** 2).sum(axis=(1, 2))) * batch.radius + np.sqrt((W[:, :, 3] ** 2).sum(axis=1))
    K = 4096.0 * np.maximum(1.0, batch.condition[members])
    return K, world_r + float(np.sqrt(screen.camera.Loc @ screen.camera.Loc))


#: The eight corners of a box as choices of (lo, hi) per axis.
_CORNERS = np.array([[(k >> a) & 1 for a in range(3)] for k in range(8)], dtype=bool)


def cluster_windows(screen: Screen, batch: MeshBatch, members: slice, clusters) -> tuple:
    """Screen windows and least depths of every (member, cluster) of ``batch``'s ``members``:
    ``(x0, x1, y0, y1, zmin)``, each (G·C,), member-major. Each window holds the window
    :func:`visible` gives any triangle of the cluster, and ``zmin`` is at most any of their
    ``zmin`` (the box's corners bound them, with the rounding of both ways of reaching them);
    a box reaching in front of the near plane gets the whole region (NaN boxes too)."""
    M = camera_from_object(screen, batch, members)
    K, scale = member_scales(screen, batch, members)
    n = len(clusters)
    corners = np.where(_CORNERS[:, None, :], clusters.hi[None], clusters.lo[None])  # (8, C, 3)
    # Corners in camera coordinates, (8 corners, 3 coordinates, G·C)
    P = (np.einsum("gij,kcj->kigc", M[:, :, :3], corners) + M[:, :, 3].T[None, :, :, None]).reshape(8, 3, -1)
    K, scale = np.repeat(K, n), np.repeat(scale, n)
    with np.errstate(**_QUIET):
        R = np.sqrt((P * P).sum(axis=1)).max(axis=0)
        slack = (K * 1.01 + 16.0) * EPS * (R + scale)
        d_lo, d_hi = P[:, 2].min(axis=0), P[:, 2].max(axis=0)
        if screen.orthographic:
            b, c, plane_slack = P[:, 0], P[:, 1], slack
        else:
            b, c = screen.w * P[:, 0] / P[:, 2], screen.w * P[:, 1] / P[:, 2]
            plane_slack = slack * (screen.w + screen.q_max()) / np.maximum(d_lo, screen.near)
        x0, x1, y0, y1 = screen.pixel_window(b.min(axis=0), b.max(axis=0), c.min(axis=0), c.max(axis=0), plane_slack)
    rx0, ry0, rx1, ry1 = screen.region
    # A pixel more each way; the whole region where the box reaches the near plane (or is NaN)
    everywhere = ~(d_lo >= screen.near) if not screen.orthographic else ~np.isfinite(d_lo + b.sum(0) + c.sum(0))
    x0 = np.where(everywhere, rx0, np.maximum(x0 - 1, rx0))
    x1 = np.where(everywhere, rx1, np.minimum(x1 + 1, rx1))
    y0 = np.where(everywhere, ry0, np.maximum(y0 - 1, ry0))
    y1 = np.where(everywhere, ry1, np.minimum(y1 + 1, ry1))
    gone = (d_hi < screen.near) | (d_lo > screen.far * (1 + 1e-6))
    x1 = np.where(gone | (x1 <= x0) | (y1 <= y0), x0, x1)
    return x0, x1, y0, y1, d_lo - slack


@dataclass
class Projected:
    """A chunk of members' vertices as the camera sees them, read by every triangle's window.

    Attributes
    ----------
    columns : (3, G·V) float64
        The vertices' camera coordinates (:func:`camera_from_object`'s), member-major, one row a coordinate.
    windows : (G·V,) int64
        Per vertex, four int16 packed: the pixel range ``x0, x1, y0, y1`` of its projection
        widened by its member's slack (a triangle's window is the least ``x0, y0`` and the
        largest ``x1, y1`` of its corners); ``x0 = NO_WINDOW`` for a vertex in front of the near
        plane (perspective), or not finite: its triangles take the per-triangle path.
    depth : (G·V,) float64
        The vertices' depths ``d``.
    slack : (G,) float64
        Each member's rounding bound ``K·eps·(R + scale)`` (``R`` its largest vertex norm).
    """

    columns: NDArray
    windows: NDArray
    depth: NDArray
    slack: NDArray


#: The ``x0`` of a vertex whose triangles' windows are found triangle by triangle.
NO_WINDOW = np.iinfo(np.int16).min


def project(screen: Screen, batch: MeshBatch, members: slice) -> Projected:
    """The :class:`Projected` vertices of ``batch``'s ``members``.

    A vertex's window uses its member's largest slack and least depth, so a triangle's window
    (the bounds of its corners' windows) holds the window :meth:`Screen.triangle_windows` gives it
    (monotone rounding: the bounds of the corners' ranges are the ranges of their bounds)."""
    M = camera_from_object(screen, batch, members)
    V = batch.mesh.vertices
    # Camera coordinates, (3, G·V): one matrix product per member chunk
    columns = np.ascontiguousarray((np.matmul(M[:, :, :3], V.T) + M[:, :, 3, None]).transpose(1, 0, 2)).reshape(3, -1)
    K, scale = member_scales(screen, batch, members)
    G = len(K)
    rx0, ry0, rx1, ry1 = screen.region
    with np.errstate(**_QUIET):
        r, u, d = columns
        R = np.sqrt(r * r + u * u + d * d).reshape(G, -1)
        ok = np.isfinite(R) if screen.orthographic else np.isfinite(R) & (d.reshape(G, -1) >= screen.near)
        slack = K * EPS * (np.where(ok, R, 0.0).max(axis=1, initial=0.0) + scale)
        if screen.orthographic:
            b, c, plane_slack = r.reshape(G, -1), u.reshape(G, -1), slack
        else:
            b, c = (screen.w * r / d).reshape(G, -1), (screen.w * u / d).reshape(G, -1)
            d_floor = np.maximum(np.where(ok, d.reshape(G, -1), np.inf).min(axis=1, initial=np.inf), screen.near)
            plane_slack = slack * (screen.w + screen.q_max()) / d_floor
        # Screen.pixel_window's arithmetic, a vertex's b and c both its bounds (finite where ok)
        b0, db, c0, dc = screen.steps()
        sx, sy = 1e-3 + plane_slack[:, None] / abs(db), 1e-3 + plane_slack[:, None] / abs(dc)
        bx, cy = (b - b0) / db, (c - c0) / dc
        window = (np.ceil(bx - sx), np.floor(bx + sx) + 1, np.ceil(cy - sy), np.floor(cy + sy) + 1)
        # (a projection or slack that overflowed: the triangle's own window, as any odd corner)
        ok &= np.isfinite(bx) & np.isfinite(cy) & np.isfinite(sx) & np.isfinite(sy)
    packed = np.empty((len(d), 4), dtype=np.int16)
    for k, (lo, hi) in enumerate(((rx0, rx1), (rx0, rx1), (ry0, ry1), (ry0, ry1))):  # (the four bounds)
        packed[:, k] = np.where(ok, np.clip(window[k], lo, hi), lo).ravel()
    packed[~ok.ravel() | (max(rx1, ry1) > np.iinfo(np.int16).max), 0] = NO_WINDOW
    return Projected(columns, packed.view(np.int64).ravel(), d, slack)


def visible(screen: Screen, batch: MeshBatch, members: slice, cam: Projected, g: NDArray, at: NDArray,
            clusters, levels: list[NDArray] | None = None):
    """The triangles ``clusters.faces[at]`` (T,) of members ``g`` (T,) (positions in ``members``,
    whose vertices ``cam`` are from :func:`project`) whose windows hold a pixel, but for those
    whose window lies wholly behind the sure depths of the max-depth pyramid ``levels`` (all
    their pairs would be dropped): ``(P (3, 3, T'), item, x0, x1, y0, y1, K, scale)`` (see
    :class:`Setup`), or None."""
    n_faces, n_vertices = len(batch.mesh.faces), len(batch.mesh.vertices)
    vertex = np.stack([np.take(clusters.corners[c], at) for c in range(3)])
    if len(cam.slack) > 1:
        vertex = vertex + (g * n_vertices)[None]
    # Windows: the bounds of the corners' windows (three gathers of four int16; int16 until kept)
    corner = np.take(cam.windows, vertex).view(np.int16).reshape(3, -1, 4)
    x0, x1 = min3(corner[..., 0]), max3(corner[..., 1])
    y0, y1 = min3(corner[..., 2]), max3(corner[..., 3])
    # Depths: the least for the pyramid's culling, the range for the clip range
    zmin, gone = None, np.zeros(len(at), dtype=bool)
    if levels is not None or screen.orthographic or np.isfinite(screen.far):
        d = np.take(cam.depth, vertex)
        d_lo, d_hi = min3(d), max3(d)
        zmin = d_lo - cam.slack[g]
        gone = (d_hi < screen.near) | (d_lo > screen.far * (1 + 1e-6))
    K, scale = member_scales(screen, batch, members)
    columns = cam.columns
    # Triangles through the near plane or with a corner not finite: their own windows, clipped
    odd = np.flatnonzero(x0 == NO_WINDOW)
    if len(odd):
        x0, x1, y0, y1 = (a.astype(np.int64) for a in (x0, x1, y0, y1))
        P = np.stack([np.stack([np.take(columns[k], vertex[c, odd]) for k in range(3)]) for c in range(3)])
        Ko, scale_o = K[g[odd]], scale[g[odd]]
        with np.errstate(**_QUIET):
            R = max3(np.stack([_norm(P[k]) for k in range(3)]))
            x0[odd], x1[odd], y0[odd], y1[odd] = screen.triangle_windows(P, Ko * EPS * (R + scale_o))
            if zmin is not None:
                zmin[odd] = min3(P[:, 2]) - Ko * EPS * (R + scale_o)
        gone[odd] = False  # (triangle_windows empties those wholly out of the clip range)
    seen = np.flatnonzero((x1 > x0) & (y1 > y0) & ~gone)
    if levels is not None and len(seen):
        seen = seen[~(window_max(levels, x0[seen], x1[seen], y0[seen], y1[seen]) < zmin[seen])]
    if not len(seen):
        return None
    # In the order of their size classes (as if oriented: most are), for add_pairs
    seen = seen[np.argsort(_size_key(x1[seen] - x0[seen], y1[seen] - y0[seen], np.ones(len(seen), bool)),
                           kind="stable")]
    # Corners in camera coordinates of the triangles kept, (3 corners, 3 coordinates, T'), the triangle axis last
    vertex = vertex[:, seen]
    P = np.stack([np.stack([np.take(columns[k], vertex[c]) for k in range(3)]) for c in range(3)])
    g = g[seen]
    item = (members.start + g) * n_faces + clusters.faces[at[seen]]
    x0, x1, y0, y1 = (a[seen].astype(np.int64) for a in (x0, x1, y0, y1))
    return P, item, x0, x1, y0, y1, K[g], scale[g]


def setup(screen: Screen, triangles) -> Setup:
    """The :class:`Setup` of ``triangles`` (from :func:`visible`)."""
    P, item, x0, x1, y0, y1, K, scale = triangles
    return _coefficients(screen, P, item, x0, x1, y0, y1, K, scale)


def max_pyramid(screen: Screen, zcut: NDArray) -> "Pyramid":
    """Levels of maxima of ``zcut`` (H·W,) over 2^L x 2^L pixel cells (beyond the image: -inf),
    level 0 a copy of ``zcut`` as it was (``zcut`` only decreases: its maxima stay upper bounds)."""
    cam = screen.camera
    levels = [zcut.reshape(cam.height, cam.width)]
    while levels[-1].shape[0] > 1 or levels[-1].shape[1] > 1:
        z = levels[-1]
        h, w = z.shape
        if h % 2 or w % 2:
            padded = np.full((h + h % 2, w + w % 2), -np.inf)
            padded[:h, :w] = z
            z = padded
        # Maxima of the four pixels of each cell, from strided views (faster than a reduction)
        levels.append(np.maximum(np.maximum(z[0::2, 0::2], z[1::2, 0::2]), np.maximum(z[0::2, 1::2], z[1::2, 1::2])))
    return Pyramid(levels)


def window_max(levels: list[NDArray], x0, x1, y0, y1) -> NDArray:
    """(T,) an upper bound of the pyramid's level 0 over each window: the level whose cells are
    as large as the window, at most 2 x 2 of its cells (four gathers from the levels laid end
    to end)."""
    size = np.maximum(x1 - x0, y1 - y0)
    level = np.minimum(_looked_up(_CEIL_LOG2, ceil_log2, size), len(levels) - 1).astype(np.int64)
    flat, start, rows, cols = _laid_end_to_end(levels)
    first, h, w = start[level], rows[level], cols[level]
    xa, xb = np.minimum(x0 >> level, w - 1), np.minimum((x1 - 1) >> level, w - 1)
    ya, yb = np.minimum(y0 >> level, h - 1) * w + first, np.minimum((y1 - 1) >> level, h - 1) * w + first
    return np.maximum(np.maximum(np.take(flat, ya + xa), np.take(flat, ya + xb)),
                      np.maximum(np.take(flat, yb + xa), np.take(flat, yb + xb)))


class Pyramid(list):
    """The levels of :func:`max_pyramid` (a list of (h, w) arrays), also laid end to end:
    ``flat`` (every level ravelled, one after another), each level's ``start`` in it and its
    ``rows`` and ``cols`` (each (L,) int64), for :func:`window_max`'s four gathers."""

    def __init__(self, levels: list[NDArray]):
        shapes = np.array([z.shape for z in levels], dtype=np.int64).reshape(-1, 2)
        self.rows, self.cols = shapes[:, 0], shapes[:, 1]
        self.start = np.r_[0, np.cumsum(self.rows * self.cols)[:-1]].astype(np.int64)
        self.flat = np.concatenate([z.ravel() for z in levels])
        super().__init__(self.flat[a:a + h * w].reshape(h, w) for a, h, w in zip(self.start, self.rows, self.cols))


def _laid_end_to_end(levels: list[NDArray]):
    """``(flat, start, rows, cols)`` of ``levels`` (a :class:`Pyramid`, or any list of levels)."""
    pyramid = levels if isinstance(levels, Pyramid) else Pyramid(levels)
    return pyramid.flat, pyramid.start, pyramid.rows, pyramid.cols


def _coefficients(screen, P, item, x0, x1, y0, y1, K, scale) -> Setup:
    """Edge functions, margins and depth terms of triangles ``P`` (3, 3, T) (see :func:`setup`)."""
    b0, db, c0, dc = screen.steps()
    w = screen.w
    with np.errstate(**_QUIET):
        # Homogeneous corners: (r, u, d) seen from the eye, or (r, u, 1) along Dir
        H = P
        if screen.orthographic:
            H = P.copy()
            H[:, 2] = 1.0
        n = np.stack([_cross(H[i], H[j]) for i, j in ((1, 2), (2, 0), (0, 1))])  # (3 edges, 3, T)
        # Orientation: a ray's line through the triangle, forwards, has every edge function of
        # the sign of det(H) (the hit is a positive mix of the corners); signed by it where
        # its rounding cannot flip it and the margins are finite, else tested with either sign
        det = n[0, 0] * H[0, 0] + n[0, 1] * H[0, 1] + n[0, 2] * H[0, 2]
        sign = np.where(det < 0, -1.0, 1.0)
        n *= sign
        bx = b0 + db * x0
        cy = c0 + dc * y0
        F0 = n[:, 0] * bx + n[:, 1] * cy + n[:, 2] * w
        Fx, Fy = n[:, 0] * db, n[:, 1] * dc
        # Sign margin: rounding of the edge functions here and of the triangle tests
        R = max3([_norm(H[k]) for k in range(3)])
        if screen.orthographic:
            L = max3([_norm(P[j] - P[i]) for i, j in ((0, 1), (1, 2), (2, 0))])
        else:  # (H is P: an edge is at most 2R long, a bound as good as its length for the margin)
            L = 2.0 * R
        qmax = screen.q_max()
        span = sum(np.abs(F0[i]) + np.abs(Fx[i]) * (x1 - x0) + np.abs(Fy[i]) * (y1 - y0) for i in range(3))
        m = K * EPS * (qmax * (3 * R * R + scale * L) + span)
        oriented = np.isfinite(m) & np.isfinite(det) & (np.abs(det) > 64.0 * EPS * R * R * R)
        # Depth: the plane N·(P - A) = 0 along the pixel's line
        N = _cross(P[1] - P[0], P[2] - P[0])
        Nlen = _norm(N)
        NA = N[0] * P[0, 0] + N[1] * P[0, 1] + N[2] * P[0, 2]
        zmin = min3(P[:, 2]) - K * EPS * (R + scale)  # (visible() culls by a lower one: its member's slack)
        if screen.orthographic:
            Z0 = (NA - N[0] * bx - N[1] * cy) / N[2]
            depth = (Z0, -N[0] * db / N[2], -N[1] * dc / N[2], K * EPS * (R + scale + qmax) * Nlen / np.abs(N[2]))
            steep = 1e-3 * Nlen
        else:
            depth = (w * NA * sign, K * EPS * (R + scale) * Nlen / np.abs(NA))  # (the sign of the sum)
            steep = 1e-3 * Nlen * qmax
    return Setup(F0, Fx, Fy, m, x0, y0, x1 - x0, y1 - y0, item, zmin, depth, steep, oriented)


def _norm(v: NDArray) -> NDArray:
    """(T,) lengths of vectors ``v`` (3, T)."""
    return np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _cross(a: NDArray, b: NDArray) -> NDArray:
    """(3, T) cross products of vectors ``a, b`` (3, T)."""
    return np.stack((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


def ceil_log2(n: NDArray) -> NDArray:
    """(T,) int64 ``ceil(log2(max(n, 1)))`` of window sizes ``n`` (T,) int: the slow twin of
    :func:`_ceil_log2` (the arithmetic on every size)."""
    return np.ceil(np.log2(np.maximum(n, 1))).astype(np.int64)


def size_rank(n: NDArray) -> NDArray:
    """(T,) int64 ranks of window sizes ``n`` (T,) int: the size itself up to 4, then 5 + log2 of
    the power of two above (the slow twin of :func:`_size_rank`)."""
    return np.where(n <= 4, n, 3 + ceil_log2(n))


#: Window sizes up to this (excluded) are looked up in tables (one gather instead of six passes
#: of float arithmetic a window); larger ones, possible only in regions wider than int16
#: windows allow, take the arithmetic.
_TABLE_SIZES = 1 << 15
_CEIL_LOG2 = ceil_log2(np.arange(_TABLE_SIZES)).astype(np.int16)
_SIZE_RANK = size_rank(np.arange(_TABLE_SIZES)).astype(np.int16)


def _looked_up(table: NDArray, twin, n: NDArray) -> NDArray:
    """``twin(n)`` read from ``table`` (:data:`_CEIL_LOG2` or :data:`_SIZE_RANK`, int16), the
    same numbers; ``twin`` itself where a size falls outside the table."""
    if len(n) and not (0 <= n.min() and n.max() < len(table)):
        return twin(n).astype(np.int16)
    return np.take(table, n)


def _size_key(wx: NDArray, wy: NDArray, oriented: NDArray) -> NDArray:
    """(T,) int16 keys of the size classes of windows ``wx × wy`` (T,) (see :func:`size_classes`):
    the oriented bit, then the ranks of :func:`size_rank` (ranks below 64: six bits each)."""
    key = _looked_up(_SIZE_RANK, size_rank, wx) * np.int16(64)
    key += _looked_up(_SIZE_RANK, size_rank, wy)
    key += oriented.astype(np.int16) << 12
    return key


def size_classes(s: Setup):
    """``(s sorted by class, [(columns, rows, oriented, start, stop), ...])``: the size classes,
    windows up to ``columns × rows`` (the size itself up to 4 pixels, powers of two beyond), the
    oriented triangles apart, each a slice of the sorted triangles (:func:`visible` gives them
    sorted by size: then, all oriented, ``s`` is already in order)."""
    def size(r):
        return r if r <= 4 else 1 << (r - 3)

    key = _size_key(s.wx, s.wy, s.oriented)
    if not (key[1:] >= key[:-1]).all():
        order = np.argsort(key, kind="stable")  # (int16: NumPy's stable sort is a radix sort)
        key, s = key[order], s.take(order)
    cuts = np.r_[0, np.flatnonzero(np.diff(key)) + 1, len(key)]
    classes = [(size((int(key[i]) >> 6) & 63), size(int(key[i]) & 63), bool(int(key[i]) >> 12), int(i), int(j))
               for i, j in zip(cuts[:-1], cuts[1:])]
    return s, classes


def add_pairs(screen: Screen, s: Setup, batch_id: int, zcut: NDArray, out: Pairs) -> None:
    """Find the candidate pairs of every triangle of ``s``, lower ``zcut`` (H·W,) by the sure
    ones, and append those not beyond ``zcut`` to ``out``."""
    budget = tolerances.ITEM_BUFFER_PAIRS_CHUNK
    s, classes = size_classes(s)
    with np.errstate(**_QUIET):
        for cols, rows, oriented, begin, end in classes:
            per_chunk = max(1, budget // (cols * rows))
            row_step = max(1, budget // cols)
            for start in range(begin, end, per_chunk):
                chunk = s.take(slice(start, min(start + per_chunk, end)))  # views
                for first in range(0, rows, row_step):
                    dy = np.arange(first, min(first + row_step, rows))[:, None]
                    kernel = _oriented_pairs if oriented else _two_sided_pairs
                    found = kernel(chunk, np.arange(cols)[:, None], dy, cols < 5 and rows < 5)
                    if found is not None:
                        _keep_pairs(screen, chunk, found, batch_id, zcut, out, oriented)


def _oriented_pairs(s: Setup, dx: NDArray, dy: NDArray, exact_size: bool):
    """Candidates of oriented triangles ``s`` (T) at window offsets ``dx`` (C, 1) and ``dy``
    (R, 1): ``(r, c, t, f)``, the candidates' offset rows, columns, triangles and the three edge
    functions there (each (P,)), or None; the rows are offsets in the window (``dy``'s values,
    not places in ``dy``: a big window comes a block of rows at a time). An edge function is
    the row part plus the column part, ``(F0 + Fy·dy) + Fx·dx``, one broadcast of (R, 1, T)
    and (1, C, T)."""
    rows = [s.F0[i] + s.Fy[i] * dy for i in range(3)]  # (R, T)
    cols = [s.Fx[i] * dx for i in range(3)]  # (C, T)
    # Least of the three edge functions, in two buffers: a candidate has it at least -m
    low = np.add(rows[0][:, None], cols[0][None])
    other = np.add(rows[1][:, None], cols[1][None])
    np.minimum(low, other, out=low)
    np.add(rows[2][:, None], cols[2][None], out=other)
    np.minimum(low, other, out=low)
    candidate = np.greater_equal(low, -s.m, out=np.empty(low.shape, dtype=bool))
    if not exact_size:  # offsets beyond the window's own size
        candidate &= (dx < s.wx)[None] & (dy < s.wy)[:, None]
    idx = np.flatnonzero(candidate)
    if not len(idx):
        return None
    # Offsets and triangles of the candidates, and their edge functions from flat gathers
    n = low.shape[2]
    r, ct = np.divmod(idx, low.shape[1] * n)
    c, t = np.divmod(ct, n)
    rt = r * n + t
    return r + dy[0, 0], c, t, [np.take(rows[i], rt) + np.take(cols[i], ct) for i in range(3)]


def _two_sided_pairs(s: Setup, dx: NDArray, dy: NDArray, exact_size: bool):
    """As :func:`_oriented_pairs` for triangles whose orientation is not certain: a candidate
    has one sign up to the margin, either (NaN: kept)."""
    f = [(s.F0[i] + s.Fy[i] * dy)[:, None] + (s.Fx[i] * dx)[None] for i in range(3)]  # (R, C, T)
    lo = np.minimum(np.minimum(f[0], f[1]), f[2])
    hi = np.maximum(np.maximum(f[0], f[1]), f[2])
    candidate = (dx < s.wx)[None] & (dy < s.wy)[:, None] & ~((lo < -s.m) & (hi > s.m))
    idx = np.flatnonzero(candidate)
    if not len(idx):
        return None
    r, rest = np.divmod(idx, lo.shape[1] * lo.shape[2])
    c, t = np.divmod(rest, lo.shape[2])
    return r + dy[0, 0], c, t, [f[i][r, c, t] for i in range(3)]


def _keep_pairs(screen: Screen, s: Setup, found, batch_id: int, zcut: NDArray, out: Pairs,
                oriented: bool = False) -> None:
    """Depths of the candidates ``found`` (from a kernel, offsets ``ddy, ddx``): lower ``zcut``
    by the sure ones and append those not beyond it to ``out``."""
    ddy, ddx, ti, f = found
    lo = np.minimum(np.minimum(f[0], f[1]), f[2])
    m = s.m[ti]
    if oriented:  # (every candidate has lo >= -m: all three below -m cannot be)
        sure = lo > m
    else:
        sure = (lo > m) | (np.maximum(np.maximum(f[0], f[1]), f[2]) < -m)
    total = f[0] + f[1] + f[2]
    # Depth along Dir of the plane's point on the pixel's line, and its rounding
    if screen.orthographic:
        Z0, Zx, Zy, zerr = s.depth
        z = Z0[ti] + Zx[ti] * ddx + Zy[ti] * ddy
        zerr = zerr[ti]
    else:
        wNA, rho = s.depth
        z = wNA[ti] / total
        zerr = np.abs(z) * (rho[ti] + 3.0 * m / np.abs(total))
    near = z - zerr
    lower = np.where(near >= s.zmin[ti], near, s.zmin[ti])  # NaN: the triangle's least depth
    start = 2.0 * screen.near
    sure &= (np.abs(total) >= s.steep[ti]) & (near > start * (1 + 1e-6) + 1e-5)
    sure &= (z + zerr < screen.far * (1 - 1e-6)) & (zerr < 1e-3 * np.abs(z))
    pix = (s.y0[ti] + ddy) * screen.camera.width + s.x0[ti] + ddx
    np.minimum.at(zcut, pix[sure], (z + zerr)[sure])
    keep = ~(lower > zcut[pix])
    out.pix.append(pix[keep])
    out.batch.append(np.full(int(keep.sum()), batch_id, dtype=np.int64))
    out.item.append(s.item[ti[keep]])
    out.lower.append(lower[keep])
