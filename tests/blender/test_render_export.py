"""Headless exports evaluate as F12 does (issue 10): render_export.export_as_render renders
through the RTCORE engine and hands over F12's own export of the render depsgraph (particles
at 100 %, Subdivision render levels, instancers hidden for renders), proven equal to a real F12
on scenes whose viewport and render settings differ. Hidden instancers are also left out when a
viewport depsgraph is exported for a render."""

import hashlib
import importlib

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive, data_fingerprint  # noqa: E402

PARTICLES = 60


@pytest.fixture
def render_export(addon):
    import importlib

    return importlib.import_module(f"{addon.__name__}.render_export")


def unwrap(shape):
    if shape.kind == "instance":
        return shape.matrix, shape.shape
    return np.eye(4), shape


def differing_scene(scene):
    """Every object here evaluates differently for the viewport and for a render."""
    add_camera(scene, location=(0, -14, 6), rotation=(np.radians(68), 0, 0))
    # A particle emitter, particles at 17 % in the viewport, emitter not shown in renders
    emitter = add_primitive("primitive_plane_add", "Emitter", 1, (-3, 0, 0), size=3)
    grain = add_primitive("primitive_ico_sphere_add", "Grain", 2, (0, 40, 0), radius=0.15, subdivisions=1)
    emitter.modifiers.new("Particles", "PARTICLE_SYSTEM")
    settings = emitter.particle_systems[0].settings
    settings.count, settings.frame_start, settings.frame_end = PARTICLES, 1, 1
    settings.physics_type, settings.render_type, settings.instance_object = "NO", "OBJECT", grain
    settings.display_percentage, settings.particle_size = 17, 1.0
    emitter.show_instancer_for_render = False
    # A vertex instancer shown in the viewport, not in renders, and its child on its 4 vertices
    dots = add_primitive("primitive_plane_add", "Dots", 3, (3, 0, 0), size=2)
    bead = add_primitive("primitive_cube_add", "Bead", 4, (3, 0, 0), size=0.3)
    bead.parent = dots
    dots.instance_type = "VERTS"
    dots.show_instancer_for_render = False
    # Subdivision: level 0 in the viewport, 2 in renders; a modifier on for renders only
    sub = add_primitive("primitive_monkey_add", "Sub", 5, (0, 3, 1))
    levels = sub.modifiers.new("Subdivision", "SUBSURF")
    levels.levels, levels.render_levels = 0, 2
    cut = add_primitive("primitive_monkey_add", "Half", 6, (0, -3, 1))
    mirror = cut.modifiers.new("Decimate", "DECIMATE")
    mirror.ratio, mirror.show_viewport = 0.3, False
    return emitter, dots, sub, cut


def summary(scene):
    """Name -> (kind, faces, matrix) of every exported object, in a comparable form."""
    out = {}
    for obj in scene.objects:
        matrix, shape = unwrap(obj.shape)
        faces = len(shape.faces) if shape.kind == "mesh" else 0
        out.setdefault(obj.name, []).append((shape.kind, faces, tuple(np.round(matrix, 12).ravel())))
    return {name: sorted(entries) for name, entries in out.items()}


def f12_export(addon, monkeypatch, scene):
    """What the engine's own export_scene returns during a real F12 render."""
    seen = []
    real = addon.exporter.export_scene

    def recording(*args, **kwargs):
        seen.append(real(*args, **kwargs))
        return seen[-1]

    monkeypatch.setattr(addon.exporter, "export_scene", recording)
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    assert bpy.ops.render.render() == {"FINISHED"}
    monkeypatch.undo()
    assert len(seen) == 1
    return seen[0]


def test_export_as_render_equals_f12(fresh_scene, addon, render_export, monkeypatch):
    differing_scene(fresh_scene)
    f12_scene, f12_camera, f12_report = f12_export(addon, monkeypatch, fresh_scene)
    fresh_scene.render.engine = "CYCLES"  # export_as_render switches to RTCORE and back
    before = data_fingerprint()
    scene, camera, report = render_export.export_as_render()
    assert fresh_scene.render.engine == "CYCLES" and data_fingerprint() == before
    # Same objects, shapes, face counts and matrices; same camera; same report
    assert summary(scene) == summary(f12_scene)
    np.testing.assert_array_equal(camera.rays().directions, f12_camera.rays().directions)
    assert report.lines() == f12_report.lines()
    # The headless commands' export (render/export/compare X.blend) is that same export
    bridge = importlib.import_module(f"{addon.__name__}.headless.bridge")
    headless_scene, headless_camera, headless_report, _ = bridge.export_rtcore(fresh_scene.camera, cycles_samples=False)
    assert summary(headless_scene) == summary(f12_scene) and headless_report.lines() == f12_report.lines()
    np.testing.assert_array_equal(headless_camera.rays().directions, f12_camera.rays().directions)
    # ... and they are the render's: every particle, no emitter, no vertex instancer, render levels
    names = [o.name for o in scene.objects]
    assert names.count("Emitter/Grain") == PARTICLES and "Emitter" not in names
    assert names.count("Dots/Bead") == 4 and "Dots" not in names
    faces = {name: entries[0][1] for name, entries in summary(scene).items()}
    # Catmull-Clark makes an n-gon n quads, then each quad 4: 2 triangles each
    corners = sum(p.loop_total for p in bpy.data.objects["Sub"].data.polygons)
    assert faces["Sub"] == 2 * 4 * corners and faces["Half"] < 968 * 0.5


def test_viewport_depsgraph_for_a_render_hides_instancers_but_keeps_viewport_evaluation(fresh_scene, addon,
                                                                                        render_export):
    """export_scene(viewport depsgraph, visibility="RENDER") follows the render's Show Instancer
    and Disable in Renders, but Blender evaluated the particles and modifiers for the viewport:
    what export_as_render exists for."""
    differing_scene(fresh_scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    scene, _, report = addon.exporter.export_scene(depsgraph, visibility="RENDER")
    names = [o.name for o in scene.objects]
    assert "Emitter" not in names and "Dots" not in names and names.count("Dots/Bead") == 4
    assert 0 < names.count("Emitter/Grain") < PARTICLES / 2  # 17 % of them: the viewport's
    faces = {o.name: len(unwrap(o.shape)[1].faces) for o in scene.objects if o.name in ("Sub", "Half")}
    assert faces == {"Sub": 968, "Half": 968}
    # The viewport itself shows the instancers (their viewport flag is on)
    shown = [o.name for o in addon.exporter.export_scene(depsgraph, visibility="VIEWPORT")[0].objects]
    assert "Emitter" in shown and "Dots" in shown
    # Hidden in the viewport but shown in renders: the emitter is exported for a render. The
    # vertex instancer is not: Blender's viewport depsgraph does not list it at all (no particles,
    # self hidden), which only a render depsgraph mends
    for name in ("Emitter", "Dots"):
        obj = bpy.data.objects[name]
        obj.show_instancer_for_viewport, obj.show_instancer_for_render = False, True
    scene, _, _ = addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    names = [o.name for o in scene.objects]
    assert "Emitter" in names and "Dots" not in names
    names = [o.name for o in render_export.export_as_render()[0].objects]
    assert "Emitter" in names and "Dots" in names


def test_export_as_render_without_the_engine_registered(fresh_scene, addon, render_export):
    """A headless run that imports the add-on without enabling it: the engine is registered
    for the call and unregistered after."""
    differing_scene(fresh_scene)
    Engine = addon.engine.RTCoreRenderEngine
    bpy.utils.unregister_class(Engine)
    try:
        scene, _, _ = render_export.export_as_render()
        assert not Engine.is_registered
        assert [o.name for o in scene.objects].count("Emitter/Grain") == PARTICLES
    finally:
        bpy.utils.register_class(Engine)


def test_export_as_render_errors(fresh_scene, addon, render_export, tmp_path):
    differing_scene(fresh_scene)
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    digest = hashlib.sha256(blend.read_bytes()).hexdigest()
    if "CUSTOM" not in {i.identifier for i in bpy.types.Camera.bl_rna.properties["type"].enum_items}:
        pytest.skip("this Blender has no custom camera (the one kind rtcore refuses)")
    fresh_scene.camera.data.type = "CUSTOM"
    with pytest.raises(ValueError, match="custom cameras are not supported"):
        render_export.export_as_render()
    assert fresh_scene.render.engine == "RTCORE" and not addon.engine.CAPTURES
    fresh_scene.camera = None
    with pytest.raises(ValueError, match="has no camera"):
        render_export.export_as_render()
    assert hashlib.sha256(blend.read_bytes()).hexdigest() == digest


def test_export_as_render_of_a_second_view_layer_switched_off(fresh_scene, addon, render_export):
    """The view layer asked for is evaluated (its own excluded collections), even when it is
    switched off for renders; the compositor does not run; every setting comes back."""
    differing_scene(fresh_scene)
    extra = bpy.data.collections.new("Extra")
    fresh_scene.collection.children.link(extra)
    extra.objects.link(bpy.data.objects.new("Lonely", bpy.data.meshes["Suzanne"]))
    second = fresh_scene.view_layers.new("Second")
    second.use = False
    fresh_scene.view_layers[0].layer_collection.children["Extra"].exclude = True
    fresh_scene.render.use_compositing = True
    names = {o.name for o in render_export.export_as_render()[0].objects}
    assert "Lonely" not in names
    names = {o.name for o in render_export.export_as_render(view_layer=second)[0].objects}
    assert "Lonely" in names
    assert not second.use and fresh_scene.render.use_compositing and fresh_scene.render.engine == "RTCORE"


def test_particle_hair_is_traced_as_render_strands(fresh_scene, addon, render_export):
    """Particle hair goes out as its own object (``Object/system``) of round strands, in both
    exports; the emitter stays; the render export has the render's strands."""
    add_camera(fresh_scene)
    head = add_primitive("primitive_uv_sphere_add", "Head", 1, (0, 0, 0))
    bpy.ops.object.shade_smooth()
    head.modifiers.new("Fur", "PARTICLE_SYSTEM")
    settings = head.particle_systems[0].settings
    settings.type, settings.count, settings.hair_length = "HAIR", 40, 0.2
    for scene, _, report in (render_export.export_as_render(),
                             addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")):
        assert not report.skipped
        kinds = {o.name: o.shape.kind for o in scene.objects}
        assert kinds["Head"] == "sphere" and kinds["Head/Fur"] in ("curves", "instance")


def test_camera_invisible_object_against_cycles(fresh_scene, addon, render_export):
    """An object with camera visibility off is not in Cycles' camera passes, nor in rtcore's."""
    import importlib

    cycles = importlib.import_module(f"{addon.__name__}.headless.cycles")
    camera = add_camera(fresh_scene)
    add_primitive("primitive_cube_add", "Wall", 1, (0, 3, 1), size=4)
    ghost = add_primitive("primitive_monkey_add", "Ghost", 2, (0, 0, 1))
    ghost.visible_camera = False
    scene, rt_camera, report = render_export.export_as_render()
    assert [o.name for o in scene.objects] == ["Wall"] and "Ghost" in report.reasons()
    rt_camera.sample_offset = tuple(float(s) for s in addon.core.rtcore.CYCLES_SAMPLE_OFFSET)
    got = addon.core.rtcore.render(scene, rt_camera, passes=("index",))["index"]
    want = cycles.render_cycles(camera).index
    assert (want == 1).sum() > 100 and not (want == 2).any()
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("holdout", ["collection", "object"])
def test_holdout_against_cycles(fresh_scene, addon, render_export, holdout):
    """A holdout object is background in Cycles' IndexOB but hides what is behind it: so in rtcore's."""
    import importlib

    cycles = importlib.import_module(f"{addon.__name__}.headless.cycles")
    camera = add_camera(fresh_scene)
    add_primitive("primitive_cube_add", "Wall", 1, (0, 3, 1), size=4)
    hole = add_primitive("primitive_uv_sphere_add", "Hole", 2, (0, 0, 1), radius=1.2)
    if holdout == "object":
        hole.is_holdout = True
    else:
        group = bpy.data.collections.new("Holdouts")
        fresh_scene.collection.children.link(group)
        fresh_scene.collection.objects.unlink(hole)
        group.objects.link(hole)
        bpy.context.view_layer.layer_collection.children["Holdouts"].holdout = True
    scene, rt_camera, report = render_export.export_as_render()
    assert {o.name: o.index for o in scene.objects} == {"Wall": 1, "Hole": 0}
    assert any(e.name == "Hole" and e.reason.startswith("holdout") for e in report.entries)
    rt_camera.sample_offset = tuple(float(s) for s in addon.core.rtcore.CYCLES_SAMPLE_OFFSET)
    got = addon.core.rtcore.render(scene, rt_camera, passes=("index",))["index"]
    want = cycles.render_cycles(camera).index
    assert (want == 1).sum() > 100 and (want == 0).sum() > 100
    assert (got != want).mean() <= 0.002  # a pixel or two on the sphere's rim (the analytic sphere is rounder)
