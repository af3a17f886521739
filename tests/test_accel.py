"""Every acceleration structure answers exactly what brute force answers.

The pair test is a local Möller–Trumbore over gathered triangle arrays (and a
sphere-per-item test for boxes that are not triangles): the same function for
every structure, so ``t`` must agree to the last bit, per ray.
"""

import numpy as np
import pytest

from rtcore import accel
from rtcore.rays import Rays, cross, dot

STRUCTURES = ["bounds", "grid", "octree", "bvh"]


def triangle_pair_test(v0, v1, v2):
    """A vectorised Möller–Trumbore pair test over triangles ``(P, 3)`` corners."""
    e1 = v1 - v0
    e2 = v2 - v0

    def pair_test(ray_idx, item_idx, origins, directions, tmin, tmax):
        a, b, c = e1[item_idx], e2[item_idx], v0[item_idx]
        pvec = cross(directions, b)
        det = dot(a, pvec)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inv = 1.0 / det
            s = origins - c
            u = dot(s, pvec) * inv
            q = cross(s, a)
            v = dot(directions, q) * inv
            t = dot(b, q) * inv
            ok = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > tmin) & (t < tmax)
        return np.where(ok, t, np.inf), np.where(ok, u, 0.0), np.where(ok, v, 0.0)

    return pair_test


def sphere_pair_test(center, radius):
    """Nearest root of ray-sphere pairs (lecture §7), spheres ``(P, 3)``, ``(P,)``."""

    def pair_test(ray_idx, item_idx, origins, directions, tmin, tmax):
        oc = origins - center[item_idx]
        b = dot(oc, directions)
        c = dot(oc, oc) - radius[item_idx] ** 2
        a = dot(directions, directions)
        disc = b * b - a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            root = np.sqrt(disc)
            t0 = (-b - root) / a
            t1 = (-b + root) / a
        t = np.where((t0 > tmin) & (t0 < tmax), t0, np.where((t1 > tmin) & (t1 < tmax), t1, np.inf))
        t = np.where(disc >= 0, t, np.inf)
        return t, np.zeros_like(t), np.zeros_like(t)

    return pair_test


def random_triangles(rng, count, spread=1.0, size=0.15):
    """Triangle soup: random centres in a cube, random small corners."""
    c = rng.uniform(-spread, spread, (count, 3))
    v0 = c + rng.normal(0, size, (count, 3))
    v1 = c + rng.normal(0, size, (count, 3))
    v2 = c + rng.normal(0, size, (count, 3))
    # a few axis-aligned triangles (flat boxes) and exact duplicates of the first ones
    k = max(1, count // 20)
    v0[:k, 2] = v1[:k, 2] = v2[:k, 2] = np.round(c[:k, 2], 1)
    return v0, v1, v2


def random_rays(rng, count, spread=1.5, lo=None, hi=None):
    """Rays from random origins, with zero direction components and origins on box faces."""
    o = rng.uniform(-spread, spread, (count, 3))
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    n = count // 8
    d[:n, 0] = 0.0  # zero components
    d[n : 2 * n, 1:] = 0.0
    d[n : 2 * n, 0] = np.sign(d[n : 2 * n, 0]) + (d[n : 2 * n, 0] == 0)
    d[: 2 * n] /= np.linalg.norm(d[: 2 * n], axis=1, keepdims=True)
    if lo is not None:  # origins on item boxes' corners and faces
        pick = rng.integers(0, len(lo), n)
        o[2 * n : 3 * n] = lo[pick]
        o[3 * n : 4 * n, :2] = hi[pick, :2]
        o[3 * n : 4 * n, 2] = 0.5 * (lo[pick, 2] + hi[pick, 2])
    return Rays(o, d)


def boxes_of(v0, v1, v2):
    return np.minimum(np.minimum(v0, v1), v2), np.maximum(np.maximum(v0, v1), v2)


def scene(seed, count):
    rng = np.random.default_rng(seed)
    v0, v1, v2 = random_triangles(rng, count)
    lo, hi = boxes_of(v0, v1, v2)
    rays = random_rays(rng, 1500, lo=lo, hi=hi)
    return lo, hi, rays, triangle_pair_test(v0, v1, v2)


def assert_same_nearest(got, want):
    t, item, u, v = got
    t0, item0, u0, v0 = want
    np.testing.assert_array_equal(item, item0)
    np.testing.assert_array_equal(t, t0)  # bit-identical, same pair test
    np.testing.assert_array_equal(u, u0)
    np.testing.assert_array_equal(v, v0)


def sorted_pairs(ray_idx, item, *rest):
    order = np.lexsort((item, ray_idx))
    return (ray_idx[order], item[order]) + tuple(r[order] for r in rest)


_REFERENCE = {}


def reference(seed, count):
    """Scene and brute-force answers, computed once per scene for all structures."""
    if (seed, count) not in _REFERENCE:
        lo, hi, rays, pair_test = scene(seed, count)
        ref = accel.build("none", lo, hi)
        answers = (
            ref.nearest(rays, pair_test),
            ref.any(rays, pair_test),
            sorted_pairs(*ref.all(rays, pair_test)),
            sorted_pairs(*ref.candidates(rays)),
        )
        _REFERENCE[seed, count] = (lo, hi, rays, pair_test, answers)
    return _REFERENCE[seed, count]


@pytest.mark.parametrize("kind", STRUCTURES)
@pytest.mark.parametrize("seed,count", [(0, 1), (1, 7), (2, 60), (3, 400), (4, 2000)])
def test_nearest_any_all_match_brute_force(kind, seed, count):
    lo, hi, rays, pair_test, (nearest, any_hit, all_hits, cands) = reference(seed, count)
    acc = accel.build(kind, lo, hi)
    assert np.isfinite(nearest[0]).sum() > (0 if count < 50 else 100)
    assert_same_nearest(acc.nearest(rays, pair_test), nearest)
    np.testing.assert_array_equal(acc.any(rays, pair_test), any_hit)
    for a, b in zip(sorted_pairs(*acc.all(rays, pair_test)), all_hits):
        np.testing.assert_array_equal(a, b)
    got = acc.candidates(rays)
    for a, b in zip(sorted_pairs(*got), cands):
        np.testing.assert_array_equal(a, b)
    # candidates hold every hit pair
    hit_pairs = set(zip(all_hits[0].tolist(), all_hits[1].tolist()))
    assert hit_pairs <= set(zip(got[0].tolist(), got[1].tolist()))


@pytest.mark.parametrize("kind", STRUCTURES)
def test_spheres_and_stats(kind):
    rng = np.random.default_rng(11)
    count = 300
    center = rng.uniform(-1, 1, (count, 3))
    radius = rng.uniform(0.01, 0.2, count)
    lo, hi = center - radius[:, None], center + radius[:, None]
    rays = random_rays(rng, 2000, lo=lo, hi=hi)
    pair_test = sphere_pair_test(center, radius)
    stats = {}
    got = accel.build(kind, lo, hi).nearest(rays, pair_test, stats=stats)
    assert_same_nearest(got, accel.build("none", lo, hi).nearest(rays, pair_test))
    assert stats["nodes"].shape == (len(rays),) and stats["tests"].shape == (len(rays),)
    # a structure must save tests on average, and rays that hit needed at least one
    assert stats["tests"].mean() < count
    assert (stats["tests"][np.isfinite(got[0])] > 0).all()


@pytest.mark.parametrize("kind", STRUCTURES)
def test_invalid_rays_and_empty(kind):
    lo, hi, rays, pair_test = scene(5, 50)
    o = np.zeros((3, 3))
    d = np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 1.0], [0.0, np.inf, 0.0]])
    bad = Rays(o, d)
    t, item, _, _ = accel.build(kind, lo, hi).nearest(bad, pair_test)
    assert np.isinf(t).all() and (item == -1).all()
    empty = accel.build(kind, np.zeros((0, 3)), np.zeros((0, 3)))
    t, item, _, _ = empty.nearest(rays, pair_test)
    assert np.isinf(t).all() and (item == -1).all()
    assert not empty.any(rays, pair_test).any()


@pytest.mark.parametrize("kind", STRUCTURES)
def test_tmax_and_ties(kind):
    """Duplicated triangles tie in t: the lowest index wins; tmax cuts hits off."""
    rng = np.random.default_rng(7)
    v0, v1, v2 = random_triangles(rng, 300)
    v0, v1, v2 = (np.concatenate((a, a)) for a in (v0, v1, v2))
    lo, hi = boxes_of(v0, v1, v2)
    rays = random_rays(rng, 1000)
    rays.tmax[:] = rng.uniform(0.1, 3.0, len(rays))
    pair_test = triangle_pair_test(v0, v1, v2)
    want = accel.build("none", lo, hi).nearest(rays, pair_test)
    assert (want[1][want[1] >= 0] < 300).all()
    assert_same_nearest(accel.build(kind, lo, hi).nearest(rays, pair_test), want)


def test_unknown_structure():
    with pytest.raises(ValueError, match="accel='kd'"):
        accel.build("kd", np.zeros((1, 3)), np.ones((1, 3)))


@pytest.mark.slow
@pytest.mark.parametrize("first", range(100, 200, 10), ids=lambda first: f"seeds{first}-{first + 9}")
def test_100_random_scenes(first):
    """100 seeded scenes of up to 5,000 triangles, every structure against brute force (ten
    seeds a test: ten tests that two workers share, not one of 110 s on one worker)."""
    for seed in range(first, first + 10):
        rng = np.random.default_rng(seed)
        count = int(rng.integers(1, 5001))
        size = float(rng.choice([0.02, 0.15, 0.5]))
        v0, v1, v2 = random_triangles(rng, count, size=size)
        lo, hi = boxes_of(v0, v1, v2)
        rays = random_rays(rng, 400, lo=lo, hi=hi)
        pair_test = triangle_pair_test(v0, v1, v2)
        ref = accel.build("none", lo, hi)
        want = ref.nearest(rays, pair_test)
        want_any = ref.any(rays, pair_test)
        for kind in STRUCTURES:
            acc = accel.build(kind, lo, hi)
            assert_same_nearest(acc.nearest(rays, pair_test), want)
            np.testing.assert_array_equal(acc.any(rays, pair_test), want_any)


@pytest.mark.parametrize("kind", STRUCTURES)
@pytest.mark.parametrize("triangle", ["lecture", "watertight"])
def test_mesh_hits_match_brute_force(kind, triangle):
    """The real mesh path: Mesh.intersect/occluded with each structure, against accel='none'."""
    from rtcore.rays import TraceOptions
    from rtcore.shapes.mesh import Mesh

    rng = np.random.default_rng(21)
    mesh = Mesh.icosphere(4)
    mesh = Mesh(mesh.vertices * rng.uniform(0.8, 1.2, (len(mesh.vertices), 1)), mesh.faces)
    lo, hi = mesh.triangle_bounds()
    rays = random_rays(rng, 2000, spread=1.3, lo=lo, hi=hi)
    want = mesh.intersect(rays, TraceOptions(accel="none", triangle=triangle))
    got = mesh.intersect(rays, TraceOptions(accel=kind, triangle=triangle))
    assert want.hit.sum() > 500
    np.testing.assert_array_equal(got.prim, want.prim)
    np.testing.assert_array_equal(got.t, want.t)
    np.testing.assert_array_equal(got.uv, want.uv)
    np.testing.assert_array_equal(
        mesh.occluded(rays, TraceOptions(accel=kind, triangle=triangle)),
        mesh.occluded(rays, TraceOptions(accel="none", triangle=triangle)),
    )


def extreme_rays(rng, n):
    """Rays aimed at the unit ball from 1 to 1e300 away, with zero, 1e-300 and 1e-30
    direction components, and tmin/tmax from -1e300 to 1e300."""
    target = rng.uniform(-0.8, 0.8, (n, 3))
    mag = 10.0 ** rng.choice([-300, -200, -30, -12, 0, 0, 0, 5], (n, 3))
    d = np.where(rng.random((n, 3)) < 0.25, 0.0, rng.normal(size=(n, 3)) * mag)
    d[np.all(d == 0, axis=1), 0] = 1.0
    big = np.abs(d).max(axis=1, keepdims=True)
    unit = d / big / np.linalg.norm(d / big, axis=1, keepdims=True)
    dist = 10.0 ** rng.choice([0, 0.3, 8, 16, 30, 100, 300], n)
    with np.errstate(over="ignore", invalid="ignore"):
        o = target - unit / big * big * dist[:, None]
    tmin = rng.choice([0.0, 0.0, 1e-300, 1e10, -1e300], n)
    tmax = np.maximum(rng.choice([np.inf, np.inf, 1e300, 1e20, 2.0], n), tmin + 1)
    return Rays(np.where(np.isfinite(o), o, 0.0), d, tmin=tmin, tmax=tmax)


@pytest.mark.parametrize("kind", STRUCTURES)
@pytest.mark.parametrize("triangle", ["lecture", "watertight"])
def test_extreme_rays_match_brute_force(kind, triangle):
    """No warning and brute force's answer, per ray, for rays far away (the float32
    node tests would lose them: they take the float64 path), with tiny direction
    components and huge tmin/tmax."""
    from rtcore.rays import TraceOptions
    from rtcore.shapes.mesh import Mesh

    rng = np.random.default_rng(41)
    mesh = Mesh.icosphere(2)
    rays = extreme_rays(rng, 3000)
    want = mesh.intersect(rays, TraceOptions(accel="none", triangle=triangle))
    got = mesh.intersect(rays, TraceOptions(accel=kind, triangle=triangle))
    assert want.hit.sum() > 300
    np.testing.assert_array_equal(got.prim, want.prim)
    np.testing.assert_array_equal(got.t, want.t)
    np.testing.assert_array_equal(mesh.occluded(rays, TraceOptions(accel=kind, triangle=triangle)),
                                  want.hit)


_EXTREME = {}


def extreme_scene():
    """Triangles, extreme rays and brute force's four answers (computed once)."""
    if not _EXTREME:
        rng = np.random.default_rng(5)
        v0, v1, v2 = random_triangles(rng, 300)
        lo, hi = boxes_of(v0, v1, v2)
        rays = extreme_rays(rng, 1500)
        pair_test = triangle_pair_test(v0, v1, v2)
        ref = accel.build("none", lo, hi)
        _EXTREME["scene"] = (lo, hi, rays, pair_test, (
            ref.nearest(rays, pair_test), ref.any(rays, pair_test),
            sorted_pairs(*ref.all(rays, pair_test)), sorted_pairs(*ref.candidates(rays))))
    return _EXTREME["scene"]


@pytest.mark.parametrize("kind", STRUCTURES)
def test_extreme_rays_every_query(kind):
    """nearest, any, all and candidates on extreme rays: exactly brute force's answers."""
    lo, hi, rays, pair_test, (nearest, any_hit, all_hits, cands) = extreme_scene()
    acc = accel.build(kind, lo, hi)
    assert np.isfinite(nearest[0]).sum() > 200
    assert_same_nearest(acc.nearest(rays, pair_test), nearest)
    np.testing.assert_array_equal(acc.any(rays, pair_test), any_hit)
    for a, b in zip(sorted_pairs(*acc.all(rays, pair_test)), all_hits):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(sorted_pairs(*acc.candidates(rays)), cands):
        np.testing.assert_array_equal(a, b)
