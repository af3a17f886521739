"""Node-major top levels (rtcore.accel._stream) equal the per-ray traversal, per ray, bit for bit.

The BVH's queries with the node-major top levels forced on (``STREAM_MIN_RAYS = 0``, several
``STREAM_LEVELS``) against the same queries with them off (``STREAM_LEVELS = 0``) and against
brute force: the same item (object, primitive), bit-identical ``t`` (and ``u, v``), the same
any-hit answers and the same set of all hits and candidates. Rays are incoherent (random
origins and directions, secondary rays leaving surfaces in random directions), with zero
direction components, origins on boxes' faces, far origins (the float64 path, which never
goes node-major: checked to give the same answers around it) and extreme ``tmin``/``tmax``.
"""

import numpy as np
import pytest

from rtcore import Scene, TraceOptions, accel, tolerances
from rtcore.accel import _stream
from tests.test_accel import (assert_same_nearest, boxes_of, extreme_rays, random_rays, random_triangles,
                              sorted_pairs, triangle_pair_test)
from tests.test_accel_scenes import random_rays as scene_rays
from tests.test_accel_scenes import random_scene


@pytest.fixture
def node_major_rays(monkeypatch):
    """Counts the rays that went through the node-major top levels (so that a test sees
    that the path was taken)."""
    calls = []
    real = _stream.top_levels

    def counting(tree, ray_cols):
        calls.append(ray_cols.shape[1])
        return real(tree, ray_cols)

    monkeypatch.setattr("rtcore.accel._tree.top_levels", counting)
    return calls


def answers(structure, rays, pair_test, levels, monkeypatch):
    """nearest, any, all and candidates of ``structure`` with ``levels`` node-major levels."""
    monkeypatch.setattr(tolerances, "STREAM_LEVELS", levels)
    monkeypatch.setattr(tolerances, "STREAM_MIN_RAYS", 0)
    return (structure.nearest(rays, pair_test), structure.any(rays, pair_test),
            sorted_pairs(*structure.all(rays, pair_test)), sorted_pairs(*structure.candidates(rays)))


def assert_same_answers(got, want):
    assert_same_nearest(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    for part in (2, 3):
        for a, b in zip(got[part], want[part]):
            np.testing.assert_array_equal(a, b)


def incoherent_rays(rng, lo, hi, count):
    """:func:`tests.test_accel.random_rays` (zero components, origins on box faces) plus
    secondary-like rays from random points inside the item boxes in random directions."""
    base = random_rays(rng, count, lo=lo, hi=hi)
    k = rng.integers(0, len(lo), count // 2)
    inside = lo[k] + rng.random((len(k), 3)) * (hi[k] - lo[k])
    d = rng.normal(size=(len(k), 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    from rtcore.rays import Rays

    return Rays(np.concatenate((base.origins, inside)), np.concatenate((base.directions, d)))


@pytest.mark.parametrize("seed,count,levels", [(0, 1, 3), (1, 9, 2), (2, 60, 1), (3, 400, 6), (4, 3000, 4),
                                               (5, 3000, 12), (6, 5000, 6)])
def test_node_major_equals_per_ray_and_brute_force(seed, count, levels, monkeypatch, node_major_rays):
    rng = np.random.default_rng(700 + seed)
    v0, v1, v2 = random_triangles(rng, count)
    lo, hi = boxes_of(v0, v1, v2)
    rays = incoherent_rays(rng, lo, hi, 1600)
    pair_test = triangle_pair_test(v0, v1, v2)
    bvh = accel.build("bvh", lo, hi)
    per_ray = answers(bvh, rays, pair_test, 0, monkeypatch)
    assert not node_major_rays
    node_major = answers(bvh, rays, pair_test, levels, monkeypatch)
    if bvh.tree.root >= 0:  # (a tree of one leaf has no levels to go down)
        assert node_major_rays and min(node_major_rays) > 800
    assert_same_answers(node_major, per_ray)
    brute = accel.build("none", lo, hi)
    assert_same_answers(node_major, (brute.nearest(rays, pair_test), brute.any(rays, pair_test),
                                     sorted_pairs(*brute.all(rays, pair_test)),
                                     sorted_pairs(*brute.candidates(rays))))
    if count > 50:  # (the scenes of a few triangles may be missed by every ray)
        assert np.isfinite(per_ray[0][0]).sum() > 200


def test_extreme_rays_node_major(monkeypatch, node_major_rays):
    """Far origins (float64 path), tiny and zero direction components, huge tmin/tmax: the
    near rays go node-major, the far ones per ray; every answer is brute force's."""
    rng = np.random.default_rng(77)
    v0, v1, v2 = random_triangles(rng, 500)
    lo, hi = boxes_of(v0, v1, v2)
    rays = extreme_rays(rng, 3000)
    pair_test = triangle_pair_test(v0, v1, v2)
    bvh = accel.build("bvh", lo, hi)
    got = answers(bvh, rays, pair_test, 5, monkeypatch)
    assert node_major_rays
    brute = accel.build("none", lo, hi)
    want = (brute.nearest(rays, pair_test), brute.any(rays, pair_test),
            sorted_pairs(*brute.all(rays, pair_test)), sorted_pairs(*brute.candidates(rays)))
    assert np.isfinite(want[0][0]).sum() > 200
    assert_same_answers(got, want)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("triangle", ["lecture", "watertight"])
def test_random_scenes_node_major(seed, triangle, monkeypatch, node_major_rays):
    """Whole scenes (meshes, instances, analytic shapes): object, primitive, t and uv per ray
    with the node-major levels on equal those with them off and brute force's."""
    rng = np.random.default_rng(900 + seed)
    scene = random_scene(300 + seed, max_primitives=3000)
    rays = scene_rays(rng, scene, 3000)
    ref = scene.intersect(rays, TraceOptions(accel="none", triangle=triangle))
    blocked = scene.occluded(rays, TraceOptions(accel="none", triangle=triangle))
    for levels in (0, 3, 8):
        monkeypatch.setattr(tolerances, "STREAM_LEVELS", levels)
        monkeypatch.setattr(tolerances, "STREAM_MIN_RAYS", 0)
        fresh = Scene()  # (structures are cached per shape: the same trees either way)
        for o in scene.objects:
            fresh.add(o.shape, name=o.name, index=o.index)
        options = TraceOptions(accel="bvh", triangle=triangle)
        got = fresh.intersect(rays, options)
        for name in ("obj", "prim", "t"):
            np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=f"{levels} {name}")
        np.testing.assert_array_equal(fresh.occluded(rays, options), blocked, err_msg=f"{levels} occluded")
    assert node_major_rays


def test_automatic_choice(monkeypatch, node_major_rays):
    """Below ``STREAM_MIN_RAYS`` rays, or with ``STREAM_LEVELS = 0``, no node-major levels."""
    rng = np.random.default_rng(3)
    v0, v1, v2 = random_triangles(rng, 2000)
    lo, hi = boxes_of(v0, v1, v2)
    bvh = accel.build("bvh", lo, hi)
    pair_test = triangle_pair_test(v0, v1, v2)
    monkeypatch.setattr(tolerances, "STREAM_LEVELS", 4)
    monkeypatch.setattr(tolerances, "STREAM_MIN_RAYS", 1000)
    bvh.nearest(incoherent_rays(rng, lo, hi, 400), pair_test)  # 600 rays
    assert not node_major_rays
    bvh.nearest(incoherent_rays(rng, lo, hi, 1400), pair_test)  # 2100 rays
    assert node_major_rays
    monkeypatch.setattr(tolerances, "STREAM_LEVELS", 0)
    node_major_rays.clear()
    bvh.nearest(incoherent_rays(rng, lo, hi, 1400), pair_test)
    assert not node_major_rays
