"""Triangle kernels and meshes (lecture §11, §12): agreement, watertightness, events, edge cases."""

import numpy as np
import pytest

from rtcore.rays import Rays, TraceOptions
from rtcore.shapes import triangles as T
from rtcore.shapes.mesh import Mesh

TESTS = ("lecture", "watertight")


def options(triangle, **kw):
    return TraceOptions(triangle=triangle, accel="none", **kw)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_pairs(rng, m, spread=0.2):
    """Random triangles, each with a ray aimed at a random barycentric point (some outside)."""
    P0, P1, P2 = (rng.uniform(-1, 1, (m, 3)) for _ in range(3))
    b = rng.uniform(-spread, 1 + spread, (m, 2))
    target = P0 + (P1 - P0) * b[:, :1] + (P2 - P0) * b[:, 1:]
    O = rng.uniform(-3, 3, (m, 3))
    D = unit(target - O)
    return P0, P1, P2, O, D, b


# -- kernels ---------------------------------------------------------------------------


def test_kernels_agree_away_from_edges():
    rng = np.random.default_rng(20131)
    m = 100_000
    P0, P1, P2, O, D, b = random_pairs(rng, m)
    tmin, tmax = np.full(m, 1e-6), np.full(m, np.inf)
    L = T.lecture_records(P0, P1, P2)
    V = T.vertex_records(P0, P1, P2)
    tl, ul, vl = T.lecture_test(L, O, D, tmin, tmax, 1e-6)
    tw, uw, vw = T.watertight_test(V, O, D, tmin, tmax)
    tm, um, vm = T.moller_trumbore_test(V, O, D, tmin, tmax)

    # Rays whose barycentrics are > 1e-6 from every edge, not parallel by the lecture's rule
    w = 1 - b[:, 0] - b[:, 1]
    away = (np.abs(b[:, 0]) > 1e-6) & (np.abs(b[:, 1]) > 1e-6) & (np.abs(w) > 1e-6)
    cos = np.abs(np.sum(L[:, 0:3] * D, axis=1))
    away &= cos >= 1e-6
    truth = (b[:, 0] >= 0) & (b[:, 1] >= 0) & (w >= 0)  # every target lies in front of O
    hits = away & truth
    assert 20_000 < hits.sum() < 60_000
    for name, t, u, v in (("lecture", tl, ul, vl), ("watertight", tw, uw, vw), ("moller", tm, um, vm)):
        np.testing.assert_array_equal(np.isfinite(t)[away], truth[away], err_msg=name)
        # t within 1e-12 relative, where the problem itself is not ill-conditioned
        good = hits & (cos >= 1e-3)
        rel = np.abs(t[good] - tm[good]) / tm[good]
        assert rel.max() <= 1e-12, (name, rel.max())
        # grazing rays: within the conditioning of the plane hit (error ~ eps / cos)
        rel_all = np.abs(t[hits] - tm[hits]) / tm[hits]
        assert (rel_all * cos[hits]).max() <= 1e-13, name
        # barycentrics: the ray's target
        good &= cos >= 1e-2
        np.testing.assert_allclose(u[good], b[good, 0], rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(v[good], b[good, 1], rtol=0, atol=1e-9, err_msg=name)
    print(f"\nkernel agreement: {away.sum()} rays away from edges, {hits.sum()} hits, "
          f"hit/miss identical for all three tests")


def test_kernels_respect_tmin_tmax_and_parallel_threshold():
    rng = np.random.default_rng(7)
    m = 2000
    P0, P1, P2, O, D, b = random_pairs(rng, m, spread=0.0)
    L, V = T.lecture_records(P0, P1, P2), T.vertex_records(P0, P1, P2)
    t_true, _, _ = T.moller_trumbore_test(V, O, D, np.zeros(m), np.full(m, np.inf))
    ok = np.isfinite(t_true)
    for kernel, rec, extra in ((T.lecture_test, L, (1e-6,)), (T.watertight_test, V, ()),
                               (T.moller_trumbore_test, V, ())):
        # The interval (tmin, tmax) is open at both ends
        t, u, v = kernel(rec, O, D, np.zeros(m), t_true * (1 - 1e-9), *extra)
        assert not np.isfinite(t[ok]).any()
        t, u, v = kernel(rec, O, D, t_true * (1 + 1e-9), np.full(m, np.inf), *extra)
        assert not np.isfinite(t[ok]).any()
        assert (u == 0).all() and (v == 0).all()
    # The lecture's rule: |N·Dray| < Threshold is no hit, even when the ray meets the triangle
    N = L[:, 0:3]
    in_plane = unit(np.cross(N, rng.normal(size=(m, 3))))
    almost = unit(in_plane + N * 0.5e-6)
    C = (P0 + P1 + P2) / 3
    t, _, _ = T.lecture_test(L, C - almost, almost, np.zeros(m), np.full(m, np.inf), 1e-6)
    assert not np.isfinite(t).any()
    above = unit(in_plane + N * 2e-6)
    t, _, _ = T.lecture_test(L, C - above, above, np.zeros(m), np.full(m, np.inf), 1e-6)
    assert np.isfinite(t).all()


def test_degenerate_triangles_never_hit():
    rng = np.random.default_rng(3)
    m = 500
    A = rng.uniform(-1, 1, (m, 3))
    B = rng.uniform(-1, 1, (m, 3))
    a, b = rng.integers(-64, 64, (2, m, 3)) / 64  # on a dyadic grid: collinear stays exact
    cases = {
        "repeated vertex": (A, B, B.copy()),
        "one point": (A, A.copy(), A.copy()),
        "collinear": (A, A + (B - A), A + 2 * (B - A)),
        "collinear between": (a, a + 0.25 * (b - a), a + 0.625 * (b - a)),
        "collinear far away": (a + 1e6, a + 1e6 + 0.5 * (b - a), a + 1e6 + 3 * (b - a)),
    }
    for name, (P0, P1, P2) in cases.items():
        assert T.degenerate(P0, P1, P2).all(), name
        L, V = T.lecture_records(P0, P1, P2), T.vertex_records(P0, P1, P2)
        assert np.isfinite(L).all() and np.isfinite(V).all()
        # Rays through the segment's middle from all directions
        O = rng.uniform(-3, 3, (m, 3))
        D = unit((P0 + P1 + P2) / 3 - O)
        args = (O, D, np.zeros(m), np.full(m, np.inf))
        for t, _, _ in (T.lecture_test(L, *args, 1e-6), T.watertight_test(V, *args), T.moller_trumbore_test(V, *args)):
            assert not np.isfinite(t).any(), name
    # In a mesh: only the proper triangle is ever hit
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [0.5, 0.5, 0]], float)
    mesh = Mesh(verts, [[0, 1, 1], [0, 1, 3], [1, 4, 2], [0, 1, 2]])
    assert (mesh.face_normals[:3] == 0).all()
    O = np.column_stack((rng.uniform(-0.5, 2.5, 400), rng.uniform(-0.5, 1.5, 400), np.ones(400)))
    rays = Rays(O, np.tile([0, 0, -1.0], (400, 1)))
    for tri in TESTS:
        hits = mesh.intersect(rays, options(tri))
        assert set(np.unique(hits.prim)) <= {-1, 3}
        inside = (O[:, 0] > 1e-6) & (O[:, 1] > 1e-6) & (O[:, 0] + O[:, 1] < 1 - 1e-6)
        np.testing.assert_array_equal(hits.hit, inside)


# -- constructors ----------------------------------------------------------------------


def edge_use(faces):
    e = np.sort(faces[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
    return np.unique(e, axis=0, return_counts=True)[1]


@pytest.mark.parametrize("subdivisions, n_vert, n_face", [(1, 12, 20), (2, 42, 80), (3, 162, 320), (4, 642, 1280)])
def test_icosphere_is_blender_like_and_closed(subdivisions, n_vert, n_face):
    center = np.array([0.5, -1.0, 2.0])
    mesh = Mesh.icosphere(subdivisions, radius=2.5, center=center)
    assert mesh.vertices.shape == (n_vert, 3) and mesh.faces.shape == (n_face, 3)
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices - center, axis=1), 2.5, rtol=1e-14)
    assert (edge_use(mesh.faces) == 2).all()  # closed, manifold
    assert np.unique(mesh.faces).size == n_vert
    outward = np.sum(mesh.face_normals * (mesh._P0 - center), axis=1)
    assert (outward > 0).all()
    assert np.allclose(mesh.vertices[np.argmax(mesh.vertices[:, 2])], center + [0, 0, 2.5])


def test_uv_sphere_cube_grid_constructors():
    s = Mesh.uv_sphere(32, 16)
    assert s.vertices.shape == (482, 3) and s.faces.shape == (960, 3)  # Blender's default UV sphere
    assert (edge_use(s.faces) == 2).all()
    assert (np.sum(s.face_normals * s._P0, axis=1) > 0).all()
    assert s.uvs.shape == (960, 3, 2) and s.uvs.min() >= 0 and s.uvs.max() <= 1
    c = Mesh.cube(size=3.0, center=(1, 2, 3))
    assert c.faces.shape == (12, 3) and (edge_use(c.faces) == 2).all()
    np.testing.assert_array_equal(c.bounds(), [[-0.5, 0.5, 1.5], [2.5, 3.5, 4.5]])
    assert (np.sum(c.face_normals * (c._P0 - [1, 2, 3]), axis=1) > 0).all()
    g = Mesh.grid_plane(4, 3, size=2.0)
    assert g.faces.shape == (24, 3) and g.vertices.shape == (20, 3)
    np.testing.assert_array_equal(g.face_normals, np.tile([0, 0, 1.0], (24, 1)))


# -- mesh queries ----------------------------------------------------------------------


@pytest.mark.parametrize("tri", TESTS)
@pytest.mark.parametrize("corner", [False, True])
def test_plane_mesh_interpolation_is_exact(tri, corner):
    rng = np.random.default_rng(12)
    g = Mesh.grid_plane(5, 3, size=2.0)
    x, y = g.vertices[:, 0], g.vertices[:, 1]
    # Fields linear in position: interpolation must reproduce them exactly
    normals = np.column_stack((0.1 * x, 0.2 * y + 0.05, np.ones_like(x)))
    uvs = np.column_stack((0.5 * x + 0.5 - 0.25 * y, 2.0 * y + 1.0))
    if corner:
        normals, uvs = normals[g.faces], uvs[g.faces]
    mesh = Mesh(g.vertices, g.faces, normals=normals, uvs=uvs)
    n = 5000
    target = np.column_stack((rng.uniform(-0.99, 0.99, n), rng.uniform(-0.99, 0.99, n), np.zeros(n)))
    O = target + unit(rng.normal(size=(n, 3)) * [1, 1, 0.2] + [0, 0, 1.5]) * rng.uniform(0.5, 4, (n, 1))
    rays = Rays(O, unit(target - O))
    hits = mesh.intersect(rays, options(tri))
    assert hits.hit.all()
    P = rays.point(hits.t)
    np.testing.assert_allclose(P, target, rtol=0, atol=1e-12)
    expected_n = unit(np.column_stack((0.1 * P[:, 0], 0.2 * P[:, 1] + 0.05, np.ones(n))))
    np.testing.assert_allclose(hits.shading_normal, expected_n, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(hits.normal, np.tile([0, 0, 1.0], (n, 1)))
    expected_uv = np.column_stack((0.5 * P[:, 0] + 0.5 - 0.25 * P[:, 1], 2.0 * P[:, 1] + 1.0))
    np.testing.assert_allclose(mesh.interpolate_uv(hits.prim, hits.uv), expected_uv, rtol=0, atol=1e-12)
    # §12: P = w·P0 + u·P1 + v·P2
    u, v = hits.uv[:, 0:1], hits.uv[:, 1:2]
    bary = (1 - u - v) * mesh._P0[hits.prim] + u * mesh._P1[hits.prim] + v * mesh._P2[hits.prim]
    np.testing.assert_allclose(bary, P, rtol=0, atol=1e-12)


def test_icosphere_from_inside_always_hits_watertight():
    rng = np.random.default_rng(2013)
    center = np.array([3.1, -2.7, 0.4])
    mesh = Mesh.icosphere(4, radius=1.7, center=center)
    # Aim at every vertex and every edge midpoint (the cracks a test can leak through)
    edges = np.unique(np.sort(mesh.faces[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1), axis=0)
    targets = np.concatenate((mesh.vertices, 0.5 * (mesh.vertices[edges[:, 0]] + mesh.vertices[edges[:, 1]])))
    O = center + rng.normal(size=targets.shape) * 0.25
    rays = Rays(O, unit(targets - O))
    misses = {}
    for tri in TESTS:
        hits = mesh.intersect(rays, options(tri))
        misses[tri] = int((~hits.hit).sum())
        found = hits.hit
        np.testing.assert_allclose(hits.t[found], np.linalg.norm(targets - O, axis=1)[found], rtol=1e-12)
    # Random directions too
    dirs = unit(rng.normal(size=(4000, 3)))
    random_rays = Rays(center + rng.normal(size=(4000, 3)) * 0.3, dirs)
    random_misses = int((~mesh.intersect(random_rays, options("watertight")).hit).sum())
    print(f"\nrays from inside at {len(rays)} vertex/edge targets: misses watertight={misses['watertight']}, "
          f"lecture={misses['lecture']}; random directions: watertight misses {random_misses} of 4000")
    assert misses["watertight"] == 0
    assert random_misses == 0
    assert mesh.occluded(rays, options("watertight")).all()


@pytest.mark.parametrize("tri", TESTS)
def test_lecture_and_watertight_agree_on_a_mesh(tri):
    rng = np.random.default_rng(99)
    mesh = Mesh.icosphere(3)
    n = 3000
    O = unit(rng.normal(size=(n, 3))) * 4
    D = unit(rng.normal(size=(n, 3)) * 0.4 - O)
    rays = Rays(O, D)
    ref = mesh.intersect(rays, options("watertight" if tri == "lecture" else "lecture"))
    hits = mesh.intersect(rays, options(tri))
    w = 1 - ref.uv.sum(axis=1)
    away = ref.hit & (np.minimum(w, ref.uv.min(axis=1)) > 1e-6)
    np.testing.assert_array_equal(hits.prim[away], ref.prim[away])
    np.testing.assert_allclose(hits.t[away], ref.t[away], rtol=1e-12)
    np.testing.assert_array_equal(hits.hit[~ref.hit & ~hits.hit], False)
    assert away.sum() > n // 3


@pytest.mark.parametrize("tri", TESTS)
def test_all_hits_of_a_closed_mesh(tri):
    rng = np.random.default_rng(5)
    center = np.array([0.2, 0.1, -0.3])
    mesh = Mesh.icosphere(3, center=center)
    n = 2000
    # From outside towards the middle: enter, then leave
    O = center + unit(rng.normal(size=(n, 3))) * 3
    aim = center + unit(rng.normal(size=(n, 3))) * rng.uniform(0, 0.9, (n, 1))  # inradius ~0.98
    D = unit(aim - O)
    ev = mesh.all_hits(Rays(O, D), options(tri))
    first = mesh.intersect(Rays(O, D), options(tri))
    assert (ev.count == 2).all()
    assert ev.entering[:, 0].all() and not ev.entering[:, 1].any()
    assert (ev.t[:, 0] < ev.t[:, 1]).all()
    np.testing.assert_array_equal(ev.t[:, 0], first.t)
    np.testing.assert_array_equal(ev.prim[:, 0], first.prim)
    assert not ev.inside0.any()
    assert (np.sum(ev.normal[:, 0] * D, axis=1) < 0).all() and (np.sum(ev.normal[:, 1] * D, axis=1) > 0).all()
    # Cut short by tmax between the two crossings: one event, still starting outside
    tmax = 0.5 * (ev.t[:, 0] + ev.t[:, 1])
    short = mesh.all_hits(Rays(O, D, tmax=tmax), options(tri))
    assert (short.count == 1).all() and short.entering[:, 0].all() and not short.inside0.any()
    # Starting between them (inside): one exit, inside0
    inner = mesh.all_hits(Rays(O + D * tmax[:, None], D), options(tri))
    assert (inner.count == 1).all() and not inner.entering[:, 0].any() and inner.inside0.all()
    # ... and inside0 holds even when tmax stops short of the surface
    stuck = mesh.all_hits(Rays(O + D * tmax[:, None], D, tmax=1e-3), options(tri))
    assert (stuck.count == 0).all() and stuck.inside0.all()


def test_all_hits_through_vertices_counts_each_crossing_once():
    mesh = Mesh.icosphere(3)
    # From outside straight through two opposite vertices (poles): several triangles each
    O = np.array([[0, 0, 3.0], [0, 0, -3.0]])
    D = np.array([[0, 0, -1.0], [0, 0, 1.0]])
    ev = mesh.all_hits(Rays(O, D), options("watertight"))
    np.testing.assert_array_equal(ev.count, [2, 2])
    np.testing.assert_allclose(ev.t[:, :2], [[2, 4], [2, 4]], rtol=1e-14)
    np.testing.assert_array_equal(ev.entering[:, :2], [[True, False], [True, False]])


def test_cube_hits_match_the_slab_method():
    rng = np.random.default_rng(8)
    cube = Mesh.cube(size=2.0, center=(1, 1, 1))
    n = 4000
    O = rng.uniform(-3, 5, (n, 3))
    D = unit(rng.uniform(0.2, 1.8, (n, 3)) - O)
    # Slab method, closed form
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (0 - O) / D, (2 - O) / D
    tnear = np.minimum(t1, t2).max(axis=1)
    tfar = np.maximum(t1, t2).min(axis=1)
    expected = np.where(tnear > 1e-6, tnear, tfar)
    axis = np.where(tnear > 1e-6, np.argmax(np.minimum(t1, t2), axis=1), np.argmin(np.maximum(t1, t2), axis=1))
    for tri in TESTS:
        hits = cube.intersect(Rays(O, D), options(tri))
        assert hits.hit.all()
        np.testing.assert_allclose(hits.t, expected, rtol=1e-12)
        P = Rays(O, D).point(hits.t)
        sign = np.sign(P[np.arange(n), axis] - 1)
        expected_n = np.zeros((n, 3))
        expected_n[np.arange(n), axis] = sign
        np.testing.assert_array_equal(hits.normal, expected_n)


def test_contains():
    rng = np.random.default_rng(11)
    center = np.array([1.0, -2.0, 0.5])
    mesh = Mesh.icosphere(3, radius=2.0, center=center)
    inradius = np.min(np.sum(mesh.face_normals * (mesh._P0 - center), axis=1))
    p = center + rng.uniform(-2.5, 2.5, (3000, 3))
    r = np.linalg.norm(p - center, axis=1)
    clear = (r < inradius * (1 - 1e-9)) | (r > 2.0 * (1 + 1e-9))
    np.testing.assert_array_equal(mesh.contains(p)[clear], r[clear] < inradius)
    cube = Mesh.cube(size=2.0)
    q = rng.uniform(-1.5, 1.5, (2000, 3))
    np.testing.assert_array_equal(cube.contains(q), np.abs(q).max(axis=1) < 1)
    assert not Mesh(np.zeros((0, 3)), np.zeros((0, 3), int)).contains(q).any()


def test_nearest_ties_go_to_the_lowest_triangle():
    tri_a = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    tri_b = [[0, 0, 1], [1, 0, 1], [0, 1, 1]]  # farther from rays coming from below
    verts = np.array(tri_b + tri_a + tri_a + tri_b, float)
    faces = np.arange(12).reshape(4, 3)
    mesh = Mesh(verts, faces)
    rng = np.random.default_rng(1)
    O = np.column_stack((rng.uniform(0.05, 0.45, 200), rng.uniform(0.05, 0.45, 200), np.full(200, -1.0)))
    rays = Rays(O, np.tile([0, 0, 1.0], (200, 1)))
    for tri in TESTS:
        np.testing.assert_array_equal(mesh.intersect(rays, options(tri)).prim, 1)
        # from above, the two copies of tri_b tie: index 0 wins over 3
        down = Rays(O + [0, 0, 3], np.tile([0, 0, -1.0], (200, 1)))
        np.testing.assert_array_equal(mesh.intersect(down, options(tri)).prim, 0)


def test_smooth_shading_and_flat_default():
    rng = np.random.default_rng(4)
    n = 1000
    O = unit(rng.normal(size=(n, 3))) * 3
    rays = Rays(O, unit(rng.normal(size=(n, 3)) * 0.2 - O))
    flat = Mesh.icosphere(3)
    hits = flat.intersect(rays, options("watertight"))
    np.testing.assert_array_equal(hits.shading_normal, hits.normal)
    # Radial vertex normals: the shading normal is close to radial, closer than the flat one
    smooth = Mesh.icosphere(3, smooth=True)
    s = smooth.intersect(rays, options("watertight"))
    radial = unit(rays.point(s.t))
    assert (np.sum(s.shading_normal * radial, axis=1) > np.sum(s.normal * radial, axis=1) - 1e-12).all()
    np.testing.assert_allclose(np.linalg.norm(s.shading_normal, axis=1), 1, rtol=1e-14)
    # smooth=True without normals: area-weighted vertex normals, radial by symmetry at the poles
    computed = Mesh(smooth.vertices, smooth.faces, smooth=True)
    pole = computed.intersect(Rays([[0, 0, 3.0]], [[0, 0, -1.0]]), options("watertight"))
    np.testing.assert_allclose(pole.shading_normal, [[0, 0, 1.0]], atol=1e-12)


def test_invalid_rays_miss_and_structures_are_shared():
    mesh = Mesh.icosphere(2)
    O = np.array([[0.1, 0.05, 3.0], [0, 0, 3.0], [np.nan, 0, 3], [0, 0, 3.0]])
    D = np.array([[0, 0, -1.0], [0, 0, 0], [0, 0, -1.0], [np.inf, 0, -1]])
    for tri in TESTS:
        hits = mesh.intersect(Rays(O, D), options(tri))
        np.testing.assert_array_equal(hits.hit, [True, False, False, False])
        np.testing.assert_array_equal(mesh.occluded(Rays(O, D), options(tri)), [True, False, False, False])
        np.testing.assert_array_equal(mesh.all_hits(Rays(O, D), options(tri)).count, [2, 0, 0, 0])
    # Built once per accelerator kind; an unregistered kind is an error naming the known ones
    assert mesh.structure("none") is mesh.structure("none")
    assert mesh.structure("octree") is not None
    with pytest.raises(ValueError, match="accel='kdtree': available are none, bounds, grid, octree, bvh"):
        mesh.structure("kdtree")


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(vertices=np.zeros((4, 2)), faces=[[0, 1, 2]]), "vertices"),
        (dict(vertices=[[0, 0, np.nan]] * 3, faces=[[0, 1, 2]]), "vertices"),
        (dict(vertices=np.zeros((3, 3)), faces=[[0, 1, 2.0]]), "faces"),
        (dict(vertices=np.zeros((3, 3)), faces=[[0, 1, 3]]), "faces"),
        (dict(vertices=np.zeros((3, 3)), faces=[[0, 1, -1]]), "faces"),
        (dict(vertices=np.zeros((3, 3)), faces=[0, 1, 2]), "faces"),
        (dict(vertices=np.zeros((3, 3)), faces=[[0, 1, 2]], normals=np.zeros((2, 3))), "normals"),
        (dict(vertices=np.zeros((3, 3)), faces=[[0, 1, 2]], normals=np.zeros((1, 3, 2))), "normals"),
        (dict(vertices=np.zeros((3, 3)), faces=[[0, 1, 2]], uvs=np.zeros((3, 3))), "uvs"),
        (dict(vertices=np.zeros((3, 3)), faces=[[0, 1, 2]], uvs=[[["a", 0]] * 3]), "uvs"),
        (dict(vertices=np.zeros((3, 3)), faces=[[0, 1, 2]], smooth="yes"), "smooth"),
    ],
)
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises(ValueError) as err:
        Mesh(**kwargs)
    message = str(err.value)
    assert field in message and "\n" not in message


def test_constructor_params_are_kept_and_inputs_untouched():
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    faces = np.array([[0, 1, 2]], np.int32)
    mesh = Mesh(verts, faces, normals=np.tile([0, 0, 1.0], (3, 1)), uvs=np.zeros((1, 3, 2)), smooth=True)
    assert mesh.faces.dtype == np.int64 and mesh.smooth is True and mesh.kind == "mesh"
    np.testing.assert_array_equal(mesh.vertices, verts)
    with pytest.raises(ValueError):
        mesh.vertices[0, 0] = 5.0  # read-only: the cached structures stay valid
    verts[0, 0] = 9.0
    assert mesh.vertices[0, 0] == 0.0
    empty = Mesh(np.zeros((0, 3)), np.zeros((0, 3), int))
    assert not empty.intersect(Rays([[0, 0, 0.0]], [[1, 0, 0.0]])).hit.any()
    assert np.isinf(empty.bounds()).all()


@pytest.mark.parametrize("tri", TESTS)
def test_every_registered_accelerator_matches_brute_force(tri):
    from rtcore import accel

    rng = np.random.default_rng(21)
    mesh = Mesh.icosphere(3, center=(0.3, 0, 0))
    n = 1500
    O = unit(rng.normal(size=(n, 3))) * rng.uniform(0.2, 3, (n, 1))
    rays = Rays(O, unit(rng.normal(size=(n, 3))), tmax=rng.uniform(0.5, 6, n))
    ref = mesh.intersect(rays, options(tri))
    ref_events = mesh.all_hits(rays, options(tri))
    for kind in accel.available():
        opt = TraceOptions(triangle=tri, accel=kind)
        hits = mesh.intersect(rays, opt)
        np.testing.assert_array_equal(hits.t, ref.t, err_msg=kind)
        np.testing.assert_array_equal(hits.prim, ref.prim, err_msg=kind)
        np.testing.assert_array_equal(mesh.occluded(rays, opt), ref.hit, err_msg=kind)
        events = mesh.all_hits(rays, opt)
        np.testing.assert_array_equal(events.t, ref_events.t, err_msg=kind)
        np.testing.assert_array_equal(events.inside0, ref_events.inside0, err_msg=kind)


# -- the three queries agree on extreme rays ---------------------------------------------


def _far_rays():
    """The fuzzer's failing batch: a ray from (1e300, 0, 0) at the icosphere, with
    invalid zero-direction rays around it."""
    O = np.array([[0, 0, 0.0], [1e300, 0, 0], [1, 2, 3.0]])
    D = np.array([[0, 0, 0.0], [-1, 0, 0], [0, 0, 0.0]])
    return Rays(O, D)


def _check_agree(mesh, rays, opt):
    hits = mesh.intersect(rays, opt)
    first = mesh.all_hits(rays, opt).first()
    np.testing.assert_array_equal(first.hit, hits.hit)
    np.testing.assert_array_equal(first.t, hits.t)  # bit-identical
    np.testing.assert_array_equal(mesh.occluded(rays, opt), hits.hit)
    return hits


@pytest.mark.parametrize(
    "accel",
    ["none", "bvh"],
)
@pytest.mark.parametrize("order", [TESTS, TESTS[::-1]])
def test_queries_agree_on_a_ray_from_1e300(order, accel):
    mesh = Mesh.icosphere(2)  # fresh: no records or structures cached yet
    rays = _far_rays()
    for tri in order:
        opt = TraceOptions(triangle=tri, accel=accel)
        hits = _check_agree(mesh, rays, opt)
        np.testing.assert_array_equal(hits.hit, [False, True, False])
        assert hits.t[1] == 1e300


@pytest.mark.parametrize(
    "accel, exponents",
    [("none", (8, 30)), ("bvh", (8, 12)), ("bvh", (16, 30))],
)
@pytest.mark.parametrize("tri", TESTS)
def test_queries_agree_on_far_rays(tri, accel, exponents):
    # From 1e9 on, the sphere's entry and exit are closer than EVENT_MERGE (relative)
    # and from ~1e16 they round to one t: all_hits must still start with
    # intersect's hit, never cancel it
    rng = np.random.default_rng(31)
    mesh = Mesh.icosphere(2)  # inradius ~0.79
    n = 300
    # Along an axis (exact origins, so the rays do pass through the sphere)
    axis = rng.integers(0, 3, n)
    sign = rng.choice([-1.0, 1.0], n)
    O = rng.uniform(-0.6, 0.6, (n, 3))
    O[np.arange(n), axis] = sign * 10.0 ** rng.uniform(*exponents, n)
    D = np.zeros((n, 3))
    D[np.arange(n), axis] = -sign
    rays = Rays(O, D)
    opt = TraceOptions(triangle=tri, accel=accel)
    hits = _check_agree(mesh, rays, opt)
    if accel != "none":
        # ... and the structure finds what brute force finds
        ref = mesh.intersect(rays, opt.with_(accel="none"))
        np.testing.assert_array_equal(hits.t, ref.t)
        np.testing.assert_array_equal(hits.prim, ref.prim)
    if tri == "watertight":  # (the lecture's test loses u, v that far away)
        assert hits.hit.all()
        # Entry then exit (one cluster when they round together): parity unchanged
        ev = mesh.all_hits(rays, opt)
        np.testing.assert_array_equal(ev.count, 2)
        assert ev.entering[:, 0].all() and not ev.entering[:, 1].any() and not ev.inside0.any()


# -- traversal statistics ---------------------------------------------------------------


def _counted_rays(n, rng):
    """Rays with pixel ids from outside at the unit sphere's region, every 7th invalid."""
    O = unit(rng.normal(size=(n, 3))) * 3
    D = unit(rng.uniform(-0.9, 0.9, (n, 3)) - O)
    D[::7] = 0.0
    return Rays(O, D, ids=np.arange(n)[::-1].copy())  # ids not the row order


@pytest.mark.parametrize("query", ["intersect", "occluded", "all_hits"])
def test_stats_count_the_pair_tests(query):
    from rtcore import stats

    rng = np.random.default_rng(41)
    mesh = Mesh.icosphere(4)
    F = len(mesh.faces)
    assert F == 1280
    n = 200
    rays = _counted_rays(n, rng)
    valid = np.zeros(n, dtype=bool)
    valid[rays.ids] = rays.valid
    # Brute force: F tests for each valid ray, none for the invalid ones
    with stats.collect(n) as c:
        getattr(mesh, query)(rays, options("watertight"))
    np.testing.assert_array_equal(c.tests, np.where(valid, F, 0))
    # BVH: far fewer on average, at least one for every ray that hits
    hit = np.zeros(n, dtype=bool)
    hit[rays.ids] = mesh.intersect(rays, options("watertight")).hit
    assert hit.sum() > n // 2
    with stats.collect(n) as c:
        getattr(mesh, query)(rays, TraceOptions(triangle="watertight", accel="bvh"))
    assert c.tests.mean() < F / 20  # measured: 9 (nearest), 8 (any), 23 (all) of 1280
    assert (c.tests[hit] >= 1).all() and (c.visits[hit] >= 1).all()
    assert (c.tests[~valid] == 0).all()
    # Nobody counting, or rays without ids: nothing recorded, same answers
    with stats.collect(n) as c:
        getattr(mesh, query)(Rays(rays.origins, rays.directions), options("watertight"))
    assert not c.tests.any() and not c.visits.any()
