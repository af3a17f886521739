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


def camera_points(screen: Screen, batch: MeshBatch, members: slice) -> NDArray:
    """(G, V, 3) the mesh's vertices in camera coordinates, per member of ``members``."""
    M = camera_from_object(screen, batch, members)
    return np.einsum("gij,vj->gvi", M[:, :, :3], batch.mesh.vertices) + M[:, None, :, 3]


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


def visible(screen: Screen, batch: MeshBatch, members: slice, cam: NDArray, g: NDArray, at: NDArray, clusters):
    """The triangles ``clusters.faces[at]`` (T,) of members ``g`` (T,) (positions in ``members``,
    whose vertices ``cam`` are from :func:`camera_points`) whose windows hold a pixel: ``(P (3,
    3, T'), item, x0, x1, y0, y1, K, scale, zmin)`` (see :class:`Setup`), or None."""
    n_faces, n_vertices = len(batch.mesh.faces), len(batch.mesh.vertices)
    face = clusters.faces[at]
    # Corners in camera coordinates, (3 corners, 3 coordinates, T), the triangle axis last
    vertex = clusters.corners[:, at] + (g * n_vertices)[None]
    columns = cam.reshape(-1, 3).T
    P = np.stack([np.stack([np.take(columns[k], vertex[c]) for k in range(3)]) for c in range(3)])
    item = (members.start + g) * n_faces + face
    # Rounding scale: member's condition, the world size of its points and the eye's
    K, scale = member_scales(screen, batch, members)
    K, scale = K[g], scale[g]
    with np.errstate(**_QUIET):
        R = max3(np.stack([_norm(P[k]) for k in range(3)]))
        x0, x1, y0, y1 = screen.triangle_windows(P, K * EPS * (R + scale))
        zmin = min3(P[:, 2]) - K * EPS * (R + scale)
    seen = np.flatnonzero((x1 > x0) & (y1 > y0))
    if not len(seen):
        return None
    return P[..., seen], item[seen], x0[seen], x1[seen], y0[seen], y1[seen], K[seen], scale[seen], zmin[seen]


def culled(levels: list[NDArray], triangles):
    """``triangles`` (from :func:`visible`) but for those whose window lies wholly behind the
    sure depths of a max-depth pyramid (all their pairs would be dropped), or None."""
    P, item, x0, x1, y0, y1, K, scale, zmin = triangles
    live = np.flatnonzero(~(window_max(levels, x0, x1, y0, y1) < zmin))
    if not len(live):
        return None
    return P[..., live], item[live], x0[live], x1[live], y0[live], y1[live], K[live], scale[live], zmin[live]


def setup(screen: Screen, triangles) -> Setup:
    """The :class:`Setup` of ``triangles`` (from :func:`visible`)."""
    P, item, x0, x1, y0, y1, K, scale, zmin = triangles
    return _coefficients(screen, P, item, x0, x1, y0, y1, K, scale)


def max_pyramid(screen: Screen, zcut: NDArray) -> list[NDArray]:
    """Levels of maxima of ``zcut`` (H·W,) over 2^L x 2^L pixel cells (beyond the image: -inf)."""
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
    return levels


def window_max(levels: list[NDArray], x0, x1, y0, y1) -> NDArray:
    """(T,) an upper bound of the pyramid's level 0 over each window: the level whose cells are
    as large as the window, at most 2 x 2 of its cells."""
    size = np.maximum(x1 - x0, y1 - y0)
    level = np.minimum(np.ceil(np.log2(np.maximum(size, 1))).astype(np.int64), len(levels) - 1)
    out = np.full(len(x0), -np.inf)
    for L in np.unique(level):  # (loop over pyramid levels)
        at = np.flatnonzero(level == L)
        z = levels[L]
        for xs in (x0[at] >> L, (x1[at] - 1) >> L):
            for ys in (y0[at] >> L, (y1[at] - 1) >> L):
                out[at] = np.maximum(out[at], z[np.minimum(ys, z.shape[0] - 1), np.minimum(xs, z.shape[1] - 1)])
    return out


def _coefficients(screen, P, item, x0, x1, y0, y1, K, scale) -> Setup:
    """Edge functions, margins and depth terms of triangles ``P`` (3, 3, T) (see :func:`setup`)."""
    b0, db, c0, dc = screen.steps()
    w = screen.w
    with np.errstate(**_QUIET):
        # Homogeneous corners: (r, u, d) seen from the eye, or (r, u, 1) along Dir
        H = P.copy()
        if screen.orthographic:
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
        R = max3(np.stack([_norm(H[k]) for k in range(3)]))
        L = max3(np.stack([_norm(P[j] - P[i]) for i, j in ((0, 1), (1, 2), (2, 0))]))
        qmax = screen.q_max()
        span = sum(np.abs(F0[i]) + np.abs(Fx[i]) * (x1 - x0) + np.abs(Fy[i]) * (y1 - y0) for i in range(3))
        m = K * EPS * (qmax * (3 * R * R + scale * L) + span)
        oriented = np.isfinite(m) & np.isfinite(det) & (np.abs(det) > 64.0 * EPS * R * R * R)
        # Depth: the plane N·(P - A) = 0 along the pixel's line
        N = _cross(P[1] - P[0], P[2] - P[0])
        Nlen = _norm(N)
        NA = N[0] * P[0, 0] + N[1] * P[0, 1] + N[2] * P[0, 2]
        zmin = min3(P[:, 2]) - K * EPS * (R + scale)  # (as visible() found it)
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


def size_classes(s: Setup):
    """``(s sorted by class, [(columns, rows, oriented, start, stop), ...])``: the size classes,
    windows up to ``columns × rows`` (the size itself up to 4 pixels, powers of two beyond), the
    oriented triangles apart, each a slice of the sorted triangles."""
    def rounded(n):
        return np.where(n <= 4, n, 1 << np.ceil(np.log2(np.maximum(n, 1))).astype(np.int64))

    cols, rows = rounded(s.wx), rounded(s.wy)
    key = (s.oriented.astype(np.int64) << 42) + cols * (1 << 21) + rows
    order = np.argsort(key, kind="stable")
    key = key[order]
    cuts = np.r_[0, np.flatnonzero(np.diff(key)) + 1, len(key)]
    classes = [(int((key[i] >> 21) & ((1 << 21) - 1)), int(key[i] & ((1 << 21) - 1)), bool(key[i] >> 42), int(i), int(j))
               for i, j in zip(cuts[:-1], cuts[1:])]
    return s.take(order), classes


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
                        _keep_pairs(screen, chunk, found, batch_id, zcut, out)


def _oriented_pairs(s: Setup, dx: NDArray, dy: NDArray, exact_size: bool):
    """Candidates of oriented triangles ``s`` (T) at window offsets ``dx`` (C, 1) and ``dy``
    (R, 1): ``(r, c, t, f)``, the candidates' offset rows, columns, triangles and the three edge
    functions there (each (P,)), or None. An edge function is the row part plus the column
    part, ``(F0 + Fy·dy) + Fx·dx``, one broadcast of (R, 1, T) and (1, C, T)."""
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
    r, rest = np.divmod(idx, low.shape[1] * low.shape[2])
    c, t = np.divmod(rest, low.shape[2])
    return r, c, t, [rows[i][r, t] + cols[i][c, t] for i in range(3)]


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
    return r, c, t, [f[i][r, c, t] for i in range(3)]


def _keep_pairs(screen: Screen, s: Setup, found, batch_id: int, zcut: NDArray, out: Pairs) -> None:
    """Depths of the candidates ``found`` (from a kernel, offsets ``ddy, ddx``): lower ``zcut``
    by the sure ones and append those not beyond it to ``out``."""
    ddy, ddx, ti, f = found
    lo = np.minimum(np.minimum(f[0], f[1]), f[2])
    hi = np.maximum(np.maximum(f[0], f[1]), f[2])
    m = s.m[ti]
    sure = (lo > m) | (hi < -m)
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
