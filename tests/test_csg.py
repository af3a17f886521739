"""CSG identities per ray (lecture §14), and a box minus a sphere against the closed form."""

import numpy as np
import pytest

from rtcore import CSG, Box, Instance, Rays, Sphere
from rtcore.shapes.csg import combine
from rtcore.rays import Events

N = 4000


def random_rays(rng, n=N, spread=3.0):
    origins = rng.uniform(-spread, spread, (n, 3))
    targets = rng.uniform(-1.2, 1.2, (n, 3))
    d = targets - origins
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return Rays(origins, d)


def intervals(events: Events, row: int):
    """The inside intervals of one ray, from its events."""
    t = events.t[row][np.isfinite(events.t[row])]
    entering = events.entering[row][: len(t)]
    out, start = [], (-np.inf if events.inside0[row] else None)
    for ti, e in zip(t, entering):
        if e:
            start = ti
        else:
            out.append((start, ti))
            start = None
    if start is not None:
        out.append((start, np.inf))
    return out


SHAPES = {
    "sphere": lambda: Sphere(center=(0.2, -0.1, 0.3), radius=0.9),
    "box": lambda: Box((-0.7, -0.5, -0.9), (0.8, 0.6, 0.4)),
    "ellipsoid": lambda: Instance(Sphere((0, 0, 0), 1.0), np.diag([1.1, 0.4, 0.7, 1.0])),
    "nested": lambda: CSG("difference", Box((-1, -1, -1), (1, 1, 1)), Sphere((0.5, 0.5, 0.5), 0.8)),
}


def assert_same_events(a: Events, b: Events):
    ka = np.isfinite(a.t).sum(axis=1)
    kb = np.isfinite(b.t).sum(axis=1)
    np.testing.assert_array_equal(ka, kb)
    width = int(ka.max(initial=0))
    np.testing.assert_array_equal(a.t[:, :width], b.t[:, :width])
    real = np.isfinite(a.t[:, :width])
    np.testing.assert_array_equal(a.entering[:, :width][real], b.entering[:, :width][real])
    np.testing.assert_array_equal(a.inside0, b.inside0)


@pytest.mark.parametrize("name", SHAPES)
def test_union_and_intersection_with_itself_is_itself(name):
    rng = np.random.default_rng(11)
    A = SHAPES[name]()
    rays = random_rays(rng)
    ea = A.all_hits(rays)
    for op in ("union", "intersection"):
        assert_same_events(CSG(op, A, A).all_hits(rays), ea)
        hits = CSG(op, A, A).intersect(rays)
        np.testing.assert_array_equal(hits.t, A.intersect(rays).t)


@pytest.mark.parametrize("name", SHAPES)
def test_a_minus_a_is_empty(name):
    rng = np.random.default_rng(12)
    A = SHAPES[name]()
    rays = random_rays(rng)
    events = CSG("difference", A, A).all_hits(rays)
    assert not np.isfinite(events.t).any()
    assert not events.inside0.any()
    assert not CSG("difference", A, A).intersect(rays).hit.any()


def test_intersection_lies_inside_both():
    rng = np.random.default_rng(13)
    A, B = SHAPES["sphere"](), SHAPES["box"]()
    rays = random_rays(rng)
    both = CSG("intersection", A, B)
    events = both.all_hits(rays)
    hits = both.intersect(rays)
    assert hits.hit.sum() > N // 4
    # Every kept event lies on A's or B's surface and inside (or on) the other
    for row in np.flatnonzero(hits.hit)[:500]:
        for lo, hi in intervals(events, row):
            mid = rays.origins[row] + rays.directions[row] * (0.5 * (max(lo, rays.tmin[row]) + hi))
            assert A.contains(mid[None])[0] and B.contains(mid[None])[0]
    # (A ∩ B) ⊆ A and ⊆ B: every inside interval of the result lies in one of each operand
    ea, eb = A.all_hits(rays), B.all_hits(rays)
    for row in range(N):
        for lo, hi in intervals(events, row):
            for operand in (ea, eb):
                assert any(a <= lo and hi <= b for a, b in intervals(operand, row)), row


def test_union_is_the_nearer_of_both():
    rng = np.random.default_rng(14)
    A, B = SHAPES["sphere"](), SHAPES["box"]()
    rays = random_rays(rng)
    hits = CSG("union", A, B).intersect(rays)
    expected = np.minimum(A.intersect(rays).t, B.intersect(rays).t)
    outside = ~A.contains(rays.origins) & ~B.contains(rays.origins)
    assert outside.sum() > N // 2
    np.testing.assert_array_equal(hits.t[outside], expected[outside])
    # From inside either, the union is first crossed where the ray leaves both
    inside = ~outside & hits.hit
    P = rays.point(np.where(inside, hits.t, 0))[inside]
    ahead = P + rays.directions[inside] * 1e-7
    assert not (A.contains(ahead) | B.contains(ahead)).any()


def box_minus_sphere_closed_form(O, D, b1, b2, c, r, tmin=1e-6):
    """First crossing of box − sphere along each ray, one ray at a time, by intervals."""
    out = np.full(len(O), np.inf)
    for k in range(len(O)):
        o, d = O[k], D[k]
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (b1 - o) / d, (b2 - o) / d
        lo = np.nanmax(np.minimum(t1, t2))
        hi = np.nanmin(np.maximum(t1, t2))
        if not lo < hi:
            continue
        oc = o - c
        bq = oc @ d
        disc = bq * bq - (oc @ oc - r * r)
        pieces = [(lo, hi)]
        if disc > 0:
            s0, s1 = -bq - np.sqrt(disc), -bq + np.sqrt(disc)
            pieces = [(lo, min(hi, s0)), (max(lo, s1), hi)]
        for a, b in pieces:
            if a >= b:
                continue
            if a > tmin:
                out[k] = a
                break
            if b > tmin:  # the ray starts inside this piece: its first crossing is the exit
                out[k] = b
                break
    return out


def test_box_minus_sphere_matches_the_closed_form():
    rng = np.random.default_rng(15)
    b1, b2 = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    c, r = np.array([0.6, 0.5, 0.4]), 0.9
    shape = CSG("difference", Box(b1, b2), Sphere(c, r))
    rays = random_rays(rng, n=3000, spread=4.0)
    hits = shape.intersect(rays)
    expected = box_minus_sphere_closed_form(rays.origins, rays.directions, b1, b2, c, r)
    np.testing.assert_array_equal(np.isfinite(hits.t), np.isfinite(expected))
    np.testing.assert_allclose(hits.t[hits.hit], expected[hits.hit], rtol=1e-12, atol=1e-12)
    # Hits on the sphere's surface carry the sphere's normal flipped (pointing into the sphere)
    P = rays.point(np.where(hits.hit, hits.t, 0))
    on_sphere = hits.hit & (np.abs(np.linalg.norm(P - c, axis=1) - r) < 1e-9)
    assert on_sphere.sum() > 50
    np.testing.assert_allclose(hits.normal[on_sphere], -(P[on_sphere] - c) / r, atol=1e-9)


def test_combine_decides_coincident_events_together():
    # A = [1, 3], B = [1, 2]: A − B = (2, 3]
    def ev(t0, t1):
        return Events(
            t=np.array([[t0, t1]]), entering=np.array([[True, False]]), normal=np.zeros((1, 2, 3)),
            prim=np.zeros((1, 2), int), uv=np.zeros((1, 2, 2)), inside0=np.array([False]),
        )

    out = combine("difference", ev(1.0, 3.0), ev(1.0, 2.0))
    np.testing.assert_array_equal(out.t[0][np.isfinite(out.t[0])], [2.0, 3.0])
    np.testing.assert_array_equal(out.entering[0][:2], [True, False])


def test_bad_csg_names_the_problem():
    with pytest.raises(ValueError, match="op"):
        CSG("xor", Sphere((0, 0, 0), 1), Sphere((0, 0, 0), 1))
    with pytest.raises(TypeError, match="operand b"):
        CSG("union", Sphere((0, 0, 0), 1), "sphere")
