"""The colour and number nodes between a texture and a shader input (rtcore.material_nodes), without Blender.

Each blend of Cycles' ``svm_mix`` against the formula written out per channel in plain Python
(``kernel/svm/color_util.h``), the Math node's safe operations, the Color Ramp, the width
conversions of a socket, and a graph of them through every reader (DiffCol, the Whitted
surface, the scene file)."""

import numpy as np
import pytest

from rtcore import Camera, Mesh, Scene, materials as m, render, scenefile
from rtcore import material_nodes as n
from rtcore.bsdf import graph as bsdf_graph
from rtcore.textures import ImageTexture

RNG = np.random.default_rng(11)
C1, C2 = RNG.uniform(-0.2, 1.3, (64, 3)), RNG.uniform(-0.2, 1.3, (64, 3))
T = RNG.uniform(0, 1, (64, 1))


def blend_twin(blend, t, a, b):
    """One channel of Cycles' svm_mix, as written there."""
    tm = 1 - t
    if blend == "SCREEN":
        return 1 - (tm + t * (1 - b)) * (1 - a)
    if blend == "OVERLAY":
        return a * (tm + 2 * t * b) if a < 0.5 else 1 - (tm + 2 * t * (1 - b)) * (1 - a)
    if blend == "DIVIDE":
        return tm * a + t * a / b if b != 0 else a
    if blend == "DODGE":
        if a == 0:
            return a
        tmp = 1 - t * b
        return 1.0 if tmp <= 0 else min(a / tmp, 1.0)
    if blend == "BURN":
        tmp = tm + t * b
        return 0.0 if tmp <= 0 else min(max(1 - (1 - a) / tmp, 0.0), 1.0)
    if blend == "SOFT_LIGHT":
        return tm * a + t * ((1 - a) * b * a + a * (1 - (1 - b) * (1 - a)))
    if blend == "LINEAR_LIGHT":
        return a + t * (2 * b - 1)
    target = {"MIX": b, "ADD": a + b, "MULTIPLY": a * b, "SUBTRACT": a - b, "DIFFERENCE": abs(a - b),
              "DARKEN": min(a, b), "LIGHTEN": max(a, b), "EXCLUSION": a + b - 2 * a * b}[blend]
    out = a + t * (target - a)
    return max(out, 0.0) if blend == "EXCLUSION" else out


@pytest.mark.parametrize("blend", n.BLENDS)
def test_every_blend_is_cycles_svm_mix(blend):
    got = n.mix(blend, T, C1, C2)
    want = np.array([[blend_twin(blend, T[i, 0], C1[i, c], C2[i, c]) for c in range(3)] for i in range(len(T))])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_math_is_safe_where_cycles_is():
    a, b = np.array([[4.0], [-8.0], [3.0], [-2.0]]), np.array([[0.0], [1 / 3], [2.0], [0.5]])
    np.testing.assert_array_equal(n.math("DIVIDE", a, b, a)[:, 0], [0.0, -24.0, 1.5, -4.0])
    np.testing.assert_array_equal(n.math("POWER", a, b, a)[:, 0], [1.0, 0.0, 9.0, 0.0])  # negative ** fraction: 0
    np.testing.assert_array_equal(n.math("SQRT", a, b, a)[:, 0], [2.0, 0.0, np.sqrt(3.0), 0.0])
    np.testing.assert_array_equal(n.math("MODULO", a, b, a)[:, 0], [0.0, np.fmod(-8.0, 1 / 3), 1.0, -0.0])
    np.testing.assert_array_equal(n.math("MULTIPLY_ADD", a, b, a)[:, 0], a[:, 0] * b[:, 0] + a[:, 0])


def test_color_ramp_interpolates_its_stops():
    ramp = n.ColorRamp(m.Rows(np.array([[0.0], [0.25], [0.5], [0.9], [1.2]])), (0.0, 0.5, 1.0),
                       ((0, 0, 0, 1), (1, 0.5, 0, 0.5), (1, 1, 1, 0)))
    ctx = m.HitContext(5)
    # Cycles bakes the band into 256 entries: at a stop between two entries the lookup is off by
    # up to the band's change over 1/255
    np.testing.assert_allclose(m.value(ramp, ctx, 3), [[0, 0, 0], [0.5, 0.25, 0], [1, 0.5, 0], [1, 0.9, 0.8],
                                                       [1, 1, 1]], atol=1 / 255 + 1e-12)
    constant = n.ColorRamp(ramp.factor, ramp.positions, ramp.colors, "CONSTANT", "Alpha")
    # CONSTANT reads the entry below: at 0.5 that is 127/255, still the first stop's
    np.testing.assert_allclose(m.value(constant, ctx, 1)[:, 0], [1, 1, 1, 0.5, 0])


def test_a_colour_into_a_number_is_its_luminance_a_number_into_a_colour_is_grey():
    ctx = m.HitContext(2)
    colour = n.MixColor("MIX", m.Constant(0.0), m.Constant((0.2, 0.4, 0.6)), m.Constant((0, 0, 0)))
    np.testing.assert_allclose(m.value(colour, ctx, 1)[:, 0], 0.2126 * 0.2 + 0.7152 * 0.4 + 0.0722 * 0.6)
    number = n.Math("ADD", m.Constant(0.25), m.Constant(0.5), m.Constant(0.0))
    np.testing.assert_allclose(m.value(number, ctx, 3), 0.75)
    np.testing.assert_allclose(m.value(n.Separate(m.Constant((0.2, 0.4, 0.6)), 2), ctx, 1), 0.6)


def product_graph():
    """gltf_XX_blender_global_test's Base Color: a Multiply of a Multiply of constants and a colour attribute."""
    first = n.MixColor("MULTIPLY", m.Constant(1.0), m.Constant((0.9, 0.8, 0.7)), m.Constant((0.1, 0.2, 0.3)))
    base = n.MixColor("MULTIPLY", m.Constant(1.0), first, m.ColorAttribute("Col"))
    return m.Principled(base, roughness=n.MapRange(m.ColorAttribute("Col", "Fac"), m.Constant(0.0), m.Constant(1.0),
                                                   m.Constant(0.2), m.Constant(0.6)),
                        specular_ior_level=m.Constant(0.0))


def test_a_product_with_a_colour_attribute_reaches_diffcol_and_the_whitted_surface():
    graph = product_graph()
    assert m.varies(graph)
    colours = np.array([[0.5, 1.0, 0.25, 1.0], [1.0, 0.0, 1.0, 1.0]])
    ctx = m.HitContext(2, attribute=lambda name: colours if name == "Col" else None)
    want = np.array([0.09, 0.16, 0.21]) * colours[:, :3]
    np.testing.assert_allclose(m.evaluate(graph, ctx).diffuse, want)
    found = bsdf_graph.closures(graph, ctx, np.ones(2))
    np.testing.assert_allclose(found.diffuse_color, want)


def test_value_nodes_round_trip_through_the_scene_file(tmp_path):
    scene = Scene()
    plane = Mesh.grid_plane(2, 2, size=2.0)
    colors = {"Col": RNG.uniform(0, 1, (len(plane.faces), 3, 4))}
    scene.add(Mesh(plane.vertices, plane.faces, uvs=plane.uvs, colors=colors), name="card", index=1, material="x")
    ramp = n.ColorRamp(m.ColorAttribute("Col", "Fac"), (0.0, 0.6), ((0.1, 0.2, 0.3, 1.0), (0.9, 0.5, 0.1, 1.0)), "EASE")
    scene.materials["x"] = m.Principled(
        n.MixColor("OVERLAY", n.Math("MULTIPLY", m.Constant(0.5), m.Constant(1.5), m.Constant(0.0), True), ramp,
                   n.Invert(m.Constant(0.3), n.Combine(m.Constant(0.2), n.Separate(m.ColorAttribute("Col"), 1),
                                                       m.Constant(0.7)))),
        roughness=n.Clamp(n.Gamma(m.ColorAttribute("Col"), m.Constant(2.2)), m.Constant(0.1), m.Constant(0.8)),
        coat_weight=m.Image(ImageTexture(RNG.random((4, 4, 4)).astype(np.float32), "Closest"), "Alpha", True,
                            ("TEXTURE", (0.1, 0.2, 0.0), (0.0, 0.0, 0.3), (2.0, 1.5, 1.0))))
    camera = Camera.look_at((0.0, 0.0, 4.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_deg=40, width=24, height=16)
    path = scenefile.save(scene, tmp_path / "scene.json", camera)
    assert '"value_node": "mix_color"' in path.read_text()
    loaded, camera2, _ = scenefile.load(path)
    got, want = loaded.materials["x"], scene.materials["x"]
    assert got.base_color == want.base_color and got.roughness == want.roughness  # (the image: compared by render)
    assert got.coat_weight.mapping == want.coat_weight.mapping and got.coat_weight.output == "Alpha"
    a = render(scene, camera, passes=("diffcol",))
    b = render(loaded, camera2, passes=("diffcol",))
    np.testing.assert_array_equal(a["diffcol"], b["diffcol"])
    assert (a["diffcol"].max(axis=-1) > 0).mean() > 0.5   # the card fills the picture


def test_a_mapping_node_moves_the_uv_coordinates_as_cycles_svm_mapping():
    uv = RNG.random((20, 2))
    z = 0.7
    rotate = np.array([[np.cos(z), -np.sin(z)], [np.sin(z), np.cos(z)]])  # Rz on (u, v) when x = y = 0
    point = n.mapped(("POINT", (0.3, -0.2, 0.0), (0.0, 0.0, z), (2.0, 3.0, 1.0)), uv)
    np.testing.assert_allclose(point, (uv * (2.0, 3.0)) @ rotate.T + (0.3, -0.2))
    # Texture is Point's inverse
    back = n.mapped(("TEXTURE", (0.3, -0.2, 0.0), (0.0, 0.0, z), (2.0, 3.0, 1.0)), point)
    np.testing.assert_allclose(back, uv, atol=1e-12)
    # A rotation about x tilts v into z: the texture sees v cos(x)
    tilted = n.mapped(("VECTOR", (5.0, 5.0, 5.0), (0.4, 0.0, 0.0), (1.0, 1.0, 1.0)), uv)
    np.testing.assert_allclose(tilted, np.stack((uv[:, 0], uv[:, 1] * np.cos(0.4)), axis=1))


@pytest.mark.parametrize("kind", n.MAPPINGS)
def test_a_mapping_node_of_linked_inputs_maps_each_point_by_its_own(kind):
    """Location, Rotation and Scale linked (per hit) against the constant mapping of each point alone,
    and through the graph (VRM's MToon materials link them: they were not evaluated)."""
    points, location, rotation = RNG.normal(size=(12, 3)), RNG.normal(size=(12, 3)), RNG.normal(size=(12, 3))
    scale = RNG.uniform(0.3, 2.0, (12, 3))
    scale[0] = (0.0, 1.0, 2.0)  # (a zero scale: Cycles' safe divide)
    slow = np.array([n.map_points(kind, location[k], rotation[k], scale[k], points[k:k + 1])[0] for k in range(12)])
    np.testing.assert_allclose(n.map_points(kind, location, rotation, scale, points), slow, atol=1e-12)
    node = n.Mapping(kind, m.Rows(points), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)),
                     m.Rows(location), None, m.Rows(scale))
    slow = np.array([n.map_points(kind, location[k], (0.0, 0.0, 0.0), scale[k], points[k:k + 1])[0] for k in range(12)])
    np.testing.assert_allclose(m.value(node, m.HitContext(12), 3), slow, atol=1e-12)


def map_range_twin(kind, x, lo, hi, to_lo, to_hi, steps, clamp):
    """Cycles' ``svm_node_map_range`` and the Clamp ``MapRangeNode::expand`` adds, one value."""
    def smoothstep(e0, e1, v):
        return 0.0 if v < e0 else 1.0 if v >= e1 else (3 - 2 * ((v - e0) / (e1 - e0))) * ((v - e0) / (e1 - e0)) ** 2

    def smootherstep(e0, e1, v):
        t = min(max((v - e0) / (e1 - e0) if e1 != e0 else 0.0, 0.0), 1.0)
        return t * t * t * (t * (t * 6 - 15) + 10)

    if hi == lo:
        result = 0.0
    else:
        f = (x - lo) / (hi - lo)
        if kind == "STEPPED":
            f = np.floor(f * (steps + 1)) / steps if steps > 0 else 0.0
        elif kind == "SMOOTHSTEP":
            f = 1 - smoothstep(hi, lo, x) if lo > hi else smoothstep(lo, hi, x)
        elif kind == "SMOOTHERSTEP":
            f = 1 - smootherstep(hi, lo, x) if lo > hi else smootherstep(lo, hi, x)
        result = to_lo + f * (to_hi - to_lo)
    return min(max(result, min(to_lo, to_hi)), max(to_lo, to_hi)) if clamp else result


@pytest.mark.parametrize("clamp", [True, False])
@pytest.mark.parametrize("kind", n.MAP_RANGE_TYPES)
def test_map_range_is_cycles_svm_node_map_range(kind, clamp):
    k = 40
    x, lo, hi = RNG.uniform(-1, 2, k), RNG.uniform(-1, 1, k), RNG.uniform(-1, 1, k)
    hi[0] = lo[0]  # (an empty source range: 0)
    to_lo, to_hi, steps = RNG.uniform(-2, 2, k), RNG.uniform(-2, 2, k), RNG.integers(-1, 6, k).astype(float)
    rows = lambda a: m.Rows(a[:, None])  # noqa: E731
    node = n.MapRange(rows(x), rows(lo), rows(hi), rows(to_lo), rows(to_hi), clamp, kind, rows(steps))
    found = m.value(node, m.HitContext(k), 1)[:, 0]
    slow = [map_range_twin(kind, *v, c) for v, c in zip(zip(x, lo, hi, to_lo, to_hi, steps), [clamp] * k)]
    np.testing.assert_allclose(found, slow, atol=1e-12)


def rotate_around_axis(p, axis, angle):
    """Cycles' ``rotate_around_axis`` (util/math_float3.h), written out."""
    c, s_ = np.cos(angle), np.sin(angle)
    x, y, z = axis
    return np.array([(c + (1 - c) * x * x) * p[0] + ((1 - c) * x * y - z * s_) * p[1] + ((1 - c) * x * z + y * s_) * p[2],
                     ((1 - c) * x * y + z * s_) * p[0] + (c + (1 - c) * y * y) * p[1] + ((1 - c) * y * z - x * s_) * p[2],
                     ((1 - c) * x * z - y * s_) * p[0] + ((1 - c) * y * z + x * s_) * p[1] + (c + (1 - c) * z * z) * p[2]])


@pytest.mark.parametrize("invert", [False, True])
@pytest.mark.parametrize("kind", n.VECTOR_ROTATIONS)
def test_vector_rotate_is_cycles_svm_node_vector_rotate(kind, invert, tmp_path):
    vector, center, axis = RNG.normal(size=(16, 3)), RNG.normal(size=(16, 3)), RNG.normal(size=(16, 3))
    axis[0] = 0.0  # (an axis of length 0: the vector as it is)
    angle, rotation = RNG.normal(size=16), RNG.normal(size=(16, 3))
    found = n.vector_rotate(kind, invert, vector, center, axis, angle, rotation)
    for k in range(16):
        if kind == "EULER_XYZ":
            R = n.euler_matrices(rotation[k], 1)[0]
            expected = (R.T if invert else R) @ (vector[k] - center[k]) + center[k]
        else:
            a = {"X_AXIS": (1, 0, 0), "Y_AXIS": (0, 1, 0), "Z_AXIS": (0, 0, 1)}.get(kind, axis[k])
            length = np.linalg.norm(a)
            expected = (vector[k] if length == 0 else
                        rotate_around_axis(vector[k] - center[k], np.asarray(a) / length, -angle[k] if invert else angle[k])
                        + center[k])
        np.testing.assert_allclose(found[k], expected, atol=1e-12)
    node = n.VectorRotate(kind, m.Constant((0.3, -0.5, 2.0)), m.Constant((0.1, 0.0, 0.0)), m.Constant((1.0, 2.0, 0.5)),
                          m.Constant(0.7), m.Constant((0.2, 0.4, -0.3)), invert)
    scene = Scene()
    scene.add(Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]), "tri", material="m")
    scene.materials["m"] = m.Diffuse(node)
    scenefile.save(scene, tmp_path / "s.json")
    assert scenefile.load(tmp_path / "s.json")[0].materials["m"] == scene.materials["m"]


def test_fresnel_and_layer_weight_follow_cycles_formulas():
    """Fresnel: F0 at normal incidence, the real Fresnel curve at an angle, 1/IOR on a back face;
    Layer Weight's Facing ``1 − |cos|^(2 blend)`` below blend 0.5."""
    normal = np.tile([0.0, 0.0, 1.0], (3, 1))
    incoming = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.6, 0.0, 0.8]])
    back = np.array([False, False, True])
    f = n.facing("FRESNEL", np.full(3, 1.5), normal, incoming, back)
    assert f[0] == pytest.approx(0.04)
    # Snell and the unpolarised mean of the s and p reflectances, by hand
    for row, eta in ((1, 1.5), (2, 1 / 1.5)):
        cos_i = 0.8
        sin_t = np.sqrt(1 - cos_i ** 2) / eta
        cos_t = np.sqrt(1 - sin_t ** 2)
        rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
        rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
        assert f[row] == pytest.approx(0.5 * (rs ** 2 + rp ** 2))
    facing = n.facing("LAYER_FACING", np.full(3, 0.3), normal, incoming, back)
    np.testing.assert_allclose(facing, 1 - np.array([1.0, 0.8, 0.8]) ** 0.6)


def test_geometry_and_vector_math_read_how_the_hit_is_seen():
    """The old glTF group's factor ``(1 − N·I)^5`` from a Geometry node, through Vector Math, and a
    vector into a number is its mean (Average), at hits whose context says how they are seen."""
    normal = np.tile([0.0, 0.0, 1.0], (2, 1))
    incoming = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]])
    ctx = m.HitContext(2).seen(normal, normal, incoming, np.array([False, True]))
    dot = n.VectorMath("DOT_PRODUCT", m.Geometry("Normal"), m.Geometry("Incoming"), m.Constant(0.0),
                       m.Constant(1.0), "Value")
    factor = n.Math("POWER", n.Math("SUBTRACT", m.Constant(1.0), dot, m.Constant(0.0)), m.Constant(5.0), m.Constant(0.0))
    np.testing.assert_allclose(m.value(factor, ctx, 1)[:, 0], [0.0, 0.2 ** 5])
    np.testing.assert_allclose(m.value(m.Geometry("Backfacing"), ctx, 1)[:, 0], [0.0, 1.0])
    np.testing.assert_allclose(m.value(n.Average(m.Geometry("Incoming")), ctx, 1)[:, 0], [1 / 3, 1.4 / 3])
    cross = n.VectorMath("CROSS_PRODUCT", m.Geometry("Incoming"), m.Geometry("Normal"), m.Constant(0.0),
                         m.Constant(1.0))
    np.testing.assert_allclose(m.value(cross, ctx, 3), np.cross(incoming, normal))
    assert m.varies(factor)


def test_seen_nodes_round_trip_through_the_scene_file(tmp_path):
    scene = Scene()
    scene.add(Mesh.grid_plane(2, 2, size=2.0), name="card", index=1, material="x")
    fresnel = n.Facing("FRESNEL", m.Constant(1.45), m.Geometry("Normal"), m.Geometry("Incoming"),
                       m.Geometry("Backfacing"))
    scene.materials["x"] = m.Mix(fresnel, m.Diffuse(m.Constant((0.8, 0.2, 0.1))), m.Principled(
        base_color=n.VectorMath("ABSOLUTE", m.Geometry("True Normal"), m.Constant(0.0), m.Constant(0.0),
                                m.Constant(1.0)),
        roughness=n.Average(m.Geometry("Incoming"))))
    camera = Camera.look_at((0.0, 0.3, 4.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_deg=40, width=24, height=16)
    path = scenefile.save(scene, tmp_path / "scene.json", camera)
    loaded, camera2, _ = scenefile.load(path)
    assert loaded.materials["x"] == scene.materials["x"]
    np.testing.assert_array_equal(render(scene, camera, passes=("diffcol",))["diffcol"],
                                  render(loaded, camera2, passes=("diffcol",))["diffcol"])


def test_the_checker_is_cycles_parity_of_cells():
    """svm_checker: ``(x % 2 == y % 2) == z % 2`` of the absolute floors of the scaled point."""
    points = np.array([[0.2, 0.2, 0.2], [1.2, 0.2, 0.2], [1.2, 1.2, 0.2], [-0.5, 0.2, 0.2], [0.2, 0.2, 1.5]])
    np.testing.assert_array_equal(n.checker(points)[:, 0], [0.0, 1.0, 0.0, 1.0, 1.0])
    node = n.Checker(m.Constant((0.3, 0.1, 0.0)), m.Constant((1.0, 0.0, 0.0)), m.Constant((0.0, 0.0, 1.0)),
                     m.Constant(5.0))
    np.testing.assert_allclose(m.value(node, m.HitContext(1), 3), [[1.0, 0.0, 0.0]])  # cells (1, 0, 0)
