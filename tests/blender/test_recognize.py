"""Recognition of primitive meshes (addon/rtcore_blender/recognize.py) and the
viewport's update planning: bpy-free, run without Blender."""

from types import SimpleNamespace

import numpy as np
import pytest

from rtcore_blender import recognize
from rtcore_blender.errors import ExportSkip
from rtcore_blender.report import ExportReport
from rtcore_blender.viewport import plan_updates


def uv_sphere(segments=32, rings=16, radius=1.0, center=(0, 0, 0)):
    """Blender's UV sphere layout: poles plus (rings - 1) rings of `segments` vertices."""
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack(np.broadcast_arrays(np.sin(theta)[:, None] * np.cos(phi), np.sin(theta)[:, None] * np.sin(phi),
                                        np.cos(theta)[:, None]), axis=-1).reshape(-1, 3)
    V = np.vstack(([0, 0, 1], ring, [0, 0, -1])) * radius + center
    faces = []
    idx = lambda r, s: 1 + r * segments + s % segments
    for s in range(segments):
        faces.append((0, idx(0, s), idx(0, s + 1)))
        faces.append((len(V) - 1, idx(rings - 2, s + 1), idx(rings - 2, s)))
        for r in range(rings - 2):
            a, b, c, d = idx(r, s), idx(r + 1, s), idx(r + 1, s + 1), idx(r, s + 1)
            faces += [(a, b, c), (a, c, d)]
    return V.astype(np.float32), np.array(faces)


def icosphere(subdivisions=2, radius=1.0):
    t = (1 + 5 ** 0.5) / 2
    V = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    F = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    V = [np.array(v, float) / np.linalg.norm(v) for v in V]
    for _ in range(subdivisions - 1):
        mid, F2 = {}, []
        def m(a, b):
            key = (min(a, b), max(a, b))
            if key not in mid:
                p = V[a] + V[b]
                V.append(p / np.linalg.norm(p))
                mid[key] = len(V) - 1
            return mid[key]
        for a, b, c in F:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            F2 += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        F = F2
    return (np.array(V) * radius).astype(np.float32), np.array(F)


def cube(lo=(-1, -1, -1), hi=(1, 1, 1)):
    lo, hi = np.array(lo, float), np.array(hi, float)
    V = np.array([[(hi if (k >> a) & 1 else lo)[a] for a in range(3)] for k in range(8)])
    quads = [(0, 2, 6, 4), (1, 5, 7, 3), (0, 4, 5, 1), (2, 3, 7, 6), (0, 1, 3, 2), (4, 6, 7, 5)]
    F = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return V.astype(np.float32), np.array(F)


def shuffled(V, F, seed):
    """The same mesh with its vertices and triangles in another order."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(V))
    inverse = np.argsort(perm)
    return V[perm], inverse[F][rng.permutation(len(F))]


@pytest.mark.parametrize("segments, rings", [(32, 16), (64, 32), (12, 6), (15, 8)])
def test_uv_spheres_are_spheres(segments, rings):
    V, F = uv_sphere(segments, rings, radius=2.5, center=(1, -2, 3))
    kind, shape = recognize.recognize(*shuffled(V, F, seed=segments))
    assert kind == "sphere"
    np.testing.assert_allclose(shape.center, (1, -2, 3), atol=1e-6)
    assert shape.radius == pytest.approx(2.5, rel=1e-6)


@pytest.mark.parametrize("subdivisions", [2, 3, 4])
def test_icospheres_are_spheres(subdivisions):
    V, F = icosphere(subdivisions, radius=0.7)
    kind, shape = recognize.recognize(V, F)
    assert kind == "sphere" and shape.radius == pytest.approx(0.7, rel=1e-6)


@pytest.mark.parametrize("make", [lambda: uv_sphere(32, 16), lambda: uv_sphere(16, 8), lambda: icosphere(2),
                                  lambda: icosphere(4)])
def test_flat_shaded_spheres_stay_meshes(make):
    """Shaded smooth, every sphere mesh is a sphere; flat-shaded, none is (even Blender's
    default UV sphere, whose silhouette is within 1% of the sphere's): Cycles shades and
    writes each facet with its own normal."""
    V, F = make()
    assert recognize.recognize(V, F, smooth=True)[0] == "sphere"
    assert recognize.recognize(V, F, smooth=False) is None


def test_not_spheres():
    # The bare icosahedron, a cube (8 vertices on a sphere), a displaced vertex, an open hemisphere
    assert recognize.match_sphere(*icosphere(1)) is None
    assert recognize.match_sphere(*cube()) is None
    V, F = uv_sphere()
    bumped = V.copy()
    bumped[40] *= 1.001
    assert recognize.match_sphere(bumped, F) is None
    assert recognize.match_sphere(V, F[: len(F) // 2]) is None
    assert recognize.recognize(bumped, F) is None


def test_cubes_are_boxes():
    V, F = cube((-1, -2, 0), (3, 0.5, 1))
    for seed in range(3):
        kind, shape = recognize.recognize(*shuffled(V, F, seed))
        assert kind == "box"
        np.testing.assert_array_equal(shape.bounds(), [[-1, -2, 0], [3, 0.5, 1]])
    # A rotated cube is not an axis-aligned box in its object space; a sheared one neither
    R = np.array([[0.8, -0.6, 0], [0.6, 0.8, 0], [0, 0, 1]])
    assert recognize.match_box(V @ R.T, F) is None
    bad = F.copy()
    bad[0] = (0, 7, 1)  # a triangle cutting through the box
    assert recognize.match_box(V, bad) is None


def test_planes_are_rectangles():
    V = np.array([(-1, -1, 0), (1, -1, 0), (-1, 1, 0), (1, 1, 0)], np.float32) * 5
    F = np.array([(0, 1, 3), (0, 3, 2)])
    kind, shape = recognize.recognize(V, F)
    assert kind == "rectangle"
    corners = {tuple(shape.corner), tuple(shape.corner + shape.edge_u), tuple(shape.corner + shape.edge_v),
               tuple(shape.corner + shape.edge_u + shape.edge_v)}
    assert corners == {tuple(v) for v in V.astype(float)}
    # Not a parallelogram, or not flat: no rectangle
    warped = V.copy()
    warped[3, 2] = 0.5
    assert recognize.match_rectangle(warped, F) is None


def test_forced_primitives():
    V, F = uv_sphere(radius=2.0)
    assert recognize.forced_primitive("SPHERE", V).radius == pytest.approx(2.0)
    np.testing.assert_allclose(recognize.forced_primitive("BOX", V).bounds(), [[-2] * 3, [2] * 3], atol=1e-6)
    assert recognize.forced_primitive("PLANE", V).kind == "plane"
    q = recognize.forced_primitive("QUADRIC", V, (1, 0, 0, 0, 1, 0, 0, 1, 0, -4))
    assert q.kind == "quadric"
    # What the user's data or settings make impossible is an ExportSkip with its reason
    with pytest.raises(ExportSkip, match="box from a flat mesh"):
        recognize.forced_primitive("BOX", np.zeros((4, 3)))
    with pytest.raises(ExportSkip, match="Quadric A..I: all zero"):
        recognize.forced_primitive("QUADRIC", V, (0,) * 9 + (1,))
    with pytest.raises(ExportSkip, match="quadric needs 10 coefficients A..J"):
        recognize.forced_primitive("QUADRIC", V, (1, 0, 0))
    with pytest.raises(ExportSkip, match="vertex positions hold NaN"):
        recognize.forced_primitive("SPHERE", np.array([[0, 0, 0], [np.nan, 1, 1]]))
    # A bad call is a bug, not a skip
    with pytest.raises(ValueError) as error:
        recognize.forced_primitive("TORUS", V)
    assert not isinstance(error.value, ExportSkip)


def test_is_closed():
    V, F = cube()
    assert recognize.is_closed(F)
    assert not recognize.is_closed(F[:-1])
    assert not recognize.is_closed(np.zeros((0, 3), int))


def update(id_type, name, geometry=False, transform=False, shading=False):
    return SimpleNamespace(id=SimpleNamespace(id_type=id_type, name=name), is_updated_geometry=geometry,
                           is_updated_transform=transform, is_updated_shading=shading)


def test_plan_updates():
    plan = plan_updates([update("OBJECT", "Cube", transform=True), update("OBJECT", "Ball", geometry=True,
                         transform=True), update("MESH", "Ball"), update("SCENE", "Scene")])
    assert plan.geometry == {"Ball"} and plan.transforms == {"Cube"} and plan.rewalk and not plan.shading
    plan = plan_updates([update("MATERIAL", "Red", shading=True)])
    assert plan.shading and not plan.geometry and plan.rewalk
    assert plan_updates([]).empty


def test_report_lines():
    report = ExportReport()
    report.count("sphere", 2)
    report.add("Smoke", "skipped", "volumes cannot be traced by rtcore")
    report.add("Smoke", "skipped", "volumes cannot be traced by rtcore")
    report.add("material Glass", "approximated", "input Base Color is driven by nodes")
    assert report.lines() == [
        "rtcore export: 2 sphere; 1 skipped; 1 note",
        "Smoke: skipped: volumes cannot be traced by rtcore",
        "material Glass: approximated: input Base Color is driven by nodes",
    ]
    assert report.reasons() == {"Smoke": "volumes cannot be traced by rtcore"}
    with pytest.raises(ValueError):
        report.add("x", "ignored", "no such action")


def test_a_smooth_sphere_mesh_is_a_sphere_only_where_its_facets_hide_in_a_pixel():
    """Issue 21 (bp_coco): Cycles draws a 2-subdivision icosphere's facets however it is shaded;
    Auto traces the analytic sphere only where the tessellation's largest gap projects below half a
    pixel (recognize.FACET_PIXELS) at the render's resolution."""
    import rtcore

    V, F = icosphere(2, radius=1.0)
    center, radius = recognize.match_sphere(V, F, smooth=True)
    deviation = recognize.sphere_deviation(V, F, center)
    assert deviation == pytest.approx(radius - recognize.facet_depth(V, F, center))
    assert 0.05 < deviation < 0.07  # the 2-subdivision icosphere's facets sink 6 % of the radius
    finer = icosphere(4, radius=1.0)
    assert recognize.sphere_deviation(*finer, (0, 0, 0)) < deviation / 10

    def camera(width, distance=10.0):
        return rtcore.Camera.blender(np.array([[1, 0, 0, 0], [0, 0, -1, -distance], [0, 1, 0, 0], [0, 0, 0, 1.0]]),
                                     res_x=width, res_y=width)

    # 50 mm lens on 36 mm: the pixel at 9 units (the sphere's front) is 9·0.72/width wide
    for width, visible in ((24, False), (40, False), (64, True), (1920, True)):
        assert recognize.facets_visible(deviation, (0, 0, 0), 1.0, camera(width)) is visible, width
    threshold = 0.5 * 9.0 * 0.72 / deviation  # the width where the gap is half a pixel
    assert recognize.facets_visible(deviation, (0, 0, 0), 1.0, camera(int(threshold) + 1))
    assert not recognize.facets_visible(deviation, (0, 0, 0), 1.0, camera(int(threshold) - 1))
    # Orthographic: the pitch; panoramic: a central pixel's angle times the distance
    ortho = rtcore.Camera.blender(np.eye(4), res_x=100, res_y=100, type="ORTHO", ortho_scale=6.0)
    assert recognize.facets_visible(deviation, (0, 0, -5), 1.0, ortho) is (deviation >= 0.5 * 0.06)
    pano = rtcore.PanoramicCamera(Loc=(0, 0, 0), Dir=(0, 1, 0), Right=(1, 0, 0), Up=(0, 0, 1), width=400, height=200)
    step = 2 * np.pi / 400
    assert recognize.facets_visible(deviation, (0, 10, 0), 1.0, pano) is (deviation >= 0.5 * step * 9.0)
    # A sphere around the camera: near, its facets show
    assert recognize.facets_visible(deviation, (0, 0, 0), 1.0, pano)
