"""Packet traversal (rtcore.accel._packets) equals the per-ray traversal, per ray, bit for bit.

Seeded random scenes (those of test_accel_scenes), cameras from many places (grazing views,
axis-aligned views whose rays have zero direction components, far cameras whose rays take
the float64 path, orthographic ones), and shadow rays from the hits towards a point: the
object, primitive, ``t`` and ``uv`` of every nearest hit and every any-hit answer must be the
same with and without :func:`rtcore.accel.coherent`.
"""

import numpy as np
import pytest

from rtcore import Camera, Mesh, Rays, Scene, TraceOptions, accel
from rtcore.accel import _packets
from tests.test_accel_scenes import random_scene


@pytest.fixture
def packet_calls(monkeypatch):
    """Counts the rays the packet traversal traced (so that a test sees it was used)."""
    calls = []
    real = _packets.trace_packets

    def counting(tree, rays, queue, *args):
        traced = real(tree, rays, queue, *args)
        calls.append(int(traced.sum()))
        return traced

    monkeypatch.setattr("rtcore.accel._tree.trace_packets", counting)
    return calls


def cameras(rng, scene: Scene, count: int):
    """Cameras at random places around the scene, and a few awkward ones."""
    lo, hi = np.nan_to_num(scene.bounds(), posinf=8.0, neginf=-8.0)
    centre, size = (lo + hi) / 2, float(np.max(hi - lo))
    out = []
    for k in range(count):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        kind = k % 5
        distance = size * rng.uniform(0.6, 2.0)
        target = centre + rng.normal(scale=0.2 * size, size=3)
        kwargs = dict(fov_deg=rng.uniform(20, 90), width=int(rng.integers(24, 72)), height=int(rng.integers(16, 56)))
        if kind == 1:  # along an axis: the middle rays have zero components
            direction = np.eye(3)[k % 3] * (1 if rng.random() < 0.5 else -1)
            target = centre
            up = np.eye(3)[(k + 1) % 3]
            kwargs["width"], kwargs["height"] = 33, 31  # odd: a column and a row of rays on the axes
        elif kind == 2:  # grazing: just above the scene's floor, looking across
            direction = np.array([direction[0], direction[1], 0.02])
            direction /= np.linalg.norm(direction)
            target = np.array([centre[0], centre[1], lo[2] + 0.05 * size])
        elif kind == 3:  # far away, narrow: float64 node tests
            distance = size * 1e7
            kwargs["fov_deg"] = 1e-5
        up = up if kind == 1 else np.array([0.0, 0.0, 1.0])
        eye = target - direction * distance
        if abs(np.dot(direction, up)) > 0.99:
            up = np.array([1.0, 0.0, 0.0])
        out.append(Camera.look_at(eye, target, up=up, orthographic=kind == 4, **kwargs))
    return out


def assert_same(scene: Scene, rays: Rays, options: TraceOptions, label: str):
    ref = scene.intersect(rays, options)
    blocked = scene.occluded(rays, options)
    with accel.coherent():
        got = scene.intersect(rays, options)
        got_blocked = scene.occluded(rays, options)
    for name in ("obj", "prim", "t"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=f"{label} {name}")
    # uv to the last bit where a mesh's triangles were hit (analytic shapes and instances compute
    # theirs through BLAS matrix products, which may round differently from call to call)
    mesh = np.array([isinstance(o.shape, Mesh) for o in scene.objects] + [False])[ref.obj]
    np.testing.assert_array_equal(got.uv[mesh], ref.uv[mesh], err_msg=f"{label} uv")
    np.testing.assert_array_equal(got_blocked, blocked, err_msg=f"{label} occluded")
    for k in np.flatnonzero([isinstance(o.shape, Mesh) for o in scene.objects])[:3]:
        assert_same_bvh(scene.objects[k].shape, rays, options, f"{label} mesh {k}")
    return ref


def assert_same_bvh(mesh: Mesh, rays: Rays, options: TraceOptions, label: str):
    """The mesh's BVH queried directly: t, triangle, u, v of nearest and the any-hits equal."""
    bvh = mesh.structure("bvh")
    pair_test = mesh.pair_test(options, rays)
    ref, ref_any = bvh.nearest(rays, pair_test), bvh.any(rays, pair_test)
    with accel.coherent():
        got, got_any = bvh.nearest(rays, pair_test), bvh.any(rays, pair_test)
    for name, a, b in zip(("t", "item", "u", "v"), got, ref):
        np.testing.assert_array_equal(a, b, err_msg=f"{label} {name}")
    np.testing.assert_array_equal(got_any, ref_any, err_msg=f"{label} any")


def shadow_rays(rays: Rays, hits, light) -> Rays:
    """Rays from the hit points towards ``light`` (3,), ending just before it."""
    P = rays.point(np.where(hits.hit, hits.t, 0.0))[hits.hit]
    to_light = light - P
    dist = np.linalg.norm(to_light, axis=1)
    return Rays(P, to_light / dist[:, None], tmin=1e-6 * (1 + np.abs(P).max(axis=1)), tmax=dist * (1 - 1e-9))


@pytest.mark.parametrize("seed", range(10))
def test_packets_equal_per_ray_on_random_scenes(seed, packet_calls):
    rng = np.random.default_rng(700 + seed)
    scene = random_scene(seed, max_primitives=3000)
    for triangle in ("lecture", "watertight"):
        options = TraceOptions(accel="bvh", triangle=triangle)
        for k, camera in enumerate(cameras(rng, scene, 5)):
            rays = camera.rays()
            label = f"seed {seed} camera {k} {triangle}"
            hits = assert_same(scene, rays, options, label)
            if hits.hit.any():
                light = scene.bounds()[1] if np.isfinite(scene.bounds()).all() else np.array([5.0, 5.0, 9.0])
                assert_same(scene, shadow_rays(rays, hits, light + 1.0), options, label + " shadow")
    assert sum(packet_calls) > 0


def terrain(n: int = 60, seed: int = 3) -> Mesh:
    """A bumpy height field (n x n cells, two triangles each) with a blob on it."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(-5, 5, n + 1), np.linspace(-5, 5, n + 1))
    z = 0.2 * np.sin(1.7 * x) * np.cos(1.3 * y) + 0.05 * rng.normal(size=x.shape)
    z += 1.5 * np.exp(-((x - 1) ** 2 + y**2) / 0.8)
    v = np.stack((x, y, z), axis=-1).reshape(-1, 3)
    i = np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]
    quads = np.stack((i, i + 1, i + n + 2, i, i + n + 2, i + n + 1), axis=-1).reshape(-1, 3)
    return Mesh(v, quads)


@pytest.mark.parametrize("height", [0.05, 0.3, 2.0])
def test_packets_equal_per_ray_on_a_grazing_terrain(height, packet_calls):
    scene = Scene()
    scene.add(terrain(), name="terrain")
    camera = Camera.look_at((-6.0, -1.0, height), (5.0, 0.5, 0.0), fov_deg=70, width=96, height=64)
    rays = camera.rays()
    for triangle in ("lecture", "watertight"):
        hits = assert_same(scene, rays, TraceOptions(accel="bvh", triangle=triangle), f"h {height}")
        assert hits.hit.mean() > 0.2
        assert_same(scene, shadow_rays(rays, hits, np.array([2.0, 3.0, 4.0])), TraceOptions(accel="bvh", triangle=triangle), "shadow")
    assert sum(packet_calls) > 0


def test_packets_on_one_leaf_and_on_rays_with_tiny_components(packet_calls):
    rng = np.random.default_rng(5)
    mesh = Mesh.icosphere(1)  # 80 triangles: a few leaves, or one
    pair_test = mesh.pair_test(TraceOptions())
    d = rng.normal(size=(3000, 3))
    d[::7, 1] = 1e-200  # tiny components: the float64 path
    d[::11, 2] = 0.0
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = Rays(rng.normal(scale=0.1, size=(3000, 3)) + [0, 0, 3], d, tmax=rng.uniform(1, 6, 3000))
    for leaf_size in (8, 128):
        lo, hi = mesh.triangle_bounds()
        bvh = accel.build("bvh", lo, hi, leaf_size=leaf_size)
        ref = bvh.nearest(rays, pair_test)
        ref_any = bvh.any(rays, pair_test)
        with accel.coherent():
            got = bvh.nearest(rays, pair_test)
            got_any = bvh.any(rays, pair_test)
        for a, b in zip(got, ref):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(got_any, ref_any)
    assert sum(packet_calls) > 0


def test_packets_give_way_to_the_per_ray_traversal_where_leaves_are_many(packet_calls, monkeypatch):
    scene = Scene()
    scene.add(terrain(), name="terrain")
    rays = Camera.look_at((-6.0, -1.0, 0.3), (5.0, 0.5, 0.0), fov_deg=70, width=64, height=48).rays()
    options = TraceOptions(accel="bvh")
    assert_same(scene, rays, options, "packets")
    assert sum(packet_calls) > 0
    packet_calls.clear()
    monkeypatch.setattr("rtcore.tolerances.PACKET_LEAF_TARGET", 0)
    assert_same(scene, rays, options, "given way")
    assert packet_calls and sum(packet_calls) == 0
