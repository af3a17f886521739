"""The other node trees rtcore reads: a world's Background node, a light's Emission node.

Notes in the export report what is approximated.
"""

from __future__ import annotations

from ..core import rtcore
from ..report import ExportReport
from .nodes import active_output, linked_node, node_tree


def export_world(world, report: ExportReport):
    """Background colour and strength (the Background node, or the world colour); an
    Environment Texture into the Background's colour as an :class:`rtcore.world.EnvironmentTexture`."""
    tree = node_tree(world)
    if tree is not None:
        background = linked_node(active_output(tree, "OUTPUT_WORLD"), "Surface")
        if background is not None and background.type == "BACKGROUND":
            color = background.inputs["Color"]
            strength = float(background.inputs["Strength"].default_value)
            out = rtcore.World(color=tuple(color.default_value[:3]), strength=strength)
            source = linked_node(background, "Color")
            if source is not None and source.type == "TEX_ENVIRONMENT":
                out.texture = environment_texture(source, world, report)
            elif color.is_linked:
                report.add(f"world {world.name}", "approximated", "background colour is driven by nodes: its own value used")
            return out
        if background is not None:
            report.add(f"world {world.name}", "approximated", f"node {background.name} is not supported: world colour used")
    return rtcore.World(color=tuple(world.color[:3]), strength=1.0)


def environment_texture(node, world, report: ExportReport):
    """An Environment Texture node (its image, projection, interpolation) fed by the default
    direction or a Mapping node of it, as Cycles samples it; None (and a report line) when
    its image cannot be read (Cycles then shows black... here: the Background's own colour)."""
    from .images import colour_space, has_pixels, pixels_of

    label = f"world {world.name}"
    image = node.image
    if not has_pixels(image):
        report.add(label, "approximated", f"{node.name}: image {getattr(image, 'name', '(none)')} is missing: "
                                          "rendered magenta")
        return rtcore.world.EnvironmentTexture(rtcore.textures.missing(getattr(image, "name", "")))
    interpolation = node.interpolation if node.interpolation in rtcore.textures.INTERPOLATIONS else "Linear"
    texture = rtcore.textures.ImageTexture(pixels_of(image), interpolation, "REPEAT", colour_space(image) or "sRGB",
                                           image.name)
    return rtcore.world.EnvironmentTexture(texture, node.projection, _mapping(node, label, report))


def _mapping(node, label, report):
    """(4, 4) the point transform of a Mapping node (type Point) between the direction and ``node``."""
    import numpy as np
    from mathutils import Euler, Matrix

    source = linked_node(node, "Vector")
    if source is None or source.type == "TEX_COORD":
        return np.eye(4)
    if source.type != "MAPPING" or source.vector_type != "POINT" or any(
            source.inputs[k].is_linked for k in ("Location", "Rotation", "Scale")):
        report.add(label, "approximated", f"{node.name}'s vector from {source.name} is not followed: the direction used")
        return np.eye(4)
    location, rotation, scale = (source.inputs[k].default_value for k in ("Location", "Rotation", "Scale"))
    matrix = Matrix.Translation(location) @ Euler(rotation, "XYZ").to_matrix().to_4x4() @ Matrix.Diagonal(
        (*scale, 1.0))
    return np.array(matrix, dtype=np.float64)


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
