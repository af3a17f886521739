"""The light buffer (rtcore/lightbuffer/) against its slow twin, the traversal: per shadow ray,
the same blocked / not blocked as ``Scene.occluded`` on the random scenes of the accel tests and
on purpose-built traps (covered cells, rays straying across edges, rays on and through sheared
instances, grazing rays under the lecture Threshold), with both triangle tests; the sun's grid
(hard and soft); auto's choices; and trace mode identical either way."""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import lightbuffer
from rtcore.camera import Camera
from rtcore.shapes.instance import Instance
from rtcore.rays import Rays, TraceOptions
from rtcore.scene import Light, Scene
from rtcore.shapes.mesh import Mesh
from rtcore.spawn import spawn_rays
from tests.scenes_random import random_scene

TESTS = ("lecture", "watertight")


def shadow_rays(scene, camera, light_point, options):
    """The shadow rays from the camera's visible points towards ``light_point``, as trace mode
    spawns them (offset along the normal, ending just short of the light)."""
    hits = scene.intersect(camera.rays(), options)
    seen = np.flatnonzero(hits.hit)
    rays = camera.rays()
    P = rays.origins[seen] + rays.directions[seen] * hits.t[seen, None]
    Ng = hits.normal[seen]
    to = light_point - P
    distance = np.sqrt((to * to).sum(axis=1))
    L = to / distance[:, None]
    Ng = np.where(((Ng * L).sum(axis=1) < 0)[:, None], -Ng, Ng)
    shadow = spawn_rays(P, L, Ng, rule=options.spawn, threshold=options.threshold)
    shadow.tmax = np.minimum(shadow.tmax, distance * (1 - 1e-9))
    return shadow


def assert_same(scene, rays, light_point, options):
    got = lightbuffer.occluded(scene, rays, options, light_point)
    want = scene.occluded(rays, options)
    differ = np.flatnonzero(got != want)
    assert not len(differ), f"{len(differ)} of {len(rays)} shadow rays differ, first {differ[:5]}"
    return got


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("triangle", TESTS)
def test_random_scenes(seed, triangle):
    scene, camera = random_scene(seed, 48, 36)
    options = TraceOptions(triangle=triangle)
    light = np.random.default_rng(seed).uniform((-3, -3, 2), (3, 5, 5))
    got = assert_same(scene, shadow_rays(scene, camera, light, options), light, options)
    assert 0.05 < got.mean() < 0.95  # some blocked, some lit


def _ground_and_blockers():
    scene = Scene()
    scene.add(Mesh.grid_plane(8, 8, size=12.0), index=1)
    scene.add(Mesh.icosphere(3, radius=0.7, center=(0.3, 0.2, 1.0)), index=2)
    cube = Mesh.cube(0.5)
    for k in range(6):
        M = np.eye(4)
        M[:3, :3] *= (1.0, -1.0, 1.0) if k % 2 else (1.0, 1.0, 1.0)  # negative scale too
        M[0, 1] = 0.3 * (k % 3)  # sheared
        M[:3, 3] = (k - 2.5, -1.5, 0.6)
        scene.add(Instance(cube, M), index=3 + k)
    camera = Camera.look_at((0.0, -7.0, 4.0), (0, 0, 0.5), width=48, height=36)
    return scene, camera


@pytest.mark.parametrize("triangle", TESTS)
@pytest.mark.parametrize("light", [(0.5, 0.4, 4.0), (0.0, 0.0, 1.0 + 0.7 + 1e-3), (5.0, 5.0, 0.3), (0.0, 0.0, 2.5)])
def test_traps(triangle, light):
    """A light on the diagonals of the cube's faces (corner and edge cells), just above a sphere
    (triangles near the light), low over the ground (grazing), over instances with negative
    scale and shear."""
    scene, camera = _ground_and_blockers()
    options = TraceOptions(triangle=triangle)
    light = np.asarray(light)
    assert_same(scene, shadow_rays(scene, camera, light, options), light, options)


def test_rays_on_cell_edges_and_through_vertices():
    """Rays aimed at the light exactly through mesh vertices and along the cube's face diagonals."""
    scene = Scene()
    mesh = Mesh.grid_plane(16, 16, size=4.0)
    scene.add(mesh, index=1)
    light = np.array([0.0, 0.0, 2.0])
    targets = np.concatenate((mesh.vertices, mesh.vertices[:40] * 1.0000001))
    origins = light + 2.0 * (targets - light)  # beyond the plane, aimed through the vertices
    D = light - origins
    dist = np.sqrt((D * D).sum(axis=1))
    rays = Rays(origins, D / dist[:, None], np.full(len(D), 1e-6), dist * (1 - 1e-9))
    diagonal = np.array([[1.0, 1.0, -1.0], [-1.0, 1.0, -1.0], [1.0, 0.0, -1.0]]) * 3
    rays2 = Rays(light + diagonal, -diagonal / np.linalg.norm(diagonal, axis=1)[:, None], np.zeros(3),
                 np.linalg.norm(diagonal, axis=1) * (1 - 1e-9))
    for r in (rays, rays2):
        for triangle in TESTS:
            assert_same(scene, r, light, TraceOptions(triangle=triangle))


def test_degenerate_nan_and_wild_rays():
    """Huge (1e30) and degenerate triangles, rays not aimed at the light (the traversal takes them), a
    ray starting at the light, and invalid rays."""
    scene, _ = _ground_and_blockers()
    V = np.array([[0, 0, 1.0], [1, 0, 1.0], [2, 0, 1.0], [1e30, 0, 1], [0, 1, 1], [0, 0, 1.0]])
    scene.add(Mesh(V, [[0, 1, 2], [3, 4, 0], [0, 4, 5], [0, 1, 4]]), index=20)
    light = np.array([0.2, 0.3, 3.0])
    rng = np.random.default_rng(3)
    O = rng.uniform(-3, 3, (400, 3)) * (1, 1, 0.3)
    D = rng.normal(size=(400, 3))
    D /= np.linalg.norm(D, axis=1)[:, None]
    aimed = light - O[:200]
    D[:200] = aimed / np.linalg.norm(aimed, axis=1)[:, None]
    tmax = np.where(np.arange(400) < 200, np.linalg.norm(light - O, axis=1) * (1 - 1e-9), 10.0)
    O[5], D[6] = light, np.nan
    rays = Rays(O, D, np.full(400, 1e-6), tmax)
    for triangle in TESTS:
        assert_same(scene, rays, light, TraceOptions(triangle=triangle))


def test_trace_mode_is_the_same_either_way():
    """Trace mode's image with shadow rays through the light buffer is the traversal's, bit for bit."""
    from rtcore.render import render

    scene, camera = _ground_and_blockers()
    scene.lights.append(Light("point", matrix=np.array([[1, 0, 0, 0.5], [0, 1, 0, 0.4], [0, 0, 1, 4.0], [0, 0, 0, 1]],
                                                        dtype=float), energy=200.0))
    scene.lights.append(Light("spot", matrix=np.array([[1, 0, 0, -1], [0, 1, 0, 0], [0, 0, 1, 3.0], [0, 0, 0, 1]],
                                                       dtype=float), energy=300.0, spot_size=1.2))
    images = {}
    for way in ("light-buffer", "traverse"):
        options = TraceOptions(shadow_rays=way)
        images[way] = render(scene, camera, ("combined",), mode="trace", options=options, workers=1)["combined"]
    np.testing.assert_array_equal(images["light-buffer"], images["traverse"])
    assert images["traverse"][..., :3].max() > 0


@pytest.mark.parametrize("radius", [0.002, 0.02, 0.4])
def test_soft_light_rays_stray_from_the_centre(radius):
    """Rays to random points of a ball around the light's centre (a soft light's samples): their
    lines miss the centre by up to ``radius``, so the cells' margins, the near triangles and the
    straddling triangles' whole faces all matter; blockers near the light and around it."""
    scene, camera = _ground_and_blockers()
    centre = np.array([0.3, 0.2, 2.2])  # 0.5 above the sphere
    scene.add(Mesh.icosphere(1, radius=0.25, center=centre + (0.6, 0.0, 0.0)), index=30)  # beside the light
    M = np.eye(4)
    M[:3, 3] = centre - (0.0, 0.0, 0.35)
    scene.add(Instance(Mesh.grid_plane(1, 1, size=1.6), M), index=31)  # big, near: it straddles faces
    rng = np.random.default_rng(7)
    hits = scene.intersect(camera.rays(), TraceOptions())
    seen = np.flatnonzero(hits.hit)
    rays = camera.rays()
    P = rays.origins[seen] + rays.directions[seen] * hits.t[seen, None]
    target = centre + rng.uniform(-radius, radius, (len(P), 3))
    to = target - P
    dist = np.linalg.norm(to, axis=1)
    shadow = Rays(P + 1e-4 * hits.normal[seen], to / dist[:, None], np.full(len(P), 1e-6), dist * (1 - 1e-9))
    for triangle in TESTS:
        got = assert_same(scene, shadow, centre, TraceOptions(triangle=triangle))
        assert 0.05 < got.mean() < 0.95


def test_covered_cells_need_no_test_and_agree():
    """A big quad between the light and the ground covers whole cells: the rays there are blocked
    with no pair test (counted), the rays beside it and above it are not, all as the traversal."""
    scene, camera = _ground_and_blockers()
    M = np.eye(4)
    M[:3, 3] = (0.0, 0.0, 3.0)
    scene.add(Instance(Mesh.grid_plane(1, 1, size=3.0), M), index=40)  # two big triangles
    light = np.array([0.1, 0.05, 4.5])
    for triangle in TESTS:
        options = TraceOptions(triangle=triangle)
        before = dict(lightbuffer.CLASSES)
        got = assert_same(scene, shadow_rays(scene, camera, light, options), light, options)
        covered = lightbuffer.CLASSES["covered"] - before["covered"]
        assert covered > 0.2 * got.sum(), (covered, got.sum())
        assert 0.05 < got.mean() < 0.95


def _sun_rays(scene, camera, light, options):
    """Trace mode's shadow rays to a sun (one sample each of its cone when it has an angle)."""
    from rtcore import lights

    hits = scene.intersect(camera.rays(), options)
    seen = np.flatnonzero(hits.hit)
    rays = camera.rays()
    P = rays.origins[seen] + rays.directions[seen] * hits.t[seen, None]
    L, _, _ = lights.sample(light, P, np.random.default_rng(1).uniform(size=(len(P), 2)))
    Ng = hits.normal[seen]
    Ng = np.where(((Ng * L).sum(axis=1) < 0)[:, None], -Ng, Ng)
    return spawn_rays(P, L, Ng, rule=options.spawn, threshold=options.threshold)


def _sun(angle, tilt=0.6):
    M = np.eye(4)
    c, s = np.cos(tilt), np.sin(tilt)
    M[:3, :3] = [[1, 0, 0], [0, c, -s], [0, s, c]]
    light = Light("sun", matrix=M, energy=3.0)
    light.angle = angle
    return light


@pytest.mark.parametrize("triangle", TESTS)
@pytest.mark.parametrize("angle", [0.0, 0.01, 0.04, 0.05])
def test_sun_grid(triangle, angle):
    """Shadow rays to a hard sun and to soft suns (their directions stray by up to the angle; at
    0.05 beyond the grid's cap, so the traversal takes them) through the orthographic grid: the
    traversal's verdict ray for ray, on the traps and on a random scene."""
    from rtcore.lightbuffer import sun

    options = TraceOptions(triangle=triangle, shadow_rays="light-buffer")
    dense = Scene()  # (small cells under a fine sphere high above: soft rays cross cells on the way)
    dense.add(Mesh.grid_plane(8, 8, size=3.0), index=1)
    dense.add(Mesh.icosphere(4, radius=0.4, center=(0.0, -1.7, 2.5)), index=2)
    dense_camera = Camera.look_at((0.0, -4.0, 3.0), (0, 0, 0.3), width=48, height=36)
    for scene, camera in (_ground_and_blockers(), random_scene(2, 48, 36), (dense, dense_camera)):
        light = _sun(angle)
        rays = _sun_rays(scene, camera, light, options)
        sun._KEPT.clear()
        before = lightbuffer.CHOSEN["light-buffer"]
        got = lightbuffer.shadowed(scene, rays, options, light)
        assert lightbuffer.CHOSEN["light-buffer"] == before + 1
        want = scene.occluded(rays, options)
        differ = np.flatnonzero(got != want)
        assert not len(differ), f"{len(differ)} of {len(rays)} sun rays differ"
        assert 0.02 < want.mean() < 0.98


def test_sun_rays_from_below_the_scene_and_parallel_to_faces():
    """Sun rays starting far below the scene (their sideways stray over the climb exceeds the
    grid's widening: the traversal takes them), rays grazing a vertical wall's plane, and a sun
    straight along an axis (rays in the grid's plane directions)."""
    scene = Scene()
    scene.add(Mesh.grid_plane(4, 4, size=2.0), index=1)
    wall = np.eye(4)
    wall[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # the plane turned upright
    wall[:3, 3] = (0.0, 0.5, 1.0)
    scene.add(Instance(Mesh.grid_plane(3, 3, size=1.0), wall), index=2)
    rng = np.random.default_rng(5)
    O = np.concatenate((rng.uniform(-1, 1, (300, 3)) * (1, 1, 0) - (0, 0, 50.0), rng.uniform(-1.2, 1.2, (300, 3))
                        * (1, 0, 1) + (0, 0.5, 0)))
    for angle, tilt in ((0.0, 0.0), (0.01, 0.0), (0.01, 0.3)):
        light = _sun(angle, tilt)
        w = light.matrix[:3, 2]
        D = np.broadcast_to(w, O.shape) + rng.normal(scale=angle / 3, size=O.shape)
        D /= np.linalg.norm(D, axis=1)[:, None]
        rays = Rays(O, D, np.zeros(len(O)), np.full(len(O), np.inf))
        for triangle in TESTS:
            options = TraceOptions(triangle=triangle, shadow_rays="light-buffer")
            got = lightbuffer.shadowed(scene, rays, options, light)
            np.testing.assert_array_equal(got, scene.occluded(rays, options))


def test_trace_mode_with_a_sun_is_the_same_either_way():
    """Trace mode's image with a soft sun's shadow rays through the grid is the traversal's."""
    from rtcore.render import render

    scene, camera = _ground_and_blockers()
    scene.lights.append(_sun(0.01))
    images = {}
    for way in ("light-buffer", "traverse"):
        images[way] = render(scene, camera, ("combined",), mode="trace", options=TraceOptions(shadow_rays=way),
                             workers=1)["combined"]
    np.testing.assert_array_equal(images["light-buffer"], images["traverse"])
    assert images["traverse"][..., :3].max() > 0


@pytest.mark.parametrize("triangle", TESTS)
def test_rays_straying_across_an_edge(triangle):
    """Rays whose line through the light's centre passes 1e-5 inside (outside) a quad's edge while
    the ray itself, aimed 1e-3 beside the centre, passes outside (inside): the edge functions from
    the light are right only with the stray's margin."""
    scene = Scene()
    scene.add(Mesh.grid_plane(1, 1, size=2.0, center=(0.0, 0.0, 2.0)), index=1)
    light = np.array([0.0, 0.0, 5.0])
    y = np.linspace(-0.9, 0.9, 40)
    origins, targets = [], []
    for side in (-1e-5, 1e-5):  # (the centre line just inside, just outside the edge x = 1)
        for shift in (1e-3, -1e-3):
            X = np.stack((np.full_like(y, 1.0 + side), y, np.full_like(y, 2.0)), axis=1)
            origins.append(light + (X - light) * (5.0 / 3.0))
            targets.append(np.broadcast_to(light + (shift, 0.0, 0.0), X.shape))
    O, T = np.concatenate(origins), np.concatenate(targets)
    to = T - O
    dist = np.linalg.norm(to, axis=1)
    rays = Rays(O, to / dist[:, None], np.zeros(len(O)), dist * (1 - 1e-9))
    got = assert_same(scene, rays, light, TraceOptions(triangle=triangle))
    assert 0.3 < got.mean() < 0.7


def _sheared_cubes():
    """The traps' sheared, negatively scaled cube instances alone, and their world vertices."""
    scene, _ = _ground_and_blockers()
    cubes = Scene()
    corners = []
    for obj in scene.objects[2:]:
        cubes.add(obj.shape, index=obj.index)
        M = obj.shape.world_from_object
        corners.append(obj.shape.shape.vertices @ M[:3, :3].T + M[:3, 3])
    return cubes, np.concatenate(corners)


@pytest.mark.parametrize("triangle", TESTS)
def test_rays_starting_on_and_passing_through_instances(triangle):
    """Rays starting exactly on a sheared instance's faces (``tmin = 0``: the plane's ``t`` is
    rounding noise, in the world and in the mesh's space differently) and rays through its
    vertices and along its edges, to a point light and to a sun: only the re-test gets them
    right."""
    from rtcore.lightbuffer import sun

    cubes, V = _sheared_cubes()
    light = np.array([0.3, 0.7, 4.0])
    rng = np.random.default_rng(11)
    faces = [(obj.shape.shape.vertices[obj.shape.shape.faces] @ obj.shape.world_from_object[:3, :3].T
              + obj.shape.world_from_object[:3, 3]) for obj in cubes.objects]
    tri = np.concatenate(faces)  # (F, 3 corners, 3)
    u, v = rng.uniform(size=(2, 4000))
    u, v = np.where(u + v > 1, 1 - u, u), np.where(u + v > 1, 1 - v, v)
    pick = rng.integers(0, len(tri), 4000)
    on = tri[pick, 0] + u[:, None] * (tri[pick, 1] - tri[pick, 0]) + v[:, None] * (tri[pick, 2] - tri[pick, 0])
    edge = tri[pick, 0] + u[:, None] * (tri[pick, 1] - tri[pick, 0])
    through = np.concatenate((V, edge))
    options = TraceOptions(triangle=triangle, shadow_rays="light-buffer")
    # To the point light: from the faces, and from beyond the vertices and edges through them
    O = np.concatenate((on, light + 1.5 * (through - light)))
    to = light - O
    dist = np.linalg.norm(to, axis=1)
    rays = Rays(O, to / dist[:, None], np.zeros(len(O)), dist * (1 - 1e-9))
    assert_same(cubes, rays, light, options)
    # To a hard sun: the same from the faces, and from below the vertices and edges
    w = _sun(0.0, 0.4).matrix[:3, 2]
    O = np.concatenate((on, through - 3.0 * w))
    rays = Rays(O, np.broadcast_to(w, O.shape).copy(), np.zeros(len(O)), np.full(len(O), np.inf))
    sun._KEPT.clear()
    got = lightbuffer.shadowed(cubes, rays, options, _sun(0.0, 0.4))
    np.testing.assert_array_equal(got, cubes.occluded(rays, options))


def test_grazing_rays_under_the_lecture_threshold():
    """Rays crossing a wall at |N·D| = 5e-7 (under the lecture's Threshold: no hit) and 5e-6 (a
    hit): the world's sure verdict must leave the first to the threshold."""
    scene = Scene()
    scene.add(Mesh.grid_plane(1, 1, size=2.0), index=1)  # z = 0, facing +z
    y = np.linspace(-0.5, 0.5, 50)
    rays, lights = [], []
    for slope in (5e-7, 5e-6):
        O = np.stack((np.full_like(y, -0.5), y, np.full_like(y, 0.2 * slope)), axis=1)
        D = np.array([1.0, 0.0, -slope])
        D /= np.linalg.norm(D)
        light = O[0] + D * 1.0  # the rays cross z = 0 at x = -0.3, 0.8 before the light
        rays.append(Rays(O, np.broadcast_to(D, O.shape).copy(), np.zeros(len(O)), np.full(len(O), 1.0 - 1e-9)))
        lights.append(light)
    for r, light, blocked in zip(rays, lights, (False, True)):
        # (rows of one line each: the light lies on the first row's line, the others stray by |y|)
        got = assert_same(scene, r, light, TraceOptions(triangle="lecture"))
        assert got[0] == blocked


def test_auto_takes_the_light_buffer_for_a_point_light_and_the_traversal_for_a_soft_one():
    """``shadow_rays="auto"``: a hard point light's rays through the buffer; a soft light's
    samples (rays straying by 0.3 around the centre) by the traversal, no buffer built; the
    verdicts the traversal's either way."""
    scene, camera = _ground_and_blockers()
    options = TraceOptions(shadow_rays="auto")
    hard = Light("point", matrix=np.array([[1, 0, 0, 0.5], [0, 1, 0, 0.4], [0, 0, 1, 4.0], [0, 0, 0, 1]], float))
    rays = shadow_rays(scene, camera, hard.matrix[:3, 3], options)
    before = dict(lightbuffer.CHOSEN)
    np.testing.assert_array_equal(lightbuffer.shadowed(scene, rays, options, hard), scene.occluded(rays, options))
    assert lightbuffer.CHOSEN["light-buffer"] == before["light-buffer"] + 1
    rng = np.random.default_rng(2)
    target = hard.matrix[:3, 3] + rng.uniform(-0.3, 0.3, (len(rays), 3))
    to = target - rays.origins
    dist = np.linalg.norm(to, axis=1)
    soft = Rays(rays.origins, to / dist[:, None], rays.tmin, dist * (1 - 1e-9))
    lightbuffer._KEPT.clear()
    np.testing.assert_array_equal(lightbuffer.shadowed(scene, soft, options, hard), scene.occluded(soft, options))
    assert lightbuffer.CHOSEN["traverse"] == before["traverse"] + 1 and not lightbuffer._KEPT


def test_auto_takes_the_grid_for_a_hard_sun_and_the_traversal_for_a_soft_one():
    """``auto`` and the sun: a hard sun's rays through its grid; a soft sun (angle 0.03, its strays
    span cells over the scene's depth) by the traversal, no grid built; the same verdicts."""
    from rtcore.lightbuffer import sun

    scene = Scene()
    scene.add(Mesh.grid_plane(24, 24, size=6.0), index=1)
    scene.add(Mesh.icosphere(3, radius=0.8, center=(0.0, 0.0, 1.2)), index=2)
    camera = Camera.look_at((0.0, -6.0, 4.0), (0, 0, 0.5), width=32, height=24)
    options = TraceOptions(shadow_rays="auto")
    for angle, way in ((0.0, "light-buffer"), (0.03, "traverse")):
        light = _sun(angle, 0.3)
        rays = _sun_rays(scene, camera, light, options)
        sun._KEPT.clear()
        before = dict(lightbuffer.CHOSEN)
        np.testing.assert_array_equal(lightbuffer.shadowed(scene, rays, options, light), scene.occluded(rays, options))
        assert lightbuffer.CHOSEN[way] == before[way] + 1
        assert bool(sun._KEPT) == (way == "light-buffer")


def test_auto_builds_nothing_over_too_many_triangles(monkeypatch):
    """``auto`` over more triangles than ``LIGHT_BUFFER_AUTO_TRIANGLES`` (its memory): the
    traversal, no buffer or grid built, for a point light and a sun."""
    from rtcore import tolerances
    from rtcore.lightbuffer import sun

    scene, camera = _ground_and_blockers()
    monkeypatch.setattr(tolerances, "LIGHT_BUFFER_AUTO_TRIANGLES", 100)
    options = TraceOptions(shadow_rays="auto")
    point = Light("point", matrix=np.array([[1, 0, 0, 0.5], [0, 1, 0, 0.4], [0, 0, 1, 4.0], [0, 0, 0, 1]], float))
    for light, rays in ((point, shadow_rays(scene, camera, point.matrix[:3, 3], options)),
                        (_sun(0.0), _sun_rays(scene, camera, _sun(0.0), options))):
        lightbuffer._KEPT.clear()
        sun._KEPT.clear()
        before = lightbuffer.CHOSEN["traverse"]
        np.testing.assert_array_equal(lightbuffer.shadowed(scene, rays, options, light), scene.occluded(rays, options))
        assert lightbuffer.CHOSEN["traverse"] == before + 1 and not lightbuffer._KEPT and not sun._KEPT
