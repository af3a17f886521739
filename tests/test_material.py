"""One material from end to end (issue 19, must show 1): a material is its shader graph, and every
mode and pass reads the surface through rtcore.shade.surfaces.

Before the change a sphere given a grey ``Material`` and a red Diffuse graph rendered grey in cast
mode (Combined [0.495 0.495 0.495]) and in forward mode, red in trace mode and in DiffCol: the
modes read two models. Now the graph is the material: cast's headlight, trace, forward and DiffCol
all show its red, and a scene file keeps graphs and corner colours bit for bit.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtcore import Camera, Light, Material, Mesh, Scene, materials as m, render, scenefile
from rtcore.shade import surfaces
from rtcore.shapes.plane import Plane
from rtcore.shapes.sphere import Sphere
from rtcore.textures import ImageTexture
from tests.test_forward import interior  # pixels whose four neighbours are in the mask too

RED = (0.9, 0.0, 0.0)


def red_scene():
    """A sphere whose material is a red graph (its Principled's own base colour grey, mixed out),
    a mesh coloured red by a colour attribute, a white floor and a point light."""
    scene = Scene()
    grey_principled = m.Principled(m.Constant((0.5, 0.5, 0.5)))
    scene.materials["red graph"] = m.Mix(m.Constant(1.0), grey_principled, m.Diffuse(m.Constant(RED)))
    corners = np.zeros((20 * 16, 3, 4))
    corners[..., 0], corners[..., 3] = RED[0], 1.0
    ico = Mesh.icosphere(2, 0.6, (1.3, 0.0, 0.6))
    ico = Mesh(ico.vertices, ico.faces, colors={"Col": corners[: len(ico.faces)]})
    # Specular IOR Level 0: no dielectric layer, DiffCol is the colour itself (the layers: test_principled_cycles)
    scene.materials["painted"] = m.Principled(m.ColorAttribute("Col"), specular_ior_level=m.Constant(0.0))
    scene.materials["white"] = Material(base_color=(0.8, 0.8, 0.8))
    scene.add(Sphere((-0.5, 0.0, 0.8), 0.8), name="ball", index=1, material="red graph")
    scene.add(ico, name="ico", index=2, material="painted")
    scene.add(Plane((0, 0, 1), 0), name="floor", index=3, material="white")
    lamp = np.eye(4)
    lamp[:3, 3] = (0.5, -3.0, 3.0)
    scene.lights.append(Light("point", name="lamp", energy=400.0, matrix=lamp))
    scene.world.color = (0.0, 0.0, 0.0)  # pixel samples that miss add no colour of their own
    camera = Camera.look_at((0.3, -4.0, 1.6), (0.3, 0.0, 0.6), fov_deg=60, width=40, height=30)
    return scene, camera


@pytest.fixture(scope="module")
def renders():
    scene, camera = red_scene()
    cast = render(scene, camera, passes=("combined", "diffcol", "index", "normal"), mode="cast")
    trace = render(scene, camera, passes=("combined", "index"), mode="trace")  # one centre sample: the pixel the index pass names
    forward = render(scene, camera, passes=("combined", "index"), mode="forward", photons=400_000)
    return scene, camera, cast, trace, forward


@pytest.mark.parametrize("index", (1, 2))
def test_every_mode_shows_the_graphs_red(renders, index):
    _, _, cast, trace, forward = renders
    where = interior(cast["index"] == index)
    assert where.sum() > 40
    for name, image in (("cast", cast["combined"]), ("trace", trace["combined"]), ("forward", forward["combined"])):
        rgb = image[where][:, :3]
        assert (rgb[:, 0] > 0).mean() > 0.5, name           # lit red
        assert np.array_equal(rgb[:, 1:], np.zeros_like(rgb[:, 1:])), name   # and nothing but red
    # Corner colours are interpolated (w·c + u·c + v·c): equal to float32 rounding
    np.testing.assert_allclose(cast["diffcol"][where], np.tile(RED, (where.sum(), 1)), rtol=0, atol=1e-7)


def test_cast_is_the_graphs_colour_times_the_headlight(renders):
    """Combined = base_color · |N·D| with the graph's colour (the sphere's red, not the grey of
    the Principled it mixes out; the painted mesh's corner colours)."""
    scene, camera, cast, _, _ = renders
    rays = camera.rays()
    hits = scene.intersect(rays)
    hit = hits.hit
    base = surfaces(scene, hits.subset(hit)).base_color
    np.testing.assert_allclose(base[hits.obj[hit] <= 1], np.tile(RED, ((hits.obj[hit] <= 1).sum(), 1)), atol=1e-12)
    cosine = np.abs(np.sum(hits.shading_normal[hit] * rays.directions[hit], axis=1))
    want = np.zeros((len(hit), 3))
    want[hit] = base * cosine[:, None]
    got = cast["combined"][..., :3].reshape(-1, 3)
    sphere = (cast["index"].reshape(-1) == 1)
    assert sphere.sum() > 40
    np.testing.assert_allclose(got[hit], want[hit], rtol=1e-6, atol=1e-7)


def test_trace_and_forward_agree_on_the_red(renders):
    """Forward (light tracing) converges to trace on diffuse surfaces: per object, their mean red."""
    _, _, cast, trace, forward = renders
    for index in (1, 2):
        inner = interior(cast["index"] == index)
        a, b = trace["combined"][inner][:, 0].mean(), forward["combined"][inner][:, 0].mean()
        assert abs(a - b) < 0.12 * a, (index, a, b)


def test_diffcol_is_the_graphs_diffuse_albedo():
    scene, camera = red_scene()
    scene.materials["red graph"] = m.Principled(m.Constant(RED), metallic=m.Constant(0.25),
                                                transmission=m.Constant(0.5), specular_ior_level=m.Constant(0.0))
    out = render(scene, camera, passes=("diffcol", "index"))
    where = out["index"] == 1
    # base · (1 − metallic) · (1 − transmission): Cycles' layers without the specular one
    want = np.float32(np.array(RED) * ((1 - 0.25) * (1 - 0.5)))
    np.testing.assert_allclose(out["diffcol"][where], np.tile(want, (where.sum(), 1)), rtol=1e-7)


def test_surface_carries_the_principled_parameters_for_a_bsdf():
    graph = m.Material(base_color=(0.2, 0.4, 0.6), roughness=0.3, metallic=0.1, specular_ior_level=0.25,
                       coat_weight=0.5, sheen_weight=0.2, alpha=0.7)
    surface = m.evaluate(graph, m.HitContext(3))
    np.testing.assert_allclose(surface.base_color, np.tile([0.2, 0.4, 0.6], (3, 1)))
    for name, want in (("roughness", 0.3), ("metallic", 0.1), ("specular_ior_level", 0.25), ("coat_weight", 0.5),
                       ("sheen_weight", 0.2), ("alpha", 0.7), ("coat_ior", 1.5)):
        np.testing.assert_allclose(getattr(surface, name), want, err_msg=name)
    # A Mix blends the parameters by closure weight, and a Transparent half is alpha 0
    half = m.evaluate(m.Mix(m.Constant(0.5), m.Transparent(), graph), m.HitContext(2))
    np.testing.assert_allclose(half.alpha, 0.5 * 0.7)
    np.testing.assert_allclose(half.roughness, 0.3)
    with pytest.raises(TypeError, match="unknown input 'shine'"):
        m.Material(shine=1.0)


# -- the scene file --------------------------------------------------------------------------


def graph_scene():
    """Graphs of every node kind, an image shared by two materials, corner colours with a default."""
    scene, camera = red_scene()
    rng = np.random.default_rng(5)
    texture = ImageTexture(rng.uniform(0, 1, (8, 8, 4)).astype(np.float32), "Closest", "REPEAT", "sRGB", "noise")
    plane = Mesh.grid_plane(4, 4, size=3.0)
    colors = {"Col": rng.uniform(0, 1, (len(plane.faces), 3, 4)), "Other": rng.uniform(0, 1, (len(plane.faces), 3, 4))}
    plane = Mesh(plane.vertices + (0, 1.2, 0.01), plane.faces, uvs=plane.uvs, colors=colors, default_color="Other")
    scene.materials["floor"] = m.Mix(m.Image(texture, "Alpha"), m.Diffuse(m.ColorAttribute("")),
                                     m.Add(m.Glossy(m.Image(texture)), m.Emission(m.Constant((0.1, 0.2, 0.3)),
                                                                                  m.Constant(2.0))))
    scene.materials["glass"] = m.Glass(m.Image(texture), m.Constant(1.5))
    scene.materials["none"] = None
    scene.add(plane, name="card", index=4, material="floor")
    scene.add(Sphere((0.3, -1.0, 0.4), 0.3), name="bead", index=5, material="glass")
    scene.add(Sphere((-1.5, -1.0, 0.4), 0.3), name="void", index=6, material="none")
    return scene, camera


def test_graphs_and_corner_colours_round_trip_bit_for_bit(tmp_path):
    scene, camera = graph_scene()
    path = scenefile.save(scene, tmp_path / "scene.json", camera)
    data = json.loads(path.read_text())
    assert data["version"] == scenefile.VERSION == 2
    assert len(data["images"]) == 1                       # the shared image is stored once
    loaded, camera2, _ = scenefile.load(path)
    card = loaded.objects[3].shape
    assert card.default_color == "Other" and set(card.colors) == {"Col", "Other"}
    for name in ("Col", "Other"):
        assert np.array_equal(card.colors[name], scene.objects[3].shape.colors[name])
    for mode, passes in (("cast", ("combined", "diffcol", "index")), ("trace", ("combined",))):
        a = render(scene, camera, passes=passes, mode=mode)
        b = render(loaded, camera2, passes=passes, mode=mode)
        for p in passes:
            assert np.array_equal(a[p], b[p]), (mode, p)
    assert (a["combined"][..., 3] > 0).mean() > 0.5
    a = render(scene, camera, passes=("combined",), mode="forward", photons=20_000)
    b = render(loaded, camera2, passes=("combined",), mode="forward", photons=20_000)
    assert np.array_equal(a["combined"], b["combined"])


def test_version_1_files_still_load(tmp_path):
    """A version 1 file (plain materials, no node) loads as Principled graphs of constants."""
    path = tmp_path / "old.json"
    path.write_text(json.dumps({
        "format": "rtcore-scene", "version": 1,
        "shapes": [{"kind": "sphere", "center": [0, 0, 0], "radius": 1}],
        "objects": [{"name": "ball", "shape": 0, "index": 1, "material": "red"}],
        "materials": {"red": {"base_color": [0.8, 0.1, 0.1], "metallic": 0.5, "roughness": 0.3}}}))
    scene, _, _ = scenefile.load(path)
    assert scene.materials["red"] == Material(base_color=(0.8, 0.1, 0.1), metallic=0.5, roughness=0.3)
    surface = m.evaluate(scene.materials["red"], m.HitContext(1))
    np.testing.assert_allclose(surface.mirror, [[0.4, 0.05, 0.05]])
    data = json.loads(path.read_text())
    data["shapes"] = [{"kind": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "faces": [[0, 1, 2]],
                       "colors": {}}]
    path.write_text(json.dumps(data))
    with pytest.raises(scenefile.SceneFileError, match="unknown field 'colors'"):
        scenefile.load(path)


def test_explain_names_the_surface_every_mode_reads(renders):
    from rtcore.explain import explain
    from rtcore.explain.text import to_text

    scene, camera, cast, _, _ = renders
    y, x = (int(v[0]) for v in np.nonzero(interior(cast["index"] == 1)))
    result = explain(scene, camera, x, y, mode="trace")
    surface = result["hit"]["surface"]
    assert surface["material"] == "red graph"
    assert surface["base_color"] == pytest.approx(list(RED)) and surface["diffuse"] == pytest.approx(list(RED))
    assert "surface: material 'red graph': base colour" in to_text(result)


def test_the_constant_table_equals_each_graph_evaluated_alone():
    """shade.constant_surfaces evaluates every Principled of constants at once
    (materials.evaluate_constants): bit for bit what evaluate gives each graph (its slow twin)."""
    rng = np.random.default_rng(9)
    graphs = [m.Material(base_color=tuple(rng.uniform(0, 1, 3)), metallic=float(rng.uniform(-0.2, 1.2)),
                         transmission=float(rng.uniform(0, 1)), ior=float(rng.uniform(1, 2)),
                         emission=tuple(rng.uniform(0, 1, 4)), emission_strength=float(rng.uniform(0, 3)),
                         roughness=float(rng.uniform()), coat_weight=float(rng.uniform()))
              for _ in range(20)]
    graphs += [m.Principled(base_color=m.Constant(0.25)), m.DEFAULT_MATERIAL, None,
               m.Mix(m.Constant(0.3), graphs[0], m.Glass(m.Constant((0.2, 0.9, 0.4)))), m.Transparent()]
    table = m.evaluate_constants(graphs)
    for i, graph in enumerate(graphs):
        alone = m.evaluate(graph, m.HitContext(1))
        row = table.take(np.array([i]))
        for name in m.WEIGHTS + m.REFRACTION + m.PARAMETERS:
            assert np.array_equal(getattr(row, name), getattr(alone, name)), (i, name)
