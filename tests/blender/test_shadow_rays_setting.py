"""The add-on's Shadow Rays choice (Render Properties > rtcore, beside Camera Rays): rtcore's own
list with stored numbers and words of its own, drawn in the panel, and passed through to the
render's TraceOptions: F12 in trace mode through the light buffer (a point light and a sun) gives
the traversal's image bit for bit."""

from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import basic_scene, exr_output  # noqa: E402


def test_the_choice_is_rtcores_with_its_own_numbers_and_words(addon):
    prop = bpy.types.Scene.bl_rna.properties["rtcore"].fixed_type.properties["shadow_rays"]
    items = {item.identifier: (item.value, item.name, item.description) for item in prop.enum_items}
    assert {k: v[0] for k, v in items.items()} == {"auto": 0, "light-buffer": 1, "traverse": 2}
    assert set(items) == set(addon.core.rtcore.rays.SHADOW_RAYS)
    assert prop.name == "Shadow Rays" and prop.default == "auto"
    assert items["light-buffer"][1] == "Light Buffer"
    assert "shadow ray" in items["traverse"][2].lower() and "camera" not in items["traverse"][2].lower()
    camera = bpy.types.Scene.bl_rna.properties["rtcore"].fixed_type.properties["camera_rays"]
    assert "camera" in {i.identifier: i.description for i in camera.enum_items}["traverse"].lower()


def test_the_panel_draws_it_beside_camera_rays(fresh_scene, addon):
    from .test_install import FakeLayout

    log = []
    addon.ui.RENDER_PT_rtcore.draw(SimpleNamespace(layout=FakeLayout(log)), SimpleNamespace(scene=fresh_scene))
    assert log[log.index("camera_rays") + 1] == "shadow_rays"


def test_f12_through_the_light_buffer_is_the_traversals_image(fresh_scene, addon, tmp_path):
    from rtcore.io.images import read_exr

    scene = fresh_scene
    basic_scene(scene)
    bpy.data.lights["Lamp"].shadow_soft_size = 0.0  # a point light the light buffer takes
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (0.5, 0.3, 0.0)
    scene.collection.objects.link(sun)
    scene.render.resolution_x, scene.render.resolution_y = 64, 48
    scene.rtcore.mode, scene.rtcore.workers = "TRACE", 1
    scene.rtcore.shadow_rays = "light-buffer"
    options = addon.settings.trace_options(scene.rtcore)
    assert options.shadow_rays == "light-buffer"
    import importlib

    lightbuffer = importlib.import_module(addon.core.rtcore.__name__ + ".lightbuffer")
    before = lightbuffer.CHOSEN["light-buffer"]
    exr_output(scene, tmp_path / "lb.exr")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    assert lightbuffer.CHOSEN["light-buffer"] >= before + 2  # (the point light and the sun, in this process)
    got = read_exr(tmp_path / "lb.exr", names="blender")["Combined"]
    rtcore = addon.core.rtcore
    rt_scene, camera, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    traverse = addon.settings.trace_options(SimpleNamespace(**{**{k: getattr(scene.rtcore, k) for k in
                                                                ("sphere", "triangle", "accel", "threshold")},
                                                             "shadow_rays": "traverse"}))
    assert traverse.shadow_rays == "traverse"
    want = rtcore.render(rt_scene, camera, passes=("combined",), options=traverse,
                         **addon.settings.render_arguments(scene.rtcore))["combined"]
    np.testing.assert_array_equal(got, want)
    assert want[..., :3].max() > 0


def test_the_headless_command_line_takes_shadow_rays(addon):
    """``rtcore render X.blend --shadow-rays light-buffer`` reaches the render's TraceOptions."""
    import importlib

    cli = importlib.import_module(addon.__name__ + ".headless.cli")
    rtcore = addon.core.rtcore
    args = cli.build_parser().parse_args(["render", "x.blend", "--shadow-rays", "light-buffer"])
    assert rtcore.options.trace_options(rtcore.options.merge(args)).shadow_rays == "light-buffer"
