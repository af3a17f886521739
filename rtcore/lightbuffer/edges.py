"""Shadow-ray pairs decided in the world by the triangles' edge planes through the light.

The light is the eye of every shadow ray aimed at it: for a triangle with corners ``Q_i``
relative to the light, ``n_i = Q_i × Q_j`` is the plane through the light and edge ``i``
(the item buffer's per-eye edge functions). For a ray ``O + t·D`` the exact edge function
``D·((V_i - O) × (V_j - O))`` equals ``D·n_i + E_i·(O' × D)`` (``E_i = Q_j - Q_i``,
``O' = O - light``), and ``|O' × D|`` is the distance of the ray's line from the light, so
``s_i = D·n_i`` is off by at most ``|E_i|·δ·|D|``: three dot products a pair. A pair is

* **surely hit** when all three ``s_i`` share a sign beyond that margin plus a rounding bound,
  the plane's ``t`` lies inside ``(tmin, tmax)`` by its own bound and (the lecture's test)
  ``|N·D|`` clears ``Threshold`` in every space the transform can make;
* **surely missed** when two ``s_i`` have opposite signs beyond the margin, or ``t`` lies
  outside the range beyond its bound;
* else **unsure**, and re-tested with the mesh's own test on the traversal's rays.

The rounding bounds (``LIGHT_BUFFER_EXACT_MARGIN`` relative to the coordinates' magnitude,
times the transform's condition number) dwarf the float64 errors of both computations, so a
sure verdict is the one the exact test gives (``tests/test_light_buffer.py``, per ray).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances

_QUIET = dict(divide="ignore", invalid="ignore", over="ignore", under="ignore")
#: Columns of :func:`table`.
N_EDGE, N_PLANE, C_PLANE, E_MAX, COND, SCALE = slice(0, 9), slice(9, 12), 12, 13, 14, 15
#: Columns of :func:`ray_table`.
R_D, R_O, R_TMIN, R_TMAX, R_DELTA, R_LEN = slice(0, 3), slice(3, 6), 6, 7, 8, 9


def table(Q: NDArray, dmax: NDArray, condition: NDArray, light_point: NDArray) -> NDArray:
    """(T, 16) per triangle: its edge planes through the light ``n_0, n_1, n_2`` (columns 0:9),
    unit normal ``N`` (9:12), plane offset ``N·Q_0`` (12), longest edge (13), condition number
    (14; inf for a degenerate or non-finite triangle: never sure) and coordinate scale (15:
    the largest world coordinate it can have), of corners ``Q`` (3 corners, 3, T) relative to
    ``light_point``."""
    with np.errstate(**_QUIET):
        out = np.empty((16, Q.shape[2]))
        for i, j in ((0, 1), (1, 2), (2, 0)):  # (the three edges)
            out[3 * i:3 * i + 3] = np.cross(Q[i].T, Q[j].T).T
        raw = np.cross((Q[1] - Q[0]).T, (Q[2] - Q[0]).T).T
        area = np.sqrt((raw * raw).sum(axis=0))
        out[N_PLANE] = raw / area
        out[C_PLANE] = (out[N_PLANE] * Q[0]).sum(axis=0)
        lengths = [np.sqrt(((Q[j] - Q[i]) ** 2).sum(axis=0)) for i, j in ((0, 1), (1, 2), (2, 0))]
        out[E_MAX] = np.maximum(np.maximum(lengths[0], lengths[1]), lengths[2])
        # Sure verdicts only for triangles far from degenerate (sine of angle above 1e-6)
        solid = (area > 1e-6 * lengths[0] * lengths[2]) & np.isfinite(out).all(axis=0)
        out[COND] = np.where(solid & np.isfinite(condition), condition, np.inf)
        out[SCALE] = np.abs(light_point).max() + dmax
    return np.ascontiguousarray(out.T)


def edge_table(table_: NDArray) -> NDArray:
    """(T, 12): the columns of :func:`table` the first look needs: ``n_0, n_1, n_2``, longest
    edge, condition number, and the edge functions' rounding bound (set per query by
    :func:`set_rounding`)."""
    return np.ascontiguousarray(np.column_stack((table_[:, np.r_[0:9, E_MAX, COND]], np.full(len(table_), np.inf))))


def set_rounding(edge_table_: NDArray, table_: NDArray, scale: float) -> None:
    """Write into ``edge_table_`` (column 11) each triangle's rounding bound of its edge functions
    for rays whose origins' coordinates are at most ``scale``: ``tol·cond·(S_tri + scale)²``."""
    with np.errstate(**_QUIET):
        edge_table_[:, 11] = tolerances.LIGHT_BUFFER_EXACT_MARGIN * table_[:, COND] * (table_[:, SCALE] + scale) ** 2


def ray_table(rays, ids: NDArray, rel: NDArray, delta: NDArray) -> NDArray:
    """(R, 10) per ray ``ids``: direction (columns 0:3), origin relative to the light (3:6; given:
    ``rel`` (R, 3)), ``tmin``, ``tmax``, its line's distance from the light ``delta`` (R,), ``|D|``."""
    out = np.empty((len(ids), 10))
    out[:, R_D] = rays.directions[ids]
    out[:, R_O] = rel
    out[:, R_TMIN] = rays.tmin[ids]
    out[:, R_TMAX] = rays.tmax[ids]
    out[:, R_DELTA] = delta
    D = out[:, R_D]
    out[:, R_LEN] = np.sqrt(D[:, 0] * D[:, 0] + D[:, 1] * D[:, 1] + D[:, 2] * D[:, 2])
    return out


def outside(edge_rows: NDArray, ray_rows: NDArray) -> NDArray:
    """(P,) bool: pairs whose ray surely misses the triangle's edges (two edge functions of
    opposite signs beyond their margins), the first look at every pair (gathered rows of
    :func:`edge_table` and :func:`ray_table`, transposed: (12, P) and (10, P))."""
    with np.errstate(**_QUIET):
        Dx, Dy, Dz, E = ray_rows[0], ray_rows[1], ray_rows[2], edge_rows
        m = ray_rows[R_LEN] * (E[9] * ray_rows[R_DELTA] + E[11])
        s0 = Dx * E[0] + Dy * E[1] + Dz * E[2]
        s1 = Dx * E[3] + Dy * E[4] + Dz * E[5]
        s2 = Dx * E[6] + Dy * E[7] + Dz * E[8]
        return (np.maximum(np.maximum(s0, s1), s2) > m) & (np.minimum(np.minimum(s0, s1), s2) < -m)


def classify(tri_table: NDArray, ray_rows: NDArray, scale: float, threshold: float | None):
    """``(hit, unsure)`` (P,) bool of pairs with triangle columns ``tri_table`` (16, P) and ray
    columns ``ray_rows`` (10, P) (gathered rows of :func:`table` and :func:`ray_table`, transposed); ``scale``:
    the largest coordinate of the rays' origins; ``threshold``: the lecture test's (``None``:
    the watertight test, no threshold)."""
    with np.errstate(**_QUIET):
        return _classify(tri_table, ray_rows, scale, threshold)


def _classify(T: NDArray, R: NDArray, scale: float, threshold):
    tol = tolerances.LIGHT_BUFFER_EXACT_MARGIN
    Dx, Dy, Dz = R[0], R[1], R[2]
    size = T[SCALE] + scale
    rounding = tol * T[COND] * size
    # Edge functions from the light, and their margin (the line's stray, rounding)
    s = [Dx * T[3 * i] + Dy * T[3 * i + 1] + Dz * T[3 * i + 2] for i in range(3)]
    m = R[R_LEN] * (T[E_MAX] * R[R_DELTA] + rounding * size)
    return plane_verdict(T, R, s, m, rounding, threshold)


def plane_verdict(T: NDArray, R: NDArray, s: list, m: NDArray, rounding: NDArray, threshold):
    """``(hit, unsure)`` (P,) of pairs with edge functions ``s`` (three (P,)) sure beyond ``m``
    (P,), by the plane's ``t`` within ``(tmin, tmax)`` (its bound from ``rounding``, (P,): the
    rounding bound of a coordinate) and the lecture's ``Threshold`` (columns ``T`` (16, P) as
    :func:`table`'s from the plane on, ``R`` (10, P) as :func:`ray_table`'s, origins relative to
    the point the plane offsets are)."""
    Dx, Dy, Dz = R[0], R[1], R[2]
    length, cond = R[R_LEN], T[COND]
    above = [x > m for x in s]
    below = [x < -m for x in s]
    inside = (above[0] & above[1] & above[2]) | (below[0] & below[1] & below[2])
    outside = (above[0] | above[1] | above[2]) & (below[0] | below[1] | below[2])
    # The plane's t along the ray, and its margin
    den = Dx * T[9] + Dy * T[10] + Dz * T[11]
    t = (T[C_PLANE] - (R[3] * T[9] + R[4] * T[10] + R[5] * T[11])) / den
    mt = cond * (rounding + tolerances.LIGHT_BUFFER_EXACT_MARGIN * cond * np.abs(t) * length) / np.abs(den)
    within = (t - mt > R[R_TMIN]) & (t + mt < R[R_TMAX])
    beyond = (t + mt < R[R_TMIN]) | (t - mt > R[R_TMAX])
    hit = inside & within
    if threshold is not None:  # (|N·D| / |D| >= Threshold in the mesh's space too)
        hit &= np.abs(den) > length * cond * (threshold * (1 + 1e-6) + tolerances.LIGHT_BUFFER_EXACT_MARGIN)
    return hit, ~hit & ~(outside | beyond)
