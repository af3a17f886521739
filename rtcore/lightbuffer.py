"""Shadow rays to a point or spot light through a light buffer (Haines and Greenberg 1986).

Around the light, a cube of six grids (the faces ``±x, ±y, ±z`` of the directions from the
light, gnomonic coordinates ``u, v`` in ``[-1, 1]``): each cell lists the triangles seen
through it, sorted by their least distance from the light. A shadow ray from a point towards
the light crosses only the cell of that point's direction (up to a margin that bounds how
far its segment strays from the line through the light), and only the triangles of the
cell nearer the light than its origin can block it. Cells are classified once: *empty*
(its rays are not blocked, no test), *covered* (a triangle nearer than the ray's origin covers
the whole cell: its rays test that one triangle first, and only those it lets through go
on) and *mixed* (every ray tests its cell's list).

Exact by contract: a ray is blocked when the selected triangle test (``options.triangle``,
``options.threshold``) hits one of its candidate pairs within ``(tmin, tmax)``, on the very
rays the traversal gives the mesh (:func:`rtcore.itembuffer.exact.tested`); the candidates
hold every triangle whose test could hit it. Objects other than meshes (analytic shapes,
curves, CSG) answer by their own ``occluded``. So :func:`occluded` is
:meth:`Scene.occluded <rtcore.scene.Scene.occluded>` ray for ray (``tests/test_light_buffer.py``).

``shadow_rays`` (:class:`rtcore.rays.TraceOptions`, ``--shadow-rays``): ``"light-buffer"``,
``"traverse"``, or ``"auto"`` (the light buffer when its estimated pairs per ray are few).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import tolerances
from .itembuffer import exact, items
from .rays import Rays, TraceOptions

EPS = np.finfo(np.float64).eps
_QUIET = dict(divide="ignore", invalid="ignore", over="ignore", under="ignore")
#: The cube's faces: (axis of z, sign, axis of u, axis of v).
FACES = [(a, s, (a + 1) % 3, (a + 2) % 3) for a in range(3) for s in (1.0, -1.0)]


@dataclass
class Buffer:
    """The light buffer of one light and one scene's mesh triangles.

    Attributes
    ----------
    n : int
        Cells along each side of a face (``6·n²`` cells).
    start : (6·n² + 1,) int64
        Where each cell's list begins in :attr:`tri` (and the end).
    tri : (E,) int64
        The lists: triangle numbers (into :attr:`batch`, :attr:`item`), each cell's by
        ascending :attr:`dmin`.
    dmin : (T,) float64
        Each triangle's least distance from the light (a lower bound).
    batch, item : (T,) int64
        Each triangle's mesh batch and item number in it (``member · faces + face``).
    cover : (6·n²,) int64
        A triangle covering the whole cell (-1: none); ``cover_far`` (6·n²,) its greatest
        distance from the light.
    margin : float
        The cells' widening in face units (the rays' strays from the light).
    near : float
        Triangles nearer the light than this are tested by every ray (``near_tri``).
    """

    n: int
    start: NDArray
    tri: NDArray
    dmin: NDArray
    batch: NDArray
    item: NDArray
    cover: NDArray
    cover_far: NDArray
    margin: float
    near: float
    near_tri: NDArray


#: What cast each light's shadow rays so far (for reports): choice -> count of calls.
CHOSEN = {"light-buffer": 0, "traverse": 0}


def shadowed(scene, rays: Rays, options: TraceOptions, light) -> NDArray:
    """(N,) bool: :meth:`Scene.occluded` of shadow ``rays`` towards ``light`` (a
    :class:`rtcore.scene.Light`), through the light buffer for a point or spot light when
    ``options.shadow_rays`` is ``"light-buffer"``, or ``"auto"`` and its estimated pairs per ray
    are at most :data:`rtcore.tolerances.LIGHT_BUFFER_MAX_PAIRS`; else by the traversal."""
    way = options.shadow_rays
    if getattr(light, "kind", None) not in ("point", "spot") or way == "traverse" or not len(rays):
        CHOSEN["traverse"] += 1
        return scene.occluded(rays, options)
    point = np.asarray(light.matrix, dtype=np.float64)[:3, 3]
    with np.errstate(**_QUIET):
        plan = Plan.of(scene, rays, point)
        if way == "auto" and plan.pairs_per_ray > tolerances.LIGHT_BUFFER_MAX_PAIRS:
            CHOSEN["traverse"] += 1
            return scene.occluded(rays, options)
        CHOSEN["light-buffer"] += 1
        return occluded(scene, rays, options, point, plan)


@dataclass
class Plan:
    """The light buffer of one query: its rays' lines, the buffer, and the work estimate."""

    batches: list
    others: list
    ids: NDArray
    delta: NDArray
    ahead: tuple
    buffer: Buffer | None
    pairs_per_ray: float

    @classmethod
    def of(cls, scene, rays: Rays, light_point: NDArray) -> "Plan":
        """Gather the items, measure the valid rays' lines and build the buffer (mesh triangles),
        or take the one kept from an earlier query of this scene and light (built for rays
        that strayed as far or farther: its margins hold for these)."""
        ids = np.flatnonzero(rays.valid)
        batches, others = items.gather(scene.objects)
        delta, ahead = _lines(rays, ids, light_point)
        if not len(ids) or not batches:
            return cls(batches, others, ids, delta, ahead, None, 0.0)
        buffer = _kept(scene, batches, light_point, float(delta.max()))
        cell, _ = ray_cells(rays, ids, light_point, buffer.n)
        per_ray = float((buffer.start[cell + 1] - buffer.start[cell]).mean() + len(buffer.near_tri))
        return cls(batches, others, ids, delta, ahead, buffer, per_ray)


#: Light buffers kept between queries: id(scene) -> (weak reference, {light point: (objects'
#: shapes, stray, buffer)}); a buffer is made for twice the stray its first rays needed.
_KEPT: dict = {}


def _kept(scene, batches, light_point: NDArray, stray: float) -> Buffer:
    """The buffer of ``scene``'s mesh triangles around ``light_point`` for rays straying up to
    ``stray``: kept from an earlier query when the objects' shapes are the same ones."""
    ref, per_light = _KEPT.get(id(scene), (None, None))
    if ref is None or ref() is not scene:
        per_light = {}
        _KEPT[id(scene)] = (weakref.ref(scene, lambda _, key=id(scene): _KEPT.pop(key, None)), per_light)
    shapes = tuple(id(o.shape) for o in scene.objects)
    key = tuple(float(x) for x in light_point)
    found = per_light.get(key)
    if found is None or found[0] != shapes or found[1] < stray:
        found = per_light[key] = (shapes, 2.0 * stray, build(batches, light_point, 2.0 * stray))
    return found[2]


def occluded(scene, rays: Rays, options: TraceOptions, light_point: NDArray, plan: Plan | None = None) -> NDArray:
    """(N,) bool: whether anything lies on each ray within ``(tmin, tmax)`` (as
    :meth:`Scene.occluded`), the mesh triangles through a light buffer around ``light_point`` (3,)
    (``plan``: made by :meth:`Plan.of` for these rays, or made here).

    Any rays are answered exactly; rays not aimed at the light (whose segments reach beyond it
    by more than the buffer's near distance) go to the traversal."""
    light_point = np.asarray(light_point, dtype=np.float64)
    with np.errstate(**_QUIET):
        plan = plan or Plan.of(scene, rays, light_point)
        blocked = np.zeros(len(rays), dtype=bool)
        for other in plan.others:
            ids = plan.ids[~blocked[plan.ids]]
            if len(ids):
                blocked[ids] = scene.objects[other.object].shape.occluded(rays.subset(ids), options)
        if plan.buffer is None:
            return blocked
        # Aimed: what lies beyond the line's nearest point to the light stays within `near` of it
        buffer, (s_near, s_end) = plan.buffer, plan.ahead
        reach = np.sqrt(np.maximum(buffer.near**2 - plan.delta**2, 0.0))
        aimed = ~blocked[plan.ids] & (s_near > 0) & (s_end - s_near <= 0.5 * reach)
        wild = plan.ids[~aimed & ~blocked[plan.ids]]
        if len(wild):
            blocked[wild] = scene.occluded(rays.subset(wild), options)
        for rows, pairs in _pair_rounds(buffer, rays, plan.ids[aimed], light_point, blocked):
            _test(plan.batches, buffer, rays, rows, pairs, options, blocked)
    return blocked


def _lines(rays: Rays, ids: NDArray, light_point: NDArray):
    """``(delta, (s_near, s_end))`` (R,) of rays ``ids``: each line's distance from the light (an
    upper bound), and the distances along it from the origin to its nearest point to the light
    and to the segment's end."""
    away = light_point - rays.origins[ids]
    D = rays.directions[ids]
    with np.errstate(**_QUIET):
        length = np.sqrt((D * D).sum(axis=1))
        cross = np.cross(away, D)
        size = np.sqrt((away * away).sum(axis=1))
        delta = np.sqrt((cross * cross).sum(axis=1)) / length * (1 + 1e-12) + 8 * EPS * size
        s_near = (away * D).sum(axis=1) / length
        s_end = rays.tmax[ids] * length
    return np.nan_to_num(delta, nan=np.inf), (s_near, s_end)


def build(batches, light_point: NDArray, stray: float) -> Buffer:
    """The light buffer of the triangles of ``batches`` (:func:`rtcore.itembuffer.items.gather`)
    around ``light_point`` (3,), for rays whose lines pass within ``stray`` of it."""
    Q, batch, item = _light_corners(batches, light_point)
    T = Q.shape[2]
    n = int(np.clip(2.0 * np.sqrt(T), 4, tolerances.LIGHT_BUFFER_MAX_CELLS))
    # Triangles nearer than `near` are left to every ray; the others' cells are widened by
    # how far (an angle) a ray's segment beyond `near` strays from its origin's direction
    dmin, dmax = _distances(Q)
    cell = 2.0 / n
    near = max(6.0 * stray / (0.25 * cell), 0.0)
    with np.errstate(**_QUIET):
        angle = np.arcsin(min(1.0, stray / near)) if near > 0 else 0.0
    margin = 3.5 * angle + 1e-9  # (the gnomonic coordinates' slope near a face: at most ~3.3)
    near_tri = np.flatnonzero(~(dmin >= near))
    far = np.flatnonzero(dmin >= near)
    cells, tris, cover, cover_far = _lists(Q, far, n, margin, dmin, dmax)
    order = np.lexsort((dmin[tris], cells))
    cells, tris = cells[order], tris[order]
    start = np.searchsorted(cells, np.arange(6 * n * n + 1))
    return Buffer(n, start, tris, dmin, batch, item, cover, cover_far, margin, near, near_tri)


def _light_corners(batches, light_point: NDArray):
    """Every triangle's corners relative to the light, (3 corners, 3, T), and its batch and item."""
    parts, batch_of, item_of = [], [], []
    for b, batch in enumerate(batches):
        mesh = batch.mesh
        world = np.einsum("gij,vj->gvi", batch.world_from_object[:, :, :3], mesh.vertices)
        world += batch.world_from_object[:, None, :, 3] - light_point
        g = len(batch.objects)
        corners = world[:, mesh.faces]  # (G, F, 3 corners, 3)
        parts.append(corners.reshape(-1, 3, 3).transpose(1, 2, 0))
        batch_of.append(np.full(g * len(mesh.faces), b, dtype=np.int64))
        item_of.append(np.arange(g * len(mesh.faces), dtype=np.int64))
    return np.concatenate(parts, axis=2), np.concatenate(batch_of), np.concatenate(item_of)


def _distances(Q: NDArray) -> tuple[NDArray, NDArray]:
    """``(dmin, dmax)`` (T,): bounds of the distances of triangles ``Q`` from the light (the
    distance to their boxes, less rounding; the farthest corner); NaN corners: 0 and inf."""
    lo, hi = Q.min(axis=0), Q.max(axis=0)  # (3, T)
    gap = np.maximum(np.maximum(lo, -hi), 0.0)
    with np.errstate(**_QUIET):
        size = np.sqrt((np.maximum(np.abs(lo), np.abs(hi)) ** 2).sum(axis=0))
        dmin = np.sqrt((gap * gap).sum(axis=0)) * (1 - 1e-9) - 1e-9 * size
        dmax = np.sqrt((Q * Q).sum(axis=1)).max(axis=0) * (1 + 1e-9)
        bad = ~np.isfinite(dmin + dmax)
        return np.where(bad, 0.0, np.maximum(dmin, 0.0)), np.where(bad, np.inf, dmax)


def _lists(Q: NDArray, tri: NDArray, n: int, margin: float, dmin: NDArray, dmax: NDArray):
    """(cell, triangle) entries of triangles ``tri`` on the six faces, and per cell a covering
    triangle (or -1) with its greatest distance."""
    cells, tris = [], []
    cover = np.full(6 * n * n, -1, dtype=np.int64)
    cover_far = np.full(6 * n * n, np.inf)
    P = Q[:, :, tri]
    for f, (a, s, bu, bv) in enumerate(FACES):  # (loop over the cube's six faces)
        z = s * P[:, a]  # (3, T)
        front = (z > 0).all(axis=0)
        u, v = P[:, bu] / z, P[:, bv] / z
        u_lo, u_hi, v_lo, v_hi = u.min(axis=0), u.max(axis=0), v.min(axis=0), v.max(axis=0)
        # Across the face's plane: the part nearer it than dmin/2 is outside the face (|u| or
        # |v| > 1.2), so the triangle clipped there bounds what the face's rays can reach
        cross = np.flatnonzero(~front & ~(z <= 0).all(axis=0))
        eps = 0.5 * dmin[tri[cross]] * (1 - 1e-9)
        u_lo[cross], u_hi[cross], v_lo[cross], v_hi[cross] = _clipped(P[:, :, cross], a, s, bu, bv, eps)
        bad = ~np.isfinite(u_lo + u_hi + v_lo + v_hi)  # (NaN corners, a triangle at the light)
        touches = front | ~(z <= 0).all(axis=0)
        i0 = np.where(bad, 0, _cell_index(u_lo - margin, n))
        i1 = np.where(bad, n - 1, _cell_index(u_hi + margin, n))
        j0 = np.where(bad, 0, _cell_index(v_lo - margin, n))
        j1 = np.where(bad, n - 1, _cell_index(v_hi + margin, n))
        on = np.flatnonzero(touches & (i1 >= i0) & (j1 >= j0) & ~(u_lo > 1.5) & ~(u_hi < -1.5) & ~(v_lo > 1.5)
                            & ~(v_hi < -1.5))
        c, t = _expand(i0[on], i1[on], j0[on], j1[on], n)
        cells.append(f * n * n + c)
        tris.append(tri[on[t]])
        _covering(f, n, margin, u, v, front & ~bad, on, c, t, tri, dmax, cover, cover_far)
    return np.concatenate(cells), np.concatenate(tris), cover, cover_far


def _clipped(P: NDArray, a: int, s: float, bu: int, bv: int, eps: NDArray):
    """Face-coordinate bounds of triangles ``P`` (3, 3, K) clipped to ``z >= eps`` (K,) (one
    plane of Sutherland-Hodgman: the corners beyond it and where the edges cross it), widened
    by a relative 1e-7; empty where nothing is left, NaN where ``eps`` is not positive or the
    arithmetic failed (then the whole face)."""
    z = s * P[:, a]
    points_u, points_v, keep = [], [], []
    for k in range(3):
        points_u.append(P[k, bu] / z[k])
        points_v.append(P[k, bv] / z[k])
        keep.append(z[k] >= eps)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        t = (eps - z[i]) / (z[j] - z[i])
        points_u.append((P[i, bu] + (P[j, bu] - P[i, bu]) * t) / eps)
        points_v.append((P[i, bv] + (P[j, bv] - P[i, bv]) * t) / eps)
        keep.append((z[i] >= eps) != (z[j] >= eps))
    U, V, K = np.stack(points_u), np.stack(points_v), np.stack(keep)
    u_lo, u_hi = np.where(K, U, np.inf).min(axis=0), np.where(K, U, -np.inf).max(axis=0)
    v_lo, v_hi = np.where(K, V, np.inf).min(axis=0), np.where(K, V, -np.inf).max(axis=0)
    widen = 1e-7 * (np.abs(u_lo) + np.abs(u_hi) + np.abs(v_lo) + np.abs(v_hi) + 1.0)
    widen = np.where(K.any(axis=0), widen, 0.0)  # (nothing left: empty bounds, +inf to -inf)
    out = [u_lo - widen, u_hi + widen, v_lo - widen, v_hi + widen]
    return tuple(np.where(eps > 0, b, np.nan) for b in out)


def _cell_index(u: NDArray, n: int) -> NDArray:
    """Cells (T,) of face coordinates ``u`` (clipped to the face)."""
    u = np.clip(np.nan_to_num(u, nan=0.0), -2.0, 2.0)  # (NaN: only where the whole face is taken)
    return np.clip(np.floor((u + 1.0) * 0.5 * n), 0, n - 1).astype(np.int64)


def _expand(i0, i1, j0, j1, n: int):
    """``(cell, which)``: every cell ``i·n + j`` of each range (which: its position)."""
    wi, wj = i1 - i0 + 1, j1 - j0 + 1
    count = wi * wj
    which = np.repeat(np.arange(len(count)), count)
    k = np.arange(len(which)) - np.repeat(np.cumsum(count) - count, count)
    di, dj = np.divmod(k, wj[which])
    return (i0[which] + di) * n + j0[which] + dj, which


def _covering(f, n, margin, u, v, front, on, c, t, tri, dmax, cover, cover_far) -> None:
    """Mark in ``cover``/``cover_far`` the cells of face ``f`` a triangle covers whole (its four
    corners, widened by ``margin``, inside the triangle's projection), the nearest-ending one."""
    keep = np.flatnonzero(front[on[t]])
    if not len(keep):  # (and below: NaN and overflowing corners are quietly never inside)
        return
    c, k = c[keep], on[t[keep]]
    ci, cj = np.divmod(c, n)
    size = 2.0 / n
    U, V = u[:, k], v[:, k]  # (3, E)
    inside = np.ones(len(c), dtype=bool)
    for du in (-margin, size + margin):  # (the cell's four corners)
        for dv in (-margin, size + margin):
            x, y = -1.0 + ci * size + du, -1.0 + cj * size + dv
            inside &= _in_triangle(U, V, x, y)
    c, k = c[inside], k[inside]
    if not len(c):
        return
    far = dmax[tri[k]]
    order = np.lexsort((far, c))[::-1]  # the nearest-ending triangle of a cell written last
    cell = f * n * n + c[order]
    cover[cell] = tri[k[order]]
    cover_far[cell] = far[order]


def _in_triangle(U: NDArray, V: NDArray, x, y) -> NDArray:
    """Whether points ``(x, y)`` lie inside triangles ``(U, V)`` (3, E) with a relative margin."""
    with np.errstate(**_QUIET):
        return _inside(U, V, x, y)


def _inside(U, V, x, y):
    e = []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        e.append((U[j] - U[i]) * (y - V[i]) - (V[j] - V[i]) * (x - U[i]))
    scale = 1e-6 * (np.abs(U).max(axis=0) + np.abs(V).max(axis=0) + 1.0) ** 2
    return ((e[0] > scale) & (e[1] > scale) & (e[2] > scale)) | ((e[0] < -scale) & (e[1] < -scale) & (e[2] < -scale))


def ray_cells(rays: Rays, ids: NDArray, light_point: NDArray, n: int) -> tuple[NDArray, NDArray]:
    """``(cell, distance)`` (R,) of rays ``ids``: the cell of each origin's direction from the
    light, and its distance from it."""
    d = rays.origins[ids] - light_point
    axis = np.argmax(np.abs(d), axis=1)
    rows = np.arange(len(ids))
    z = d[rows, axis]
    sign = np.where(z >= 0, 0, 1)
    with np.errstate(**_QUIET):
        u = np.nan_to_num(d[rows, (axis + 1) % 3] / np.abs(z))
        v = np.nan_to_num(d[rows, (axis + 2) % 3] / np.abs(z))
    face = axis * 2 + sign
    cell = face * n * n + _cell_index(u, n) * n + _cell_index(v, n)
    return cell, np.sqrt((d * d).sum(axis=1))


def _pair_rounds(buffer: Buffer, rays: Rays, ids: NDArray, light_point: NDArray, blocked: NDArray):
    """The candidate pairs in rounds: ``(rows, pairs)`` (ray ids and triangle numbers, each (P,)).

    First every ray of a covered cell with its covering triangle (when its origin lies beyond
    it), then, for the rays still open, their cells' lists up to their origins' distance and the
    triangles near the light."""
    cell, dist = ray_cells(rays, ids, light_point, buffer.n)
    reach = dist * (1 + 1e-9) + 1e-12
    cover = buffer.cover[cell]
    first = np.flatnonzero((cover >= 0) & (buffer.cover_far[cell] < dist))
    yield ids[first], cover[first]
    open_ = np.flatnonzero(~blocked[ids])
    ids, cell, reach = ids[open_], cell[open_], reach[open_]
    # Each ray's list: its cell's entries with dmin within its reach (lists sorted by dmin)
    a, b = buffer.start[cell], buffer.start[cell + 1]
    count = b - a
    which = np.repeat(np.arange(len(ids)), count)
    rank = np.arange(len(which)) - np.repeat(np.cumsum(count) - count, count)
    tri = buffer.tri[rank + np.repeat(a, count)]
    keep = buffer.dmin[tri] <= reach[which]
    # A few of each list first, the rest for the rays still open
    for part in (keep & (rank < tolerances.LIGHT_BUFFER_FIRST_ROUND), keep & (rank >= tolerances.LIGHT_BUFFER_FIRST_ROUND)):
        yield ids[which[part]], tri[part]
    if len(buffer.near_tri):
        near = buffer.near_tri
        yield np.repeat(ids, len(near)), np.tile(near, len(ids))


def _test(batches, buffer: Buffer, rays: Rays, rows: NDArray, pairs: NDArray, options, blocked: NDArray) -> None:
    """Mark in ``blocked`` the rays ``rows`` (P,) whose pair with triangle ``pairs`` (P,) hits."""
    live = np.flatnonzero(~blocked[rows])
    rows, pairs = rows[live], pairs[live]
    bat = buffer.batch[pairs]
    for b, batch in enumerate(batches):  # (loop over mesh batches)
        at = np.flatnonzero(bat == b)
        if not len(at):
            continue
        slot, face = np.divmod(buffer.item[pairs[at]], len(batch.mesh.faces))
        t, _, _ = exact.tested(batch, rays, rows[at], face, slot, options)
        blocked[rows[at][t < np.inf]] = True
