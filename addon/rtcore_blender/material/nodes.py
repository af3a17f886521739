"""The node table, and reading a shader node tree as Cycles' shader sync reads it.

The tree an ID renders with (:func:`node_tree`), the output Cycles uses
(:func:`active_output`: target All or Cycles, never an EEVEE-only output), and
the links into a socket (:func:`input_link`) with Cycles' rules: a muted or
invalid link is no link, a reroute or muted node passes its input through, and
a link from a node Cycles does not evaluate (``cycles.cpp`` ``add_node`` makes
no node of it: EEVEE's Specular BSDF, Shader to RGB, an add-on's custom node)
is no link either, so the socket keeps its own value or, for a shader socket,
has no closure (black, opaque). Only reads; never changes a tree.
"""

from __future__ import annotations

#: Every node type (``bl_idname``) Cycles' shader sync turns into a node of its graph
#: (intern/cycles/blender/shader.cpp, ``add_node``), and the legacy ones older lines still
#: evaluate. A node of any other type is skipped by Cycles: its links carry nothing.
CYCLES_NODES = frozenset((
    "ShaderNodeRGBCurve", "ShaderNodeVectorCurve", "ShaderNodeFloatCurve", "ShaderNodeValToRGB", "ShaderNodeRGB",
    "ShaderNodeValue", "ShaderNodeCameraData", "ShaderNodeInvert", "ShaderNodeGamma", "ShaderNodeBrightContrast",
    "ShaderNodeMixRGB", "ShaderNodeMix", "ShaderNodeSeparateColor", "ShaderNodeCombineColor",
    "ShaderNodeSeparateXYZ", "ShaderNodeCombineXYZ", "ShaderNodeHueSaturation", "ShaderNodeRGBToBW",
    "ShaderNodeMapRange", "ShaderNodeClamp", "ShaderNodeMath", "ShaderNodeVectorMath", "ShaderNodeVectorRotate",
    "ShaderNodeVectorTransform", "ShaderNodeNormal", "ShaderNodeMapping", "ShaderNodeFresnel",
    "ShaderNodeLayerWeight", "ShaderNodeAddShader", "ShaderNodeMixShader", "ShaderNodeAttribute",
    "ShaderNodeBackground", "ShaderNodeHoldout", "ShaderNodeBsdfDiffuse", "ShaderNodeSubsurfaceScattering",
    "ShaderNodeBsdfMetallic", "ShaderNodeBsdfAnisotropic", "ShaderNodeBsdfGlossy", "ShaderNodeBsdfGlass",
    "ShaderNodeBsdfRefraction", "ShaderNodeBsdfToon", "ShaderNodeBsdfHair", "ShaderNodeBsdfHairPrincipled",
    "ShaderNodeBsdfPrincipled", "ShaderNodeBsdfTranslucent", "ShaderNodeBsdfTransparent", "ShaderNodeBsdfRayPortal",
    "ShaderNodeBsdfSheen", "ShaderNodeEmission", "ShaderNodeAmbientOcclusion", "ShaderNodeVolumeScatter",
    "ShaderNodeVolumeAbsorption", "ShaderNodeVolumeCoefficients", "ShaderNodeVolumePrincipled",
    "ShaderNodeNewGeometry", "ShaderNodeWireframe", "ShaderNodeWavelength", "ShaderNodeBlackbody",
    "ShaderNodeLightPath", "ShaderNodeLightFalloff", "ShaderNodeObjectInfo", "ShaderNodeParticleInfo",
    "ShaderNodeHairInfo", "ShaderNodePointInfo", "ShaderNodeVolumeInfo", "ShaderNodeVertexColor", "ShaderNodeBump",
    "ShaderNodeScript", "ShaderNodeTexImage", "ShaderNodeTexEnvironment", "ShaderNodeTexGradient",
    "ShaderNodeTexVoronoi", "ShaderNodeTexMagic", "ShaderNodeTexWave", "ShaderNodeTexChecker", "ShaderNodeTexBrick",
    "ShaderNodeTexNoise", "ShaderNodeTexGabor", "ShaderNodeTexCoord", "ShaderNodeTexSky", "ShaderNodeTexIES",
    "ShaderNodeTexWhiteNoise", "ShaderNodeNormalMap", "ShaderNodeRadialTiling", "ShaderNodeTangent",
    "ShaderNodeUVMap", "ShaderNodeBevel", "ShaderNodeDisplacement", "ShaderNodeVectorDisplacement",
    "ShaderNodeOutputAOV",
    # Older lines (Blender 4.2 to 4.5) also evaluate these
    "ShaderNodeTexPointDensity", "ShaderNodeTexMusgrave", "ShaderNodeBsdfVelvet", "ShaderNodeSeparateRGB",
    "ShaderNodeCombineRGB", "ShaderNodeSeparateHSV", "ShaderNodeCombineHSV",
))

#: Nodes Cycles reads structurally rather than as graph nodes (groups are inlined, outputs are the root).
STRUCTURAL = ("REROUTE", "GROUP", "GROUP_INPUT", "GROUP_OUTPUT", "FRAME", "OUTPUT_MATERIAL", "OUTPUT_WORLD",
              "OUTPUT_LIGHT", "OUTPUT_AOV")

#: Volume shader nodes: in the Surface socket they make no closure (Cycles evaluates volume closures
#: only for a material's Volume), so they add no transparency (and no colour).
VOLUME_NODES = ("VOLUME_ABSORPTION", "VOLUME_SCATTER", "PRINCIPLED_VOLUME", "VOLUME_COEFFICIENTS")

#: The shader nodes rtcore reads into a graph (:mod:`.graph`), with the sockets it reads: field -> names
#: (4.x and 5.x socket names, the first found is used).
SHADER_SOCKETS = {
    "BSDF_PRINCIPLED": {
        "base_color": ("Base Color",), "metallic": ("Metallic",), "roughness": ("Roughness",),
        "transmission": ("Transmission Weight", "Transmission"), "ior": ("IOR",),
        "emission": ("Emission Color", "Emission"), "emission_strength": ("Emission Strength",), "alpha": ("Alpha",),
        "specular_ior_level": ("Specular IOR Level", "Specular"), "specular_tint": ("Specular Tint",),
        "coat_weight": ("Coat Weight", "Clearcoat"), "coat_roughness": ("Coat Roughness", "Clearcoat Roughness"),
        "coat_ior": ("Coat IOR",), "coat_tint": ("Coat Tint",), "sheen_weight": ("Sheen Weight", "Sheen"),
        "sheen_roughness": ("Sheen Roughness",), "sheen_tint": ("Sheen Tint",),
        "subsurface_weight": ("Subsurface Weight",),
    },
    "SUBSURFACE_SCATTERING": {"color": ("Color",)},
    "BSDF_DIFFUSE": {"color": ("Color",), "roughness": ("Roughness",)},
    "BSDF_GLOSSY": {"color": ("Color",), "roughness": ("Roughness",)},
    "BSDF_METALLIC": {"color": ("Base Color", "Color"), "roughness": ("Roughness",)},
    "BSDF_GLASS": {"color": ("Color",), "ior": ("IOR",), "roughness": ("Roughness",)},
    "BSDF_TRANSPARENT": {"color": ("Color",)},
    "BSDF_TRANSLUCENT": {"color": ("Color",)},
    "BSDF_SHEEN": {"color": ("Color",), "roughness": ("Roughness", "Sigma")},
    "EMISSION": {"color": ("Color",), "strength": ("Strength",)},
}


def node_tree(idblock):
    """The node tree an ID (material, world, light) renders with, or None.

    ``use_nodes`` decides while Blender honours it; where reading it warns that it
    is deprecated, the ID always renders with its nodes (materials and worlds from
    Blender 5.0, lights later: measured, a 5.0 light still has ``use_nodes`` off by
    default and no tree, a 5.3 light's is deprecated).
    """
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        use_nodes = getattr(idblock, "use_nodes", True)
    deprecated = any(issubclass(w.category, DeprecationWarning) for w in caught)
    if not (use_nodes or deprecated):
        return None
    return idblock.node_tree


def active_output(tree, node_type):
    """The output node of ``node_type`` (``"OUTPUT_MATERIAL"``) Cycles renders, or None.

    Blender's ``ntreeShaderOutputNode`` for the Cycles target: outputs targeting
    EEVEE only are ignored; one targeting Cycles wins over one targeting All; among
    equals the active one wins, else the first.
    """
    best = None
    for node in tree.nodes:
        if node.type != node_type or getattr(node, "target", "ALL") not in ("ALL", "CYCLES"):
            continue
        if best is None or _output_rank(node) > _output_rank(best):
            best = node
    return best


def _output_rank(node) -> tuple:
    return (getattr(node, "target", "ALL") == "CYCLES", bool(getattr(node, "is_active_output", False)))


def evaluated_by_cycles(node) -> bool:
    """Whether Cycles' shader sync makes a node of ``node`` (else it drops the node and its links)."""
    return node.type in STRUCTURAL or getattr(node, "bl_idname", "") in CYCLES_NODES


def _socket(node, socket):
    if isinstance(socket, int):
        return node.inputs[socket] if socket < len(node.inputs) else None
    return node.inputs.get(socket)


def input_link(node, socket, depth: int = 0):
    """The link into ``node``'s input ``socket`` (a name or an index) as Cycles follows it, or None.

    Muted and invalid links are none; a muted node or a reroute passes on the link
    into the input its internal link starts from; a link from a node Cycles does not
    evaluate (:func:`evaluated_by_cycles`) is none.
    """
    if node is None:
        return None
    sockets = _socket(node, socket)
    if sockets is None or not sockets.is_linked:
        return None
    link = sockets.links[0]
    if getattr(link, "is_muted", False) or not getattr(link, "is_valid", True):
        return None
    source = link.from_node
    if depth < 64 and (getattr(source, "mute", False) and source.type != "REROUTE"):
        through = next((k for k in getattr(source, "internal_links", ()) if k.to_socket == link.from_socket), None)
        if through is None:
            return None
        return input_link(source, list(source.inputs).index(through.from_socket), depth + 1)
    if not evaluated_by_cycles(source):
        return None
    return link


def skipped_source(node, socket):
    """The node feeding ``socket`` that Cycles does not evaluate (so the socket reads as unlinked), or None."""
    sockets = _socket(node, socket) if node is not None else None
    if sockets is None or not sockets.is_linked:
        return None
    source = sockets.links[0].from_node
    return None if evaluated_by_cycles(source) or getattr(source, "mute", False) else source


def linked_node(node, socket):
    """The node feeding ``node``'s input ``socket`` (a name or an index), or None."""
    link = input_link(node, socket)
    return None if link is None else link.from_node
