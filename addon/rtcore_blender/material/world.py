"""The other node trees rtcore reads: a world's Background node, a light's Emission node.

Notes in the export report what is approximated.
"""

from __future__ import annotations

from ..core import rtcore
from ..report import ExportReport
from .nodes import active_output, linked_node, node_tree
from .world_graph import WorldGraphReader, environment_texture


def export_world(world, report: ExportReport):
    """The world as Cycles shows it: a Background of constants as a colour and strength; a
    Background whose colour is an Environment Texture (of the direction, or through a Mapping)
    as that texture and the strength; any other tree read into a world graph
    (:mod:`.world_graph`, what it cannot read noted in the report)."""
    tree = node_tree(world)
    if tree is None:
        return rtcore.World(color=tuple(world.color[:3]), strength=1.0)
    output = active_output(tree, "OUTPUT_WORLD")
    reader = WorldGraphReader(world, report)
    link = reader._link(output, "Surface") if output is not None else None
    background = link.from_node if link is not None else None
    if background is None:
        return rtcore.World(color=(0.0, 0.0, 0.0), strength=1.0)  # Cycles: no surface, a black world
    if background.type == "BACKGROUND" and not reader._link(background, "Strength"):
        strength = float(background.inputs["Strength"].default_value)
        source = reader._link(background, "Color")
        if source is None:
            return rtcore.World(color=tuple(background.inputs["Color"].default_value[:3]), strength=strength)
        if source.from_node.type == "TEX_ENVIRONMENT" and source.from_socket.name == "Color" \
                and _plain_vector(reader, source.from_node):
            texture = environment_texture(source.from_node, world, report)
            return rtcore.World(color=(0.0, 0.0, 0.0), strength=strength, texture=texture)
    graph = reader.shader(output, "Surface")
    return rtcore.World(color=(0.0, 0.0, 0.0), strength=1.0, texture=graph)


def _plain_vector(reader, node) -> bool:
    """Whether an Environment Texture reads the direction, or a Mapping (Point, constants) of it."""
    link = reader._link(node, "Vector")
    if link is None or link.from_node.type == "TEX_COORD" and link.from_socket.name == "Generated":
        return True
    source = link.from_node
    return source.type == "MAPPING" and source.vector_type == "POINT" and not any(
        source.inputs[k].is_linked for k in ("Location", "Rotation", "Scale") if k in source.inputs) and (
        reader._link(source, "Vector") is None or reader._link(source, "Vector").from_node.type == "TEX_COORD"
        and reader._link(source, "Vector").from_socket.name == "Generated")


def light_emission(light, report: ExportReport) -> tuple[tuple, float]:
    """``(colour, energy)`` a light emits: its colour and power times its node tree's
    Emission colour and strength (Cycles multiplies them), when it has one.

    A strength from a Light Falloff node's Quadratic output is that node's strength
    (quadratic is the falloff rtcore's lights have); other links are noted and their
    sockets' own values used.
    """
    color, energy = tuple(float(c) for c in light.color), float(light.energy)
    tree = node_tree(light)
    emission = linked_node(active_output(tree, "OUTPUT_LIGHT"), "Surface") if tree is not None else None
    if emission is None or emission.type != "EMISSION":
        return color, energy
    label = f"light {light.name}"
    tint = emission.inputs["Color"]
    if tint.is_linked:
        report.add(label, "approximated", f"emission colour is driven by {tint.links[0].from_node.name}: its own value used")
    color = tuple(c * float(t) for c, t in zip(color, tint.default_value[:3]))
    strength = emission.inputs["Strength"]
    value = float(strength.default_value)
    if strength.is_linked:
        link = strength.links[0]
        if link.from_node.type == "LIGHT_FALLOFF" and link.from_socket.name == "Quadratic" \
                and not link.from_node.inputs["Strength"].is_linked:
            value = float(link.from_node.inputs["Strength"].default_value)
        else:
            report.add(label, "approximated", f"emission strength is driven by {link.from_node.name}: its own value used")
    return color, energy * value
