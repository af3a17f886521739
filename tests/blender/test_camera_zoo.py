"""Scenes from the adversarial zoo that Cycles renders and rtcore got wrong: an Empty, a mesh or a
spot light as the scene camera (Cycles renders through any object, with its default camera),
depth of field, motion blur and stereoscopy (noted in the report, off in the referee's recipe),
and Curves or point-cloud objects whose node tree makes a mesh (not reported "skipped").

The scenes are built here through bpy; compare and render run through ``python -m rtcore`` on a
saved copy, as a user runs them."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_primitive, basic_scene, exr_output  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
#: Cycles' camera for an object that is not a camera (intern/cycles/blender/camera.cpp, BlenderCamera;
#: the lens: 50 mm with bpy 4.5, 35 mm with bpy 5.3, measured against Cycles' own render).
CYCLES_DEFAULTS = {"sensor_width": 36.0, "sensor_height": 24.0, "sensor_fit": "AUTO",
                   "shift_x": 0.0, "shift_y": 0.0, "clip_start": 1e-5, "clip_end": 1e5}
SPOT_SIZE = math.radians(60.0)


@pytest.fixture
def render_export(addon):
    import importlib

    return importlib.import_module(f"{addon.__name__}.render_export")


def f12_passes(scene, path):
    """F12 of ``scene`` into a multilayer EXR at ``path``, read back by Blender's pass names."""
    from rtcore.io.images import read_exr

    exr_output(scene, path)
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    return read_exr(path, names="blender")


def viewer(kind: str, scene):
    """An object of ``kind`` (EMPTY, MESH: one vertex, no face, or SPOT) at the scene camera's matrix."""
    if kind == "EMPTY":
        data = None
    elif kind == "MESH":
        data = bpy.data.meshes.new("Dot")
        data.from_pydata([(0.0, 0.0, 0.0)], [], [])
    else:
        data = bpy.data.lights.new("Spot", "SPOT")
        data.spot_size, data.energy = SPOT_SIZE, 10.0
    obj = bpy.data.objects.new(f"View{kind.title()}", data)
    scene.collection.objects.link(obj)
    obj.matrix_world = scene.camera.matrix_world.copy()
    return obj


def run_rtcore(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "rtcore", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def compare(path):
    """``rtcore compare PATH --json``: (completed process, result dict or None)."""
    done = run_rtcore("compare", path, "--json")
    lines = done.stdout.strip().splitlines()
    return done, (json.loads(lines[-1]) if lines else None)


def save_copy(tmp_path, name: str) -> Path:
    path = tmp_path / f"{name}.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


# -- D1: any object as the camera -------------------------------------------------------------


@pytest.mark.parametrize("kind", ["EMPTY", "MESH", "SPOT"])
def test_f12_through_an_object_that_is_not_a_camera(fresh_scene, addon, tmp_path, kind):
    """F12 through an Empty, a face-less mesh or a spot light equals F12 through a camera object
    with Cycles' default settings (a spot light: the lens of its cone) at the same matrix."""
    scene = fresh_scene
    basic_scene(scene)
    scene.camera = viewer(kind, scene)
    got = f12_passes(scene, tmp_path / "through.exr")
    settings = dict(CYCLES_DEFAULTS, lens=50.0 if bpy.app.version < (5, 1, 0) else 35.0)  # measured
    if kind == "SPOT":
        # Cycles: "can also look through spot light", in float32 (what a camera's lens holds)
        settings["lens"] = float(np.float32(16.0) / np.tan(np.float32(SPOT_SIZE) * np.float32(0.5)))
    data = bpy.data.cameras.new("Default")
    for name, value in settings.items():
        setattr(data, name, value)
    camera = bpy.data.objects.new("Default", data)
    scene.collection.objects.link(camera)
    camera.matrix_world = scene.camera.matrix_world.copy()
    scene.camera = camera
    want = f12_passes(scene, tmp_path / "camera.exr")
    for name in ("Combined", "Depth", "IndexOB", "Normal"):
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
    assert {1.0, 2.0, 3.0} <= set(np.unique(got["IndexOB"]))  # the scene is in view


@pytest.mark.parametrize("kind", ["EMPTY", "SPOT"])
def test_headless_renders_through_an_object_as_cycles(fresh_scene, addon, tmp_path, kind):
    """compare agrees with Cycles through an Empty or a spot light (it refused the file)."""
    scene = fresh_scene
    basic_scene(scene)
    scene.camera = viewer(kind, scene)
    path = save_copy(tmp_path, "object_camera")
    done, result = compare(path)
    if kind == "EMPTY" and "Blender crashed (SIGSEGV) while rendering with Cycles" in done.stderr:
        assert (5, 1, 0) <= bpy.app.version < (5, 3, 0), done.stderr  # the crash is one clear line
        pytest.skip("Cycles 5.1 and 5.2 crash (SIGSEGV) rendering through an Empty (measured: 5.1.2, 5.2.4)")
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["camera"] == scene.camera.name and result["verdict"]["passed"], result["verdict"]
    assert {n for m in result["objects"].values() for n in m["names"]} == {"Ball", "Crate", "Floor"}


# -- D5: depth of field and motion blur -----------------------------------------------------


def blurred_scene(scene):
    """basic_scene with a strong depth of field and a cube that moves across frame 2 with motion blur on."""
    basic_scene(scene)
    dof = scene.camera.data.dof
    dof.use_dof, dof.aperture_fstop, dof.focus_distance = True, 0.1, 2.0
    scene.render.use_motion_blur = True
    mover = add_primitive("primitive_cube_add", "Mover", 4, (-2.0, -2.0, 0.5), size=0.8)
    mover.keyframe_insert("location", frame=1)
    mover.location = (2.0, -2.0, 0.5)
    mover.keyframe_insert("location", frame=3)
    scene.frame_set(2)


def test_depth_of_field_and_motion_blur_are_noted_and_off_for_the_referee(fresh_scene, addon, render_export,
                                                                        tmp_path):
    scene = fresh_scene
    blurred_scene(scene)
    _, _, report = render_export.export_as_render()
    lines = report.lines()
    assert "Camera: approximated: depth of field is not traced: a pinhole camera, everything in focus" in lines
    assert "scene: approximated: motion blur is not traced: the frame's instant" in lines
    path = save_copy(tmp_path, "blurred")
    done, result = compare(path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["verdict"]["passed"], result["verdict"]
    assert {n for m in result["objects"].values() for n in m["names"]} == {"Ball", "Crate", "Floor", "Mover"}
    # The user's file still asks for both (compare changed its copy in memory only)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    assert bpy.context.scene.render.use_motion_blur and bpy.context.scene.camera.data.dof.use_dof


# -- D6: stereoscopy ----------------------------------------------------------------------------


def test_stereo_3d_is_noted_compared_and_rendered_as_one_view(fresh_scene, addon, render_export, tmp_path):
    from rtcore.io.images import read_exr

    scene = fresh_scene
    basic_scene(scene)
    scene.render.use_multiview, scene.render.views_format = True, "STEREO_3D"
    scene.camera.data.stereo.interocular_distance = 0.3
    _, camera, report = render_export.export_as_render()
    note = "scene: approximated: stereoscopy (multiview) is not rendered: the mono view of Camera only"
    assert note in report.lines()
    path = save_copy(tmp_path, "stereo")
    done, result = compare(path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["verdict"]["passed"], result["verdict"]
    # rtcore render: the note, and one view of the scene camera
    out = tmp_path / "stereo.exr"
    done = run_rtcore("render", path, "-o", out)
    assert done.returncode == 0, done.stderr[-2000:]
    assert note in done.stderr.splitlines()
    got = read_exr(out, names="blender")
    assert set(got) == {"Combined", "Depth", "IndexOB", "Normal", "Position"}
    assert got["Depth"].shape == (camera.height, camera.width)


# -- D8: Curves and point clouds made into meshes -------------------------------------------


def node_group(name, build):
    group = bpy.data.node_groups.new(name, "GeometryNodeTree")
    group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    build(group.nodes, group.links, group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput"))
    return group


def tubes(nodes, links, given, out):
    """Curve to Mesh with a circle profile: every curve a tube."""
    profile = nodes.new("GeometryNodeCurvePrimitiveCircle")
    profile.inputs["Radius"].default_value = 0.15
    to_mesh = nodes.new("GeometryNodeCurveToMesh")
    links.new(given.outputs[0], to_mesh.inputs["Curve"])
    links.new(profile.outputs[0], to_mesh.inputs["Profile Curve"])
    links.new(to_mesh.outputs[0], out.inputs[0])


def a_cube(nodes, links, given, out):
    cube = nodes.new("GeometryNodeMeshCube")
    cube.inputs["Size"].default_value = (0.8, 0.8, 0.8)
    links.new(cube.outputs[0], out.inputs[0])


def test_curves_and_point_clouds_made_into_meshes_are_not_skipped(fresh_scene, addon, render_export):
    scene = fresh_scene
    basic_scene(scene)
    hair = bpy.data.hair_curves.new("Strands")
    hair.add_curves([4, 4])
    keys = [(-1.5, 0, 0.2), (-1.0, 0, 1.0), (-0.5, 0, 1.4), (0, 0, 1.6),
            (0.5, 0.5, 0.2), (1.0, 0.5, 1.0), (1.5, 0.5, 1.4), (2.0, 0.5, 1.6)]
    for point, co in zip(hair.points, keys):
        point.position = co
    strands = bpy.data.objects.new("Strands", hair)
    scene.collection.objects.link(strands)
    strands.modifiers.new("Tubes", "NODES").node_group = node_group("Tubes", tubes)
    cloud = bpy.data.objects.new("Cloud", bpy.data.pointclouds.new("Cloud"))
    scene.collection.objects.link(cloud)
    cloud.location = (0.0, -2.0, 0.5)
    cloud.modifiers.new("Cube", "NODES").node_group = node_group("Cube", a_cube)
    # A control: an empty Curves object without nodes is still reported
    scene.collection.objects.link(bpy.data.objects.new("Bare", bpy.data.hair_curves.new("Bare")))
    rt_scene, _, report = render_export.export_as_render()
    names = {o.name for o in rt_scene.objects}
    assert {"Strands/Strands", "Cloud/Cloud"} <= names
    assert [e.name for e in report.skipped] == ["Bare"], report.lines()
    assert report.reasons()["Bare"] == "the curves object has no points"
