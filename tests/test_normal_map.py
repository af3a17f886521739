"""The Normal Map node (rtcore.normal_map) at hits: the vectorised tangent frame against a per-hit
brute force over the triangle's corners, Strength 0, object space under an instance, missing
tangents, the valid-reflection tilt and the scene file's round trip."""

import numpy as np

import rtcore
import rtcore.material_nodes
from rtcore import materials as m
from rtcore import normal_map, shade
from rtcore.normal_map import NormalMap
from rtcore.rays import Rays


def _scene(tangents, material, matrix=None, seed=0):
    """A bumpy grid of triangles (random heights, random corner normals and tangents) under ``matrix``."""
    rng = np.random.default_rng(seed)
    xs, ys = np.meshgrid(np.linspace(-1, 1, 6), np.linspace(-1, 1, 6))
    V = np.stack((xs.ravel(), ys.ravel(), 0.1 * rng.random(36)), axis=1)
    quads = [(i * 6 + j, i * 6 + j + 1, i * 6 + j + 7, i * 6 + j + 6) for i in range(5) for j in range(5)]
    F = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    normals = rng.normal(size=(len(F), 3, 3)) * 0.2 + (0, 0, 1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    tangent = np.concatenate((rng.normal(size=(len(F), 3, 3)) * 0.2 + (1, 0, 0),
                              rng.choice((-1.0, 1.0), (len(F), 1, 1)).repeat(3, axis=1)), axis=-1)
    mesh = rtcore.Mesh(V, F, normals=normals, uvs=V[:, :2], tangents={"": tangent} if tangents else None)
    scene = rtcore.Scene()
    scene.materials["nm"] = material
    shape = mesh if matrix is None else rtcore.shapes.instance.Instance(mesh, matrix)
    scene.add(shape, material="nm")
    return scene, mesh, tangent, normals


def _rays(n=400, seed=1):
    rng = np.random.default_rng(seed)
    origins = np.concatenate((rng.uniform(-0.9, 0.9, (n, 2)), np.full((n, 1), 3.0)), axis=1)
    return Rays(origins, np.tile([0.0, 0.0, -1.0], (n, 1)))


COLOUR = rtcore.material_nodes.Combine(m.Constant(0.8), m.Constant(0.35), m.Constant(0.9))


def test_the_tangent_frame_matches_a_per_hit_brute_force():
    material = m.Principled(normal=NormalMap(COLOUR, m.Constant(0.7)))
    scene, mesh, tangent, normals = _scene(True, material)
    rays = _rays()
    hits = scene.intersect(rays)
    assert hits.hit.all()
    found = shade.material_normals(scene, hits, rays.directions)
    c = 2 * (np.array([0.8, 0.35, 0.9]) - 0.5)
    c = np.array([c[0] * 0.7, c[1] * 0.7, 1 + (c[2] - 1) * 0.7])
    for k in range(len(hits.t)):  # the slow twin: one hit at a time, corner by corner
        u, v = hits.uv[k]
        w = (1 - u - v, u, v)
        T = sum(w[i] * tangent[hits.prim[k], i, :3] for i in range(3))
        sign = sum(w[i] * tangent[hits.prim[k], i, 3] for i in range(3))
        n = sum(w[i] * normals[hits.prim[k], i] for i in range(3))
        N = c[0] * T + c[1] * sign * np.cross(n, T) + c[2] * n
        np.testing.assert_allclose(found[k], N / np.linalg.norm(N), atol=1e-12)


def test_strength_0_and_missing_tangents_give_the_smooth_normal():
    rays = _rays()
    for tangents, strength in ((True, 0.0), (False, 1.0)):
        scene, *_ = _scene(tangents, m.Principled(normal=NormalMap(COLOUR, m.Constant(strength))))
        hits = scene.intersect(rays)
        np.testing.assert_allclose(shade.material_normals(scene, hits, rays.directions), hits.shading_normal,
                                   atol=1e-12)


def test_an_object_space_map_follows_the_instance():
    angle = 0.4
    R = np.eye(4)
    R[:2, :2] = [[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]]
    scene, *_ = _scene(False, m.Principled(normal=NormalMap(COLOUR, m.Constant(1.0), "OBJECT")), R)
    rays = _rays()
    hits = scene.intersect(rays)
    c = 2 * (np.array([0.8, 0.35, 0.9]) - 0.5)
    expected = R[:3, :3] @ (c / np.linalg.norm(c))
    hit = hits.hit
    assert hit.sum() > 200
    np.testing.assert_allclose(shade.material_normals(scene, hits, rays.directions)[hit],
                               np.tile(expected, (hit.sum(), 1)), atol=1e-12)


def test_valid_reflection_keeps_the_mirror_direction_above_the_surface():
    rng = np.random.default_rng(3)
    Ng = np.tile([0.0, 0.0, 1.0], (500, 1))
    I = rng.normal(size=(500, 3))
    I[:, 2] = np.abs(I[:, 2])
    I /= np.linalg.norm(I, axis=1, keepdims=True)
    N = rng.normal(size=(500, 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    N[:, 2] = np.abs(N[:, 2])
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    out = normal_map.valid_reflection(Ng, I, N)
    R = 2 * np.sum(out * I, axis=1, keepdims=True) * out - I
    threshold = np.minimum(0.9 * I[:, 2], 0.01)
    assert (R[:, 2] >= threshold - 1e-9).all()
    fine = (2 * np.sum(N * I, axis=1, keepdims=True) * N - I)[:, 2] >= threshold
    np.testing.assert_array_equal(out[fine], N[fine])


def test_a_normal_mapped_scene_round_trips_through_the_scene_file(tmp_path):
    from rtcore import scenefile

    scene, *_ = _scene(True, m.Principled(normal=NormalMap(COLOUR, m.Constant(0.7), "TANGENT", "")))
    path = tmp_path / "scene.json"
    scenefile.save(scene, path)
    loaded = scenefile.load(path)
    loaded_scene = loaded[0] if isinstance(loaded, tuple) else loaded.scene if hasattr(loaded, "scene") else loaded
    rays = _rays()
    a = shade.material_normals(scene, scene.intersect(rays), rays.directions)
    b = shade.material_normals(loaded_scene, loaded_scene.intersect(rays), rays.directions)
    np.testing.assert_allclose(a, b, atol=1e-12)
    assert loaded_scene.materials["nm"] == scene.materials["nm"]


def test_a_bump_of_a_linear_height_tilts_the_normal_by_its_gradient():
    """A flat square whose height is ``a x + b y`` (a Combine of its UV coordinates): the Bump's
    normal is ``normalize(N − distance ∇h)`` exactly (the brute force), inverted with Invert, mixed by Strength."""
    V = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    mesh = rtcore.Mesh(V, [[0, 1, 2], [0, 2, 3]], uvs=V[:, :2])
    x = rtcore.material_nodes.Separate(m.UVMap(), 0)
    y = rtcore.material_nodes.Separate(m.UVMap(), 1)
    height = rtcore.material_nodes.MixFloat(m.Constant(1.0), m.Constant(0.0),
                                            rtcore.material_nodes.Math("ADD", rtcore.material_nodes.Math(
                                                "MULTIPLY", x, m.Constant(0.3), m.Constant(0.0)),
                                                rtcore.material_nodes.Math("MULTIPLY", y, m.Constant(-0.2),
                                                                           m.Constant(0.0)), m.Constant(0.0)))
    rays = _rays(200)
    for strength, distance, invert in ((1.0, 0.5, False), (0.4, 0.5, True)):
        scene = rtcore.Scene()
        scene.materials["b"] = m.Principled(normal=normal_map.Bump(height, m.Constant(strength), m.Constant(distance),
                                                                   invert))
        scene.add(mesh, material="b")
        hits = scene.intersect(rays)
        found = shade.material_normals(scene, hits, rays.directions)
        N = np.array([0.0, 0.0, 1.0])
        out = N - (-distance if invert else distance) * np.array([0.3, -0.2, 0.0])  # (the UVs are x and y)
        out = out / np.linalg.norm(out)
        mixed = strength * out + (1 - strength) * N
        np.testing.assert_allclose(found[hits.hit], np.tile(mixed / np.linalg.norm(mixed), (hits.hit.sum(), 1)),
                                   atol=1e-6)


def test_every_mode_shades_with_the_mapped_normal():
    """Cast, trace and path mode and the Normal pass read the material's normal: a tilted constant
    normal map changes each picture (the same scene without the map is the reference); the Normal
    pass is the map's normal where its mirror direction stays above the surface."""
    from rtcore import Camera, Light

    pictures = {}
    for mapped in (False, True):
        normal = NormalMap(m.Constant((0.5, 0.4, 1.0)), m.Constant(1.0), "WORLD") if mapped else None
        scene, *_ = _scene(False, m.Principled(normal=normal))
        M = np.eye(4)
        M[:3, 2] = (0.3, -0.2, 1.0) / np.linalg.norm((0.3, -0.2, 1.0))
        scene.lights.append(Light(kind="sun", energy=2.0, matrix=M))
        camera = Camera.look_at((0.0, -1.0, 3.0), (0.0, 0.0, 0.0), width=12, height=10)
        for mode in ("cast", "trace", "path"):
            out = rtcore.render(scene, camera, passes=("combined", "normal"), mode=mode, samples=2)
            pictures[mapped, mode] = np.asarray(out["combined"])[..., :3]
            pictures[mapped, "normal"] = np.asarray(out["normal"])
    for mode in ("cast", "trace", "path", "normal"):
        assert np.abs(pictures[True, mode] - pictures[False, mode]).max() > 0.05, mode
    expected = np.array([0.0, -0.2, 1.0]) / np.linalg.norm([0.0, -0.2, 1.0])  # (its mirror stays above: as it is)
    hit = np.abs(pictures[True, "normal"]).sum(axis=-1) > 0
    np.testing.assert_allclose(pictures[True, "normal"][hit], np.tile(expected, (hit.sum(), 1)), atol=1e-6)
