"""Blender materials and worlds as rtcore's :class:`rtcore.Material` and :class:`rtcore.World`.

Reads the Principled BSDF's inputs (4.x and 5.x socket names), the world's
Background node; notes in the export report what is approximated.
"""

from __future__ import annotations

from .core import rtcore
from .nodes import active_output, linked_node, node_tree
from .report import ExportReport


def first_material(obj):
    """The material of the object's first filled slot, or None (all its faces use it)."""
    for slot in obj.material_slots:
        if slot.material is not None:
            return slot.material
    return None


def export_material(material, report: ExportReport):
    """A Blender material's Principled BSDF inputs as an :class:`rtcore.Material`."""
    label = f"material {material.name}"
    viewport = {"base_color": tuple(material.diffuse_color[:3]), "metallic": float(material.metallic),
                "roughness": float(material.roughness)}
    out = rtcore.Material(**viewport)
    tree = node_tree(material)
    if tree is None:
        return out
    output = active_output(tree, "OUTPUT_MATERIAL")
    note_untraced(material, output, report)
    shader = linked_node(output, "Surface")
    if shader is not None and shader.type == "MIX_SHADER":
        # A mix with a Transparent BSDF is the other shader where opaque (the alpha mask cuts the rest)
        mixed = [linked_node(shader, k) for k in (1, 2)]
        kinds = [getattr(node, "type", None) for node in mixed]
        if "BSDF_TRANSPARENT" in kinds and kinds != ["BSDF_TRANSPARENT"] * 2:
            shader = mixed[1 - kinds.index("BSDF_TRANSPARENT")]
    if shader is None:
        return out
    if shader.type != "BSDF_PRINCIPLED":
        report.add(label, "approximated", f"shader node {shader.name} ({shader.type}) is not supported: viewport colour used")
        return out
    values = {}
    for field, names in (
        ("base_color", ("Base Color",)),
        ("metallic", ("Metallic",)),
        ("roughness", ("Roughness",)),
        ("transmission", ("Transmission Weight", "Transmission")),
        ("ior", ("IOR",)),
        ("emission", ("Emission Color", "Emission")),
        ("emission_strength", ("Emission Strength",)),
    ):
        socket = next((shader.inputs[n] for n in names if n in shader.inputs), None)
        if socket is None:
            continue
        if socket.is_linked:
            report.add(label, "approximated", f"input {socket.name} is driven by nodes: its own value used")
        value = socket.default_value
        values[field] = tuple(value[:3]) if field in ("base_color", "emission") else float(value)
    return rtcore.Material(**{**viewport, **values})


def note_untraced(material, output, report: ExportReport) -> None:
    """Notes for what Cycles renders of the material that rtcore leaves out: a volume shader
    behind a surface, and true displacement (the surface moved, not only its normals)."""
    label = f"material {material.name}"
    if linked_node(output, "Surface") is not None and linked_node(output, "Volume") is not None:
        report.add(label, "approximated", "its volume shader is not traced (the surface is)")
    method = getattr(material, "displacement_method", None) or getattr(getattr(material, "cycles", None),
                                                                        "displacement_method", "BUMP")
    if linked_node(output, "Displacement") is not None and method in ("DISPLACEMENT", "BOTH"):
        report.add(label, "approximated", "true displacement is not traced: the undisplaced surface is")


def export_world(world, report: ExportReport):
    """Background colour and strength (the Background node, or the world colour)."""
    tree = node_tree(world)
    if tree is not None:
        background = linked_node(active_output(tree, "OUTPUT_WORLD"), "Surface")
        if background is not None and background.type == "BACKGROUND":
            color = background.inputs["Color"]
            if color.is_linked:
                report.add(f"world {world.name}", "approximated", "background colour is driven by nodes: its own value used")
            return rtcore.World(color=tuple(color.default_value[:3]), strength=float(background.inputs["Strength"].default_value))
        if background is not None:
            report.add(f"world {world.name}", "approximated", f"node {background.name} is not supported: world colour used")
    return rtcore.World(color=tuple(world.color[:3]), strength=1.0)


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
