"""The lecture's analytic primitives against closed-form truth, ray by ray.

Truth is computed independently of the code under test: in extended precision
(``np.longdouble``), from each shape's own geometric description (a circle in
the cylinder's cross-section, the six faces of a box, ...), never from the
expanded ``a, b, c`` of §9 or the slab method. Rays whose answer is ambiguous
at double precision (grazing within 1e-9, or a root within 1e-9 of ``tmin``)
are left out of the random comparisons and tested on their own with exactly
constructed tangent, parallel and edge rays.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import validate
from rtcore.camera import Camera
from rtcore.shapes.instance import Instance
from rtcore.rays import Rays, TraceOptions
from rtcore.shapes.box import Box
from rtcore.shapes.mesh import Mesh
from rtcore.shapes.plane import Plane, Rectangle
from rtcore.shapes.quadric import Quadric
from rtcore.shapes.sphere import (
    Sphere,
    sphere_nearest_algebraic,
    sphere_nearest_geometric,
)
from rtcore.tolerances import Threshold

ALG = TraceOptions(sphere="algebraic")
GEO = TraceOptions(sphere="geometric")
EPS = np.finfo(np.float64).eps
LD = np.longdouble
AMBIGUOUS = 1e-9


# -- ray batches -----------------------------------------------------------------------------


def unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None]


def random_rays(rng, n, spread=3.0, tmin=None):
    """Origins in a cube (many inside the shapes), unit directions; a quarter with
    one or two zero direction components."""
    O = rng.uniform(-spread, spread, size=(n, 3))
    D = unit(rng, n)
    k = n // 4
    D[:k, rng.integers(0, 3)] = 0.0
    D[k // 2 : k, rng.integers(0, 3)] = 0.0
    D /= np.linalg.norm(D, axis=1)[:, None]
    D[np.linalg.norm(D, axis=1) == 0] = (0, 0, 1)
    return Rays(O, D, tmin=tmin)


def invalid_rays():
    nan, inf = np.nan, np.inf
    O = [[0, 0, -5], [0, 0, -5], [0, 0, -5], [0, 0, -5], [nan, 0, -5], [inf, 0, 0], [0, 0, -5]]
    D = [[0, 0, 0], [nan, 0, 1], [0, inf, 1], [-inf, inf, nan], [0, 0, 1], [1, 0, 0], [0, 0, 1]]
    rays = Rays(O, D)
    rays.tmin[-1], rays.tmax[-1] = 2.0, 1.0  # tmin > tmax
    assert not rays.valid.any()
    return rays


# -- truth helpers (extended precision) -------------------------------------------------


def nearest_root(a, b, c, tmin, tmax, scale):
    """Nearest root of ``a t² + b t + c`` in (tmin, tmax) in long double, and a
    mask of rays whose answer is ambiguous at double precision."""
    a, b, c = (np.asarray(x, LD) for x in (a, b, c))
    disc = b * b - 4 * a * c
    root = np.sqrt(np.maximum(disc, 0))
    q = -(b + np.where(b < 0, -root, root)) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = np.where(a != 0, q / a, np.inf)
        r2 = np.where(q != 0, c / q, r1)
    t1, t2 = np.minimum(r1, r2), np.maximum(r1, r2)
    tmin = tmin.astype(LD)
    t = np.where((disc >= 0) & (t1 > tmin), t1, np.where((disc >= 0) & (t2 > tmin), t2, np.inf))
    t = np.where(t < tmax, t, np.inf)
    with np.errstate(invalid="ignore"):
        grazing = np.abs(disc) < AMBIGUOUS * scale**2 * np.maximum(np.abs(a), 1e-300) * 4
        near_tmin = (np.abs(t1 - tmin) < AMBIGUOUS * scale) | (np.abs(t2 - tmin) < AMBIGUOUS * scale)
    return t.astype(np.float64), grazing | near_tmin


def assert_same_hits(hits, t_true, ambiguous, t_tol):
    """Per ray: hit/miss as the truth, t within t_tol (array or float)."""
    ok = ~ambiguous
    assert ok.sum() > 0.9 * len(ok)
    hit_true = np.isfinite(t_true)
    mismatch = ok & (hits.hit != hit_true)
    assert not mismatch.any(), f"{mismatch.sum()} rays disagree on hit/miss, first {np.flatnonzero(mismatch)[:5]}"
    both = ok & hit_true
    tol = np.broadcast_to(t_tol, t_true.shape)
    err = np.abs(hits.t[both] - t_true[both])
    assert (err <= tol[both]).all(), f"max t error {err.max():.3g}"
    assert (hits.prim[both] == 0).all() and (hits.prim[~hits.hit] == -1).all()
    return both


def root_tolerance(scale, t):
    """Error bound of a root by the lecture's formula: a few ulps of the
    magnitudes it subtracts (scale² over the square root it divides by is
    covered by leaving grazing rays out, sqrt(disc) >= sqrt(1e-9)·scale)."""
    return 64 * EPS * (scale**2 / (np.sqrt(AMBIGUOUS) * scale) + np.abs(np.where(np.isfinite(t), t, 0)))


# -- shared properties of every primitive -----------------------------------------------------


def check_events(shape, rays, options, surface_distance):
    """all_hits agrees with intersect, with contains, and is ordered."""
    hits = shape.intersect(rays, options)
    ev = shape.all_hits(rays, options)
    n = len(rays)
    assert ev.t.shape[0] == n and ev.inside0.shape == (n,)

    # First event == nearest hit, bit for bit
    first = ev.first()
    np.testing.assert_array_equal(first.t, hits.t)
    np.testing.assert_array_equal(first.normal[hits.hit], hits.normal[hits.hit])
    np.testing.assert_array_equal(first.uv[hits.hit], hits.uv[hits.hit])
    np.testing.assert_array_equal(shape.occluded(rays, options), hits.hit)

    # Sorted, padded with inf, all inside (tmin, tmax)
    t = ev.t
    assert (t[:, 1:] >= t[:, :-1]).all()
    real = np.isfinite(t)
    assert (t[real] > np.broadcast_to(rays.tmin[:, None], t.shape)[real]).all()
    assert (t[real] < np.broadcast_to(rays.tmax[:, None], t.shape)[real]).all()
    assert (ev.prim[real] == 0).all() and (ev.prim[~real] == -1).all()

    # Entering and leaving alternate, starting from inside0
    state = ev.inside0.copy()
    for k in range(t.shape[1]):
        r = real[:, k]
        assert (ev.entering[r, k] == ~state[r]).all(), f"event {k} does not toggle the state"
        state = np.where(r, ev.entering[:, k], state)

    # inside0 == contains(start point) off the surface
    start = rays.origins + rays.directions * rays.tmin[:, None]
    off = rays.valid & (surface_distance(start) > AMBIGUOUS)
    np.testing.assert_array_equal(ev.inside0[off], shape.contains(start)[off])

    # Outward normals: unit, against the ray when entering
    n_real = ev.normal[real]
    assert np.allclose(np.linalg.norm(n_real, axis=1), 1.0, rtol=0, atol=1e-12)
    D = np.broadcast_to(rays.directions[:, None, :], ev.normal.shape)[real]
    cos = np.sum(D * n_real, axis=1)
    assert (cos[ev.entering[real]] <= 1e-12).all() and (cos[~ev.entering[real]] >= -1e-12).all()
    return hits, ev


def check_invalid(shape, options=ALG):
    rays = invalid_rays()
    hits = shape.intersect(rays, options)
    assert not hits.hit.any() and (hits.prim == -1).all() and np.isinf(hits.t).all()
    assert not shape.occluded(rays, options).any()
    ev = shape.all_hits(rays, options)
    assert (ev.count == 0).all() and not ev.inside0.any()


# -- sphere -----------------------------------------------------------------------------------


def sphere_truth(rays, C, R):
    O = rays.origins.astype(LD) - C.astype(LD)
    D = rays.directions.astype(LD)
    a = np.sum(D * D, axis=1)
    b = 2 * np.sum(O * D, axis=1)
    c = np.sum(O * O, axis=1) - LD(R) ** 2
    scale = np.sqrt(np.sum(O * O, axis=1)).astype(np.float64) + R
    t, amb = nearest_root(a, b, c, rays.tmin, rays.tmax, scale)
    return t, amb, scale


@pytest.mark.parametrize("options", [ALG, GEO], ids=["algebraic", "geometric"])
def test_sphere_against_closed_form(options):
    rng = np.random.default_rng(7)
    C, R = np.array([0.3, -0.2, 0.5]), 1.7
    sphere = Sphere(C, R)
    rays = random_rays(rng, 20000)
    t_true, amb, scale = sphere_truth(rays, C, R)
    hits = sphere.intersect(rays, options)
    both = assert_same_hits(hits, t_true, amb, root_tolerance(scale, t_true))
    starts_inside = np.linalg.norm(rays.origins - C, axis=1) < R
    assert (both & starts_inside).sum() > 1000 and (both & ~starts_inside).sum() > 1000
    P = rays.point(np.where(both, hits.t, 0))
    np.testing.assert_allclose(hits.normal[both], (P[both] - C) / R, rtol=0, atol=1e-12)
    # uv: spherical angles of the normal
    n = hits.normal[both]
    np.testing.assert_allclose(np.cos(hits.uv[both, 1] * np.pi), n[:, 2], atol=1e-12)
    np.testing.assert_allclose(np.cos(hits.uv[both, 0] * 2 * np.pi) * np.sin(hits.uv[both, 1] * np.pi), n[:, 0], atol=1e-9)


def test_sphere_methods_agree_on_100000_rays():
    rng = np.random.default_rng(12345)
    n = 100_000
    C = rng.uniform(-1, 1, 3)
    R = 1.3
    sphere = Sphere(C, R)
    # Origins anywhere (some inside), aimed at points around the sphere (most hit, some miss)
    O = rng.uniform(-4, 4, (n, 3))
    O[: n // 10] = C + 0.9 * R * unit(rng, n // 10) * rng.uniform(0, 1, (n // 10, 1))
    target = C + 1.5 * R * unit(rng, n) * rng.uniform(0, 1, (n, 1)) ** (1 / 3)
    rays = Rays(O, (target - O) / np.linalg.norm(target - O, axis=1)[:, None])
    ta = sphere_nearest_algebraic(rays, sphere.center, R)
    tg = sphere_nearest_geometric(rays, sphere.center, R)
    np.testing.assert_array_equal(np.isfinite(ta), np.isfinite(tg))
    both = np.isfinite(ta)
    rel = np.abs(ta[both] - tg[both]) / np.abs(ta[both])
    assert rel.max() <= 1e-12, f"max relative difference {rel.max():.3g}"
    assert 0.2 * n < both.sum() < 0.9 * n
    print(f"sphere methods: {both.sum()} hits of {n}, max relative t difference {rel.max():.3g}")
    # Through the shape: the same with records
    ha, hg = sphere.intersect(rays, ALG), sphere.intersect(rays, GEO)
    np.testing.assert_array_equal(ha.hit, hg.hit)


@pytest.mark.parametrize("options", [ALG, GEO], ids=["algebraic", "geometric"])
def test_sphere_tangent_and_surface_rays(options):
    s = Sphere((0, 0, 0), 1.0)
    O = [[1, 0, -5], [1 + 1e-7, 0, -5], [1 - 1e-7, 0, -5], [0, 0, 1], [0, 0, 1], [0, 0, 3], [0, 0, -3]]
    D = [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, -1], [0, 0, 1], [0, 0, 1], [0, 0, -1]]
    hits = s.intersect(Rays(O, D), options)
    # Exactly tangent: the lecture's h² = 0 is a hit, at the point of contact
    assert hits.t[0] == 5.0 and np.array_equal(hits.normal[0], [1, 0, 0])
    assert not hits.hit[1] and hits.hit[2]
    np.testing.assert_allclose(hits.t[2], 5 - np.sqrt(1 - (1 - 1e-7) ** 2), rtol=1e-9)
    # Starting on the surface: inward leaves through the far side, outward misses
    assert hits.t[3] == 2.0 and not hits.hit[4]
    # Sphere behind the ray
    assert not hits.hit[5] and not hits.hit[6]


@pytest.mark.parametrize("options", [ALG, GEO], ids=["algebraic", "geometric"])
def test_sphere_tmin_consistency(options):
    """Near root <= tmin takes the far root; both roots <= tmin miss."""
    s = Sphere((0, 0, 0), 1.0)
    O = np.array([[0, 0, -3.0]] * 5)
    D = np.array([[0, 0, 1.0]] * 5)
    rays = Rays(O, D, tmin=[0.0, 1.5, 2.0, 4.0, 5.0], tmax=[np.inf, np.inf, np.inf, np.inf, 3.9])
    hits = s.intersect(rays, options)
    np.testing.assert_array_equal(hits.t, [2.0, 2.0, 4.0, np.inf, np.inf])
    ev = s.all_hits(rays, options)
    np.testing.assert_array_equal(ev.inside0, [False, False, True, False, False])


@pytest.mark.parametrize("options", [ALG, GEO], ids=["algebraic", "geometric"])
def test_sphere_events(options):
    rng = np.random.default_rng(3)
    C, R = np.array([0.1, 0.2, -0.3]), 1.5
    s = Sphere(C, R)
    rays = random_rays(rng, 5000)
    rays.tmin[:1000] = rng.uniform(-3, 3, 1000)
    hits, ev = check_events(s, rays, options, lambda p: np.abs(np.linalg.norm(p - C, axis=1) - R))
    # A line crossing the sphere from outside: enter then leave
    two = ev.count == 2
    assert two.sum() > 200 and (ev.entering[two, 0] & ~ev.entering[two, 1]).all()
    check_invalid(s, options)


def test_sphere_equals_ellipsoid_quadric():
    rng = np.random.default_rng(11)
    C, R = np.array([0.4, -0.7, 0.2]), 1.2
    sphere, quad = Sphere(C, R), Quadric.ellipsoid(C, (R, R, R))
    rays = random_rays(rng, 20000)
    t_true, amb, scale = sphere_truth(rays, C, R)
    hs, hq = sphere.intersect(rays), quad.intersect(rays)
    ok = ~amb
    np.testing.assert_array_equal(hs.hit[ok], hq.hit[ok])
    both = ok & hs.hit
    tol = root_tolerance(scale, t_true)[both]
    assert (np.abs(hs.t[both] - hq.t[both]) <= tol).all()
    np.testing.assert_allclose(hs.normal[both], hq.normal[both], rtol=0, atol=1e-9)
    np.testing.assert_allclose(hs.uv[both], hq.uv[both], rtol=0, atol=1e-6)
    np.testing.assert_allclose(quad.bounds(), sphere.bounds(), rtol=1e-11)
    pts = rng.uniform(-3, 3, (5000, 3))
    off = np.abs(np.linalg.norm(pts - C, axis=1) - R) > 1e-9
    np.testing.assert_array_equal(sphere.contains(pts)[off], quad.contains(pts)[off])


# -- plane and rectangle ----------------------------------------------------------------------


def test_plane_against_closed_form():
    rng = np.random.default_rng(5)
    normal, d = np.array([1.0, -2.0, 0.5]), 0.7
    plane = Plane(normal, d)
    rays = random_rays(rng, 20000)
    N = normal.astype(LD) / np.sqrt(np.sum(normal.astype(LD) ** 2))
    dist = (rays.origins.astype(LD) @ N + LD(d) / np.sqrt(np.sum(normal.astype(LD) ** 2)))
    cos = rays.directions.astype(LD) @ N
    with np.errstate(divide="ignore", invalid="ignore"):
        t_true = -dist / cos
    t_true = np.where((np.abs(cos) >= Threshold) & (t_true > rays.tmin), t_true, np.inf).astype(np.float64)
    amb = (np.abs(np.abs(cos) - Threshold) < 1e-12) | (np.abs(dist.astype(np.float64)) < AMBIGUOUS)
    hits = plane.intersect(rays)
    # t = -dist/cos: cos carries an absolute error of a few ulps, i.e. relative eps/|cos|
    t_abs = np.abs(np.where(np.isfinite(t_true), t_true, 0))
    both = assert_same_hits(hits, t_true, amb, 16 * EPS * (1 + t_abs) * (1 + 1 / np.abs(cos.astype(np.float64))))
    np.testing.assert_allclose(hits.normal[both], np.broadcast_to(N.astype(float), (both.sum(), 3)), rtol=0, atol=1e-15)
    check_events(plane, rays, TraceOptions(), lambda p: np.abs(p @ N.astype(float) + d / np.linalg.norm(normal)))
    check_invalid(plane)


def test_plane_parallel_rays_and_threshold():
    plane = Plane((0, 0, 2.0), -2.0)  # z = 1, solid z < 1
    O = [[0, 0, 0]] * 4 + [[0, 0, 3]]
    c_small, c_big = 0.5 * Threshold, 2 * Threshold
    D = [[1, 0, 0], [np.sqrt(1 - c_small**2), 0, c_small], [np.sqrt(1 - c_big**2), 0, c_big], [0, 0, 1], [1, 0, 0]]
    rays = Rays(O, D)
    hits = plane.intersect(rays)
    np.testing.assert_array_equal(hits.hit, [False, False, True, True, False])
    np.testing.assert_allclose(hits.t[2], 1 / c_big, rtol=1e-12)
    assert hits.t[3] == 1.0
    ev = plane.all_hits(rays)
    # Parallel rays stay on their side: below the plane is inside
    np.testing.assert_array_equal(ev.inside0, [True, True, True, True, False])
    assert ev.entering[3, 0] == False  # noqa: E712  leaving the half-space upwards
    np.testing.assert_array_equal(plane.bounds(), [[-np.inf] * 3, [np.inf, np.inf, 1.0]])
    assert np.isinf(Plane((1, 1, 0), 0).bounds()).all()


def test_rectangle_against_closed_form():
    rng = np.random.default_rng(9)
    corner, eu, ev = np.array([0.2, -0.5, 0.1]), np.array([1.5, 0.3, -0.2]), np.array([-0.4, 1.1, 0.6])
    rect = Rectangle(corner, eu, ev)
    rays = random_rays(rng, 20000, spread=2.0)
    # Truth: solve O + tD = corner + a·eu + b·ev as a 3x3 system per ray
    M = np.stack([np.broadcast_to(-eu, (len(rays), 3)), np.broadcast_to(-ev, (len(rays), 3)), rays.directions], axis=2)
    det = np.linalg.det(M)
    sol = np.linalg.solve(M[np.abs(det) > 1e-3], (corner - rays.origins)[np.abs(det) > 1e-3][..., None])[..., 0]
    a, b, t = (np.full(len(rays), np.nan) for _ in range(3))
    a[np.abs(det) > 1e-3], b[np.abs(det) > 1e-3], t[np.abs(det) > 1e-3] = sol.T
    inside = (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1) & (t > rays.tmin)
    t_true = np.where(inside, t, np.inf)
    amb = ~(np.abs(det) > 1e-3) | (np.minimum.reduce([np.abs(a), np.abs(a - 1), np.abs(b), np.abs(b - 1)]) < AMBIGUOUS)
    amb |= np.abs(t - rays.tmin) < AMBIGUOUS
    amb |= np.isnan(t)
    hits = rect.intersect(rays)
    both = assert_same_hits(hits, t_true, amb, 1e-12 * (1 + np.abs(np.where(np.isfinite(t_true), t_true, 0))))
    assert both.sum() > 500
    np.testing.assert_allclose(hits.uv[both], np.stack((a, b), axis=1)[both], rtol=0, atol=1e-11)
    n = np.cross(eu, ev) / np.linalg.norm(np.cross(eu, ev))
    np.testing.assert_allclose(hits.normal[both], np.broadcast_to(n, (both.sum(), 3)), atol=1e-15)
    # Zero thickness: each crossing is an entry then an exit at the same t; no inside
    events = rect.all_hits(rays)
    np.testing.assert_array_equal(events.first().t, hits.t)
    assert (events.t[:, 0] == events.t[:, 1]).all()
    assert (events.entering[hits.hit, 0] & ~events.entering[hits.hit, 1]).all()
    assert not events.inside0.any() and not rect.contains(rays.origins).any()
    corners = corner + np.array([[0, 0, 0], eu, eu + ev, ev])
    np.testing.assert_array_equal(rect.bounds(), [corners.min(0), corners.max(0)])
    check_invalid(rect)
    # Parallel to the rectangle: miss
    assert not rect.intersect(Rays([corner - n], [eu / np.linalg.norm(eu)])).hit.any()


# -- box --------------------------------------------------------------------------------------


def box_truth(rays, lo, hi):
    """Nearest hit over the six faces, each a plane crossing tested against its
    rectangle; ambiguous where a crossing lies within 1e-9 of a face's edge or of tmin."""
    O, D = rays.origins.astype(LD), rays.directions.astype(LD)
    n = len(rays)
    best = np.full(n, np.inf, dtype=LD)
    normal = np.zeros((n, 3))
    amb = np.zeros(n, bool)
    for k in range(3):
        for value, sign in ((lo[k], -1.0), (hi[k], 1.0)):
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (LD(value) - O[:, k]) / D[:, k]
            crossing = np.isfinite(t)
            P = O + D * np.where(crossing, t, 0)[:, None]
            on_face = crossing.copy()
            near_face = crossing.copy()
            inner = crossing.copy()
            for j in ((k + 1) % 3, (k + 2) % 3):
                on_face &= (P[:, j] >= lo[j]) & (P[:, j] <= hi[j])
                near_face &= (P[:, j] > lo[j] - AMBIGUOUS) & (P[:, j] < hi[j] + AMBIGUOUS)
                inner &= (P[:, j] > lo[j] + AMBIGUOUS) & (P[:, j] < hi[j] - AMBIGUOUS)
            amb |= near_face & ~inner
            amb |= near_face & (np.abs(t - rays.tmin) < AMBIGUOUS)
            take = on_face & (t > rays.tmin) & (t < best)
            best = np.where(take, t, best)
            normal[take] = 0.0
            normal[take, k] = sign
    return best.astype(np.float64), normal, amb


def test_box_against_closed_form():
    rng = np.random.default_rng(21)
    lo, hi = np.array([-1.5, -1.0, -2.0]), np.array([1.0, 2.0, 0.5])
    box = Box(hi, lo)  # corners in any order
    rays = random_rays(rng, 20000)
    t_true, n_true, amb = box_truth(rays, lo, hi)
    hits = box.intersect(rays)
    both = assert_same_hits(hits, t_true, amb, 8 * EPS * (1 + np.abs(np.where(np.isfinite(t_true), t_true, 0))))
    inside = box.contains(rays.origins)
    assert (both & inside).sum() > 1000 and (both & ~inside).sum() > 1000
    np.testing.assert_array_equal(hits.normal[both], n_true[both])
    # uv on the face hit, in [0, 1]
    assert (hits.uv[both] >= -1e-12).all() and (hits.uv[both] <= 1 + 1e-12).all()

    def distance(p):
        return np.min(np.concatenate((np.abs(p - lo), np.abs(p - hi)), axis=1), axis=1)

    rays.tmin[:2000] = rng.uniform(-3, 3, 2000)
    check_events(box, rays, TraceOptions(), distance)
    check_invalid(box)


def test_box_rays_with_zero_components_and_grazing():
    box = Box((-1, -1, -1), (1, 1, 1))
    O = [[0, 0, -5], [2, 0, -5], [-1, 0, -5], [-2, -1, 0], [-2, 1.0000001, 0], [0, 0, 0], [0.5, 0.5, 3]]
    D = [[0, 0, 1], [0, 0, 1], [0, 0, 1], [1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    hits = Box((-1, -1, -1), (1, 1, 1)).intersect(Rays(O, D))
    # Dx = 0 outside the x slab misses; on a face plane it stays in the (closed) slab
    np.testing.assert_array_equal(hits.t, [4.0, np.inf, 4.0, 1.0, np.inf, 1.0, np.inf])
    np.testing.assert_array_equal(hits.normal[[0, 2, 3, 5]], [[0, 0, -1], [0, 0, -1], [-1, 0, 0], [0, 1, 0]])
    np.testing.assert_allclose(hits.uv[0], [0.5, 0.5])
    ev = box.all_hits(Rays(O, D))
    np.testing.assert_array_equal(ev.t[0], [4.0, 6.0])
    np.testing.assert_array_equal(ev.normal[0], [[0, 0, -1], [0, 0, 1]])
    assert ev.inside0[5] and ev.count[5] == 1 and not ev.entering[5, 0]
    # tmin exactly at tnear: inside just after tmin, only the exit counts
    ev = box.all_hits(Rays([[0, 0, -3]], [[0, 0, 1]], tmin=2.0))
    assert ev.inside0[0] and ev.t[0].tolist() == [4.0] and not ev.entering[0, 0]
    assert box.intersect(Rays([[0, 0, -3]], [[0, 0, 1]], tmin=2.0)).t[0] == 4.0


# -- quadrics ---------------------------------------------------------------------------------


def perp(v, axis):
    """Components of v (..., 3) along and across the unit axis."""
    h = v @ axis
    return h, v - h[..., None] * axis


def quadric_cases():
    """(quadric, closed-form a, b, c along the ray and gradient, name): each from
    the surface's own geometry."""
    ax = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    c0 = np.array([0.3, -0.4, 0.2])
    cases = []

    radii = np.array([1.0, 2.0, 0.7])

    def ell(O, D):
        o, d = (O - c0) / radii, D / radii
        return (d * d).sum(1), 2 * (o * d).sum(1), (o * o).sum(1) - 1, lambda P: (P - c0) / radii**2

    cases.append((Quadric.ellipsoid(c0, radii), ell, "ellipsoid"))

    def cyl(O, D, r=1.1):
        _, o = perp(O - c0, ax)
        _, d = perp(D, ax)
        return (d * d).sum(1), 2 * (o * d).sum(1), (o * o).sum(1) - r * r, lambda P: perp(P - c0, ax)[1]

    cases.append((Quadric.cylinder(1.1, c0, ax), cyl, "cylinder"))

    def cone(O, D, k=0.6):
        oh, o = perp(O - c0, ax)
        dh, d = perp(D, ax)
        grad = lambda P: perp(P - c0, ax)[1] - k * k * perp(P - c0, ax)[0][:, None] * ax  # noqa: E731
        return (d * d).sum(1) - k * k * dh * dh, 2 * ((o * d).sum(1) - k * k * oh * dh), (o * o).sum(1) - k * k * oh * oh, grad

    cases.append((Quadric.cone(0.6, c0, ax), cone, "cone"))

    def parab(O, D, k=0.8):
        z = np.array([0.0, 0.0, 1.0])
        oh, o = perp(O - c0, z)
        dh, d = perp(D, z)
        grad = lambda P: 2 * k * perp(P - c0, z)[1] - z  # noqa: E731
        return k * (d * d).sum(1), 2 * k * (o * d).sum(1) - dh, k * (o * o).sum(1) - oh, grad

    cases.append((Quadric.paraboloid(0.8, c0, "z"), parab, "paraboloid"))

    for sheets in (1, 2):
        def hyp(O, D, k=0.9, R=0.8, s=-1 if sheets == 1 else 1):
            # r⊥² - k²h² ∓ R²: one sheet's waist, or two sheets' bowls
            oh, o = perp(O - c0, ax)
            dh, d = perp(D, ax)
            grad = lambda P: perp(P - c0, ax)[1] - k * k * perp(P - c0, ax)[0][:, None] * ax  # noqa: E731
            a = (d * d).sum(1) - k * k * dh * dh
            b = 2 * ((o * d).sum(1) - k * k * oh * dh)
            c = (o * o).sum(1) - k * k * oh * oh + s * R * R
            return a, b, c, grad

        cases.append((Quadric.hyperboloid(0.8, 0.9, c0, ax, sheets=sheets), hyp, f"hyperboloid{sheets}"))
    return cases


@pytest.mark.parametrize("case", range(6), ids=["ellipsoid", "cylinder", "cone", "paraboloid", "hyperboloid1", "hyperboloid2"])
def test_quadrics_against_closed_form(case):
    quad, truth, name = quadric_cases()[case]
    rng = np.random.default_rng(100 + case)
    rays = random_rays(rng, 20000)
    O, D = rays.origins.astype(LD), rays.directions.astype(LD)
    a, b, c, grad = truth(O, D)
    scale = 1 + np.linalg.norm(rays.origins, axis=1)
    t_true, amb = nearest_root(a, b, c, rays.tmin, rays.tmax, scale)
    # Directions near the lecture's degenerate a ~ 0 are the linear case's, tested on their own
    amb |= np.abs(quad.ray_coefficients(rays)[0]) < 1e-3
    hits = quad.intersect(rays)
    # Error bound of a root: a few ulps times the quadratic's condition, 1/|a| (roots
    # far out along near-asymptotic rays) plus scale/sqrt(disc) (near-grazing rays)
    a_, disc = np.abs(a.astype(float)), np.abs((b * b - 4 * a * c).astype(float))
    with np.errstate(divide="ignore"):
        condition = 1 / a_ + scale / np.sqrt(disc)
    tol = 16 * EPS * (scale + np.abs(np.where(np.isfinite(t_true), t_true, 0))) * condition
    both = assert_same_hits(hits, t_true, amb, tol)
    assert both.sum() > 1000
    P = rays.point(np.where(both, hits.t, 0)).astype(LD)
    g = grad(P).astype(np.float64)
    g /= np.linalg.norm(g, axis=1)[:, None]
    np.testing.assert_allclose(hits.normal[both], g[both], rtol=0, atol=1e-8)

    def distance(p):
        a_, b_, c_, grad_ = truth(p.astype(LD), np.zeros_like(p, dtype=LD))
        gn = np.linalg.norm(grad_(p.astype(LD)).astype(float), axis=1)
        return np.abs(c_.astype(float)) / np.maximum(gn, 1e-300)

    rays.tmin[:2000] = rng.uniform(-3, 3, 2000)
    check_events(quad, rays, TraceOptions(), distance)
    check_invalid(quad)


def test_quadric_linear_case():
    """|a| < Threshold: b·t + c = 0, one crossing (lecture §9's degenerate case)."""
    par = Quadric.paraboloid(1.0)  # z = x² + y², solid above
    cyl = Quadric.cylinder(1.0)
    O = [[0, 0, -1], [0, 0, 2], [0.5, 0, -3], [2, 0, -3]]
    D = [[0, 0, 1], [0, 0, -1], [0, 0, 1], [0, 0, 1]]
    rays = Rays(O, D)
    hp = par.all_hits(rays)
    np.testing.assert_array_equal(hp.t[:2, 0], [1.0, 2.0])
    np.testing.assert_array_equal(hp.entering[:2, 0], [True, False])
    np.testing.assert_array_equal(hp.inside0[:2], [False, True])
    np.testing.assert_array_equal(par.intersect(rays).normal[0], [0, 0, -1])
    # Along the cylinder's axis: no crossing, inside or outside throughout
    hc = cyl.all_hits(rays)
    assert (hc.count == 0).all()
    np.testing.assert_array_equal(hc.inside0, [True, True, True, False])


def test_capped_cylinder_against_closed_form():
    """clip gives the capped solid quadric ∩ box: side hits plus flat caps."""
    rng = np.random.default_rng(31)
    cap = Quadric.cylinder(1.0, clip=[[-2, -2, -1], [2, 2, 1]])
    rays = random_rays(rng, 20000)
    O, D = rays.origins, rays.directions
    # Truth: the circle x² + y² = 1 for |z| < 1, and the discs z = ±1 for x² + y² < 1
    t_side = []
    a = D[:, 0] ** 2 + D[:, 1] ** 2
    b = 2 * (O[:, 0] * D[:, 0] + O[:, 1] * D[:, 1])
    c = O[:, 0] ** 2 + O[:, 1] ** 2 - 1
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        for sign in (-1, 1):
            t_side.append((-b + sign * np.sqrt(disc)) / (2 * a))
        t_caps = [(z - O[:, 2]) / D[:, 2] for z in (-1.0, 1.0)]
    cand, normals, amb = [], [], np.abs(disc) < 1e-6
    for t in t_side:
        z = O[:, 2] + D[:, 2] * t
        cand.append(np.where(np.isfinite(t) & (np.abs(z) < 1) & (t > rays.tmin), t, np.inf))
        P = rays.point(np.where(np.isfinite(t), t, 0))
        normals.append(np.stack((P[:, 0], P[:, 1], 0 * P[:, 0]), 1))
        amb |= np.isfinite(t) & (np.abs(np.abs(z) - 1) < 1e-9)
    for t, zc in zip(t_caps, (-1.0, 1.0)):
        P = rays.point(np.where(np.isfinite(t), t, 0))
        r2 = P[:, 0] ** 2 + P[:, 1] ** 2
        cand.append(np.where(np.isfinite(t) & (r2 < 1) & (t > rays.tmin), t, np.inf))
        normals.append(np.broadcast_to([0, 0, zc], (len(rays), 3)))
        amb |= np.isfinite(t) & (np.abs(r2 - 1) < 1e-9)
    cand = np.stack(cand, 1)
    for t in [*t_side, *t_caps]:
        amb |= np.abs(t - rays.tmin) < 1e-9
    amb |= a < 1e-3  # near-axial rays are the linear case
    k = np.argmin(cand, 1)
    t_true = cand[np.arange(len(rays)), k]
    n_true = np.stack(normals, 1)[np.arange(len(rays)), k]
    hits = cap.intersect(rays)
    both = assert_same_hits(hits, t_true, amb, 1e-9)
    np.testing.assert_allclose(hits.normal[both], n_true[both], atol=1e-9)
    on_cap = both & (np.abs(hits.normal[:, 2]) == 1)
    assert on_cap.sum() > 300 and (both & ~on_cap).sum() > 300
    inside = cap.contains(O)
    np.testing.assert_array_equal(inside, (O[:, 0] ** 2 + O[:, 1] ** 2 < 1) & (np.abs(O[:, 2]) < 1))
    np.testing.assert_array_equal(cap.bounds(), [[-2, -2, -1], [2, 2, 1]])

    def distance(p):
        return np.minimum(np.abs(np.hypot(p[:, 0], p[:, 1]) - 1), np.abs(np.abs(p[:, 2]) - 1))

    check_events(cap, rays, TraceOptions(), distance)


def test_events_order_two_sheets_clipped():
    """A clipped two-sheet hyperboloid along its axis: cap in, vertex out, vertex in, cap out."""
    h = Quadric.hyperboloid(1.0, 1.0, sheets=2, clip=[[-5, -5, -3], [5, 5, 3]])
    ev = h.all_hits(Rays([[0, 0, -10]], [[0, 0, 1]]))
    np.testing.assert_allclose(ev.t[0], [7, 9, 11, 13], rtol=1e-15)
    np.testing.assert_array_equal(ev.entering[0], [True, False, True, False])
    np.testing.assert_allclose(ev.normal[0], [[0, 0, -1], [0, 0, 1], [0, 0, -1], [0, 0, 1]], atol=1e-15)
    assert not ev.inside0[0]
    # Unclipped, from the origin (between the sheets): in at 1, and inside from -inf
    ev = Quadric.hyperboloid(1.0, 1.0, sheets=2).all_hits(Rays([[0, 0, -10]], [[0, 0, 1]]))
    np.testing.assert_allclose(ev.t[0], [9, 11])
    np.testing.assert_array_equal(ev.entering[0], [False, True])
    assert ev.inside0[0]


def test_quadric_matrix_and_bounds():
    rng = np.random.default_rng(41)
    # A rotated, shifted ellipsoid through from_matrix: bounds touch the surface's extremes
    Rm, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    M = Rm @ np.diag([1 / 1.5**2, 1 / 0.5**2, 1.0]) @ Rm.T
    c = np.array([1.0, -2.0, 0.5])
    Q = np.zeros((4, 4))
    Q[:3, :3] = M
    Q[:3, 3] = Q[3, :3] = -M @ c
    Q[3, 3] = c @ M @ c - 1
    q = Quadric.from_matrix(Q)
    np.testing.assert_allclose(q.matrix, Q, rtol=0, atol=1e-15)
    assert Quadric.from_matrix(q.matrix).matrix.tolist() == q.matrix.tolist()
    half = np.sqrt(np.diag(np.linalg.inv(M)))
    np.testing.assert_allclose(q.bounds(), [c - half, c + half], rtol=0, atol=1e-10)
    # Points on the surface: inside the bounds
    u = unit(rng, 20000)
    L = np.linalg.cholesky(np.linalg.inv(M))
    surface = c + u @ L.T
    lo, hi = q.bounds()
    assert (surface >= lo).all() and (surface <= hi).all()
    # Unbounded quadrics: infinite, or the clip box
    assert np.isinf(Quadric.cylinder(1.0).bounds()).all()
    np.testing.assert_array_equal(Quadric.cone(clip=[[0, 0, 0], [1, 2, 3]]).bounds(), [[0, 0, 0], [1, 2, 3]])
    # Negated ellipsoid: the solid is outside, unbounded
    assert np.isinf(Quadric.from_matrix(-Q).bounds()).all()
    # The constructors' parameters are kept
    assert (q.A, q.J) == (Q[0, 0], Q[3, 3]) and q.kind == "quadric"


def test_scale_invariance_of_degenerate_test():
    """Coefficients are scaled before |a| < Threshold: a large ellipsoid works."""
    big = Quadric.ellipsoid((0, 0, 0), (1000.0, 1000.0, 1000.0))
    hits = big.intersect(Rays([[0, 0, -5000]], [[0, 0, 1]]))
    np.testing.assert_allclose(hits.t, [4000.0], rtol=1e-14)
    ev = big.all_hits(Rays([[0, 0, 0]], [[0, 0, 1]]))
    np.testing.assert_allclose(ev.t[0], [1000.0], rtol=1e-14)


# -- construction and attributes --------------------------------------------------------------


def test_attributes_and_kinds():
    assert Plane((0, 0, 2), 1).kind == "plane" and Plane((0, 0, 2), 1).normal.tolist() == [0, 0, 2]
    assert Plane((0, 0, 2), 1).d == 1.0
    r = Rectangle((0, 0, 0), (1, 0, 0), (0, 1, 0))
    assert r.kind == "rectangle" and r.edge_v.tolist() == [0, 1, 0]
    s = Sphere((1, 2, 3), 2)
    assert s.kind == "sphere" and s.center.tolist() == [1, 2, 3] and s.radius == 2.0
    b = Box((1, 1, 1), (0, 0, 0))
    assert b.kind == "box" and b.b1.tolist() == [1, 1, 1] and b.bounds().tolist() == [[0, 0, 0], [1, 1, 1]]
    q = Quadric(1, 0, 0, 0, 1, 0, 0, 1, 0, -1, clip=[[-1, -1, 0], [1, 1, 1]])
    assert q.clip.tolist() == [[-1, -1, 0], [1, 1, 1]] and q.H == 1.0


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: Sphere((0, 0, 0), -1), "Sphere radius"),
        (lambda: Sphere((0, 0), 1), "Sphere center"),
        (lambda: Plane((0, 0, 0), 1), "Plane normal"),
        (lambda: Plane((0, 0, 1), np.nan), "Plane d"),
        (lambda: Rectangle((0, 0, 0), (1, 0, 0), (2, 0, 0)), "Rectangle edge_u"),
        (lambda: Box((0, 0, np.inf), (1, 1, 1)), "Box b1"),
        (lambda: Quadric(0, 0, 0, 0, 0, 0, 0, 0, 0, 1), "Quadric A..I"),
        (lambda: Quadric(1, 0, 0, 0, 1, 0, 0, 1, 0, "x"), "Quadric J"),
        (lambda: Quadric(1, 0, 0, 0, 1, 0, 0, 1, 0, -1, clip=[0, 1]), "Quadric clip"),
        (lambda: Quadric.from_matrix(np.arange(16.0).reshape(4, 4)), "symmetric"),
        (lambda: Quadric.cylinder(0), "radius"),
        (lambda: Quadric.hyperboloid(sheets=3), "sheets"),
        (lambda: Quadric.cone(axis="w"), "axis"),
    ],
)
def test_bad_parameters_give_one_line_errors(make, words):
    with pytest.raises(ValueError) as err:
        make()
    assert words in str(err.value) and "\n" not in str(err.value)


def test_quadric_tangent_ray():
    """Exactly tangent to a cylinder: the double root is a hit (enter and leave at once)."""
    cyl = Quadric.cylinder(1.0)
    rays = Rays([[1, -5, 0], [1 + 1e-7, -5, 0], [1 - 1e-7, -5, 0]], [[0, 1, 0]] * 3)
    hits = cyl.intersect(rays)
    assert hits.t[0] == 5.0 and np.array_equal(hits.normal[0], [1, 0, 0])
    assert not hits.hit[1] and hits.hit[2]
    np.testing.assert_allclose(hits.t[2], 5 - np.sqrt(1 - (1 - 1e-7) ** 2), rtol=1e-8)
    ev = cyl.all_hits(rays)
    assert ev.t[0].tolist() == [5.0, 5.0] and ev.entering[0].tolist() == [True, False]


# -- one set of checks for every constructor (rtcore.validate) -----------------------------


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: Sphere((0, 0, 0), "big"), "Sphere radius: expected a number, got 'big'"),
        (lambda: Sphere((0, 0, 0), -1), "Sphere radius: expected a positive finite number, got -1"),
        (lambda: Sphere((0, 0, 0), [2]), "Sphere radius: expected a number, got [2]"),
        (lambda: Sphere((0, 0), 1), "Sphere center: expected 3 numbers, got shape (2,)"),
        (lambda: Sphere(("a", 0, 0), 1), "Sphere center: expected 3 numbers, got ('a', 0, 0)"),
        (lambda: Box((0, 0, np.inf), (1, 1, 1)), "Box b1: holds NaN or infinite values"),
        (lambda: Plane((0, 0, 1), np.nan), "Plane d: expected a finite number, got nan"),
        (lambda: Rectangle((0, 0, 0), (1, 0), (0, 1, 0)), "Rectangle edge_u: expected 3 numbers, got shape (2,)"),
        (lambda: Quadric(1, 0, 0, 0, 1, 0, 0, 1, 0, "x"), "Quadric J: expected a number, got 'x'"),
        (lambda: Quadric(1, 0, 0, 0, 1, 0, 0, 1, 0, -1, clip=[0, 1]),
         "Quadric clip: expected a (2, 3) box, got shape (2,)"),
        (lambda: Quadric.cylinder(0), "Quadric.cylinder radius: expected a positive finite number, got 0"),
        (lambda: Quadric.ellipsoid(radii=(1, 0, 1)), "Quadric.ellipsoid radii: expected positive finite values, "
                                                     "got (1, 0, 1)"),
        (lambda: Quadric.cone(axis=(0, np.nan, 1)), "Quadric.cone axis: holds NaN or infinite values"),
        (lambda: Mesh.cube(size=-2), "cube size: expected a positive finite number, got -2"),
        (lambda: Mesh.icosphere(radius="r"), "icosphere radius: expected a number, got 'r'"),
        (lambda: Instance(Sphere((0, 0, 0), 1), np.eye(3)), "instance matrix: expected a 4x4 matrix, got shape (3, 3)"),
        (lambda: Camera.look_at((0, 0, 0), (0, 1, 0), near=0.0), "camera ProjDist: expected a positive finite number, "
                                                                  "got 0.0"),
    ],
)
def test_constructors_share_one_set_of_messages(make, message):
    with pytest.raises(ValueError) as err:
        make()
    assert str(err.value) == message


def test_checks_copy_their_input():
    center = np.array([1.0, 2.0, 3.0])
    sphere = Sphere(center, 1)
    center[0] = 9.0
    assert sphere.center.tolist() == [1.0, 2.0, 3.0]
    assert validate.number(np.float32(2), "x", positive=True) == 2.0 and type(validate.number(2, "x")) is float
