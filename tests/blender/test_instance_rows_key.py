"""Instances gathered as rows are keyed by the mesh they place, not by its name: geometry nodes
name every mesh they make "Mesh", and the depsgraph's iterator presents the instances of two of
them under one instancer and one object (gltf_22_simple_GN.blend: cones and icospheres on a
cube's faces, each with its own material; with the name-only key all became cones)."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera  # noqa: E402
from .test_instance_arrays import export  # noqa: E402


def scatter_branch(tree, points, make, material):
    """``make`` (a mesh primitive node) with ``material``, instanced on ``points``: the Instances socket."""
    nodes, links = tree.nodes, tree.links
    shape, paint, place = nodes.new(make), nodes.new("GeometryNodeSetMaterial"), nodes.new("GeometryNodeInstanceOnPoints")
    paint.inputs["Material"].default_value = material
    links.new(shape.outputs["Mesh"], paint.inputs["Geometry"])
    links.new(points, place.inputs["Points"])
    links.new(paint.outputs["Geometry"], place.inputs["Instance"])
    place.inputs["Scale"].default_value = (0.2, 0.2, 0.2)
    return place.outputs["Instances"]


def two_meshes_on_a_cube(scene):
    """A cube whose nodes put cones (material "Cones") on some points of its faces and
    icospheres ("Balls") on others, joined with the cube: two node-made meshes, both "Mesh"."""
    add_camera(scene)
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    cube = bpy.context.object
    cube.pass_index = 1
    tree = bpy.data.node_groups.new("TwoMeshes", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = tree.nodes, tree.links
    group_in, join = nodes.new("NodeGroupInput"), nodes.new("GeometryNodeJoinGeometry")
    for seed, make, name in ((1, "GeometryNodeMeshCone", "Cones"), (0, "GeometryNodeMeshIcoSphere", "Balls")):
        distribute = nodes.new("GeometryNodeDistributePointsOnFaces")
        distribute.inputs["Density"].default_value = 3.0
        distribute.inputs["Seed"].default_value = seed
        links.new(group_in.outputs[0], distribute.inputs["Mesh"])
        links.new(scatter_branch(tree, distribute.outputs["Points"], make, bpy.data.materials.new(name)),
                  join.inputs[0])
    links.new(join.outputs[0], nodes.new("NodeGroupOutput").inputs[0])
    cube.modifiers.new("TwoMeshes", "NODES").node_group = tree


def rows_by_material(scene) -> dict:
    """Material -> (what the placed shape is: kind and vertex count, sorted (G, 4, 4) world matrices),
    from either path."""
    found = {}
    for obj in scene.objects:
        shape = obj.shape
        rows = {"instances": lambda: list(shape.world_from_object), "instance": lambda: [shape.matrix]}.get(shape.kind)
        if rows is not None:
            found.setdefault(obj.material, (leaf(shape.shape), []))[1].extend(rows())
    return {k: (n, np.array(sorted(M, key=lambda m: tuple(m.ravel())))) for k, (n, M) in found.items()}


def leaf(shape) -> tuple:
    """What an instance places: its kind, and for a mesh its vertex count."""
    return shape.kind, len(getattr(shape, "vertices", ()))


def test_two_node_meshes_of_one_name_get_rows_each(fresh_scene, addon):
    from rtcore import render

    two_meshes_on_a_cube(fresh_scene)
    arrays, alone = export(addon, rows=True), export(addon, rows=False)
    a, b = rows_by_material(arrays), rows_by_material(alone)
    assert sorted(a) == sorted(b) == ["Balls", "Cones"]
    for material in a:  # each mesh with its own material, at every one of its instances' matrices
        assert a[material][0] == b[material][0]
        np.testing.assert_array_equal(a[material][1], b[material][1])
    assert a["Balls"][0] != a["Cones"][0] and min(len(a[m][1]) for m in a) > 3
    camera = addon.camera.export_camera(fresh_scene.camera, fresh_scene.render, None, None)
    pa, pb = (render(s, camera, ("index", "depth"), workers=1) for s in (arrays, alone))
    for name in ("index", "depth"):
        np.testing.assert_array_equal(pa[name], pb[name], err_msg=name)
