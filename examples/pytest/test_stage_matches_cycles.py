"""A pipeline's own tests: its scenes rendered by rtcore must match Cycles, object by object.

This folder is what a user's test folder looks like: no conftest.py, no
configuration; rtcore's pytest plugin is loaded by pytest itself (installed
with rtcore, entry point ``pytest11``). Run it with::

    pytest examples/pytest                                # the stage passes
    pytest examples/pytest --rtcore-compare-dir pictures  # keep the comparison pictures
    RTCORE_EXAMPLE_SHOW_FAILURE=1 pytest examples/pytest  # and see a failure, on purpose

The scene is built on the fly with bpy (a floor, a crate, a ball; the wrong
one adds a stencil whose cut-out comes from a procedural texture, which rtcore
cannot evaluate: it traces the stencil opaque where Cycles sees the floor
through it, and the failure names the stencil).
"""

import math
import os

import pytest

from rtcore_blender.testing import assert_matches_cycles


def build_stage(path, stencil: bool = False):
    """Save a 120x90 stage to ``path``: Floor, Crate, Ball (and Stencil)."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 120, 90
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.location, camera.rotation_euler = (0.0, -7.0, 6.0), (math.radians(48), 0.0, 0.0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    for op, name, kwargs in (("primitive_plane_add", "Floor", {"size": 8.0}),
                             ("primitive_cube_add", "Crate", {"size": 1.5, "location": (-1.8, 1.0, 0.75)}),
                             ("primitive_uv_sphere_add", "Ball", {"radius": 1.0, "location": (1.8, 1.0, 1.0)})):
        getattr(bpy.ops.mesh, op)(**kwargs)
        bpy.context.active_object.name = name
    if stencil:
        bpy.ops.mesh.primitive_plane_add(size=3.0, location=(0.0, -1.2, 1e-4))
        bpy.context.active_object.name = "Stencil"
        bpy.context.active_object.data.materials.append(checker_cutout())
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def checker_cutout():
    """A material whose Alpha is a procedural Checker Texture: holes Cycles sees through."""
    import bpy

    material = bpy.data.materials.new("CheckerCutout")
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    nodes = material.node_tree.nodes
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    checker = nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 4.0
    material.node_tree.links.new(checker.outputs["Fac"], bsdf.inputs["Alpha"])
    return material


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    return build_stage(tmp_path_factory.mktemp("stage") / "stage.blend")


def test_the_stage_matches_cycles(stage):
    verdict = assert_matches_cycles(stage, iou=0.98, depth_rel=1e-4)
    assert {name for o in verdict.objects for name in o.names} == {"Floor", "Crate", "Ball"}


def test_the_stage_at_half_size_with_the_fixture(stage, matches_cycles):
    verdict = matches_cycles(stage, percentage=50)
    assert verdict.result["resolution"] == [60, 45]


@pytest.mark.skipif(not os.environ.get("RTCORE_EXAMPLE_SHOW_FAILURE"),
                    reason="fails on purpose; RTCORE_EXAMPLE_SHOW_FAILURE=1 shows the message")
def test_a_procedural_cutout_does_not_match(tmp_path):
    assert_matches_cycles(build_stage(tmp_path / "stencil.blend", stencil=True), iou=0.98)
