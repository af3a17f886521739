"""rtcore.procedural against its slow twin: Cycles' hashes, Perlin noise, the fractals and Voronoi
written point by point in plain Python (the C of util/hash.h, kernel/svm/noise.h, fractal_noise.h and
voronoi.h, line for line), on random points with a fixed seed; the texture space and scene files."""

import math
import struct

import numpy as np
import pytest

from rtcore import Scene, materials, procedural
from rtcore.scenefile import load, save
from rtcore.shapes.mesh import Mesh

M32 = 0xFFFFFFFF


# -- the slow twin: one point at a time ------------------------------------------------------


def rot(x, k):
    return ((x << k) | (x >> (32 - k))) & M32


def final(a, b, c):
    c = ((c ^ b) - rot(b, 14)) & M32
    a = ((a ^ c) - rot(c, 11)) & M32
    b = ((b ^ a) - rot(a, 25)) & M32
    c = ((c ^ b) - rot(b, 16)) & M32
    a = ((a ^ c) - rot(c, 4)) & M32
    b = ((b ^ a) - rot(a, 14)) & M32
    c = ((c ^ b) - rot(b, 24)) & M32
    return a, b, c


def mix(a, b, c):
    a = ((a - c) & M32) ^ rot(c, 4)
    c = (c + b) & M32
    b = ((b - a) & M32) ^ rot(a, 6)
    a = (a + c) & M32
    c = ((c - b) & M32) ^ rot(b, 8)
    b = (b + a) & M32
    a = ((a - c) & M32) ^ rot(c, 16)
    c = (c + b) & M32
    b = ((b - a) & M32) ^ rot(a, 19)
    a = (a + c) & M32
    c = ((c - b) & M32) ^ rot(b, 4)
    b = (b + a) & M32
    return a, b, c


def hash_uint(*k):
    a = b = c = (0xDEADBEEF + (len(k) << 2) + 13) & M32
    k = [x & M32 for x in k]
    if len(k) == 4:
        a, b, c = (a + k[0]) & M32, (b + k[1]) & M32, (c + k[2]) & M32
        a, b, c = mix(a, b, c)
        a = (a + k[3]) & M32
    else:
        a = (a + k[0]) & M32
        if len(k) > 1:
            b = (b + k[1]) & M32
        if len(k) > 2:
            c = (c + k[2]) & M32
    return final(a, b, c)[2]


def bits(x):
    return struct.unpack("<I", struct.pack("<f", x))[0]


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def hash_float(*k):
    return f32(float(f32(float(hash_uint(*(bits(x) for x in k))))) * 2.0 ** -32)


def fade(t):
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def grad3(h, x, y, z):
    h &= 15
    u = x if h < 8 else y
    v = y if h < 4 else (x if h in (12, 14) else z)
    return (-u if h & 1 else u) + (-v if h & 2 else v)


def perlin_3d(x, y, z):
    X, Y, Z = math.floor(x), math.floor(y), math.floor(z)
    fx, fy, fz = x - X, y - Y, z - Z
    u, v, w = fade(fx), fade(fy), fade(fz)

    def g(i, j, k):
        return grad3(hash_uint(X + i, Y + j, Z + k), fx - i, fy - j, fz - k)

    def lerp(a, b, t):
        return (1 - t) * a + t * b

    return lerp(lerp(lerp(g(0, 0, 0), g(1, 0, 0), u), lerp(g(0, 1, 0), g(1, 1, 0), u), v),
                lerp(lerp(g(0, 0, 1), g(1, 0, 1), u), lerp(g(0, 1, 1), g(1, 1, 1), u), v), w)


def snoise_3d(p):
    q = [math.fmod(c, 100000.0) + (0.5 if abs(c) >= 1000000.0 else 0.0) for c in p]
    return 0.9820 * perlin_3d(*q)


def fbm_3d(p, detail, roughness, lacunarity, normalize):
    fscale, amp, maxamp, total = 1.0, 1.0, 0.0, 0.0
    for _ in range(int(detail) + 1):
        t = snoise_3d([fscale * c for c in p])
        total += t * amp
        maxamp += amp
        amp *= roughness
        fscale *= lacunarity
    rmd = detail - math.floor(detail)
    if rmd != 0.0:
        t = snoise_3d([fscale * c for c in p])
        total2 = total + t * amp
        if normalize:
            a, b = 0.5 * total / maxamp + 0.5, 0.5 * total2 / (maxamp + amp) + 0.5
            return a + rmd * (b - a)
        return total + rmd * (total2 - total)
    return 0.5 * total / maxamp + 0.5 if normalize else total


def hash_float3_to_float3(k):
    return (hash_float(*k), hash_float(*k, 1.0), hash_float(*k, 2.0))


def pcg3(k):
    def wrap(x):
        return ((x + 2**31) % 2**32) - 2**31

    v = [wrap(x * 1664525 + 1013904223) for x in k]
    for step in range(2):
        v[0] = wrap(v[0] + v[1] * v[2])
        v[1] = wrap(v[1] + v[2] * v[0])
        v[2] = wrap(v[2] + v[0] * v[1])
        if step == 0:
            v = [x ^ (x >> 16) for x in v]
    return [f32(float(f32(float(x & 0x7FFFFFFF))) * 2.0 ** -31) for x in v]


def voronoi_f1_3d(coord, randomness, cell_hash):
    """Cycles' voronoi_f1 (3D, Euclidean): (distance, colour, position)."""
    cell = [math.floor(c) for c in coord]
    local = [c - f for c, f in zip(coord, cell)]
    best, target, offset = float("inf"), None, None
    for k in (-1, 0, 1):
        for j in (-1, 0, 1):
            for i in (-1, 0, 1):
                o = (i, j, k)
                here = [c + d for c, d in zip(cell, o)]
                jitter = hash_float3_to_float3(here) if cell_hash == "JENKINS_FLOAT" else pcg3(here)
                point = [d + h * randomness for d, h in zip(o, jitter)]
                d2 = sum((a - b) ** 2 for a, b in zip(point, local))
                if d2 < best:
                    best, target, offset = d2, point, o
    here = [c + d for c, d in zip(cell, offset)]
    color = hash_float3_to_float3(here) if cell_hash == "JENKINS_FLOAT" else pcg3(here)
    return math.sqrt(best), color, [t + c for t, c in zip(target, cell)]


# -- the comparisons -------------------------------------------------------------------------


@pytest.fixture
def points():
    return np.random.default_rng(20261224).uniform(-40.0, 40.0, (300, 3))


def test_hashes_match_the_scalar_twin(points):
    keys = np.random.default_rng(7).integers(0, 2**32, (200, 4), dtype=np.uint64).astype(np.uint32)
    for n in (1, 2, 3, 4):
        fast = procedural.hash_uint(*(keys[:, i] for i in range(n)))
        assert fast.tolist() == [hash_uint(*(int(x) for x in row[:n])) for row in keys]
    fast = procedural.hash_float_to_vec(points, 3)
    slow = [hash_float3_to_float3([float(np.float32(c)) for c in p]) for p in points]
    np.testing.assert_array_equal(fast, np.array(slow))
    cells = np.floor(points).astype(np.int64)
    np.testing.assert_array_equal(procedural.hash_int_to_vec(cells, 3), np.array([pcg3(list(map(int, c)))
                                                                                  for c in cells]))


def test_hash_uint_known_value():
    """lookup3's hashword of one key 0 with Cycles' seed (a fixed point of the arithmetic)."""
    assert hash_uint(0) == int(procedural.hash_uint(np.array([0], np.uint32))[0])
    assert procedural.hash_uint(np.array([0], np.uint32)).dtype == np.uint32


def test_perlin_and_fbm_match_the_scalar_twin(points):
    fast = procedural.snoise(points)
    slow = np.array([snoise_3d(p) for p in points])
    np.testing.assert_allclose(fast, slow, atol=1e-12)
    assert np.abs(fast).max() <= 1.0 and fast.std() > 0.1
    n = len(points)
    rng = np.random.default_rng(3)
    detail, roughness = rng.uniform(0, 6, n), rng.uniform(0, 1, n)
    lacunarity = rng.uniform(1.5, 3.0, n)
    for normalize in (True, False):
        fast = procedural.fractal("FBM", points, detail, roughness, lacunarity, np.zeros(n), np.ones(n), normalize)
        slow = [fbm_3d(p, d, r, la, normalize) for p, d, r, la in zip(points, detail, roughness, lacunarity)]
        np.testing.assert_allclose(fast, slow, atol=1e-12)


def test_voronoi_f1_matches_the_scalar_twin(points):
    n = len(points)
    randomness = np.random.default_rng(5).uniform(0, 1, n)
    for cell_hash in procedural.CELL_HASHES:
        distance, color, position = procedural.voronoi_texture(
            points, np.ones(n), np.zeros(n), np.full(n, 0.5), np.full(n, 2.0), np.ones(n), np.ones(n), randomness,
            "F1", "EUCLIDEAN", False, cell_hash)
        for k, p in enumerate(points):
            d, c, q = voronoi_f1_3d(p, randomness[k], cell_hash)
            assert distance[k] == pytest.approx(d, abs=1e-9)
            np.testing.assert_allclose(color[k], c, atol=0)
            np.testing.assert_allclose(position[k], q, atol=1e-9)


def test_the_fractal_types_are_finite_and_differ(points):
    n = len(points)
    args = (np.full(n, 3.3), np.full(n, 0.5), np.full(n, 2.0), np.full(n, 0.8), np.full(n, 1.2), True)
    values = {kind: procedural.fractal(kind, points, *args) for kind in procedural.NOISE_TYPES}
    for kind, v in values.items():
        assert np.isfinite(v).all(), kind
    kinds = list(values)
    for a in range(len(kinds)):
        for b in range(a + 1, len(kinds)):
            assert not np.allclose(values[kinds[a]], values[kinds[b]]), (kinds[a], kinds[b])


def test_auto_texspace_and_generated():
    vertices = np.array([[-1.0, 2.0, 0.0], [3.0, 4.0, 0.0], [1.0, 2.0, 0.0]])
    location, size = procedural.auto_texspace(vertices)
    np.testing.assert_array_equal(location, [1.0, 3.0, 0.0])
    np.testing.assert_array_equal(size, [2.0, 1.0, 1.0])  # a flat axis: size 1
    np.testing.assert_allclose(procedural.generated(vertices, (location, size)),
                               [[0.0, 0.0, 0.5], [1.0, 1.0, 0.5], [0.5, 0.0, 0.5]])


def test_scene_file_keeps_procedural_nodes_and_texspace(tmp_path):
    noise = procedural.NoiseTexture(procedural.TextureCoordinate("Object"), materials.Constant(0.3),
                                    materials.Constant(4.0), materials.Constant(2.5), materials.Constant(0.6),
                                    materials.Constant(2.0), materials.Constant(0.0), materials.Constant(1.0),
                                    materials.Constant(0.2), 4, "RIDGED_MULTIFRACTAL", False, "Color")
    target = tuple(tuple(float(x) for x in row) for row in np.diag([2.0, 1.0, 0.5, 1.0]))
    voronoi = procedural.VoronoiTexture(procedural.TextureCoordinate("Object", target), *(materials.Constant(v) for v in
                                        (0.0, 5.0, 0.0, 0.5, 2.0, 1.0, 0.5, 1.0)), 2, "F2", "MINKOWSKI", True,
                                        "PCG_INT", "Position")
    scene = Scene()
    mesh = Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], texspace=((0.5, 0.5, 0.0), (0.5, 0.5, 1.0)))
    scene.add(mesh, "tri", material="m")
    scene.materials["m"] = materials.Mix(procedural.GradientTexture(procedural.TextureCoordinate("Generated"),
                                                                    "RADIAL"),
                                         materials.Diffuse(noise), materials.Diffuse(voronoi))
    path = tmp_path / "scene.json"
    save(scene, path)
    back = load(path)[0]
    assert back.materials["m"] == scene.materials["m"]
    assert back.objects[0].shape.texspace == mesh.texspace
    import json

    assert json.loads(path.read_text())["version"] == 5


def test_texture_coordinates_of_a_hit():
    """Object, Generated, Normal and Position at a hit of an instanced mesh: the object-space hit
    through the instance's matrix, the shading normal by the matrix's transpose."""
    from rtcore import Instance, Camera, render  # noqa: F401
    from rtcore.shade import _hit_context
    from rtcore.rays import Hits

    mesh = Mesh([[0, 0, 0], [2, 0, 0], [0, 2, 0]], [[0, 1, 2]])
    M = np.eye(4)
    M[:3, :3] = np.diag([1.0, 2.0, 3.0])
    M[:3, 3] = (5.0, 0.0, 0.0)
    hits = Hits(t=np.array([1.0]), prim=np.array([0]), uv=np.array([[0.25, 0.5]]), normal=np.array([[0, 0, 1.0]]))
    ctx = _hit_context(Instance(mesh, M), hits).seen(np.array([[0, 0, 1.0]]), np.array([[0, 0, 1.0]]),
                                                    np.array([[0, 0, 1.0]]), np.array([False]))
    read = lambda output: materials.value(procedural.TextureCoordinate(output), ctx, 3)[0]  # noqa: E731
    np.testing.assert_allclose(read("Object"), [0.5, 1.0, 0.0])
    np.testing.assert_allclose(read("Generated"), [0.25, 0.5, 0.5])
    np.testing.assert_allclose(read("Position"), [5.5, 2.0, 0.0])
    np.testing.assert_allclose(read("Normal"), [0.0, 0.0, 1.0])


def test_generated_follows_the_undeformed_mesh():
    """A mesh deformed by an armature (its ``orco`` the undeformed positions): Generated reads those,
    Object the deformed ones; the scene file keeps them."""
    from rtcore.rays import Hits
    from rtcore.shade import _hit_context

    mesh = Mesh([[0, 0, 0], [4, 0, 0], [0, 4, 0]], [[0, 1, 2]], orco=[[0, 0, 0], [2, 0, 0], [0, 2, 0]],
                texspace=((1.0, 1.0, 0.0), (1.0, 1.0, 1.0)))
    hits = Hits(t=np.array([1.0]), prim=np.array([0]), uv=np.array([[0.5, 0.25]]), normal=np.array([[0, 0, 1.0]]))
    ctx = _hit_context(mesh, hits)
    np.testing.assert_allclose(materials.value(procedural.TextureCoordinate("Generated"), ctx, 3)[0], [0.5, 0.25, 0.5])
    np.testing.assert_allclose(materials.value(procedural.TextureCoordinate("Object"), ctx, 3)[0], [2.0, 1.0, 0.0])


def test_scene_file_keeps_the_other_textures(tmp_path):
    """Magic, Wave, Brick, Hue/Saturation, RGB Curves and Object Info, and an object's colour and random number."""
    from rtcore import material_nodes

    c = materials.Constant
    generated = procedural.TextureCoordinate("Generated")
    brick = procedural.BrickTexture(generated, *(c(v) for v in ((0.8, 0.1, 0.1), (0.2, 0.2, 0.2), (0.0, 0.0, 0.0),
                                                                3.0, 0.02, 0.1, 0.0, 0.5, 0.25)), (0.3, 3), (0.7, 2))
    magic = procedural.MagicTexture(generated, c(2.0), c(1.3), 4, True, "Fac")
    wave = procedural.WaveTexture(generated, *(c(v) for v in (1.5, 3.0, 2.5, 1.0, 0.5, 0.7)), "RINGS", "Z", "TRI")
    curves = material_nodes.RGBCurves(c(0.85), material_nodes.HueSaturation(c(0.3), c(1.4), c(0.8), c(0.9), brick),
                                      tuple((k / 255, k / 255, 1 - k / 255) for k in range(256)), -0.5, 1.5, True)
    graph = materials.Mix(magic, materials.Diffuse(curves), materials.Diffuse(
        material_nodes.MixColor("MULTIPLY", wave, procedural.ObjectInfo("Color"), procedural.ObjectInfo("Random"))))
    scene = Scene()
    obj = scene.add(Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]), "tri", material="m")
    obj.color, obj.random = (0.2, 0.4, 0.6, 0.5), 0.25
    scene.materials["m"] = graph
    save(scene, tmp_path / "scene.json")
    back = load(tmp_path / "scene.json")[0]
    assert back.materials["m"] == graph
    assert back.objects[0].color == (0.2, 0.4, 0.6, 0.5) and back.objects[0].random == 0.25


def test_object_random_of_a_name():
    """Cycles' hash of an object's name: the float32 of ``hash_uint2(hash_string(name), 0) / 2^32``,
    the twin's arithmetic (and C's signed char for a byte above 127)."""
    for name in ("Cube", "Suzanne.001", "Ünïcode"):
        i = 0
        for byte in name.encode("utf-8"):
            i = (i * 37 + (byte - 256 if byte >= 128 else byte)) & M32
        assert procedural.object_random(name=name) == f32(float(f32(float(hash_uint(i, 0)))) * 2.0 ** -32)
    assert procedural.object_random(2**32 - 1) < 1.0 + 1e-9


def test_scene_file_keeps_the_camera_coordinates(tmp_path):
    from rtcore import Camera

    matrix, view = procedural.camera_view(Camera.look_at((1.0, -8.0, 2.0), (0.0, 0.0, 0.0), width=30, height=20))
    scene = Scene()
    scene.add(Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]), "tri", material="m")
    scene.materials["m"] = materials.Mix(materials.Constant(0.5),
                                         materials.Diffuse(procedural.TextureCoordinate("Window", matrix, view)),
                                         materials.Diffuse(procedural.TextureCoordinate("Reflection")))
    save(scene, tmp_path / "scene.json")
    assert load(tmp_path / "scene.json")[0].materials["m"] == scene.materials["m"]


def test_camera_and_window_coordinates_are_where_the_camera_sees_a_point():
    """Camera (the point in the camera's frame: Right, Up, Dir) and Window (its place on the frame, [0, 1]
    from the bottom-left) against the camera's own projection of the point (:meth:`Camera.raster`), for
    a shifted pinhole camera and an orthographic one; Reflection mirrors the incoming direction."""
    from rtcore import Camera

    rng = np.random.default_rng(7)
    points = rng.uniform(-3.0, 3.0, (50, 3))
    for camera in (Camera.blender(np.array([[1, 0, 0, 0.5], [0, 0, -1, -9.0], [0, 1, 0, 1.0], [0, 0, 0, 1]]),
                                  res_x=64, res_y=48, lens=35.0, shift_x=0.1, shift_y=-0.2),
                   Camera.blender(np.array([[0, 0, 1, 9.0], [1, 0, 0, 0.2], [0, 1, 0, 0.0], [0, 0, 0, 1]]),
                                  res_x=40, res_y=60, type="ORTHO", ortho_scale=7.0, shift_x=-0.3),
                   Camera.look_at((1.0, -8.0, 2.0), (0.0, 0.0, 0.0), fov_deg=50.0, width=30, height=20, near=0.3)):
        matrix, view = procedural.camera_view(camera)
        T = np.asarray(matrix)
        ctx = materials.HitContext(len(points), object_position=points, world_from_object=np.eye(4))
        camera_space = materials.value(procedural.TextureCoordinate("Camera", matrix), ctx, 3)
        X = points - camera.Loc
        np.testing.assert_allclose(camera_space, np.stack([X @ camera.Right, X @ camera.Up, X @ camera.Dir], 1),
                                   atol=1e-12)
        found = materials.value(procedural.TextureCoordinate("Window", matrix, view), ctx, 3)
        raster = camera.raster(points)
        expected = np.stack([raster[:, 0] / camera.width, 1.0 - raster[:, 1] / camera.height], axis=1)
        ahead = np.isfinite(expected).all(axis=1)
        np.testing.assert_allclose(found[ahead, :2], expected[ahead], atol=1e-9)
        assert (found[:, 2] == 0).all() and np.allclose(T[3], [0, 0, 0, 1])
    assert procedural.camera_view(None) is None
    N, incoming = np.array([[0.0, 0.0, 1.0]]), np.array([[0.6, 0.0, 0.8]])
    ctx = materials.HitContext(1).seen(N, N, incoming, np.array([False]))
    np.testing.assert_allclose(materials.value(procedural.TextureCoordinate("Reflection"), ctx, 3), [[-0.6, 0.0, 0.8]])


def test_the_geometry_tangent_is_cycles_primitive_tangent():
    """Cycles' ``primitive_tangent`` point by point: ``(−(y − ½), x − ½, 0)`` of Generated, by the object's
    normal matrix, then ``N × normalize(t × N)``."""
    rng = np.random.default_rng(5)
    generated, normal = rng.random((20, 3)), rng.normal(size=(20, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    M = np.eye(4)
    M[:3, :3] = rng.normal(size=(3, 3))
    found = procedural.radial_tangent(generated, normal, M)
    for g, n, f in zip(generated, normal, found):
        t = np.linalg.inv(M[:3, :3]).T @ np.array([-(g[1] - 0.5), g[0] - 0.5, 0.0])
        t /= np.linalg.norm(t)
        side = np.cross(t, n)
        np.testing.assert_allclose(f, np.cross(n, side / np.linalg.norm(side)), atol=1e-12)
    np.testing.assert_allclose(procedural.radial_tangent(generated, normal, np.broadcast_to(M, (20, 4, 4))), found,
                               atol=1e-12)


@pytest.mark.parametrize("kind", procedural.TRANSFORM_TYPES)
def test_vector_transform_is_cycles_svm_node_vector_transform(kind):
    """Every pair of spaces against Cycles' branches written out with the matrices (a scaled, sheared
    object; a turned camera)."""
    rng = np.random.default_rng(9)
    v = rng.normal(size=(10, 3))
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = rng.normal(size=(3, 3)), rng.normal(size=3)
    C = np.eye(4)
    C[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    C[:3, 3] = rng.normal(size=3)
    camera = tuple(tuple(float(x) for x in row) for row in C)
    unit = lambda x: x / np.linalg.norm(x)  # noqa: E731
    for frm in procedural.TRANSFORM_SPACES:
        for to in procedural.TRANSFORM_SPACES:
            found = procedural.vector_transform(procedural.VectorTransform(None, kind, frm, to, camera), v, M)
            for x, f in zip(v, found):
                w = x
                if frm != to:
                    if frm == "CAMERA":  # camera -> world
                        w = unit(C[:3, :3].T @ x) if kind == "NORMAL" else C[:3, :3].T @ (x - (C[:3, 3] if kind == "POINT" else 0))
                    if frm == "OBJECT":  # object -> world
                        w = unit(np.linalg.inv(M[:3, :3]).T @ x) if kind == "NORMAL" else M[:3, :3] @ x + (M[:3, 3] if kind == "POINT" else 0)
                    if to == "OBJECT":  # world -> object
                        w = unit(M[:3, :3].T @ w) if kind == "NORMAL" else np.linalg.inv(M[:3, :3]) @ (w - (M[:3, 3] if kind == "POINT" else 0))
                    if to == "CAMERA":  # world -> camera
                        w = unit(C[:3, :3] @ w) if kind == "NORMAL" else C[:3, :3] @ w + (C[:3, 3] if kind == "POINT" else 0)
                np.testing.assert_allclose(f, w, atol=1e-9)
