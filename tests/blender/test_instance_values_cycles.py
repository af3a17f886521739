"""Per-instance values of a geometry-nodes scatter exported as arrays: each row's Object Info Random
(the depsgraph instance's ``random_id``), Location and matrix, against Cycles and against the
per-instance path (one Instance object per depsgraph instance).

Cycles shows one colour per instance where a material reads Object Info Random or Location, or a
hit's world Position (Geometry): rtcore showed the first instance's for every row before its hits
named their row (board-s9 06:36). DiffCol by Cycles' exact recipe (1 sample): where both see the
same object, 99% of the pixels within 0.01.
"""

import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .test_diffcol_cycles import cycles_diffcol, rtcore_diffcol  # noqa: E402
from .test_diffcol_values import node  # noqa: E402
from .test_instance_arrays import export, scatter  # noqa: E402


def per_instance_material():
    """A Principled whose Base Color is (Random, Location x / 8 + 0.5, Position y / 8 + 0.5): Object
    Info's Random and Location and the Geometry node's world Position."""
    mat = bpy.data.materials.new("PerInstance")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    t = mat.node_tree
    principled = next(n for n in t.nodes if n.type == "BSDF_PRINCIPLED")
    info, geometry = node(t, "ShaderNodeObjectInfo"), node(t, "ShaderNodeNewGeometry")
    combine = node(t, "ShaderNodeCombineColor")
    t.links.new(info.outputs["Random"], combine.inputs[0])
    for k, (socket, axis) in enumerate(((info.outputs["Location"], 0), (geometry.outputs["Position"], 1)), start=1):
        split = node(t, "ShaderNodeSeparateXYZ")
        t.links.new(socket, split.inputs[0])
        scaled = node(t, "ShaderNodeMath", operation="MULTIPLY_ADD")
        scaled.inputs[1].default_value, scaled.inputs[2].default_value = 0.125, 0.5
        t.links.new(split.outputs[axis], scaled.inputs[0])
        t.links.new(scaled.outputs[0], combine.inputs[k])
    t.links.new(combine.outputs[0], principled.inputs["Base Color"])
    principled.inputs["Specular IOR Level"].default_value = 0.0
    return mat


def object_normal_material():
    """A Principled whose Base Color is the Texture Coordinate Normal (object space: the instance's
    own turn) times 0.5 plus 0.5."""
    mat = bpy.data.materials.new("ObjectNormal")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    t = mat.node_tree
    principled = next(n for n in t.nodes if n.type == "BSDF_PRINCIPLED")
    coordinates = node(t, "ShaderNodeTexCoord")
    scaled = node(t, "ShaderNodeVectorMath", operation="MULTIPLY_ADD")
    scaled.inputs[1].default_value, scaled.inputs[2].default_value = (0.5,) * 3, (0.5,) * 3
    t.links.new(coordinates.outputs["Normal"], scaled.inputs[0])
    t.links.new(scaled.outputs[0], principled.inputs["Base Color"])
    principled.inputs["Specular IOR Level"].default_value = 0.0
    return mat


def per_instance_scatter(scene, count=400):
    """:func:`scatter`'s three meshes seen from above: the cube and the sphere with the per-instance
    material, the cone with the object-space normal."""
    ground = scatter(scene, count)
    mat, normal = per_instance_material(), object_normal_material()
    for obj in bpy.data.collections["Parts"].objects:
        obj.data.materials.clear()
        obj.data.materials.append(normal if obj.name.startswith("Cone") else mat)
    scene.camera.location, scene.camera.rotation_euler = (0.3, -5.5, 6.5), (0.7, 0.0, 0.0)
    scene.render.resolution_x, scene.render.resolution_y = 96, 72
    return ground


@pytest.mark.parametrize("source", ["geometry set", "iterator"])
def test_rows_hold_each_instances_random_number(fresh_scene, addon, monkeypatch, source):
    """The rows' Object Info Random is each depsgraph instance's (``random_id``), as the per-instance
    path reads it instance by instance: matched by matrix, equal."""
    per_instance_scatter(fresh_scene)
    if source == "iterator":
        monkeypatch.setattr(addon.placement, "geometry_instances", lambda depsgraph: {})
    elif not hasattr(bpy.types.Object, "evaluated_geometry"):
        pytest.skip("this Blender has no Object.evaluated_geometry (4.5+)")
    arrays, alone = export(addon, rows=True), export(addon, rows=False)
    by_matrix = {tuple(o.shape.matrix.ravel()): o.random for o in alone.objects if o.shape.kind == "instance"}
    rows = [o.shape for o in arrays.objects if o.shape.kind == "instances"]
    assert len(rows) == 3 and all(a.random is not None for a in rows)
    got = np.concatenate([a.random for a in rows])
    want = np.array([by_matrix[tuple(m.ravel())] for a in rows for m in a.world_from_object])
    np.testing.assert_array_equal(got, want)
    assert len(np.unique(got)) > 0.95 * len(got)  # one number per instance


def test_per_instance_values_match_cycles(fresh_scene, addon):
    """DiffCol of the scatter whose materials read Object Info Random and Location, the world
    Position and the object-space Normal: rtcore's rows against Cycles' instances, pixel by pixel."""
    per_instance_scatter(fresh_scene)
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_diffcol(addon, fresh_scene, Path(tmp))
    rt, rt_index = rtcore_diffcol(addon)
    same = (cy_index == rt_index) & (cy_index > 1)  # the instances (the ground is 1)
    assert same.sum() > 0.15 * same.size
    close = (np.abs(rt - cy) <= 0.01).all(axis=-1)
    print(f"per-instance DiffCol: {close[same].mean():.4f} of {same.sum()} instance pixels within 0.01 "
          f"(worst {np.abs(rt - cy)[same].max():.4f}); {len(np.unique(np.round(cy[same], 2), axis=0))} colours")
    assert close[same].mean() >= 0.99
    cones = same & (cy_index == 4)
    print(f"object-space normals: {close[cones].mean():.4f} of {cones.sum()} cone pixels within 0.01")
    assert cones.sum() > 200 and close[cones].mean() >= 0.99
    assert len(np.unique(np.round(rt[same & (cy_index < 4)][:, 0], 2))) > 20  # Random: many values, not one
