"""Opacity through node groups, as the legacy glTF importer's "glTF Metallic Roughness" group builds it
(addon/rtcore_blender/material/opacity.py): the image alpha enters a group, an alpha-mode switch picks
the cut-out branch by a Mix Shader whose Fac is a Math of a group input (a constant), a double-sided
switch reads Backfacing (the same on both sides when double-sided), and the cut-out is a Math Greater
Than of the alpha by a cutoff given outside the group, into a Mix with a Transparent BSDF; and a
Principled BSDF's Alpha of ``1 − (alpha < cutoff)``. The plane's index mask is checked against Cycles'."""

import numpy as np
import pytest


def graded_image(bpy, width=48, height=32):
    """An RGBA image of alpha 0.8 in a ring, 0.55 in two bars (below the cutoff 0.6, above the view
    layer's threshold 0.5: cut by the Math, not the threshold) and 0.3 elsewhere."""
    image = bpy.data.images.new("Graded", width, height, alpha=True, float_buffer=True)
    v, u = np.mgrid[0:height, 0:width]
    x, y = (u + 0.5) / width - 0.5, (v + 0.5) / height - 0.5
    r = np.hypot(x * 1.5, y)
    alpha = np.full((height, width), 0.3, np.float32)
    alpha[((np.abs(x) < 0.05) & (np.abs(y) < 0.45)) | ((y > 0.3) & (x < -0.2))] = 0.55
    alpha[(r > 0.2) & (r < 0.35)] = 0.8
    rgba = np.ones((height, width, 4), np.float32)
    rgba[..., 3] = alpha
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    return image


def group(bpy, name, inputs, build):
    """A shader node group of float ``inputs`` (a name ending in "Shader" is a shader socket) and
    one Shader output, its nodes made by ``build(tree, group_input)`` (returning the output shader)."""
    tree = bpy.data.node_groups.new(name, "ShaderNodeTree")
    for socket in inputs:
        kind = "NodeSocketShader" if socket.endswith("Shader") else "NodeSocketFloat"
        tree.interface.new_socket(name=socket, in_out="INPUT", socket_type=kind)
    tree.interface.new_socket(name="Shader", in_out="OUTPUT", socket_type="NodeSocketShader")
    given, out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    tree.links.new(build(tree, given), out.inputs["Shader"])
    return tree


def math(tree, operation, a, b):
    """A Math node of ``a`` and ``b`` (an output socket or a number)."""
    node = tree.nodes.new("ShaderNodeMath")
    node.operation = operation
    for socket, value in zip(node.inputs[:2], (a, b)):
        if isinstance(value, float):
            socket.default_value = value
        else:
            tree.links.new(value, socket)
    return node.outputs[0]


def mix(tree, fac, first, second):
    node = tree.nodes.new("ShaderNodeMixShader")
    tree.links.new(fac, node.inputs[0])
    tree.links.new(first, node.inputs[1])
    tree.links.new(second, node.inputs[2])
    return node.outputs[0]


def gltf_like_material(bpy, image):
    """The material: image -> group "MR" (alpha mode 1 = mask, double-sided 1, cutoff 0.6)."""
    def mask(tree, given):  # transparent where alpha <= cutoff (as the legacy AlphaMask group, Greater Than)
        clear = tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0]
        return mix(tree, math(tree, "GREATER_THAN", given.outputs["Alpha"], given.outputs["AlphaCutoff"]), clear,
                   given.outputs["Shader"])

    mask_tree = group(bpy, "Mask", ("Shader", "Alpha", "AlphaCutoff"), mask)

    def metallic_roughness(tree, given):
        bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
        tree.links.new(given.outputs["Color"], bsdf.inputs["Base Color"])
        blend = mix(tree, given.outputs["Alpha"], tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0],
                    bsdf.outputs[0])
        cut = tree.nodes.new("ShaderNodeGroup")
        cut.node_tree = mask_tree
        for name in ("Alpha", "AlphaCutoff"):
            tree.links.new(given.outputs[name], cut.inputs[name])
        tree.links.new(bsdf.outputs[0], cut.inputs["Shader"])
        mode = mix(tree, math(tree, "GREATER_THAN", given.outputs["AlphaMode"], 0.5), blend, cut.outputs[0])
        front = math(tree, "SUBTRACT", 1.0, tree.nodes.new("ShaderNodeNewGeometry").outputs["Backfacing"])
        sided = math(tree, "MAXIMUM", math(tree, "GREATER_THAN", given.outputs["DoubleSided"], 0.5), front)
        return mix(tree, sided, tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], mode)

    mr_tree = group(bpy, "MR", ("Color", "Alpha", "AlphaCutoff", "AlphaMode", "DoubleSided"), metallic_roughness)
    mat = bpy.data.materials.new("GltfCut")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    for node in [n for n in tree.nodes if n.type == "BSDF_PRINCIPLED"]:
        tree.nodes.remove(node)
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, "Closest"
    mr = tree.nodes.new("ShaderNodeGroup")
    mr.node_tree = mr_tree
    tree.links.new(tex.outputs["Color"], mr.inputs["Color"])
    tree.links.new(tex.outputs["Alpha"], mr.inputs["Alpha"])
    mr.inputs["AlphaCutoff"].default_value, mr.inputs["AlphaMode"].default_value = 0.6, 1.0
    mr.inputs["DoubleSided"].default_value = 1.0
    tree.links.new(mr.outputs["Shader"], out.inputs["Surface"])
    return mat


def step_alpha_material(bpy, image):
    """A Principled BSDF whose Alpha is ``1 − (alpha < 0.6)`` (the glTF importer's alpha cut-off)."""
    from .scenes import principled

    mat = principled("GltfCut")
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, "Closest"
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    tree.links.new(math(tree, "SUBTRACT", 1.0, math(tree, "LESS_THAN", tex.outputs["Alpha"], 0.6)), bsdf.inputs["Alpha"])
    return mat


@pytest.mark.blender
@pytest.mark.parametrize("build", [gltf_like_material, step_alpha_material], ids=["group", "principled step"])
def test_gltf_group_cutout_against_cycles(fresh_scene, addon, build):
    bpy = pytest.importorskip("bpy")
    from .scenes import card_against_cycles

    report, _, got, want = card_against_cycles(fresh_scene, addon, build(bpy, graded_image(bpy)))
    assert any(e.name == "Card" and e.reason.startswith("alpha cut-out") for e in report.entries), report.lines()
    assert not [e.reason for e in report.entries if e.name == "material GltfCut" and "opacity" in e.reason]
    card_rt, card_cy = got == 1, want == 1
    iou = (card_rt & card_cy).sum() / (card_rt | card_cy).sum()
    print(f"glTF-like cut-out ({build.__name__}): IoU {iou:.4f}, {(got != want).mean():.2%} differ")
    # Cycles sees the backdrop through the bars (alpha 0.55 < cutoff 0.6) and the rest: only the ring is card
    assert (want == 2).sum() > card_cy.sum() and card_cy.sum() > 300
    assert iou >= 0.98 and (got != want).mean() <= 0.01


def test_an_unlinked_reroute_reads_zero_as_in_cycles(fresh_scene, addon):
    """vrm_mtoon1_2_10_0 (VRM add-on tests): a Mix Shader of a Transparent BSDF and a Diffuse whose Fac is
    the product of a Value (1) and a Reroute with no input. Cycles' reroute is a proxy of no input, 0, so
    the card is fully transparent; rtcore read the Math node's own second input (1) and drew it opaque
    (IoU 0 on the file's object)."""
    bpy = pytest.importorskip("bpy")
    from .scenes import card_against_cycles
    from .test_diffcol_nodes import bare

    mat, t, output = bare("UnlinkedReroute")
    mix, value, times = t.nodes.new("ShaderNodeMixShader"), t.nodes.new("ShaderNodeValue"), t.nodes.new("ShaderNodeMath")
    reroute = t.nodes.new("NodeReroute")
    times.operation = "MULTIPLY"
    value.outputs[0].default_value = 1.0
    times.inputs[1].default_value = 1.0  # what was read in the Reroute's place
    t.links.new(value.outputs[0], times.inputs[0])
    t.links.new(reroute.outputs[0], times.inputs[1])
    t.links.new(times.outputs[0], mix.inputs[0])
    t.links.new(t.nodes.new("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[1])
    t.links.new(t.nodes.new("ShaderNodeBsdfDiffuse").outputs[0], mix.inputs[2])
    t.links.new(mix.outputs[0], output.inputs["Surface"])
    _, _, got, want = card_against_cycles(fresh_scene, addon, mat)
    if bpy.app.version < (5, 0, 0):  # Cycles 4.x: the backdrop through the card; 5.3 (measured): the card opaque
        assert (want == 1).sum() == 0 and (want == 2).sum() > 1000
    else:
        assert (want == 1).sum() > 1000
    assert (got == want).all(), f"{(got != want).sum()} pixels differ"
