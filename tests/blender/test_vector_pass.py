"""The Vector pass (issue 21) against Cycles': a moving, a deforming and an instanced object.

Cycles' convention (measured, :mod:`rtcore.motion`): XY = raster(previous) - raster(now),
ZW = raster(now) - raster(next), pixels, y up; written only with motion blur off. Each scene
is rendered at frame 2 by Cycles (one sample, its Vector, IndexOB) and by rtcore from the
export with the neighbouring frames (``export_as_render(motion=True)``); the vectors are
compared on the pixels where both see the same object."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import exr_output  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
#: The largest per-pixel difference (px) from Cycles' Vector on pixels both see the same object.
#: Measured (bpy 4.5.17 and 5.3.1): max 7e-5 (moving), 8.4e-5 (deforming), 6.5e-5 (collection
#: instance), 1.2e-4 (geometry-nodes instances), medians 6-7e-6: Cycles' float32; 4x headroom.
MAX_PX = 5e-4


def _linear(obj):
    """Every key of ``obj``'s (or its shape keys') animation linear, as bpy 4 and 5 spell it."""
    for data in (obj.animation_data, getattr(getattr(obj.data, "shape_keys", None), "animation_data", None)):
        action = getattr(data, "action", None)
        if action is None:
            continue
        curves = list(getattr(action, "fcurves", ()))
        for layer in getattr(action, "layers", ()):
            for strip in layer.strips:
                for bag in strip.channelbags:
                    curves += list(bag.fcurves)
        for curve in curves:
            for key in curve.keyframe_points:
                key.interpolation = "LINEAR"


def _base(scene):
    scene.render.engine = "CYCLES"
    cycles = scene.cycles
    cycles.device, cycles.samples, cycles.use_adaptive_sampling, cycles.use_denoising = "CPU", 1, False, False
    cycles.seed = 0
    scene.render.use_motion_blur = False
    layer = scene.view_layers[0]
    layer.use_pass_z = layer.use_pass_object_index = layer.use_pass_vector = True
    data = bpy.data.cameras.new("Cam")
    camera = bpy.data.objects.new("Cam", data)
    scene.collection.objects.link(camera)
    scene.camera = camera
    # The camera moves too (its motion is in the vector)
    for frame, at in ((1, (0.2, -9.0, 3.0)), (2, (0.0, -9.0, 3.2)), (3, (-0.3, -9.2, 3.3))):
        camera.location, camera.rotation_euler = at, (1.28, 0.0, 0.02 * frame)
        camera.keyframe_insert("location", frame=frame)
        camera.keyframe_insert("rotation_euler", frame=frame)
    _linear(camera)
    bpy.ops.mesh.primitive_plane_add(size=30.0, location=(0, 4, -1))  # a still floor: camera motion only
    bpy.context.active_object.pass_index = 9
    return camera


def moving(scene):
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    cube = bpy.context.active_object
    cube.pass_index = 1
    for frame, at, turn in ((1, (-0.6, 0.0, 0.2), 0.0), (2, (0.0, 0.1, 0.3), 0.2), (3, (0.9, 0.0, 0.1), 0.5)):
        cube.location, cube.rotation_euler = at, (0.1, 0.2, turn)
        cube.keyframe_insert("location", frame=frame)
        cube.keyframe_insert("rotation_euler", frame=frame)
    _linear(cube)


def deforming(scene):
    bpy.ops.mesh.primitive_uv_sphere_add(radius=1.5, segments=16, ring_count=8)
    ball = bpy.context.active_object
    ball.pass_index = 2
    ball.shape_key_add(name="Basis")
    key = ball.shape_key_add(name="Squash")
    for k, vertex in enumerate(key.data):
        x, y, z = vertex.co
        vertex.co = (x * 1.4 + 0.1 * z, y, z * 0.6 + 0.2 * x)
    for frame, value in ((1, 0.0), (2, 0.4), (3, 1.0)):
        key.value = value
        key.keyframe_insert("value", frame=frame)
    _linear(ball)


def instanced(scene):
    group = bpy.data.collections.new("Group")
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.8, 0, 0))
    cube = bpy.context.active_object
    cube.pass_index = 3
    for collection in list(cube.users_collection):
        collection.objects.unlink(cube)
    group.objects.link(cube)
    empty = bpy.data.objects.new("Holder", None)
    empty.instance_type, empty.instance_collection = "COLLECTION", group
    scene.collection.objects.link(empty)
    for frame, at, turn in ((1, (-0.5, 0.0, 0.0), -0.3), (2, (0.0, 0.0, 0.2), 0.0), (3, (0.7, 0.2, 0.3), 0.4)):
        empty.location, empty.rotation_euler = at, (0.0, 0.0, turn)
        empty.keyframe_insert("location", frame=frame)
        empty.keyframe_insert("rotation_euler", frame=frame)
    _linear(empty)


def nodes_instanced(scene):
    """Geometry nodes: a cube instanced on each vertex of a moving, turning plane (persistent ids)."""
    bpy.ops.mesh.primitive_plane_add(size=2.6)
    holder = bpy.context.active_object
    holder.pass_index = 4
    tree = bpy.data.node_groups.new("Cubes", "GeometryNodeTree")
    if hasattr(tree, "interface"):
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    given, out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    points, cube = tree.nodes.new("GeometryNodeMeshToPoints"), tree.nodes.new("GeometryNodeMeshCube")
    cube.inputs["Size"].default_value = (0.9, 0.9, 0.9)
    on_points = tree.nodes.new("GeometryNodeInstanceOnPoints")
    tree.links.new(given.outputs[0], points.inputs["Mesh"])
    tree.links.new(points.outputs["Points"], on_points.inputs["Points"])
    tree.links.new(cube.outputs["Mesh"], on_points.inputs["Instance"])
    tree.links.new(on_points.outputs["Instances"], out.inputs[0])
    holder.modifiers.new("Cubes", "NODES").node_group = tree
    for frame, at, turn in ((1, (-0.4, 0.0, 0.0), -0.2), (2, (0.0, 0.0, 0.3), 0.0), (3, (0.5, 0.3, 0.4), 0.3)):
        holder.location, holder.rotation_euler = at, (0.0, 0.0, turn)
        holder.keyframe_insert("location", frame=frame)
        holder.keyframe_insert("rotation_euler", frame=frame)
    _linear(holder)


CASES = {"moving": moving, "deforming": deforming, "instanced": instanced, "nodes_instanced": nodes_instanced}


@pytest.fixture
def render_export(addon):
    import importlib

    return importlib.import_module(f"{addon.__name__}.render_export")


def _cycles(scene, path):
    from rtcore.io.images import read_exr

    scene.frame_set(2)
    exr_output(scene, path)
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    return read_exr(path, names="blender")


def errors(scene, render_export, tmp_path, case):
    """(Cycles' passes, rtcore's passes, the (M,) per-pixel vector errors on shared pixels)."""
    import rtcore
    from rtcore.camera import CYCLES_SAMPLE_OFFSET

    _base(scene)
    CASES[case](scene)
    got = _cycles(scene, tmp_path / "cycles.exr")
    rt_scene, camera, _ = render_export.export_as_render(motion=True)
    assert scene.frame_current == 2
    camera.sample_offset = tuple(float(s) for s in CYCLES_SAMPLE_OFFSET)
    mine = rtcore.render(rt_scene, camera, passes=("vector", "index"))
    same = (mine["index"] == got["IndexOB"]) & (got["IndexOB"] > 0)
    error = np.abs(mine["vector"] - got["Vector"]).max(axis=-1)[same]
    return got, mine, same, error


@pytest.mark.parametrize("case", list(CASES))
def test_vector_pass_matches_cycles(fresh_scene, render_export, tmp_path, case):
    got, mine, same, error = errors(fresh_scene, render_export, tmp_path, case)
    index = {"moving": 1, "deforming": 2, "instanced": 3, "nodes_instanced": 4}[case]
    mover = same & (got["IndexOB"] == index)
    assert mover.sum() >= 100
    assert np.abs(got["Vector"][mover]).max() > 2.0  # the object moves pixels per frame
    print(f"{case}: max {error.max():.2e} px, median {np.median(error):.2e} px on {same.sum()} pixels")
    assert error.max() <= MAX_PX, (case, error.max(), np.median(error))
    assert not mine["vector"][mine["index"] == 0].any() and not got["Vector"][got["IndexOB"] == 0].any()


def test_deformation_needs_the_neighbouring_vertices(fresh_scene, render_export, tmp_path):
    # Without the triangle corners at each frame (rigid motion only) the squashing ball is wrong
    import rtcore

    got, mine, same, error = errors(fresh_scene, render_export, tmp_path, "deforming")
    rt_scene, camera, _ = render_export.export_as_render(motion=True)
    ball = [o for o in rt_scene.objects if o.index == 2]
    assert ball and all(o.motion is not None and o.motion.corners is not None for o in ball)
    floor = [o for o in rt_scene.objects if o.index == 9]
    assert all(o.motion is None for o in floor)  # the floor stays still (the camera moves)
    for o in ball:
        o.motion = rtcore.Motion(o.motion.moves)
    from rtcore.camera import CYCLES_SAMPLE_OFFSET

    camera.sample_offset = tuple(float(s) for s in CYCLES_SAMPLE_OFFSET)
    rigid = rtcore.render(rt_scene, camera, passes=("vector",))["vector"]
    on_ball = same & (got["IndexOB"] == 2)
    assert np.abs(rigid - got["Vector"]).max(axis=-1)[on_ball].max() > 0.5


def test_f12_and_the_command_line_write_the_vector_pass(fresh_scene, render_export, tmp_path):
    from rtcore.io.images import read_exr

    scene = fresh_scene
    _, _, same, _ = errors(scene, render_export, tmp_path, "moving")
    cycles = read_exr(tmp_path / "cycles.exr", names="blender")
    # F12 with the view layer's Vector pass on
    scene.render.engine = "RTCORE"
    exr_output(scene, tmp_path / "f12.exr")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    assert scene.frame_current == 2
    f12 = read_exr(tmp_path / "f12.exr", names="blender")
    # rtcore's rays go through pixel centres, Cycles' through its first sample: a perspective's vectors
    # vary by ~1e-3 px across a pixel
    assert np.abs(f12["Vector"] - cycles["Vector"]).max(axis=-1)[same].max() < 0.05
    # The command line
    path = tmp_path / "moving.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    done = subprocess.run([sys.executable, "-m", "rtcore", "render", str(path), "-o", str(tmp_path / "cli.exr"),
                           "--passes", "vector,index", "--frame", "2", "-q"], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    cli = read_exr(tmp_path / "cli.exr", names="blender")
    np.testing.assert_allclose(cli["Vector"], f12["Vector"], atol=1e-5)


def test_a_changing_vertex_count_is_reported(fresh_scene, render_export):
    # A Subdivision whose levels are animated changes the vertex count: object motion only, said so
    scene = fresh_scene
    _base(scene)
    moving(scene)
    cube = bpy.data.objects["Cube"]
    subdivided = cube.modifiers.new("Subdivide", "SUBSURF")
    for frame, levels in ((1, 0), (2, 1), (3, 2)):
        subdivided.levels = subdivided.render_levels = levels
        subdivided.keyframe_insert("render_levels", frame=frame)
        subdivided.keyframe_insert("levels", frame=frame)
    scene.frame_set(2)
    rt_scene, camera, report = render_export.export_as_render(motion=True)
    assert scene.frame_current == 2
    lines = "\n".join(report.lines())
    assert "Cube" in lines and "vertex count changes between frames" in lines, lines
    moved = [o for o in rt_scene.objects if o.index == 1]
    assert moved and all(o.motion is not None and o.motion.corners is None for o in moved)


def test_a_distributed_render_refuses_the_vector_pass(fresh_scene, tmp_path):
    _base(fresh_scene)
    path = tmp_path / "still.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    done = subprocess.run([sys.executable, "-m", "rtcore", "render", str(path), "-o", str(tmp_path / "out.exr"),
                           "--passes", "vector", "--split", "tiles"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode != 0 and "Vector pass is rendered on this machine only" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "out.exr").exists()
