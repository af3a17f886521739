"""DiffCol against Cycles where a material reads mesh attributes other than the render UV map and
the colour attributes (docs/bsdf.md): Cycles gives its shaders every attribute a node names.

One sphere per case, each failing before the exporter wrote them (it wrote the render UV map and the
colour attributes only; the first two read the render map, the others their socket's own value):
- a UV Map node naming a second UV map, not the render one (gltf_32_uvmap_indices, gltf_33_*);
- an Attribute node naming a UV map (Vector: ``(u, v, 0)``; Fac: ``u``);
- an Attribute node reading a 3D vector attribute on the corners as an image's Vector through a
  Mapping (gltf_32_custom_uvmap_attribute: DiffCol 21% of pixels within 0.01);
- float attributes on the points and on the faces, an integer and a boolean one (Fac, Color);
- an attribute a geometry-nodes modifier stores (Store Named Attribute), which only the evaluated
  mesh holds.
Cycles' exact recipe (1 sample); where both see the same object, 99% of the pixels within 0.01.
"""

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive  # noqa: E402
from .test_diffcol_cycles import cycles_diffcol, rtcore_diffcol  # noqa: E402
from .test_diffcol_nodes import bare, image_through  # noqa: E402
from .test_diffcol_values import node  # noqa: E402


def second_uv_map(mesh, name="Second"):
    """A UV map ``name`` (not the render one): the first map turned and scaled, per corner."""
    first = mesh.uv_layers[0]
    uv = np.empty(len(first.data) * 2, np.float32)
    first.data.foreach_get("uv", uv)
    uv = uv.reshape(-1, 2)
    second = mesh.uv_layers.new(name=name)
    turned = np.stack((0.3 + 1.7 * uv[:, 1], 0.6 - 1.3 * uv[:, 0]), axis=1).astype(np.float32)
    second.data.foreach_set("uv", turned.ravel())
    mesh.uv_layers[0].active_render = True
    return second


def attribute(mesh, name, kind, domain, seed):
    """A generic attribute ``name`` of random values (``kind``: FLOAT, FLOAT_VECTOR, INT, BOOLEAN)."""
    mesh.attributes.new(name, kind, domain)
    found = mesh.attributes[name]  # (a reference from new() may not survive the next attribute's)
    rng = np.random.default_rng(seed)
    width = 3 if kind == "FLOAT_VECTOR" else 1
    values = {"FLOAT": lambda n: rng.uniform(0.0, 1.0, n).astype(np.float32),
              "FLOAT_VECTOR": lambda n: rng.uniform(0.0, 1.0, n).astype(np.float32),
              "INT": lambda n: rng.integers(0, 2, n).astype(np.int32),
              "BOOLEAN": lambda n: rng.integers(0, 2, n).astype(bool)}[kind](len(found.data) * width)
    found.data.foreach_set("vector" if width == 3 else "value", values)
    read = np.empty_like(values)
    mesh.attributes[name].data.foreach_get("vector" if width == 3 else "value", read)
    assert (read == values).all(), name


def colour_from(t, out, socket, scale=1.0):
    """A Principled whose Base Color is ``socket`` (times ``scale``, plus a little red)."""
    mix = node(t, "ShaderNodeMix", data_type="RGBA", blend_type="MULTIPLY")
    mix.inputs["Factor"].default_value = 1.0
    mix.inputs[7].default_value = (scale, scale * 0.8, scale * 0.6, 1.0)
    t.links.new(socket, mix.inputs[6])
    principled = node(t, "ShaderNodeBsdfPrincipled")
    t.links.new(mix.outputs[2], principled.inputs["Base Color"])
    t.links.new(principled.outputs[0], out.inputs["Surface"])


def named_uv_map(obj):
    second_uv_map(obj.data)
    mat, t, out = bare("NamedUVMap")
    image_through(t, node(t, "ShaderNodeUVMap", uv_map="Second").outputs["UV"], out)
    return mat


def uv_attribute(obj):
    second_uv_map(obj.data)
    mat, t, out = bare("UVAttribute")
    found = node(t, "ShaderNodeAttribute", attribute_name="Second")
    image_through(t, found.outputs["Vector"], out)
    principled = next(n for n in t.nodes if n.type == "BSDF_PRINCIPLED")
    t.links.new(found.outputs["Fac"], principled.inputs["Roughness"])
    return mat


def vector_corners(obj):
    """gltf_32_custom_uvmap_attribute: a FLOAT_VECTOR corner attribute through a Mapping into an image."""
    second_uv_map(obj.data, "Scratch")
    uv = np.empty(len(obj.data.loops) * 2, np.float32)
    obj.data.uv_layers["Scratch"].data.foreach_get("uv", uv)
    obj.data.uv_layers.remove(obj.data.uv_layers["Scratch"])
    custom = obj.data.attributes.new("_CustomUVMap", "FLOAT_VECTOR", "CORNER")
    custom.data.foreach_set("vector", np.concatenate((uv.reshape(-1, 2), np.zeros((len(uv) // 2, 1), np.float32)),
                                                     axis=1).ravel())
    mat, t, out = bare("VectorCorners")
    mapping = node(t, "ShaderNodeMapping", vector_type="POINT")
    mapping.inputs["Scale"].default_value = (0.7, 1.2, 1.0)
    t.links.new(node(t, "ShaderNodeAttribute", attribute_name="_CustomUVMap").outputs["Vector"], mapping.inputs["Vector"])
    image_through(t, mapping.outputs[0], out)
    return mat


def float_points(obj):
    attribute(obj.data, "Wear", "FLOAT", "POINT", 3)
    mat, t, out = bare("FloatPoints")
    colour_from(t, out, node(t, "ShaderNodeAttribute", attribute_name="Wear").outputs["Color"])
    return mat


def float_faces(obj):
    attribute(obj.data, "Dirt", "FLOAT", "FACE", 4)
    mat, t, out = bare("FloatFaces")
    ramp = node(t, "ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.1, 0.5, 0.2, 1.0)
    t.links.new(node(t, "ShaderNodeAttribute", attribute_name="Dirt").outputs["Fac"], ramp.inputs[0])
    colour_from(t, out, ramp.outputs[0])
    return mat


def vector_points(obj):
    attribute(obj.data, "Tint3", "FLOAT_VECTOR", "POINT", 5)
    mat, t, out = bare("VectorPoints")
    found = node(t, "ShaderNodeAttribute", attribute_name="Tint3")
    colour_from(t, out, found.outputs["Color"])
    principled = next(n for n in t.nodes if n.type == "BSDF_PRINCIPLED")
    t.links.new(found.outputs["Fac"], principled.inputs["Roughness"])  # the mean of the three
    return mat


def int_and_bool(obj):
    attribute(obj.data, "Flag", "BOOLEAN", "FACE", 6)
    attribute(obj.data, "Count", "INT", "POINT", 7)
    mat, t, out = bare("IntAndBool")
    add = node(t, "ShaderNodeMix", data_type="RGBA", blend_type="ADD")
    add.inputs["Factor"].default_value = 0.5
    t.links.new(node(t, "ShaderNodeAttribute", attribute_name="Flag").outputs["Color"], add.inputs[6])
    t.links.new(node(t, "ShaderNodeAttribute", attribute_name="Count").outputs["Color"], add.inputs[7])
    colour_from(t, out, add.outputs[2], 0.6)
    return mat


def stored_by_nodes(obj):
    """A geometry-nodes modifier stores the position's z as the point attribute "Height"."""
    group = bpy.data.node_groups.new("StoreHeight", "GeometryNodeTree")
    if hasattr(group, "interface"):
        group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    inputs, outputs = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    store = group.nodes.new("GeometryNodeStoreNamedAttribute")
    store.data_type, store.domain = "FLOAT", "POINT"
    store.inputs["Name"].default_value = "Height"
    separate = group.nodes.new("ShaderNodeSeparateXYZ")
    group.links.new(group.nodes.new("GeometryNodeInputPosition").outputs[0], separate.inputs[0])
    group.links.new(separate.outputs["Z"], store.inputs["Value"])
    group.links.new(inputs.outputs[0], store.inputs["Geometry"])
    group.links.new(store.outputs["Geometry"], outputs.inputs[0])
    obj.modifiers.new("Store", "NODES").node_group = group
    mat, t, out = bare("StoredByNodes")
    ramp = node(t, "ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.9, 0.2, 0.1, 1.0)
    ramp.color_ramp.elements[1].color = (0.1, 0.3, 0.9, 1.0)
    ramp.color_ramp.elements[0].position, ramp.color_ramp.elements[1].position = 0.1, 0.9
    height = node(t, "ShaderNodeMath", operation="MULTIPLY_ADD")
    height.inputs[1].default_value, height.inputs[2].default_value = 0.5, 0.5
    t.links.new(node(t, "ShaderNodeAttribute", attribute_name="Height").outputs["Fac"], height.inputs[0])
    t.links.new(height.outputs[0], ramp.inputs[0])
    colour_from(t, out, ramp.outputs[0])
    return mat


MAKERS = (named_uv_map, uv_attribute, vector_corners, float_points, float_faces, vector_points, int_and_bool,
          stored_by_nodes)


def attributes_scene(scene):
    add_camera(scene, location=(0.0, -25.0, 0.0), rotation=(math.radians(90), 0.0, 0.0))
    for k, make in enumerate(MAKERS, start=1):
        sphere = add_primitive("primitive_uv_sphere_add", make.__name__, k, (-7.7 + 2.2 * (k - 1), 0.0, 0.0),
                               radius=0.95, segments=32, ring_count=16)
        bpy.ops.object.shade_smooth()
        sphere.data.materials.append(make(sphere))
    light = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    light.location = (2.0, -3.0, 5.0)
    scene.collection.objects.link(light)


def test_attributes_and_uv_maps_shader_nodes_name_match_cycles(fresh_scene, addon):
    fresh_scene.render.resolution_x, fresh_scene.render.resolution_y = 640, 80
    attributes_scene(fresh_scene)
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_diffcol(addon, fresh_scene, Path(tmp), "diffcol")
    rt, rt_index = rtcore_diffcol(addon, "diffcol")
    error = np.abs(rt - cy).max(axis=-1)
    fractions = {}
    for index, make in enumerate(MAKERS, start=1):
        same = (cy_index == index) & (rt_index == index)
        assert same.sum() > 100, make.__name__
        fractions[make.__name__] = float((error[same] <= 0.01).mean())
        print(f"{make.__name__}: {same.sum()} pixels, {fractions[make.__name__]:.4f} within 0.01, mean Cycles "
              f"{cy[same].mean(axis=0).round(4)} rtcore {rt[same].mean(axis=0).round(4)}")
    assert min(fractions.values()) >= 0.99, fractions
