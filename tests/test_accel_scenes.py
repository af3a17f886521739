"""Every acceleration structure returns exactly what ``none`` returns, on whole scenes.

Seeded random scenes mix meshes, spheres, boxes, quadrics, planes, instances of a
shared mesh and CSG nodes; rays include axis-aligned ones (zero direction
components) and rays starting on surfaces. Per ray the object, the primitive and
``t`` (to the last bit) must be the same for every structure.
"""

import numpy as np
import pytest

from rtcore import CSG, Box, Instance, Mesh, Plane, Quadric, Rays, Scene, Sphere, TraceOptions

STRUCTURES = ("bounds", "grid", "octree", "bvh")


def random_rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q


def random_matrix(rng, spread):
    M = np.eye(4)
    M[:3, :3] = random_rotation(rng) * rng.uniform(0.3, 1.5, 3)
    M[:3, 3] = rng.uniform(-spread, spread, 3)
    return M


def random_scene(seed: int, max_primitives: int) -> Scene:
    """A scene of roughly ``max_primitives`` primitives (triangles count one each)."""
    rng = np.random.default_rng(seed)
    scene = Scene()
    spread = 6.0
    budget = int(rng.integers(max_primitives // 4, max_primitives + 1))
    shared = Mesh.icosphere(int(rng.integers(2, 4)), radius=0.6)
    used = 0
    while used < budget:
        kind = rng.choice(["sphere", "box", "quadric", "mesh", "soup", "instance", "csg", "plane"],
                          p=[0.22, 0.15, 0.1, 0.08, 0.08, 0.2, 0.15, 0.02])
        c = rng.uniform(-spread, spread, 3)
        if kind == "sphere":
            shape, cost = Sphere(c, rng.uniform(0.1, 1.0)), 1
        elif kind == "box":
            shape, cost = Box(c - rng.uniform(0.1, 1, 3), c + rng.uniform(0.1, 1, 3)), 1
        elif kind == "quadric":
            shape, cost = Quadric.ellipsoid(c, rng.uniform(0.1, 1.0, 3)), 1
        elif kind == "mesh":
            m = Mesh.icosphere(int(rng.integers(2, 4)), radius=rng.uniform(0.3, 1.2), center=c)
            jitter = m.vertices * (1 + rng.uniform(-0.05, 0.05, (len(m.vertices), 1)))
            shape, cost = Mesh(jitter, m.faces), len(m.faces)
        elif kind == "soup":
            n = int(rng.integers(10, 300))
            v = c + rng.normal(scale=0.8, size=(3 * n, 3))
            shape, cost = Mesh(v, np.arange(3 * n).reshape(n, 3)), n
        elif kind == "instance":
            shape, cost = Instance(shared, random_matrix(rng, spread)), len(shared.faces)
        elif kind == "csg":
            op = rng.choice(["union", "intersection", "difference"])
            a = Box(c - 0.8, c + 0.8)
            b = Sphere(c + rng.uniform(-0.5, 0.5, 3), rng.uniform(0.4, 1.0))
            inner = CSG(op, a, b)
            shape = Instance(inner, random_matrix(rng, 0.5)) if rng.random() < 0.5 else inner
            cost = 2
        else:
            n = rng.normal(size=3)
            shape, cost = Plane(n, -spread * 1.5 * np.linalg.norm(n)), 1
        scene.add(shape, name=f"{kind}{len(scene)}", index=len(scene) + 1)
        used += cost
    return scene


def random_rays(rng, scene: Scene, n: int) -> Rays:
    origins = rng.uniform(-9, 9, (n, 3))
    # Most rays aimed near an object's box centre, the rest anywhere
    boxes = np.array([o.shape.bounds() for o in scene.objects])
    finite = np.isfinite(boxes).all(axis=(1, 2))
    centres = np.where(finite[:, None], np.where(finite[:, None, None], boxes, 0.0).mean(axis=1), 0.0)
    targets = centres[rng.integers(0, len(centres), n)] + rng.normal(scale=0.5, size=(n, 3))
    d = np.where(rng.random((n, 1)) < 0.8, targets - origins, rng.normal(size=(n, 3)))
    # A third of the rays axis-aligned or in an axis plane: zero direction components
    zero = rng.random((n, 3)) < 0.25
    zero[zero.all(axis=1), 0] = False
    d[zero] = 0.0
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = Rays(origins, d)
    # A quarter start on the surfaces they hit first, leaving in a new direction
    first = scene.intersect(rays, TraceOptions(accel="none"))
    on = np.flatnonzero(first.hit)[: n // 4]
    P = rays.point(np.where(first.hit, first.t, 0))
    new_d = rng.normal(size=(len(on), 3))
    new_d /= np.linalg.norm(new_d, axis=1, keepdims=True)
    origins[on] = P[on]
    d[on] = new_d
    return Rays(origins, d)


def assert_structures_agree(seed: int, max_primitives: int, n_rays: int):
    rng = np.random.default_rng(10_000 + seed)
    scene = random_scene(seed, max_primitives)
    rays = random_rays(rng, scene, n_rays)
    for triangle in ("lecture", "watertight"):
        ref = scene.intersect(rays, TraceOptions(accel="none", triangle=triangle))
        ref_blocked = scene.occluded(rays, TraceOptions(accel="none", triangle=triangle))
        assert ref.hit.sum() > n_rays // 20
        for accel in STRUCTURES:
            options = TraceOptions(accel=accel, triangle=triangle)
            got = scene.intersect(rays, options)
            label = f"seed {seed} {accel} {triangle}"
            np.testing.assert_array_equal(got.obj, ref.obj, err_msg=label)
            np.testing.assert_array_equal(got.prim, ref.prim, err_msg=label)
            np.testing.assert_array_equal(got.t, ref.t, err_msg=label)
            np.testing.assert_array_equal(got.normal, ref.normal, err_msg=label)
            np.testing.assert_array_equal(scene.occluded(rays, options), ref_blocked, err_msg=label)


@pytest.mark.parametrize("seed", range(8))
def test_structures_agree_on_small_scenes(seed):
    assert_structures_agree(seed, max_primitives=400, n_rays=1500)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(100))
def test_structures_agree_on_100_scenes_of_up_to_5000_primitives(seed):
    assert_structures_agree(100 + seed, max_primitives=5000, n_rays=1000)
