"""Nodes only EEVEE evaluates, read as Cycles reads them (issue 21), and the material package's
reader (issue 19), against Cycles' IndexOB.

Cycles' shader sync (intern/cycles/blender/shader.cpp, ``add_node``) makes no node of EEVEE's
Specular BSDF or of Shader to RGB, so their links carry nothing: a Surface fed by the Specular
BSDF is no closure (black and opaque, whatever its Transparency: the collision boxes of
ph_simple_walker_finished.blend), a Mix Shader whose factor comes from Shader to RGB mixes by
its own factor; and Cycles renders the output node targeting All or Cycles, never the one
targeting EEVEE only, even when that one is active. Before the material package, rtcore cut
the box with an EEVEE output out (its Transparent BSDF), and traced the Shader-to-RGB card opaque
(a factor it could not follow), where Cycles sees through it.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest


def specular_material(bpy, name="Collision"):
    """EEVEE's Specular BSDF with Transparency 0.8 (as the Phobos add-on makes collision materials)."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.remove(next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED"))
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    spec = tree.nodes.new("ShaderNodeEeveeSpecular")
    spec.inputs["Base Color"].default_value = (0.8, 0.5, 0.0, 0.2)
    spec.inputs["Transparency"].default_value = 0.8
    tree.links.new(spec.outputs[0], out.inputs["Surface"])
    return mat


def eevee_output_material(bpy):
    """Two outputs: the active one targets EEVEE (a Transparent BSDF), the other All (a Principled)."""
    from .scenes import principled

    mat = principled("TwoOutputs", (0.1, 0.6, 0.2))
    tree = mat.node_tree
    eevee = tree.nodes.new("ShaderNodeOutputMaterial")
    eevee.target = "EEVEE"
    tree.links.new(tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], eevee.inputs["Surface"])
    eevee.is_active_output = True
    return mat


def shader_to_rgb_material(bpy):
    """A Mix Shader (factor 1: all Transparent) whose factor is linked from Shader to RGB's Alpha."""
    from .scenes import principled

    mat = principled("ToRGB", (0.2, 0.3, 0.9))
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    mix = tree.nodes.new("ShaderNodeMixShader")
    mix.inputs[0].default_value = 1.0
    to_rgb = tree.nodes.new("ShaderNodeShaderToRGB")
    tree.links.new(tree.nodes.new("ShaderNodeBsdfDiffuse").outputs[0], to_rgb.inputs[0])
    tree.links.new(to_rgb.outputs["Alpha"], mix.inputs[0])
    tree.links.new(bsdf.outputs[0], mix.inputs[1])
    tree.links.new(tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], out.inputs["Surface"])
    return mat


@pytest.mark.blender
def test_eevee_only_nodes_as_cycles_reads_them(fresh_scene, addon):
    bpy = pytest.importorskip("bpy")
    from .scenes import add_camera, add_primitive

    cycles = importlib.import_module(f"{addon.__name__}.headless.cycles")
    render_export = importlib.import_module(f"{addon.__name__}.render_export")
    rtcore = addon.core.rtcore
    scene = fresh_scene
    scene.render.resolution_x, scene.render.resolution_y = 96, 64
    camera = add_camera(scene, location=(0.0, -7.0, 2.5), rotation=(1.25, 0.0, 0.0))
    boxes = {}
    for k, (name, make) in enumerate((("Specular", specular_material), ("Outputs", eevee_output_material),
                                      ("ToRGB", shader_to_rgb_material))):
        box = add_primitive("primitive_cube_add", name, k + 1, (-2.2 + 2.2 * k, 0.0, 1.0), size=1.4)
        box.data.materials.append(make(bpy))
        boxes[name] = box
    add_primitive("primitive_plane_add", "Floor", 4, (0.0, 0.0, 0.0), size=14.0)
    rt_scene, rt_camera, report = render_export.export_as_render()
    rt_camera.sample_offset = tuple(float(s) for s in rtcore.CYCLES_SAMPLE_OFFSET)
    got = rtcore.render(rt_scene, rt_camera, passes=("index", "diffcol"))
    want = cycles.render_cycles(camera).index
    counts = {k: (int((want == k).sum()), int((got["index"] == k).sum())) for k in (1, 2, 3)}
    print("pixels per box (Cycles, rtcore):", counts)
    # Cycles: the Specular box and the two-output box opaque, the Shader-to-RGB box unseen
    assert counts[1][0] > 300 and counts[2][0] > 300 and counts[3][0] == 0
    assert (got["index"] != want).mean() <= 0.005
    for k in (1, 2):
        iou = ((got["index"] == k) & (want == k)).sum() / ((got["index"] == k) | (want == k)).sum()
        assert iou >= 0.98, (k, iou)
    # The Specular BSDF is no closure: black (DiffCol 0), and the report says why
    assert rt_scene.materials["Collision"] is None
    assert np.all(got["diffcol"][got["index"] == 1] == 0)
    lines = [e.reason for e in report.entries if e.name == "material Collision"]
    assert any("only EEVEE evaluates" in line and "ShaderNodeEeveeSpecular" in line for line in lines), lines
    assert any("ShaderNodeShaderToRGB" in e.reason for e in report.entries if e.name == "material ToRGB")


@pytest.mark.blender
def test_materials_are_read_once_per_datablock_and_the_render_uv_map_is_the_default(fresh_scene, addon):
    bpy = pytest.importorskip("bpy")
    from .scenes import add_primitive, principled

    material = importlib.import_module(f"{addon.__name__}.material")
    report = importlib.import_module(f"{addon.__name__}.report").ExportReport()
    reader = material.Materials(report, lambda: 0.5)
    red = principled("Paint", (0.9, 0.1, 0.1))
    first = reader.read(red)
    assert reader.read(red) is first and first.graph.base_color.value == pytest.approx((0.9, 0.1, 0.1))
    assert first.mask is None and first.holdout == 0.0
    # Cycles' default UV map is the render one (active_render), not the one active for editing
    cube = add_primitive("primitive_cube_add", "Cube", 1, (0, 0, 1))
    render = cube.data.uv_layers.new(name="Render")
    render.active_render = True
    cube.data.uv_layers.active = cube.data.uv_layers[0]
    assert material.uv_layer(cube.data).name == "Render"


def mixed_material(bpy):
    """Mix Shader (Fac 0.25) of a Holdout and an Add Shader of a Transparent BSDF and a Toon BSDF
    (which rtcore does not read), behind a reroute: every rule of the one walk at once."""
    mat = bpy.data.materials.new("Mixed")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.remove(next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED"))
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    mix, add = tree.nodes.new("ShaderNodeMixShader"), tree.nodes.new("ShaderNodeAddShader")
    mix.inputs[0].default_value = 0.25
    toon = tree.nodes.new("ShaderNodeBsdfToon")
    reroute = tree.nodes.new("NodeReroute")
    tree.links.new(tree.nodes.new("ShaderNodeHoldout").outputs[0], mix.inputs[1])
    tree.links.new(tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], add.inputs[0])
    tree.links.new(toon.outputs[0], add.inputs[1])
    tree.links.new(add.outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], reroute.inputs[0])
    tree.links.new(reroute.outputs[0], out.inputs["Surface"])
    return mat, toon


@pytest.mark.blender
def test_the_reader_walks_a_node_tree_once_for_graph_mask_holdout_and_notes(fresh_scene, addon, monkeypatch):
    bpy = pytest.importorskip("bpy")
    reader = importlib.import_module(f"{addon.__name__}.material.reader")
    m = importlib.import_module(f"{addon.__name__}.core").rtcore.materials  # the add-on's own rtcore
    mat, toon = mixed_material(bpy)
    visits = []
    shader = reader.Reader.shader
    monkeypatch.setattr(reader.Reader, "shader", lambda self, node, depth=0, output=None: (
        visits.append(node.name), shader(self, node, depth, output))[1])
    read = reader.read_material(mat, 0.5)
    # Each shader node once: the reroute, the Mix, the Holdout, the Add, the Transparent and the Toon
    assert sorted(visits) == sorted(n.name for n in mat.node_tree.nodes if n.type != "OUTPUT_MATERIAL")
    assert isinstance(read.graph, m.Mix) and read.graph.factor.value == 0.25 and read.graph.a is None
    assert isinstance(read.graph.b, m.Add) and isinstance(read.graph.b.a, m.Transparent)
    assert isinstance(read.graph.b.b, m.Diffuse)  # the Toon BSDF: the viewport colour
    assert read.holdout == pytest.approx(0.75)  # (1 − 0.25) · 1 + 0.25 · 0
    # Transparency 0.25 · 1 (the Transparent inside the Add): opacity 0.75 ≥ 0.5, opaque for the passes
    assert read.mask is None
    assert [note.split(":")[0] for note in read.notes] == ["Holdout", f"shader node {toon.name} (BSDF_TOON) is not "
                                                           "supported"]
    # At a threshold above the opacity, the data passes see through it
    assert "constant opacity 0.75" in reader.read_material(mat, 0.9).mask.reason


@pytest.mark.blender
def test_the_graphs_defaults_are_those_of_blenders_new_nodes(fresh_scene, addon):
    # rtcore.materials owns the Principled's (and Glass's) defaults: a new node of the running Blender
    # reads as the graph node of no arguments (the IOR was 1.45, Blender 3.x's, until issue 19)
    bpy = pytest.importorskip("bpy")
    import dataclasses

    graph = importlib.import_module(f"{addon.__name__}.material.graph")
    m = importlib.import_module(f"{addon.__name__}.core").rtcore.materials
    tree = bpy.data.node_groups.new("Defaults", "ShaderNodeTree")
    for kind, default in (("ShaderNodeBsdfPrincipled", m.Principled()), ("ShaderNodeBsdfGlass", m.Glass())):
        read = graph.GraphNodes([], {}).leaf(tree.nodes.new(kind))
        for field in dataclasses.fields(default):
            got, want = getattr(read, field.name), getattr(default, field.name)
            if isinstance(want, str) or want is None:  # (a setting; the Normal: unlinked, none)
                assert got == want, (kind, field.name)
            else:
                assert np.allclose(got.value, want.value, atol=1e-6), (kind, field.name, got.value, want.value)
    assert m.Principled().ior.value == m.Glass().ior.value == 1.5


@pytest.mark.blender
def test_an_attribute_node_naming_a_uv_map_colour_or_nothing_is_read(fresh_scene, addon):
    """gltf_32_custom_uvmap_attribute: a Mapping of an Attribute node naming a UV (FLOAT2) attribute
    reads that UV map (``(u, v, 0)``; its Fac is ``u``: Cycles' ``svm_node_attr`` of a float2); an
    Attribute naming a colour attribute, or one no mesh has, is a colour attribute (tests/blender/
    test_diffcol_attributes.py renders them against Cycles)."""
    bpy = pytest.importorskip("bpy")
    from .scenes import add_primitive, principled

    material = importlib.import_module(f"{addon.__name__}.material")
    cube = add_primitive("primitive_cube_add", "Cube", 1, (0, 0, 1))
    cube.data.attributes.new("uvs", "FLOAT2", "CORNER")
    cube.data.color_attributes.new("Tint", "FLOAT_COLOR", "POINT")
    found = {}
    for name in ("uvs", "Tint", "nowhere"):
        mat = principled("Mapped" + name)
        tree = mat.node_tree
        image = tree.nodes.new("ShaderNodeTexImage")
        image.image = bpy.data.images.new("Img" + name, 4, 4)
        mapping = tree.nodes.new("ShaderNodeMapping")
        attribute = tree.nodes.new("ShaderNodeAttribute")
        attribute.attribute_name = name
        tree.links.new(attribute.outputs["Vector"], mapping.inputs["Vector"])
        tree.links.new(mapping.outputs[0], image.inputs["Vector"])
        bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
        tree.links.new(image.outputs["Color"], bsdf.inputs["Base Color"])
        fac = next(o for o in attribute.outputs if o.identifier == "Fac")  # named Factor from 5.0
        tree.links.new(fac, bsdf.inputs["Roughness"])
        found[name] = material.read_material(mat, 0.5)
    uvs = found["uvs"].graph
    assert uvs.base_color.vector is not None and uvs.base_color.vector.vector == addon.core.rtcore.materials.UVMap("uvs")
    assert uvs.roughness == addon.core.rtcore.material_nodes.Separate(addon.core.rtcore.materials.UVMap("uvs"), 0)
    assert not any("not read" in note for note in found["uvs"].notes), found["uvs"].notes
    for name in ("Tint", "nowhere"):  # a colour attribute, or one no mesh has (Cycles reads 0)
        vector = found[name].graph.base_color.vector
        assert vector is not None and vector.vector.name == name, found[name].notes
        assert found[name].graph.roughness.output == "Fac"
