"""The rendered viewport (addon/rtcore_blender/viewport.py, engine.view_update/view_draw):
``view_update`` exports and renders, ``view_draw`` only draws the cached image
and asks for an update when the view moved. No GPU here: the two GPU calls
(``make_texture``, ``draw_pixels``) are replaced by recorders, and the engine's
methods run on a stand-in object with the engine's ``tag_update`` / ``tag_redraw``."""

from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import basic_scene  # noqa: E402


def camera_view(scene, width=64, height=48):
    """(region, region_data) of a viewport looking through the scene camera."""
    cam = scene.camera
    window = cam.calc_matrix_camera(bpy.context.evaluated_depsgraph_get(), x=width, y=height)
    region_data = SimpleNamespace(view_matrix=cam.matrix_world.inverted(), window_matrix=window, is_perspective=True)
    return SimpleNamespace(width=width, height=height), region_data


class Counted:
    """Wraps rtcore.render and counts its calls."""

    def __init__(self, render):
        self.render, self.calls = render, 0

    def __call__(self, *args, **kwargs):
        self.calls += 1
        return self.render(*args, **kwargs)


@pytest.fixture
def no_gpu(addon, monkeypatch):
    """Record the GPU calls instead of making them; count the renders."""
    drawn, textures = [], []
    monkeypatch.setattr(addon.viewport, "make_texture", lambda image: textures.append(image.key) or len(textures))
    monkeypatch.setattr(addon.viewport, "draw_pixels", lambda engine, scene, texture, w, h: drawn.append((texture, w, h)))
    renders = Counted(addon.core.rtcore.render)
    monkeypatch.setattr(addon.core.rtcore, "render", renders)
    return SimpleNamespace(drawn=drawn, textures=textures, renders=renders)


def fake_engine():
    calls = []
    return SimpleNamespace(session=None, calls=calls, tag_update=lambda: calls.append("update"),
                           tag_redraw=lambda: calls.append("redraw"))


def test_view_draw_only_draws_and_view_update_renders(fresh_scene, addon, no_gpu):
    basic_scene(fresh_scene)
    fresh_scene.rtcore.viewport_scale = 2
    Engine = addon.engine.RTCoreRenderEngine
    region, region_data = camera_view(fresh_scene)
    context = SimpleNamespace(region=region, region_data=region_data)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    engine = fake_engine()
    # Blender's first call: view_update exports and renders at 1/2, then asks for a redraw
    Engine.view_update(engine, context, depsgraph)
    session = engine.session
    assert no_gpu.renders.calls == 1 and session.renders == 1 and engine.calls == ["redraw"]
    assert (session.image.width, session.image.height) == (32, 24)
    assert session.image.pixels.shape == (32 * 24 * 4,) and session.image.pixels.dtype == np.float32
    # view_draw draws that image over the whole region, renders nothing, asks for nothing
    for _ in range(3):
        Engine.view_draw(engine, context, depsgraph)
    assert no_gpu.renders.calls == 1 and engine.calls == ["redraw"]
    assert no_gpu.drawn == [(1, 64, 48)] * 3 and len(no_gpu.textures) == 1  # one texture for the three draws
    # The user orbits: view_draw still renders nothing, draws the old image and asks for an update
    moved = SimpleNamespace(view_matrix=region_data.view_matrix.copy(), window_matrix=region_data.window_matrix,
                            is_perspective=True)
    moved.view_matrix[0][3] += 0.5
    orbit = SimpleNamespace(region=region, region_data=moved)
    Engine.view_draw(engine, orbit, depsgraph)
    assert no_gpu.renders.calls == 1 and engine.calls == ["redraw", "update"] and len(no_gpu.drawn) == 4
    # Blender answers tag_update with view_update (no depsgraph change): the new view is rendered
    Engine.view_update(engine, orbit, depsgraph)
    assert no_gpu.renders.calls == 2 and engine.calls[-1] == "redraw"
    Engine.view_draw(engine, orbit, depsgraph)
    assert no_gpu.renders.calls == 2 and engine.calls.count("update") == 1 and len(no_gpu.textures) == 2


def test_image_cache_key(fresh_scene, addon, no_gpu):
    basic_scene(fresh_scene)
    settings = fresh_scene.rtcore
    session = addon.viewport.ViewportSession()
    session.update(bpy.context.evaluated_depsgraph_get())
    region, region_data = camera_view(fresh_scene)
    assert session.render_view(region, region_data, settings)
    first = session.image.key
    # Same view, size, settings and scene: the cached image, no render
    assert not session.render_view(region, region_data, settings) and session.renders == 1
    again_region, again_data = camera_view(fresh_scene)
    assert not session.render_view(again_region, again_data, settings)
    # Each of size, settings, projection, and a re-export makes a new image
    changes = []
    assert session.render_view(SimpleNamespace(width=80, height=48), region_data, settings)
    changes.append(session.image.key)
    settings.viewport_scale = 3
    assert session.render_view(region, region_data, settings)
    changes.append(session.image.key)
    settings.accel = "grid"
    assert session.render_view(region, region_data, settings)
    changes.append(session.image.key)
    ortho = SimpleNamespace(view_matrix=region_data.view_matrix, window_matrix=region_data.window_matrix,
                            is_perspective=False)
    assert session.render_view(region, ortho, settings)
    changes.append(session.image.key)
    settings.accel = "bvh"
    assert session.render_view(region, region_data, settings) and session.image.key[:-1] == changes[1][:-1]
    # A change in the scene (the depsgraph's updates, as view_update gets them) re-exports: a new generation
    handler = lambda scene, depsgraph: session.update(depsgraph)  # noqa: E731
    bpy.app.handlers.depsgraph_update_post.append(handler)
    try:
        bpy.data.objects["Ball"].location.x += 1.0
        bpy.context.view_layer.update()
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(handler)
    assert session.generation == 2
    assert session.render_view(region, region_data, settings)
    changes.append(session.image.key)
    assert len({first, *changes}) == 6 and session.renders == 7 == no_gpu.renders.calls
    # The key is plain data (tuples of floats), equal when computed twice from the same view
    key = addon.viewport.view_key(region, region_data, settings)
    assert key == addon.viewport.view_key(region, region_data, settings) and hash(key) == hash(key)


def test_viewport_image_is_the_camera_render(fresh_scene, addon, no_gpu):
    """The image view_update renders equals rtcore.render of the exported scene through the view's camera."""
    basic_scene(fresh_scene)
    fresh_scene.rtcore.viewport_scale = 1
    session = addon.viewport.ViewportSession()
    session.update(bpy.context.evaluated_depsgraph_get())
    region, region_data = camera_view(fresh_scene)
    session.render_view(region, region_data, fresh_scene.rtcore)
    camera = addon.viewport.view_camera(region_data, 64, 48)
    want = no_gpu.renders.render(session.scene, camera, passes=("combined",),
                                 options=addon.settings.trace_options(fresh_scene.rtcore))["combined"]
    np.testing.assert_array_equal(session.image.pixels.reshape(48, 64, 4), want[::-1])
    assert (want[..., 3] > 0).any() and (want[..., 3] == 0).any()  # objects and background both seen
