"""The add-on's settings come from rtcore's own lists: the enum choices from
rtcore.accel's registry and rtcore.rays, the quadric letters from rtcore.shapes.quadric, the Render Result
passes from rtcore.passes; settings.py turns scene.rtcore into rtcore's arguments."""

from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender


def enum_items(prop):
    return {item.identifier: item.value for item in bpy.types.Scene.bl_rna.properties["rtcore"].fixed_type
            .properties[prop].enum_items}


def test_enum_choices_are_rtcores_and_keep_their_saved_numbers(addon):
    rays = addon.core.rtcore.rays
    # .blend files store the number: the choices that existed keep theirs
    assert enum_items("accel") == {"bvh": 0, "octree": 1, "grid": 2, "bounds": 3, "none": 4}
    assert enum_items("sphere") == {"algebraic": 0, "geometric": 1}
    assert enum_items("triangle") == {"lecture": 0, "watertight": 1}
    assert enum_items("camera_rays") == {"auto": 0, "item-buffer": 1, "traverse": 2}
    assert enum_items("mode") == {"CAST": 0, "TRACE": 1, "PATH": 2}
    assert set(enum_items("camera_rays")) == set(rays.CAMERA_RAYS)
    assert set(enum_items("accel")) == set(addon.core.rtcore.accel.available())
    assert set(enum_items("sphere")) == set(rays.SPHERE_METHODS)
    assert set(enum_items("triangle")) == set(rays.TRIANGLE_TESTS)
    assert addon.props.CHOICE_NUMBERS == {"accel": {"bvh": 0, "octree": 1, "grid": 2, "bounds": 3, "none": 4},
                                          "sphere": {"algebraic": 0, "geometric": 1},
                                          "triangle": {"lecture": 0, "watertight": 1},
                                          "camera_rays": {"auto": 0, "item-buffer": 1, "traverse": 2},
                                          "shadow_rays": {"auto": 0, "light-buffer": 1, "traverse": 2},
                                          "mode": {"cast": 0, "trace": 1, "path": 2}}


def test_a_new_structure_neither_renumbers_the_saved_choices_nor_breaks_the_import(addon):
    """A structure registered before the add-on loads (a plug-in's "kdtree", with no UI words):
    the add-on imports, shows its name, and every existing choice keeps its stored number."""
    props = addon.props
    with_new = props.choice_items("accel", ("kdtree", *addon.core.rtcore.accel.available()))
    numbers = {item[0]: item[3] for item in with_new}
    assert {k: v for k, v in numbers.items() if k != "kdtree"} == props.CHOICE_NUMBERS["accel"]
    assert numbers["kdtree"] >= props.UNLISTED_NUMBERS and numbers["kdtree"] == props.choice_number("accel", "kdtree")
    assert next(item for item in with_new if item[0] == "kdtree")[1:3] == ("Kdtree", "kdtree")
    # Its number depends on its name alone: another plug-in registered beside it changes nothing
    again = props.choice_items("accel", ("quadtree", "kdtree", *addon.core.rtcore.accel.available()))
    assert {item[0]: item[3] for item in again}["kdtree"] == numbers["kdtree"]
    assert len({item[3] for item in again}) == len(again)


def test_quadric_letters_are_rtcores(fresh_scene, addon):
    from .test_install import FakeLayout

    letters = addon.core.rtcore.shapes.quadric.COEFFICIENTS
    obj = bpy.data.objects.new("Q", bpy.data.meshes.new("Q"))
    fresh_scene.collection.objects.link(obj)
    obj.rtcore.primitive = "QUADRIC"
    assert len(obj.rtcore.quadric) == len(letters)
    log = []

    class Recording(FakeLayout):
        def prop(self, data, name, **kwargs):
            super().prop(data, name)
            log.append(kwargs.get("text", name))

    addon.ui.OBJECT_PT_rtcore_primitive.draw(SimpleNamespace(layout=Recording([])), SimpleNamespace(object=obj))
    assert log == ["primitive", *letters]
    assert not hasattr(addon.props, "QUADRIC_NAMES")


def test_settings_become_rtcore_arguments(fresh_scene, addon):
    settings = fresh_scene.rtcore
    settings.accel, settings.sphere, settings.triangle, settings.threshold = "octree", "geometric", "watertight", 1e-4
    settings.mode, settings.samples, settings.max_depth, settings.camera_rays = "TRACE", 3, 5, "item-buffer"
    options = addon.settings.trace_options(settings)
    assert (options.accel, options.sphere, options.triangle) == ("octree", "geometric", "watertight")
    assert options.threshold == pytest.approx(1e-4)
    assert addon.settings.render_arguments(settings) == {"mode": "trace", "samples": 3, "max_depth": 5,
                                                         "camera_rays": "item-buffer"}
    # Path mode's bounces: the scene's Cycles Light Paths settings, Cycles' defaults without them
    cycles = fresh_scene.cycles
    cycles.max_bounces, cycles.diffuse_bounces, cycles.glossy_bounces, cycles.transmission_bounces = 7, 3, 2, 5
    assert addon.settings.cycles_bounces(fresh_scene) == (7, 3, 2, 5)
    assert addon.settings.cycles_bounces(SimpleNamespace()) == (12, 4, 4, 12)
    # Plain objects with the same fields will do (the module reads attributes only)
    plain = SimpleNamespace(accel="grid", sphere="algebraic", triangle="lecture", threshold=1e-6, viewport_scale=0)
    assert addon.settings.trace_options(plain).accel == "grid" and addon.settings.viewport_scale(plain) == 1


def test_render_result_passes_come_from_the_pass_table(addon):
    passes = addon.core.rtcore.passes
    registered = []
    engine = SimpleNamespace(register_pass=lambda scene, layer, *row: registered.append(row))
    addon.engine.RTCoreRenderEngine.update_render_passes(engine, None, None)
    want = [(passes.PASSES[n].blender, len(passes.PASSES[n].channels), passes.PASSES[n].channels,
             passes.PASSES[n].blender_type) for n in passes.RENDER_RESULT_PASSES]
    assert registered == want
    assert [r[0] for r in registered] == ["Combined", "Depth", "IndexOB", "Normal"]
    # A tile in Blender's layout: rows from the bottom, float32, Depth's background as Blender writes it
    depth = np.array([[1.0, np.inf], [2.0, 3.0]])
    rows = addon.engine.to_blender_rows(depth, passes.PASSES["depth"])
    assert rows.dtype == np.float32 and rows.shape == (4, 1)
    np.testing.assert_array_equal(rows[:, 0], [2.0, 3.0, 1.0, passes.DEPTH_BACKGROUND])
    normal = np.arange(12.0).reshape(2, 2, 3)
    np.testing.assert_array_equal(addon.engine.to_blender_rows(normal, passes.PASSES["normal"]),
                                  normal[::-1].reshape(4, 3))


def test_no_import_cycle_between_engine_and_viewport():
    import ast
    from pathlib import Path

    package = Path(__file__).resolve().parents[2] / "addon" / "rtcore_blender"

    def imports(name):
        tree = ast.parse((package / f"{name}.py").read_text())
        found = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                found |= {node.module} if node.module else {a.name for a in node.names}
        return found

    assert "engine" not in imports("viewport") and "viewport" in imports("engine")
    assert "settings" in imports("viewport") and "settings" in imports("engine")
    assert not imports("settings") - {"core"}
