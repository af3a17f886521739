"""Ray/triangle kernels, vectorised over ``M`` (ray, triangle) pairs (lecture §11, §12).

Three tests, all with the same calling convention and the same answer format:

* :func:`lecture_test`: the lecture's test (§11). Per triangle the plane
  ``N·P = D`` and the vectors ``U1, u0, V1, v0`` are precomputed once
  (:func:`lecture_records`), so that a test is a plane hit and two dot products.
* :func:`watertight_test`: Woop, Benthin and Wald, "Watertight Ray/Triangle
  Intersection", JCGT 2(1), 2013. The ray is sheared to look along +z and the
  three 2D edge functions ``U, V, W`` decide, with signs that are consistent
  between neighbouring triangles, so that no ray slips through a shared edge.
* :func:`moller_trumbore_test`: Möller and Trumbore (1997), the reference the
  tests compare against.

Every kernel takes per-pair arrays (the triangle records gathered with
``np.take(records, idx, axis=0)``, and the rays' rows gathered likewise) and
returns ``(t, u, v)``, each ``(M,)``: ``t = inf`` where the pair does not hit
within ``(tmin, tmax)``, and the barycentric coordinates ``(w, u, v)`` of §12,
``P = w·P0 + u·P1 + v·P2`` with ``w = 1 - u - v`` (``u = v = 0`` for a miss).

Degenerate (zero-area) triangles never hit and never warn: the record builders
flag them (:func:`degenerate`), and all kernel arithmetic runs under
``np.errstate``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import tolerances
from ..rays import TRIANGLE_TESTS, cross, dot

#: Columns of a vertex record (watertight and Möller–Trumbore): ``P0, P1, P2, ok``.
VERTEX_COLUMNS = 10

#: A triangle is degenerate when the computed ``|s1 × s2|`` is within this many
#: float64 epsilons of ``|s1| |s2|``: at that size it is rounding noise (the
#: triangle's sine of angle is below about 1e-15), and its normal is meaningless.
DEGENERATE_EPS = 4.0 * np.finfo(np.float64).eps

_ERRSTATE = dict(divide="ignore", invalid="ignore", over="ignore", under="ignore")


def degenerate(P0: NDArray, P1: NDArray, P2: NDArray) -> NDArray:
    """(F,) bool: triangles of (numerically) zero area, or with non-finite vertices.

    Parameters
    ----------
    P0, P1, P2 : (F, 3) float64
        The triangles' vertices.
    """
    with np.errstate(**_ERRSTATE):
        s1 = P1 - P0
        s2 = P2 - P0
        N = cross(s1, s2)
        n2 = dot(N, N)
        bound = DEGENERATE_EPS**2 * dot(s1, s1) * dot(s2, s2)
        finite = np.isfinite(P0).all(axis=1) & np.isfinite(P1).all(axis=1) & np.isfinite(P2).all(axis=1)
        return ~(finite & (n2 > bound) & np.isfinite(n2))


def lecture_records(P0: NDArray, P1: NDArray, P2: NDArray) -> NDArray:
    """Precompute the lecture's per-triangle record ``N, D, U1, u0, V1, v0`` (§11).

    Parameters
    ----------
    P0, P1, P2 : (F, 3) float64
        The triangles' vertices.

    Returns
    -------
    (F, 12) float64, C-contiguous
        Columns ``N`` (0:3), ``D`` (3), ``U1`` (4:7), ``u0`` (7), ``V1`` (8:11),
        ``v0`` (11). Degenerate triangles get all zeros, so ``|N·Dray| = 0 <
        Threshold`` rejects every ray.

    Notes
    -----
    Two choices, both leaving the lecture's formulas' values unchanged:

    * ``N = (P1 - P0) × (P2 - P0)`` is stored normalised. ``t = (D - N·O)/(N·Dray)``
      does not depend on the length of ``N`` (``D`` scales with it), but the
      rejection ``|N·Dray| < Threshold`` does: with the raw cross product, every
      triangle of area below ``Threshold / 2`` would reject every ray. With unit
      ``N`` the rule means "ray within 1e-6 rad of the plane", at any scale.
    * The denominator ``s1²·s2² - (s1·s2)²`` is evaluated as ``|s1 × s2|²``, its
      value by Lagrange's identity, which does not cancel catastrophically for
      thin triangles.
    """
    P0 = np.asarray(P0, dtype=np.float64)
    P1 = np.asarray(P1, dtype=np.float64)
    P2 = np.asarray(P2, dtype=np.float64)
    bad = degenerate(P0, P1, P2)
    with np.errstate(**_ERRSTATE):
        # Plane N·P = D through the triangle (unit N)
        s1 = P1 - P0
        s2 = P2 - P0
        Nraw = cross(s1, s2)
        den = dot(Nraw, Nraw)  # = s1²·s2² - (s1·s2)²
        N = Nraw / np.sqrt(den)[:, None]
        D = dot(N, P0)
        # The 2x2 system r = s1·u + s2·v solved once: u = P·U1 - u0, v = P·V1 - v0
        s1s1 = dot(s1, s1)
        s2s2 = dot(s2, s2)
        s1s2 = dot(s1, s2)
        U1 = (s1 * s2s2[:, None] - s2 * s1s2[:, None]) / den[:, None]
        V1 = (s2 * s1s1[:, None] - s1 * s1s2[:, None]) / den[:, None]
        u0 = dot(P0, U1)
        v0 = dot(P0, V1)
    records = np.concatenate([N, D[:, None], U1, u0[:, None], V1, v0[:, None]], axis=1)
    # Degenerate triangles: all zeros (one row-mask write: masked column writes cost 1 s a million)
    records[bad] = 0.0
    return records


def vertex_records(P0: NDArray, P1: NDArray, P2: NDArray) -> NDArray:
    """Per-triangle vertex record for the watertight and Möller–Trumbore tests.

    Parameters
    ----------
    P0, P1, P2 : (F, 3) float64

    Returns
    -------
    (F, 10) float64, C-contiguous
        Columns ``P0`` (0:3), ``P1`` (3:6), ``P2`` (6:9) and ``ok`` (9): 1.0 for a
        proper triangle, 0.0 for a degenerate one (never hit).
    """
    P0 = np.asarray(P0, dtype=np.float64)
    records = np.empty((len(P0), VERTEX_COLUMNS))
    records[:, 0:3] = P0
    records[:, 3:6] = P1
    records[:, 6:9] = P2
    records[:, 9] = ~degenerate(P0, np.asarray(P1, np.float64), np.asarray(P2, np.float64))
    records[records[:, 9] == 0, 0:9] = 0.0
    return records


def _finish(hit: NDArray, t: NDArray, u: NDArray, v: NDArray):
    """Set ``t = inf``, ``u = v = 0`` where ``hit`` is False."""
    return np.where(hit, t, np.inf), np.where(hit, u, 0.0), np.where(hit, v, 0.0)


def lecture_plane_uv(records: NDArray, origins: NDArray, directions: NDArray):
    """The numbers of the lecture's triangle test (§11) before any is compared:
    what :func:`lecture_test` decides on (and ``rtcore explain`` prints).

    Parameters
    ----------
    records : (M, 12) float64
        Rows of :func:`lecture_records`, gathered per pair.
    origins, directions : (M, 3) float64

    Returns
    -------
    NDray, t, u, v : (M,) float64
        ``N·Dray``, the plane's ``t = (D - N·O) / (N·Dray)``, and
        ``u = P·U1 - u0``, ``v = P·V1 - v0`` at ``P = O + Dray·t``.
    """
    N = records[:, 0:3]
    D = records[:, 3]
    U1 = records[:, 4:7]
    u0 = records[:, 7]
    V1 = records[:, 8:11]
    v0 = records[:, 11]
    with np.errstate(**_ERRSTATE):
        # 1. Hit with the plane N·P = D: t = (D - N·O) / (N·Dray)
        NDray = dot(N, directions)
        t = (D - dot(N, origins)) / NDray
        P = origins + directions * t[:, None]
        # 2. Is P in the triangle: u = P·U1 - u0, v = P·V1 - v0
        u = dot(P, U1) - u0
        v = dot(P, V1) - v0
    return NDray, t, u, v


def lecture_test(
    records: NDArray,
    origins: NDArray,
    directions: NDArray,
    tmin: NDArray,
    tmax: NDArray,
    threshold: float,
):
    """The lecture's ray/triangle test (§11), pair by pair.

    Parameters
    ----------
    records : (M, 12) float64
        Rows of :func:`lecture_records`, gathered per pair.
    origins, directions : (M, 3) float64
        The pairs' rays ``O``, ``Dray``.
    tmin, tmax : (M,) float64
    threshold : float
        The lecture's ``Threshold``: no hit when ``|N·Dray| < Threshold``.

    Returns
    -------
    t, u, v : (M,) float64
        ``t = inf`` (and ``u = v = 0``) where there is no hit in ``(tmin, tmax)``.
    """
    NDray, t, u, v = lecture_plane_uv(records, origins, directions)
    with np.errstate(**_ERRSTATE):
        hit = (np.abs(NDray) >= threshold) & (t > tmin) & (t < tmax)
        hit &= (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1) & (u + v <= 1)
    return _finish(hit, t, u, v)


def ray_shear(directions: NDArray) -> NDArray:
    """Per-ray shear of the watertight test, as three selection rows.

    ``kz = argmax |D|``, ``kx = kz + 1``, ``ky = kx + 1`` (mod 3), swapped when
    ``D[kz] < 0`` to keep the winding; ``Sx = D[kx]/D[kz]``, ``Sy = D[ky]/D[kz]``,
    ``Sz = 1/D[kz]``. The rows are ``Mx = e_kx - Sx e_kz``, ``My = e_ky - Sy e_kz``
    and ``Mz = Sz e_kz``, so that a point ``A`` relative to the origin shears to
    ``(A·Mx, A·My, A·Mz) = (A[kx] - Sx A[kz], A[ky] - Sy A[kz], Sz A[kz])``, equal
    to the last bit to the paper's formulas (the extra terms are exact zeros).

    Parameters
    ----------
    directions : (M, 3) float64

    Returns
    -------
    (M, 9) float64
        ``Mx`` (0:3), ``My`` (3:6), ``Mz`` (6:9).
    """
    directions = np.asarray(directions, dtype=np.float64)
    m = len(directions)
    rows = np.arange(m)
    # Dominant axis kz, and kx, ky after it, swapped if D[kz] < 0
    kz = np.argmax(np.abs(directions), axis=1)
    kx = (kz + 1) % 3
    ky = (kx + 1) % 3
    Dz = directions[rows, kz]
    flip = Dz < 0
    kx, ky = np.where(flip, ky, kx), np.where(flip, kx, ky)
    # Shear constants Sx, Sy, Sz as selection rows
    with np.errstate(**_ERRSTATE):
        Sz = 1.0 / Dz
        Sx = directions[rows, kx] * Sz
        Sy = directions[rows, ky] * Sz
    shear = np.zeros((m, 9))
    shear[rows, kx] = 1.0
    shear[rows, kz] = -Sx
    shear[rows, 3 + ky] = 1.0
    shear[rows, 3 + kz] = -Sy
    shear[rows, 6 + kz] = Sz
    return shear


def _edge_sign(E: NDArray, Px: NDArray, Py: NDArray, Qx: NDArray, Qy: NDArray) -> NDArray:
    """(M,) sign of the edge function ``E`` of the directed 2D edge ``P -> Q``, ties broken.

    Where ``E = 0`` (the ray meets the edge or a vertex exactly) the sign is that
    of ``E`` at the point ``(e, e²)`` for an infinitesimal ``e``:
    ``E + e·(Qy - Py) + e²·(Px - Qx)``. The reversed edge of the neighbouring
    triangle gets exactly the opposite sign, so a ray through an edge or a vertex
    is in exactly the triangles a ray beside it would be in (by symbolic
    perturbation): it is never lost and never counted twice.
    """
    tie = np.where(Qy != Py, np.sign(Qy - Py), np.sign(Px - Qx))
    return np.where(E != 0, np.sign(E), tie)


def watertight_edges(records: NDArray, origins: NDArray, directions: NDArray, shear: NDArray | None = None):
    """The numbers of the watertight test before ``t`` is compared: what
    :func:`watertight_test` decides on (and ``rtcore explain`` prints).

    Parameters
    ----------
    records : (M, 10) float64
    origins, directions : (M, 3) float64
    shear : (M, 9) float64, optional

    Returns
    -------
    U, V, W : (M,) float64
        The 2D edge functions.
    inside : (M,) bool
        The three signs (ties broken by :func:`_edge_sign`) agree.
    det, t, u, v : (M,) float64
        ``U + V + W``, and ``t``, ``u = V/det``, ``v = W/det``.
    """
    if shear is None:
        shear = ray_shear(directions)
    Mx, My, Mz = shear[:, 0:3], shear[:, 3:6], shear[:, 6:9]
    with np.errstate(**_ERRSTATE):
        # Vertices relative to the ray origin, sheared so that the ray is +z
        A = records[:, 0:3] - origins
        B = records[:, 3:6] - origins
        C = records[:, 6:9] - origins
        Ax, Ay = dot(A, Mx), dot(A, My)
        Bx, By = dot(B, Mx), dot(B, My)
        Cx, Cy = dot(C, Mx), dot(C, My)
        # Scaled barycentric coordinates: the 2D edge functions
        U = Cx * By - Cy * Bx
        V = Ax * Cy - Ay * Cx
        W = Bx * Ay - By * Ax
        # A zero edge function takes the sign it has at the point moved by (e, e²):
        # the two triangles sharing the edge then get opposite signs, one hit
        sU = _edge_sign(U, Bx, By, Cx, Cy)
        sV = _edge_sign(V, Cx, Cy, Ax, Ay)
        sW = _edge_sign(W, Ax, Ay, Bx, By)
        # Inside when all three have one sign, both windings
        inside = ((sU > 0) & (sV > 0) & (sW > 0)) | ((sU < 0) & (sV < 0) & (sW < 0))
        det = U + V + W
        # Hit distance from the scaled z coordinates
        T = U * dot(A, Mz) + V * dot(B, Mz) + W * dot(C, Mz)
        t = T / det
        u = V / det
        v = W / det
    return U, V, W, inside, det, t, u, v


def watertight_test(
    records: NDArray,
    origins: NDArray,
    directions: NDArray,
    tmin: NDArray,
    tmax: NDArray,
    shear: NDArray | None = None,
):
    """Woop, Benthin and Wald's watertight ray/triangle test (2013), pair by pair.

    Front and back faces both hit. The paper's fallback to double precision
    when an edge function is exactly zero is moot here: everything is float64.
    What makes the test watertight is kept: a vertex's sheared 2D position
    depends only on the vertex and the ray, and an edge's function in one
    triangle is exactly minus its function in the neighbour. Where it is
    exactly zero (a ray through an edge or a vertex) the paper counts the ray
    inside both triangles; here a tie-break by symbolic perturbation
    (:func:`_edge_sign`) gives it to exactly one side, so that ``all_hits``
    counts a crossing once and a ray touching a vertex from inside not at all.

    Parameters
    ----------
    records : (M, 10) float64
        Rows of :func:`vertex_records`, gathered per pair.
    origins, directions : (M, 3) float64
    tmin, tmax : (M,) float64
    shear : (M, 9) float64, optional
        Rows of :func:`ray_shear` for the pairs' rays (computed here if absent).

    Returns
    -------
    t, u, v : (M,) float64
        ``u = V/det``, ``v = W/det`` (weights of ``P1`` and ``P2``).
    """
    U, V, W, inside, det, t, u, v = watertight_edges(records, origins, directions, shear)
    with np.errstate(**_ERRSTATE):
        hit = inside & (det != 0) & (records[:, 9] > 0) & (t > tmin) & (t < tmax)
    return _finish(hit, t, u, v)


def moller_trumbore_test(
    records: NDArray,
    origins: NDArray,
    directions: NDArray,
    tmin: NDArray,
    tmax: NDArray,
):
    """Möller–Trumbore ray/triangle test (1997), the reference, pair by pair.

    Parameters
    ----------
    records : (M, 10) float64
        Rows of :func:`vertex_records`, gathered per pair.
    origins, directions : (M, 3) float64
    tmin, tmax : (M,) float64

    Returns
    -------
    t, u, v : (M,) float64
    """
    P0 = records[:, 0:3]
    with np.errstate(**_ERRSTATE):
        # Edges and the determinant of [-D, e1, e2]
        e1 = records[:, 3:6] - P0
        e2 = records[:, 6:9] - P0
        pvec = cross(directions, e2)
        det = dot(e1, pvec)
        inv = 1.0 / det
        # Barycentric u, v and distance t by Cramer's rule
        tvec = origins - P0
        u = dot(tvec, pvec) * inv
        qvec = cross(tvec, e1)
        v = dot(directions, qvec) * inv
        t = dot(e2, qvec) * inv
        hit = (det != 0) & (records[:, 9] > 0) & (u >= 0) & (v >= 0) & (u + v <= 1)
        hit &= (t > tmin) & (t < tmax)
    return _finish(hit, t, u, v)


#: Kernel names: :data:`rtcore.rays.TRIANGLE_TESTS` (the choices of
#: :class:`~rtcore.rays.TraceOptions`), and Möller-Trumbore, a third kernel the tests compare them with.
TESTS = TRIANGLE_TESTS + ("moller-trumbore",)


def build_records(kind: str, P0: NDArray, P1: NDArray, P2: NDArray) -> NDArray:
    """The per-triangle records the kernel ``kind`` reads ((F, 12) or (F, 10))."""
    if kind == "lecture":
        return lecture_records(P0, P1, P2)
    if kind in ("watertight", "moller-trumbore"):
        return vertex_records(P0, P1, P2)
    raise ValueError(f"triangle={kind!r}: expected one of {', '.join(TESTS)}")


def make_pair_test(kind: str, records: NDArray, threshold: float, rays=None):
    """A pair test for :mod:`rtcore.accel` from one of the kernels.

    Parameters
    ----------
    kind : {"lecture", "watertight", "moller-trumbore"}
    records : (F, 12) or (F, 10) float64
        From :func:`build_records` with the same ``kind``.
    threshold : float
        The lecture's ``Threshold`` (used by ``"lecture"`` only).
    rays : Rays, optional
        The batch the structure will query; for ``"watertight"`` its per-ray
        shear is then computed once and gathered by ``ray_idx``.

    Returns
    -------
    callable
        ``pair_test(ray_idx, item_idx, origins, directions, tmin, tmax) -> (t, u, v)``.
    """
    records = np.ascontiguousarray(records, dtype=np.float64)
    if kind == "lecture":

        def kernel(rec, origins, directions, tmin, tmax):
            return lecture_test(rec, origins, directions, tmin, tmax, threshold)

    elif kind == "watertight":
        per_ray = None if rays is None else ray_shear(rays.directions)

        def kernel(rec, origins, directions, tmin, tmax, ray_idx=None):
            shear = None if per_ray is None else np.take(per_ray, ray_idx, axis=0)
            return watertight_test(rec, origins, directions, tmin, tmax, shear)

    elif kind == "moller-trumbore":

        def kernel(rec, origins, directions, tmin, tmax):
            return moller_trumbore_test(rec, origins, directions, tmin, tmax)

    else:
        raise ValueError(f"triangle={kind!r}: expected one of {', '.join(TESTS)}")
    wants_rays = kind == "watertight"

    def pair_test(ray_idx, item_idx, origins, directions, tmin, tmax):
        m = len(item_idx)
        t = np.empty(m)
        u = np.empty(m)
        v = np.empty(m)
        # Blocks of tolerances.PAIR_BLOCK pairs: the gathered records stay in cache
        block = tolerances.PAIR_BLOCK
        for start in range(0, m, block):
            sl = slice(start, start + block)
            rec = np.take(records, item_idx[sl], axis=0)
            extra = (ray_idx[sl],) if wants_rays else ()
            t[sl], u[sl], v[sl] = kernel(rec, origins[sl], directions[sl], tmin[sl], tmax[sl], *extra)
        return t, u, v

    return pair_test
