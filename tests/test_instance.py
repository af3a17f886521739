"""Transformed objects (lecture §13): an instance equals the shape transformed by hand."""

import numpy as np
import pytest

from rtcore import Box, Instance, Mesh, Quadric, Rays, Sphere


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
