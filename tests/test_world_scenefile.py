"""The world's node graph in scene files (``world.graph``, version 4): saved and loaded back it
shows the same radiance to camera and lighting rays; a bad field is one line naming it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtcore import Scene, Sphere, World, cli, scenefile, textures
from rtcore.world import EnvironmentTexture, SkyTexture, radiance
from rtcore.world import nodes as wn


def graph_scene() -> Scene:
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="ball", index=1)
    ramp = wn.ColorRamp([0.1, 0.7], [[0.9, 0.5, 0.2, 1], [0.1, 0.2, 0.8, 0.5]], "EASE",
                        wn.Socket(wn.GradientTexture("QUADRATIC", wn.Socket(wn.Mapping(
                            wn.Socket(wn.TextureCoordinate(), "Normal"), np.diag([2.0, 1.0, 0.5, 1.0]), True), "Vector")),
                            "Fac"))
    pixels = np.random.default_rng(4).random((8, 16, 4)).astype(np.float32)
    env = EnvironmentTexture(textures.ImageTexture(pixels, "Linear", "REPEAT", "Linear", "sky.exr"))
    seen = wn.Background(wn.Socket(wn.MixColor("SCREEN", 0.4, wn.Socket(ramp, "Color"), wn.Socket(env, "Color"),
                                               clamp_result=True), "Result"), wn.Socket(ramp, "Alpha"))
    light = wn.AddShader(wn.Background(wn.Socket(SkyTexture(sun_elevation=0.4, sun_rotation=1.0), "Color"), 0.01),
                         wn.Background((0.1, 0.1, 0.1), 1.0))
    scene.world = World(texture=wn.MixShader(wn.Socket(wn.LightPath(), "Is Camera Ray"), light, seen), strength=1.0)
    return scene


def test_a_world_graph_round_trips(tmp_path):
    scene = graph_scene()
    path = scenefile.save(scene, tmp_path / "s.json")
    data = json.loads(path.read_text())
    assert data["version"] == 4 and data["world"]["graph"]["node"] == "mix_shader" and len(data["images"]) == 1
    loaded, _, _ = scenefile.load(path)
    D = np.random.default_rng(5).normal(size=(400, 3))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    for camera in (True, False):
        assert np.allclose(radiance(loaded.world, D, camera), radiance(scene.world, D, camera), rtol=1e-6)


def test_an_environment_texture_world_round_trips_with_its_strength(tmp_path):
    pixels = np.random.default_rng(6).random((4, 8, 4)).astype(np.float32)
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="ball")
    scene.world = World(strength=2.5, texture=EnvironmentTexture(textures.ImageTexture(pixels, "Closest", "REPEAT",
                                                                                       "Linear", "e")))
    loaded, _, _ = scenefile.load(scenefile.save(scene, tmp_path / "s.json"))
    D = np.eye(3)
    assert np.allclose(radiance(loaded.world, D), radiance(scene.world, D))


def test_a_uniform_world_stays_version_3_or_less(tmp_path):
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="ball")
    data = json.loads(scenefile.save(scene, tmp_path / "s.json").read_text())
    assert data["version"] < 4 and "graph" not in data["world"]


def _render(tmp_path, capsys, data):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    try:
        status = cli.main(["render", str(path), "-o", str(tmp_path / "o.png"), "-q", "--mode", "cast"])
    except SystemExit as exc:
        status = exc.code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error" not in err and "Traceback" not in err, err
    return status, err


def _base(graph, version=4):
    return {"format": "rtcore-scene", "version": version, "camera": None,
            "shapes": [{"kind": "sphere", "center": [0, 0, 0], "radius": 1.0}], "objects": [{"name": "b", "shape": 0}],
            "world": {"graph": graph}}


BG = {"node": "background", "color": [0.2, 0.3, 0.4], "strength": 1.0}


@pytest.mark.parametrize("graph, version, message", [
    (BG, 3, "world.graph: version 3 files have no world graph (version 4 does)"),
    ({"node": "noise"}, 4, "world.graph: expected a world shader"),
    ({"node": "background", "color": {"node": "wave"}}, 4, "world.graph.color.node: 'wave' is not one of"),
    ({"node": "background", "colour": [1, 1, 1]}, 4, "world.graph: unknown field 'colour'"),
    ({"node": "background", "color": [1, 1]}, 4, "world.graph.color: expected a number, 3 or 4 numbers, or a node"),
    ({"node": "background", "color": {"node": "gradient", "gradient_type": "WAVY"}}, 4,
     "world.graph.color: gradient texture: type 'WAVY'"),
    ({"node": "background", "strength": {"node": "light_path", "output": "Is Shadow Ray"}}, 4,
     "world.graph.strength.output: 'Is Shadow Ray' is not one of Is Camera Ray"),
    ({"node": "background", "color": {"node": "environment", "image": 3}}, 4,
     "world.graph.color.image: unknown image 3 (the images table has 0)"),
    ({"node": "background", "color": BG}, 4, "world.graph.color: a shader (background) where a value is expected"),
    ({"node": "mix_shader", "fac": 0.5, "a": [1, 1, 1]}, 4, "world.graph.a: expected a world shader"),
    ({"node": "background", "color": {"node": "sky", "altitude": -5}}, 4,
     "world.graph.color: sky texture: altitude -5.0: expected a non-negative number"),
    ({"node": "background", "color": {"node": "color_ramp", "positions": [0, 1], "colors": [[1, 1, 1]]}}, 4,
     "world.graph.color.colors[0]: expected 4 elements, got 3"),
    ({"node": "background", "strength": float("nan")}, 4, "world.graph.strength"),
])
def test_bad_world_graph_fields_are_one_line(tmp_path, capsys, graph, version, message):
    status, err = _render(tmp_path, capsys, _base(graph, version))
    assert status == 1 and message in err, err


def test_a_graph_nested_too_deep_is_refused(tmp_path, capsys):
    graph = BG
    for _ in range(70):
        graph = {"node": "add_shader", "a": graph, "b": None}
    status, err = _render(tmp_path, capsys, _base(graph))
    assert status == 1 and "world graph nested more than 64 deep" in err, err


def test_a_world_graph_file_renders_as_its_graph(tmp_path, capsys):
    """Cast mode through the command line: the background pixels are the graph's camera colour."""
    data = _base({"node": "mix_shader", "fac": {"node": "light_path"}, "a": {"node": "background", "color": [1, 0, 0]},
                  "b": BG})
    data["camera"] = {"model": "lecture", "Loc": [0, -6, 0], "Dir": [0, 1, 0], "Right": [1, 0, 0], "Up": [0, 0, 1],
                      "ProjDist": 0.1, "Wp": 0.054, "Hp": 0.04, "width": 16, "height": 12}
    path = tmp_path / "ok.json"
    path.write_text(json.dumps(data))
    assert cli.main(["render", str(path), "-o", str(tmp_path / "o.exr"), "-q", "--mode", "cast"]) == 0
    from rtcore.io.images import read_exr
    image = read_exr(tmp_path / "o.exr")["combined"]
    assert np.allclose(image[0, 0, :3], [0.2, 0.3, 0.4], atol=1e-6)


def test_a_preetham_sky_round_trips(tmp_path):
    from rtcore.world import PreethamSky

    scene = Scene()
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="ball")
    scene.world = World(texture=PreethamSky((0.2, -0.4, 0.5), 4.0), strength=0.5)
    loaded, _, _ = scenefile.load(scenefile.save(scene, tmp_path / "s.json"))
    D = np.array([[0, 0, 1.0], [0.6, 0.8, 0.0], [0.0, 0.6, -0.8]])
    assert np.allclose(radiance(loaded.world, D), radiance(scene.world, D))


def test_hosek_wilkie_and_multiple_scattering_skies_round_trip(tmp_path):
    from rtcore.world import HosekWilkieSky

    D = np.array([[0, 0, 1.0], [0.6, 0.8, 0.0], [0.0, 0.6, -0.8]])
    for texture in (HosekWilkieSky((0.2, -0.4, 0.5), 4.5, 0.7),
                    SkyTexture(sun_elevation=0.2, sun_disc=False, altitude=100.0, layout="BLENDER5", scattering="MULTIPLE")):
        scene = Scene()
        scene.add(Sphere(center=(0, 0, 0), radius=1), name="ball")
        scene.world = World(texture=texture, strength=0.5)
        path = scenefile.save(scene, tmp_path / "s.json")
        loaded, _, _ = scenefile.load(path)
        assert np.allclose(radiance(loaded.world, D), radiance(scene.world, D))
    data = json.loads(path.read_text())
    data["world"]["graph"]["color"]["layout"] = "BLENDER4"
    path.write_text(json.dumps(data))
    with pytest.raises(scenefile.SceneFileError, match="world.graph.color.*multiple scattering is Blender 5's"):
        scenefile.load(path)


def test_a_checker_world_round_trips(tmp_path):
    """A Checker Texture of the direction (Cycles' svm_checker, the surfaces' own) into the Background."""
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="ball", index=1)
    checker = wn.CheckerTexture(None, (0.9, 0.6, 0.3), (0.1, 0.2, 0.4), 3.0)
    scene.world = World(texture=wn.Background(wn.Socket(checker, "Color"), 1.0), strength=1.0)
    loaded, _, _ = scenefile.load(scenefile.save(scene, tmp_path / "s.json"))
    D = np.random.default_rng(6).normal(size=(300, 3))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    seen = radiance(scene.world, D)
    np.testing.assert_allclose(radiance(loaded.world, D), seen)
    parity = np.abs(np.floor((D * 3.0 + 1e-6) * 0.999999)).astype(int) % 2
    first = (parity[:, 0] == parity[:, 1]) == parity[:, 2]
    np.testing.assert_allclose(seen[first], np.tile((0.9, 0.6, 0.3), (first.sum(), 1)))
    np.testing.assert_allclose(seen[~first], np.tile((0.1, 0.2, 0.4), ((~first).sum(), 1)))
    assert first.any() and (~first).any()
