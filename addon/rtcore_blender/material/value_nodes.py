"""Blender's colour and number nodes as rtcore's (:mod:`rtcore.material_nodes`).

:func:`value_node` makes the graph value of one node's output from its settings and its
inputs (``read(index or identifier)`` gives each input's graph value, linked or its own);
None for a node rtcore does not evaluate (the input it feeds keeps its own value, noted by
the caller). Socket names and identifiers of Blender 4.2 to 5.x.
"""

from __future__ import annotations

from ..core import rtcore
from .nodes import input_link
from .procedural_nodes import COLOR_TYPES, TEXTURE_TYPES, color_node, texture_node, texture_vector

_SEPARATE_CHANNELS = {"Red": 0, "Green": 1, "Blue": 2, "R": 0, "G": 1, "B": 2, "X": 0, "Y": 1, "Z": 2}


def by_identifier(node, identifier: str):
    """The index of ``node``'s input whose identifier (else name) is ``identifier``, or None."""
    for i, socket in enumerate(node.inputs):
        if socket.identifier == identifier:
            return i
    for i, socket in enumerate(node.inputs):
        if socket.name == identifier:
            return i
    return None


def group_output(group):
    """The Group Output node a node group renders through (the active one), or None."""
    nodes = [n for n in getattr(group.node_tree, "nodes", ()) if n.type == "GROUP_OUTPUT"]
    return next((n for n in nodes if getattr(n, "is_active_output", False)), nodes[0] if nodes else None)


def own_value(socket):
    """A socket's own value: a number, or a colour or vector cut to 3."""
    own = getattr(socket, "default_value", 0.0)
    return tuple(own[:3]) if hasattr(own, "__len__") else float(own)


def value_node(node, output, read, camera=None):
    """The :mod:`rtcore.material_nodes` node of ``node``'s ``output``, or None (``camera``: the render's
    rtcore camera, which a Vector Transform of camera space reads)."""
    n = rtcore.material_nodes
    kind = node.type
    if kind == "MIX":
        return _mix(node, read)
    if kind == "MIX_RGB":
        if node.blend_type not in n.BLENDS:
            return None
        return n.MixColor(node.blend_type, read(0), read(1), read(2), True, bool(node.use_clamp))
    if kind == "MATH":
        if node.operation not in n.MATH:
            return None
        return n.Math(node.operation, read(0), read(1), read(2), bool(node.use_clamp))
    if kind == "INVERT":
        return n.Invert(read(0), read(1))
    if kind == "GAMMA":
        return n.Gamma(read(0), read(1))
    if kind == "BRIGHTCONTRAST":
        return n.BrightContrast(read(0), read(1), read(2))
    if kind == "RGBTOBW":
        return n.ToBW(read(0))
    if kind in ("SEPARATE_COLOR", "SEPRGB", "SEPXYZ"):
        if getattr(node, "mode", "RGB") != "RGB" or output.name not in _SEPARATE_CHANNELS:
            return None
        return n.Separate(read(0), _SEPARATE_CHANNELS[output.name])
    if kind in ("COMBINE_COLOR", "COMBRGB", "COMBXYZ"):
        if getattr(node, "mode", "RGB") != "RGB":
            return None
        return n.Combine(read(0), read(1), read(2))
    if kind == "CLAMP":
        return n.Clamp(read(0), read(1), read(2), getattr(node, "clamp_type", "MINMAX"))
    if kind == "MAP_RANGE":
        if getattr(node, "data_type", "FLOAT") != "FLOAT" or node.interpolation_type not in n.MAP_RANGE_TYPES:
            return None
        steps = read("Steps") if node.interpolation_type == "STEPPED" else None
        return n.MapRange(read(0), read(1), read(2), read(3), read(4), bool(node.clamp), node.interpolation_type,
                          steps)
    if kind == "VALTORGB":
        return _ramp(node, output, read)
    if kind == "VECT_MATH":
        if node.operation not in n.VECTOR_MATH:
            return None
        return n.VectorMath(node.operation, read(0), read(1), read(2), read("Scale"),
                            "Value" if output.name == "Value" else "Vector")
    if kind == "VECT_TRANSFORM":
        return _vector_transform(node, read, camera)
    if kind == "VECTOR_ROTATE" and node.rotation_type in n.VECTOR_ROTATIONS:
        return n.VectorRotate(node.rotation_type, read("Vector"), read("Center"), read("Axis"), read("Angle"),
                              read("Rotation"), bool(node.invert))
    if kind in ("FRESNEL", "LAYER_WEIGHT"):
        return _facing(node, output, read)
    if kind in TEXTURE_TYPES:
        return texture_node(node, output, read)
    if kind in COLOR_TYPES:
        return color_node(node, read)
    if kind == "TEX_CHECKER":
        return n.Checker(texture_vector(node, read), read("Color1"), read("Color2"), read("Scale"),
                         "Fac" if output.identifier == "Fac" else "Color")  # 5.x names it "Factor"
    if kind == "AMBIENT_OCCLUSION" and output.name == "Color":
        return read("Color")  # unoccluded (AO 1): the caller notes it
    return None


def _vector_transform(node, read, camera):
    """A Vector Transform node (:class:`rtcore.procedural.VectorTransform`), of the render's ``camera``
    (an rtcore camera, or None: no camera space; a panoramic one's is not evaluated: None)."""
    p = rtcore.procedural
    spaces = (node.convert_from, node.convert_to)
    view = p.camera_view(camera)
    if "CAMERA" in spaces and view is None:
        return None
    return p.VectorTransform(read("Vector"), node.vector_type, *spaces, None if view is None else view[0])


def _facing(node, output, read):
    """The Fresnel node, or a Layer Weight output, of the Normal input (unlinked: the shading normal)."""
    m, n = rtcore.materials, rtcore.material_nodes
    kind = "FRESNEL" if node.type == "FRESNEL" else {"Fresnel": "LAYER_FRESNEL", "Facing": "LAYER_FACING"}[output.name]
    normal = read("Normal") if input_link(node, "Normal") is not None else m.Geometry("Normal")
    return n.Facing(kind, read(0), normal, m.Geometry("Incoming"), m.Geometry("Backfacing"))


def _mix(node, read):
    """The Mix node (colour, float or vector with a uniform factor)."""
    n = rtcore.material_nodes
    data = node.data_type
    clamp = bool(getattr(node, "clamp_factor", True))
    if data == "RGBA":
        if node.blend_type not in n.BLENDS:
            return None
        return n.MixColor(node.blend_type, read("Factor_Float"), read("A_Color"), read("B_Color"), clamp,
                          bool(getattr(node, "clamp_result", False)))
    if data == "FLOAT":
        return n.MixFloat(read("Factor_Float"), read("A_Float"), read("B_Float"), clamp, 1)
    if data == "VECTOR" and getattr(node, "factor_mode", "UNIFORM") == "UNIFORM":
        return n.MixFloat(read("Factor_Float"), read("A_Vector"), read("B_Vector"), clamp, 3)
    return None


def _ramp(node, output, read):
    """A Color Ramp (RGB colour mode; B-spline and cardinal ramps are not evaluated)."""
    ramp = node.color_ramp
    if ramp.color_mode != "RGB" or ramp.interpolation not in ("LINEAR", "CONSTANT", "EASE"):
        return None
    stops = sorted(ramp.elements, key=lambda e: e.position)
    return rtcore.material_nodes.ColorRamp(read(0), tuple(float(e.position) for e in stops),
                                           tuple(tuple(float(c) for c in e.color) for e in stops),
                                           ramp.interpolation, "Alpha" if output.name == "Alpha" else "Color")
