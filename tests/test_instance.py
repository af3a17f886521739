"""Transformed objects (lecture §13): an instance equals the shape transformed by hand."""

import numpy as np
import pytest

from rtcore import Box, Instance, Mesh, Quadric, Rays, Scene, Sphere, TraceOptions


def random_rays(rng, n, spread=4.0, target=1.5):
    origins = rng.uniform(-spread, spread, (n, 3))
    d = rng.uniform(-target, target, (n, 3)) - origins
    return Rays(origins, d / np.linalg.norm(d, axis=1, keepdims=True))


def random_affine(rng, *, negative=False, shear=True):
    L = np.diag(rng.uniform(0.3, 2.5, 3))
    if shear:
        L = L + np.triu(rng.uniform(-0.6, 0.6, (3, 3)), 1)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    L = q @ L
    if negative:
        L[:, 0] *= -1
    M = np.eye(4)
    M[:3, :3] = L
    M[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return M


def test_scaled_unit_sphere_equals_the_ellipsoid_quadric():
    rng = np.random.default_rng(21)
    radii = np.array([1.7, 0.6, 1.1])
    center = np.array([0.3, -0.2, 0.5])
    M = np.diag([*radii, 1.0])
    M[:3, 3] = center
    inst = Instance(Sphere((0, 0, 0), 1.0), M)
    quad = Quadric.ellipsoid(center, radii)
    rays = random_rays(rng, 20000)
    a, b = inst.intersect(rays), quad.intersect(rays)
    np.testing.assert_array_equal(a.hit, b.hit)
    assert a.hit.sum() > 5000
    np.testing.assert_allclose(a.t[a.hit], b.t[b.hit], rtol=1e-10)
    np.testing.assert_allclose(a.normal[a.hit], b.normal[b.hit], atol=1e-8)


@pytest.mark.parametrize("negative", [False, True])
def test_instance_of_a_mesh_equals_the_transformed_mesh(negative):
    rng = np.random.default_rng(22 + negative)
    mesh = Mesh.icosphere(2)
    M = random_affine(rng, negative=negative)
    moved = Mesh(mesh.vertices @ M[:3, :3].T + M[:3, 3], mesh.faces)
    if negative:  # a mirror reverses the winding; keep the moved mesh's normals outward
        moved = Mesh(moved.vertices, mesh.faces[:, ::-1])
    inst = Instance(mesh, M)
    rays = random_rays(rng, 5000)
    a, b = inst.intersect(rays), moved.intersect(rays)
    same = a.hit & b.hit
    # Hit/miss may differ only at edges (rounding); hit distances agree to rounding
    assert (a.hit != b.hit).sum() <= 2
    assert same.sum() > 1000
    np.testing.assert_allclose(a.t[same], b.t[same], rtol=1e-9)
    np.testing.assert_allclose(a.normal[same], b.normal[same], atol=1e-9)
    # Outward normals: from the centre outwards
    P = rays.point(np.where(same, a.t, 0))[same]
    assert (np.einsum("ij,ij->i", a.normal[same], P - M[:3, 3]) > 0).all()


def test_sheared_box_normals_use_the_inverse_transpose():
    rng = np.random.default_rng(24)
    M = random_affine(rng)
    inst = Instance(Box((-1, -1, -1), (1, 1, 1)), M)
    rays = random_rays(rng, 5000)
    hits = inst.intersect(rays)
    assert hits.hit.sum() > 1000
    # Each normal is perpendicular to the two transformed edges of its face
    P = rays.point(np.where(hits.hit, hits.t, 0))[hits.hit]
    n = hits.normal[hits.hit]
    local = (P - M[:3, 3]) @ np.linalg.inv(M[:3, :3]).T
    axis = np.argmax(np.abs(local), axis=1)
    for k in range(3):
        rows = axis == k
        for e in range(3):
            if e != k:
                assert np.abs(n[rows] @ M[:3, e]).max() < 1e-9
    # The hit points lie on the box surface in object space
    np.testing.assert_allclose(np.abs(local).max(axis=1), 1.0, atol=1e-9)


def test_singular_matrix_is_never_hit():
    M = np.diag([1.0, 0.0, 1.0, 1.0])
    inst = Instance(Sphere((0, 0, 0), 1.0), M)
    rays = random_rays(np.random.default_rng(25), 100)
    assert not inst.intersect(rays).hit.any()
    assert not inst.occluded(rays).any()
    assert not np.isfinite(inst.all_hits(rays).t).any()


@pytest.mark.parametrize(
    "matrix, message",
    [(np.eye(3), "4x4"), (np.full((4, 4), np.nan), "NaN"), (np.ones((4, 4)), "last row")],
)
def test_bad_matrices_name_the_problem(matrix, message):
    with pytest.raises(ValueError, match=message):
        Instance(Sphere((0, 0, 0), 1.0), matrix)


def test_one_matrix_per_ray_gives_the_bits_of_each_instance():
    """rays_to_object / normals_to_world with gathered (N, 3, 4) matrices (the grouped top
    level) equal each instance's own transform, bit for bit."""
    from rtcore.shapes.instance import normals_to_world, rays_to_object

    rng = np.random.default_rng(26)
    instances = [Instance(Sphere((0, 0, 0), 1.0), random_affine(rng, negative=k % 2 == 1)) for k in range(5)]
    rays = random_rays(rng, 2000)
    which = rng.integers(0, 5, len(rays))
    Minv = np.array([inst.object_from_world[:3] for inst in instances])[which]
    O, D, tmin, tmax, scale = rays_to_object(Minv, rays.origins, rays.directions, rays.tmin, rays.tmax)
    n = rng.normal(size=(len(rays), 3))
    world_n = normals_to_world(Minv, n)
    for k, inst in enumerate(instances):
        rows = which == k
        local, s = inst.to_object(rays.subset(rows))
        np.testing.assert_array_equal(O[rows], local.origins)
        np.testing.assert_array_equal(D[rows], local.directions)
        np.testing.assert_array_equal(tmax[rows], local.tmax)
        np.testing.assert_array_equal(scale[rows], s)
        np.testing.assert_array_equal(world_n[rows], inst.normals_to_world(n[rows]))


def test_instance_of_nothing_is_empty_not_unbounded():
    """An instance of a singular instance (or of an empty mesh) has an empty box: the scene's
    top level hands it no rays (it was unbounded, handed every ray)."""
    flat = Instance(Sphere((0, 0, 0), 1.0), np.diag([1.0, 0.0, 1.0, 1.0]))
    empty = Mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    for inner in (flat, empty):
        lo, hi = Instance(inner, random_affine(np.random.default_rng(27))).bounds()
        assert (lo > hi).all()
    scene = Scene()
    scene.add(Instance(flat, np.eye(4)), name="nothing")
    scene.add(Sphere((0, 0, 0), 1.0), name="ball")
    rays = random_rays(np.random.default_rng(28), 100)
    assert [k for k, _ in scene.object_rays(rays, TraceOptions())] == [1]
    assert not (scene.intersect(rays).obj == 0).any()
