"""Geometry-nodes instances exported as arrays (issue 18): one InstanceArray per instanced mesh,
read from the evaluated geometry set (bpy 4.5+) or gathered from the depsgraph's iterator, against
the per-instance path (one Instance object per depsgraph instance): the same placements, pass
indices and rendered pixels."""

import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera  # noqa: E402


def scatter(scene, count=400):
    """A moved, turned and scaled grid whose geometry nodes scatter a collection of three meshes
    (Distribute Points on Faces, Instance on Points with Pick Instance, random rotation and scale)."""
    add_camera(scene)
    parts = bpy.data.collections.new("Parts")
    scene.collection.children.link(parts)
    for k, make in enumerate((lambda: bpy.ops.mesh.primitive_cube_add(size=0.3),
                              lambda: bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=1, radius=0.2),
                              lambda: bpy.ops.mesh.primitive_cone_add(radius1=0.15, depth=0.4))):
        make()
        obj = bpy.context.object
        obj.pass_index = 2 + k
        for c in obj.users_collection:
            c.objects.unlink(obj)
        parts.objects.link(obj)
    bpy.context.view_layer.layer_collection.children["Parts"].exclude = True
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=4, y_subdivisions=4, size=6.0)
    ground = bpy.context.object
    ground.pass_index = 1
    ground.location, ground.rotation_euler, ground.scale = (0.3, -0.2, 0.1), (0.1, 0.0, 0.4), (1.1, 0.9, 1.0)
    tree = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = tree.nodes, tree.links
    group_in, group_out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    distribute = nodes.new("GeometryNodeDistributePointsOnFaces")
    distribute.inputs["Density"].default_value = count / 36.0
    info = nodes.new("GeometryNodeCollectionInfo")
    info.inputs["Collection"].default_value = parts
    info.inputs["Separate Children"].default_value = True
    info.inputs["Reset Children"].default_value = True
    place = nodes.new("GeometryNodeInstanceOnPoints")
    place.inputs["Pick Instance"].default_value = True
    pick = nodes.new("FunctionNodeRandomValue")
    pick.data_type = "INT"
    next(s for s in pick.inputs if s.name == "Max" and s.type == "INT").default_value = 2
    turn = nodes.new("FunctionNodeRandomValue")
    turn.data_type = "FLOAT_VECTOR"
    next(s for s in turn.inputs if s.name == "Max" and s.type == "VECTOR").default_value = (math.tau,) * 3
    join = nodes.new("GeometryNodeJoinGeometry")
    links.new(group_in.outputs[0], distribute.inputs["Mesh"])
    links.new(distribute.outputs["Points"], place.inputs["Points"])
    links.new(info.outputs[0], place.inputs["Instance"])
    links.new(next(s for s in pick.outputs if s.type == "INT"), place.inputs["Instance Index"])
    links.new(next(s for s in turn.outputs if s.type == "VECTOR"), place.inputs["Rotation"])
    links.new(place.outputs["Instances"], join.inputs[0])
    links.new(group_in.outputs[0], join.inputs[0])
    links.new(join.outputs[0], group_out.inputs[0])
    ground.modifiers.new("Scatter", "NODES").node_group = tree
    return ground


def export(addon, rows: bool):
    """The scene, exported with instances as arrays (``rows``) or one object per instance."""
    exporter = addon.exporter.Exporter(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    exporter.placement.gather = rows
    exporter.motion_keys = {}
    return exporter.run()[0]


def placements(scene) -> dict:
    """Pass index -> (G, 4, 4) world matrices of the instances (sorted), from either path."""
    found = {}
    for obj in scene.objects:
        shape = obj.shape
        if shape.kind == "instances":
            found.setdefault(obj.index, []).extend(shape.world_from_object)
        elif shape.kind == "instance":
            found.setdefault(obj.index, []).append(shape.matrix)
    return {k: np.array(sorted(v, key=lambda m: tuple(m.ravel()))) for k, v in found.items()}


@pytest.mark.parametrize("source", ["geometry set", "iterator"])
def test_arrays_render_as_one_object_per_instance(fresh_scene, addon, monkeypatch, source):
    from rtcore import render

    scatter(fresh_scene)
    if source == "iterator":  # as on Blender 4.2 (no evaluated_geometry): the iterator's instances gathered
        monkeypatch.setattr(addon.placement, "geometry_instances", lambda depsgraph: {})
    elif not hasattr(bpy.types.Object, "evaluated_geometry"):
        pytest.skip("this Blender has no Object.evaluated_geometry (4.5+)")
    arrays, alone = export(addon, rows=True), export(addon, rows=False)
    assert [o.shape.kind for o in arrays.objects].count("instances") == 3
    assert len(alone.objects) > 300 and len(arrays.objects) == 4
    a, b = placements(arrays), placements(alone)
    assert sorted(a) == sorted(b) == [1, 2, 3, 4]  # the ground (moved) and the three meshes
    for k in a:  # every instance at its place: the depsgraph's own matrices
        np.testing.assert_array_equal(a[k], b[k])
    camera = addon.camera.export_camera(fresh_scene.camera, fresh_scene.render, None, None)
    pa, pb = (render(s, camera, ("index", "depth"), workers=1) for s in (arrays, alone))
    for name in ("index", "depth"):
        np.testing.assert_array_equal(pa[name], pb[name], err_msg=name)
    assert set(np.unique(pa["index"])) >= {1, 2, 3, 4}  # the ground and every mesh seen
