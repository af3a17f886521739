"""Degenerate input (issue 6, must show 3): no crash, no warning, a defined result.

pytest turns every RuntimeWarning into an error (pyproject), so each test here
also shows that nothing warned.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from rtcore.camera import Camera
from rtcore.shapes.csg import CSG
from rtcore.shapes.instance import Instance
from rtcore.rays import Rays, TraceOptions, normalize
from rtcore.render import render
from rtcore.scene import Scene
from rtcore.shapes.box import Box
from rtcore.shapes.mesh import Mesh
from rtcore.shapes.plane import Plane, Rectangle
from rtcore.shapes.quadric import Quadric
from rtcore.shapes.sphere import Sphere

TRIANGLES = ("lecture", "watertight")
SPHERES = ("algebraic", "geometric")


def shapes():
    """One of every kind of shape, near the origin."""
    return {
        "sphere": Sphere((0, 0, 0), 1.0),
        "plane": Plane((0, 0, 1), 3.0),
        "rectangle": Rectangle((-1, -1, 2), (2, 0, 0), (0, 2, 0)),
        "box": Box((-1, -1, -1), (1, 1, 1)),
        "quadric": Quadric.cylinder(0.5, clip=[[-1, -1, -1], [1, 1, 1]]),
        "mesh": Mesh.icosphere(2),
        "instance": Instance(Sphere((0, 0, 0), 1.0), np.diag([2.0, 1.0, 0.5, 1.0])),
        "csg": CSG("difference", Box((-1, -1, -1), (1, 1, 1)), Sphere((0, 0, 1), 0.8)),
    }


def non_finite_rays() -> Rays:
    """Rays with NaN or infinite origins or directions, and zero directions."""
    bad = [np.nan, np.inf, -np.inf]
    O, D = [], []
    for b in bad:
        for k in range(3):
            o = np.array([0.0, 0.0, -5.0])
            o[k] = b
            O.append(o)
            D.append([0.0, 0.0, 1.0])
            d = np.array([0.0, 0.0, 1.0])
            d[k] = b
            O.append([0.0, 0.0, -5.0])
            D.append(d)
    O.append([0.0, 0.0, -5.0])
    D.append([0.0, 0.0, 0.0])
    return Rays(np.array(O), np.array(D))


def scene_of_everything() -> Scene:
    scene = Scene()
    for k, (name, shape) in enumerate(shapes().items()):
        scene.add(Instance(shape, np.eye(4) + np.pad(np.diag([0, 0, 0]), ((0, 1), (0, 1)))), name=name, index=k + 1)
    return scene


# -- NaN and Inf rays ----------------------------------------------------------------------


@pytest.mark.parametrize("name", list(shapes()))
@pytest.mark.parametrize("triangle", TRIANGLES)
@pytest.mark.parametrize("sphere", SPHERES)
def test_non_finite_rays_miss_every_shape(name, triangle, sphere):
    shape = shapes()[name]
    rays = non_finite_rays()
    options = TraceOptions(triangle=triangle, sphere=sphere)
    hits = shape.intersect(rays, options)
    assert not hits.hit.any() and (hits.prim == -1).all()
    assert not shape.occluded(rays, options).any()
    events = shape.all_hits(rays, options)
    assert (events.count == 0).all() and not events.inside0.any()


def test_non_finite_rays_miss_in_a_scene():
    scene = scene_of_everything()
    rays = non_finite_rays()
    for accel in ("none", "bvh"):
        options = TraceOptions(accel=accel)
        hits = scene.intersect(rays, options)
        assert not hits.hit.any() and (hits.obj == -1).all()
        assert not scene.occluded(rays, options).any()


def _median_time(fn, repeat: int = 7) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def test_non_finite_rays_are_not_slower_than_normal_rays():
    """Median over several runs, in one process; only the ratio is asserted (<= 2.5)."""
    scene = Scene()
    scene.add(Mesh.icosphere(4), name="mesh")
    scene.add(Sphere((3, 0, 0), 1.0), name="sphere")
    scene.add(Instance(Quadric.ellipsoid(radii=(1, 2, 1)), np.diag([1.0, 1.0, 1.0, 1.0]) + np.eye(4, k=3) * 0),
              name="ellipsoid")
    rng = np.random.default_rng(5)
    n = 20000
    O = np.column_stack((rng.uniform(-2, 5, n), rng.uniform(-2, 2, n), np.full(n, -10.0)))
    normal = Rays(O, np.broadcast_to([0.0, 0.0, 1.0], (n, 3)))
    bad = Rays(np.where(rng.uniform(size=(n, 1)) < 0.5, np.nan, O),
               np.where(rng.uniform(size=(n, 1)) < 0.5, [np.inf, 0.0, 1.0], [0.0, 0.0, 1.0]))
    bad.origins[~np.isnan(bad.origins[:, 0]) & np.isfinite(bad.directions[:, 0])] = np.nan
    assert not bad.valid.any()
    options = TraceOptions(triangle="watertight")
    scene.intersect(normal, options)  # build the structures
    t_normal = _median_time(lambda: scene.intersect(normal, options))
    t_bad = _median_time(lambda: scene.intersect(bad, options))
    ratio = t_bad / t_normal
    print(f"\nNaN/Inf rays: {t_bad * 1e3:.2f} ms, normal rays {t_normal * 1e3:.2f} ms, ratio {ratio:.3f}")
    assert ratio <= 2.5


# -- degenerate triangles ------------------------------------------------------------------


def degenerate_mesh() -> Mesh:
    """A good triangle (face 0) among zero-area, collinear and repeated-vertex ones."""
    V = np.array([
        [-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0],  # 0-2: the good triangle
        [0.0, 0.0, -1.0], [0.5, 0.0, -1.0], [1.0, 0.0, -1.0],  # 3-5: collinear
        [-1.0, -1.0, 0.0],  # 6: a duplicate of vertex 0
    ])
    F = np.array([[0, 1, 2], [3, 4, 5], [3, 3, 4], [0, 6, 1], [4, 4, 4], [6, 1, 2]])
    return Mesh(V, F)


@pytest.mark.parametrize("triangle", TRIANGLES + ("moller-trumbore",))
def test_degenerate_triangles_are_never_hit(triangle):
    mesh = degenerate_mesh()
    rng = np.random.default_rng(3)
    n = 2000
    O = np.column_stack((rng.uniform(-1.5, 1.5, (n, 2)), np.full(n, 5.0)))
    rays = Rays(O, np.broadcast_to([0.0, 0.0, -1.0], (n, 3)))
    # Also rays along the collinear triangle's line
    line = Rays(np.array([[-5.0, 0.0, -1.0], [0.5, 0.0, 4.0]]), np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]))
    for accel in ("none", "bvh"):
        if triangle == "moller-trumbore":
            from rtcore.shapes import triangles as tri

            rec = tri.build_records(triangle, mesh._P0, mesh._P1, mesh._P2)
            assert (rec[1:5, 9] == 0).all() and rec[5, 9] == 1
            continue
        options = TraceOptions(triangle=triangle, accel=accel)
        hits = mesh.intersect(rays, options)
        # Faces 0 and 5 are the same triangle (vertex 6 duplicates vertex 0): face 0 wins ties
        inside = (O[:, 1] > -1) & (np.abs(O[:, 0]) < (1 - O[:, 1]) / 2) & (O[:, 1] < 1)
        clear = inside & (np.abs(O[:, 0]) < (1 - O[:, 1]) / 2 - 1e-9) & (O[:, 1] > -1 + 1e-9)
        assert (hits.prim[clear] == 0).all()
        assert np.isin(hits.prim, [-1, 0, 5]).all()
        assert not hits.hit[~inside].any()
        assert not mesh.intersect(line, options).hit[0]
        assert (np.linalg.norm(mesh.face_normals[1:5], axis=1) == 0).all()


def test_mesh_of_only_degenerate_triangles_and_empty_mesh():
    V = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    rays = Rays(np.array([[0.5, 0.0, 1.0]]), np.array([[0.0, 0.0, -1.0]]))
    for mesh in (Mesh(V, [[0, 1, 2], [0, 0, 1]]), Mesh(np.zeros((0, 3)), np.zeros((0, 3), int))):
        for triangle in TRIANGLES:
            options = TraceOptions(triangle=triangle)
            assert not mesh.intersect(rays, options).hit.any()
            assert not mesh.occluded(rays, options).any()
            assert (mesh.all_hits(rays, options).count == 0).all()


# -- zero-scale and singular matrices ---------------------------------------------------------


@pytest.mark.parametrize("matrix", [
    np.diag([1.0, 1.0, 0.0, 1.0]),
    np.diag([0.0, 0.0, 0.0, 1.0]),
    np.array([[1.0, 1, 0, 0], [1, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),  # rank 2
    np.diag([1.0, 1.0, 1e-300, 1.0]),
])
def test_singular_instances_are_never_hit(matrix):
    for shape in (Sphere((0, 0, 0), 1.0), Mesh.cube(), Box((-1, -1, -1), (1, 1, 1))):
        inst = Instance(shape, matrix)
        rays = Rays(np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, -1.0], [1.0, 0, 0]]))
        assert not inst.intersect(rays).hit.any()
        assert not inst.occluded(rays).any()
        assert (inst.all_hits(rays).count == 0).all()
        assert not inst.contains(np.zeros((1, 3))).any()
        scene = Scene()
        scene.add(inst, name="flat")
        scene.add(Sphere((0, 0, -3), 1.0), name="ball", index=2)
        hits = scene.intersect(rays)
        assert hits.obj[0] == 1 and hits.t[0] == pytest.approx(7.0)


# -- empty scene, camera inside, coincident surfaces -----------------------------------------


def small_camera(eye=(0.0, -6.0, 0.0), target=(0.0, 0.0, 0.0)) -> Camera:
    return Camera.look_at(eye, target, width=16, height=12)


def test_empty_scene_renders_the_background():
    out = render(Scene(), small_camera(), passes=("combined", "depth", "index", "normal", "object"))
    assert np.isinf(out["depth"]).all()
    assert (out["index"] == 0).all() and (out["object"] == -1).all()
    assert (out["combined"][..., 3] == 0).all() and (out["normal"] == 0).all()


@pytest.mark.parametrize("shape", ["sphere", "mesh", "box"])
def test_camera_inside_an_object_sees_its_inside(shape):
    solid = {"sphere": Sphere((0, 0, 0), 2.0), "mesh": Mesh.icosphere(3, radius=2.0), "box": Box((-2,) * 3, (2,) * 3)}[shape]
    scene = Scene()
    scene.add(solid, name="room", index=4)
    camera = small_camera(eye=(0.1, 0.2, -0.3), target=(1.0, 0.5, 0.2))
    out = render(scene, camera, passes=("index", "distance", "normal"), options=TraceOptions(triangle="watertight"))
    assert (out["index"] == 4).all()
    # Every pixel sees the wall: between the inscribed and the circumscribed distance
    assert (out["distance"] > 1.0).all() and (out["distance"] < 4.0).all()
    # Normals face the camera (the inside of the wall)
    rays = camera.rays()
    n = out["normal"].reshape(-1, 3)
    assert (np.sum(n * rays.directions, axis=1) < 0).all()


def test_coincident_surfaces_go_to_the_first_object():
    scene = Scene()
    scene.add(Sphere((0, 0, 0), 1.0), name="first", index=1)
    scene.add(Sphere((0, 0, 0), 1.0), name="second", index=2)
    scene.add(Mesh.cube(2.0), name="cube", index=3)
    scene.add(Mesh.cube(2.0), name="cube again", index=4)
    rng = np.random.default_rng(4)
    n = 500
    O = np.column_stack((rng.uniform(-0.5, 0.5, (n, 2)), np.full(n, -5.0)))
    rays = Rays(O, np.broadcast_to([0.0, 0.0, 1.0], (n, 3)))
    for accel in ("none", "bvh"):
        hits = scene.intersect(rays, TraceOptions(accel=accel))
        # The cube's face z = -1 is nearer than the sphere's surface except at its centre
        assert np.isin(hits.obj, [0, 2]).all()
        assert (hits.obj[hits.t < 4.0 - 1e-12] == 2).all()
    # A mesh holding one triangle twice: the lower index wins
    tri = Mesh(np.array([[-1.0, -1, 0], [1, -1, 0], [0, 1, 0]]), [[0, 1, 2], [0, 1, 2]])
    hits = tri.intersect(Rays(np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 0.0, -1.0]])))
    assert hits.prim[0] == 0


def test_csg_of_a_shape_with_itself():
    A = Sphere((0, 0, 0), 1.0)
    rays = Rays(np.array([[0.0, 0.0, -5.0], [0.3, 0.2, -5.0]]), np.array([[0.0, 0.0, 1.0]] * 2))
    assert not CSG("difference", A, A).intersect(rays).hit.any()
    assert np.array_equal(CSG("union", A, A).intersect(rays).t, A.intersect(rays).t)
    assert np.array_equal(CSG("intersection", A, A).intersect(rays).t, A.intersect(rays).t)
