"""Secondary rays (issue 6, must show 2): no self-intersection at any scale.

For triangles, spheres and convex quadrics (ellipsoid, capped cylinder, capped
paraboloid), each under a random :class:`~rtcore.shapes.instance.Instance` transform
(rotation, non-uniform scale 0.5..2, translation up to 10 sizes) at scales
1e-6 .. 1e6: a primary ray hits the object at ``P``; rays spawned from ``P``
leaving the surface (both sides for a triangle, the outside for the convex
solids; half of them grazing, 1e-6 < cos < 1e-2) must not hit the object again.
The project's rule (``"scaled"``) must give 0 self-hits; the lecture's rule
(``P + R·Threshold``) is measured by :func:`print_table` (``python -m tests.test_spawn``) and must
self-hit at 1e6 (it fails at large scales).
Rays spawned *into* a solid must find its far side.

The full counts (1,000 objects x 1,000 rays per kind and scale) are ``slow``.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import tolerances
from rtcore.shapes.instance import Instance
from rtcore.rays import Rays, TraceOptions, dot, normalize
from rtcore.shapes.mesh import Mesh
from rtcore.shapes.quadric import Quadric
from rtcore.shapes.sphere import Sphere
from rtcore.spawn import reflect, spawn_offset, spawn_rays, spawn_rays_to

KINDS = ("triangle", "sphere", "ellipsoid", "cylinder", "paraboloid")
SCALES = (1e-6, 1e-3, 1.0, 1e3, 1e6)
OPTIONS = TraceOptions(triangle="watertight")


def random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def random_matrix(rng, scale: float) -> np.ndarray:
    """world_from_object: rotation, non-uniform scale, rotation, translation, at ``scale``."""
    M = np.eye(4)
    M[:3, :3] = scale * random_rotation(rng) @ np.diag(rng.uniform(0.5, 2.0, 3)) @ random_rotation(rng)
    M[:3, 3] = scale * rng.uniform(-10, 10, 3)
    return M


def make_shape(kind: str, rng):
    """A random object-space primitive of size ~1."""
    box = [[-2, -2, -2], [2, 2, 2]]
    if kind == "triangle":
        return Mesh(rng.normal(size=(3, 3)), [[0, 1, 2]])
    if kind == "sphere":
        return Sphere(rng.uniform(-1, 1, 3), rng.uniform(0.5, 2))
    if kind == "ellipsoid":
        return Quadric.ellipsoid(rng.uniform(-1, 1, 3), rng.uniform(0.3, 2, 3))
    if kind == "cylinder":
        return Quadric.cylinder(rng.uniform(0.3, 1.5), rng.uniform(-1, 1, 3), normalize(rng.normal(size=3)), clip=box)
    if kind == "paraboloid":
        return Quadric.paraboloid(rng.uniform(0.3, 2), rng.uniform(-0.5, 0.5, 3), normalize(rng.normal(size=3)),
                                  clip=box)
    raise ValueError(kind)


def primary_hit(shape, rng):
    """(P (1, 3), Ng (1, 3)) where a ray from outside the object's box hits it, or None."""
    lo, hi = shape.bounds()
    centre = 0.5 * (lo + hi)
    size = np.max(hi - lo)
    for _ in range(20):
        aim = lo + (hi - lo) * rng.uniform(0.2, 0.8, 3)
        O0 = centre + normalize(rng.normal(size=3)) * size * 2
        ray = Rays(O0[None], normalize(aim - O0)[None], tmin=0.0)
        hits = shape.intersect(ray, OPTIONS)
        if hits.hit[0]:
            return ray.point(hits.t), hits.normal
    return None


def leaving_directions(rng, Ng: np.ndarray, n: int, both_sides: bool) -> np.ndarray:
    """(n, 3) unit directions, half of them grazing; on the side of Ng unless ``both_sides``."""
    R = normalize(rng.normal(size=(n, 3)))
    g = n // 2
    T = normalize(R[:g] - dot(R[:g], Ng)[:, None] * Ng)
    cos = 10 ** rng.uniform(-6, -2, g) * np.where(rng.uniform(-1, 1, g) < 0, -1.0, 1.0)
    R[:g] = normalize(T + cos[:, None] * Ng)
    if not both_sides:
        R = R * np.where(dot(R, Ng) < 0, -1.0, 1.0)[:, None]
    return R


def self_hits(kind: str, scale: float, rule: str, n_shapes: int, n_rays: int, seed: int = 7):
    """(self-hits, rays spawned) over ``n_shapes`` random objects of ``kind``."""
    rng = np.random.default_rng(seed)
    bad = total = 0
    for _ in range(n_shapes):
        shape = Instance(make_shape(kind, rng), random_matrix(rng, scale))
        found = primary_hit(shape, rng)
        if found is None:
            continue
        P, Ng = found
        R = leaving_directions(rng, Ng, n_rays, both_sides=kind == "triangle")
        rays = spawn_rays(np.repeat(P, n_rays, 0), R, np.repeat(Ng, n_rays, 0), rule=rule)
        bad += int(shape.occluded(rays, OPTIONS).sum())
        total += n_rays
    return bad, total


def lost_inward(kind: str, scale: float, rule: str, n_shapes: int, n_rays: int, seed: int = 8):
    """(rays spawned into a solid that miss its far side or hit within 1e-4 sizes, rays)."""
    rng = np.random.default_rng(seed)
    bad = total = 0
    for _ in range(n_shapes):
        shape = Instance(make_shape(kind, rng), random_matrix(rng, scale))
        found = primary_hit(shape, rng)
        if found is None:
            continue
        P, Ng = found
        # Into the solid, at least 0.1 off the tangent plane (a chord of >= ~0.03 sizes)
        R = normalize(rng.normal(size=(n_rays, 3)))
        R = R * np.where(dot(R, Ng) > 0, -1.0, 1.0)[:, None]
        R = R[dot(R, Ng) < -0.1]
        rays = spawn_rays(np.repeat(P, len(R), 0), R, np.repeat(Ng, len(R), 0), rule=rule)
        t = shape.intersect(rays, OPTIONS).t
        bad += int((~(t > 1e-4 * scale)).sum() + (~np.isfinite(t)).sum())
        total += len(R)
    return bad, total


# -- the spawn rules themselves ------------------------------------------------------------


def test_lecture_rule_is_P_plus_R_threshold():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(50, 3))
    R = normalize(rng.normal(size=(50, 3)))
    Ng = normalize(rng.normal(size=(50, 3)))
    rays = spawn_rays(P, R, Ng, rule="lecture", threshold=1e-6)
    assert np.array_equal(rays.origins, P + rays.directions * 1e-6)
    assert np.allclose(rays.directions, R, rtol=0, atol=1e-15)
    assert (rays.tmin == 1e-6).all()


def test_scaled_rule_steps_along_the_normal_to_the_side_R_leaves_to():
    rng = np.random.default_rng(1)
    for magnitude in (1e-6, 1.0, 1e6):
        P = rng.normal(size=(200, 3)) * magnitude
        R = normalize(rng.normal(size=(200, 3)))
        Ng = normalize(rng.normal(size=(200, 3)))
        rays = spawn_rays(P, R, Ng, rule="scaled")
        step = rays.origins - P
        along = dot(step, Ng)
        # On the side of R, by the scaled length, and (up to rounding of P) along Ng only
        delta = spawn_offset(np.abs(P).max(axis=1))
        assert (np.sign(along) == np.where(dot(R, Ng) < 0, -1, 1)).all()
        assert np.allclose(np.abs(along), delta, rtol=1e-3, atol=4 * np.spacing(np.abs(P).max()))
        assert (rays.tmin == 0).all()
        assert (delta >= tolerances.SCALED_OFFSET_ULPS * np.spacing(np.abs(P).max(axis=1))).all()


def test_scaled_rule_without_normal_steps_along_R():
    P = np.array([[1.0, 2.0, 3.0]])
    R = np.array([[0.0, 0.0, 1.0]])
    rays = spawn_rays(P, R, np.zeros((1, 3)), rule="scaled")
    assert rays.origins[0, 2] > 3.0 and np.array_equal(rays.origins[0, :2], P[0, :2])


def test_non_finite_input_gives_invalid_rays_without_warnings():
    P = np.array([[np.nan, 0, 0], [np.inf, 0, 0], [0, 0, 0], [0, 0, 0]])
    R = np.array([[0, 0, 1.0], [0, 0, 1.0], [np.nan, 0, 0], [0, 0, 0]])
    Ng = np.array([[0, 0, 1.0]] * 4)
    for rule in ("lecture", "scaled"):
        rays = spawn_rays(P, R, Ng, rule=rule)
        assert not rays.valid.any()


def test_unknown_rule_is_a_one_line_error():
    with pytest.raises(ValueError, match="spawn rule 'x'"):
        spawn_rays(np.zeros((1, 3)), np.ones((1, 3)), np.ones((1, 3)), rule="x")


def test_shadow_rays_to_a_point_end_before_it():
    rng = np.random.default_rng(2)
    P = rng.normal(size=(100, 3))
    Ng = normalize(rng.normal(size=(100, 3)))
    light = np.array([5.0, 6.0, 7.0])
    for rule in ("lecture", "scaled"):
        rays = spawn_rays_to(P, Ng, light, rule=rule)
        end = rays.point(rays.tmax)
        gap = np.linalg.norm(light - end, axis=1)
        assert (gap > 0).all() and (gap < 1e-5).all()
        assert np.allclose(np.linalg.norm(rays.directions, axis=1), 1.0)


def test_reflect_mirrors_about_the_normal():
    D = normalize(np.array([[1.0, -1.0, 0.0]]))
    N = np.array([[0.0, 1.0, 0.0]])
    assert np.allclose(reflect(D, N), normalize(np.array([[1.0, 1.0, 0.0]])))


# -- self-hits at every scale ------------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("scale", SCALES)
def test_no_self_hits_with_the_scaled_rule(kind, scale):
    """(The lecture's rule on the same rays: ``print_table(60, 200)``; it self-hits at 1e6, tested below.)"""
    bad, total = self_hits(kind, scale, "scaled", 60, 200)
    assert total >= 50 * 200
    assert bad == 0, f"{kind} scale {scale:g}: {bad}/{total} self-hits"


@pytest.mark.parametrize("kind", KINDS)
def test_the_lecture_rule_self_hits_at_large_scale(kind):
    """The test can fail: the fixed Threshold leaves the surface too little at 1e6."""
    bad, total = self_hits(kind, 1e6, "lecture", 60, 200)
    assert bad > 0


@pytest.mark.parametrize("kind", KINDS[1:])
@pytest.mark.parametrize("scale", SCALES)
def test_rays_into_a_solid_find_its_far_side(kind, scale):
    bad, total = lost_inward(kind, scale, "scaled", 40, 100)
    assert total > 0 and bad == 0


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("scale", SCALES)
def test_no_self_hits_full(kind, scale):
    """The issue's counts: 1,000 objects x 1,000 spawned rays. (The lecture's rule's counts at
    these sizes, docs/robustness.md's table, are printed by ``python -m tests.test_spawn``: they
    assert nothing and a test run does not show them, so the test does not spend half its time on them.)"""
    bad, total = self_hits(kind, scale, "scaled", 1000, 1000)
    assert bad == 0, f"{kind} scale {scale:g}: {bad}/{total} self-hits"


def print_table(n_shapes: int = 1000, n_rays: int = 1000) -> None:
    """docs/robustness.md's table: self-hits of both rules for every kind and scale, the full counts."""
    for kind in KINDS:
        for rule in ("lecture", "scaled"):
            cells = [self_hits(kind, scale, rule, n_shapes, n_rays) for scale in SCALES]
            print(f"{kind} {rule}: " + ", ".join(f"{scale:g}: {bad}/{total}" for scale, (bad, total)
                                                 in zip(SCALES, cells)), flush=True)


if __name__ == "__main__":
    print_table()
