"""Blender shader node trees as rtcore node graphs (:mod:`rtcore.materials`), images and colours.

:func:`shader_graph` reads a material's surface: Principled, Diffuse,
Glossy/Metallic, Glass, Transparent, Emission, Holdout (black), Mix Shader and Add Shader (a volume
node there is no closure, as in Cycles), whose
inputs are constants, Image Texture nodes (through the mesh's UV map) or Color
Attribute nodes; anything else becomes its viewport colour with a report line.
A plain Principled BSDF with constant inputs gives None (the material's plain
inputs say it all). An image that is missing (no file, no packed data) renders
magenta, as in Blender, and is named in the report. :func:`corner_colors`
reads a mesh's colour attributes per triangle corner, for Color Attribute nodes.
"""

from __future__ import annotations

import numpy as np

from .core import rtcore
from .cutout import VOLUME_NODES
from .nodes import active_output, input_link, linked_node, node_tree
from .report import ExportReport

SHADERS = ("BSDF_PRINCIPLED", "BSDF_DIFFUSE", "BSDF_GLOSSY", "BSDF_METALLIC", "BSDF_GLASS", "BSDF_TRANSPARENT",
           "EMISSION", "MIX_SHADER", "ADD_SHADER")


#: Principled inputs read: graph field -> socket names (4.x/5.x first, then older names)
PRINCIPLED_SOCKETS = {
    "base_color": ("Base Color",), "metallic": ("Metallic",), "roughness": ("Roughness",),
    "transmission": ("Transmission Weight", "Transmission"), "ior": ("IOR",),
    "emission": ("Emission Color", "Emission"), "emission_strength": ("Emission Strength",), "alpha": ("Alpha",),
    "specular_ior_level": ("Specular IOR Level", "Specular"), "specular_tint": ("Specular Tint",),
    "coat_weight": ("Coat Weight", "Clearcoat"), "coat_roughness": ("Coat Roughness", "Clearcoat Roughness"),
    "coat_ior": ("Coat IOR",), "coat_tint": ("Coat Tint",), "sheen_weight": ("Sheen Weight", "Sheen"),
    "sheen_roughness": ("Sheen Roughness",), "sheen_tint": ("Sheen Tint",),
}


def shader_graph(material, report: ExportReport, images: dict | None = None):
    """The rtcore graph of ``material``'s surface, or None when its plain inputs are exact."""
    tree = node_tree(material)
    if tree is None:
        return None
    link = input_link(active_output(tree, "OUTPUT_MATERIAL"), "Surface")
    if link is None or _plain(link.from_node):
        return None
    label = f"material {material.name}"
    if no_closure(link.from_node):
        report.add(label, "approximated", f"its Surface is only volume nodes ({link.from_node.name}): Cycles makes "
                                          "no surface closure of them (a black, opaque surface)")
    reader = _Reader(label, report, images if images is not None else {}, tuple(material.diffuse_color[:3]))
    return reader.shader(link.from_node)


def no_closure(node, depth: int = 0) -> bool:
    """Whether a shader node makes no surface closure: nothing linked, a volume node (Cycles
    evaluates volume closures only for the Volume socket), or an Add/Mix Shader of such."""
    if node is None or node.type in VOLUME_NODES:
        return True
    if depth > 64 or node.type not in ("REROUTE", "ADD_SHADER", "MIX_SHADER"):
        return False
    sockets = {"REROUTE": (0,), "ADD_SHADER": (0, 1), "MIX_SHADER": (1, 2)}[node.type]
    return all(no_closure(linked_node(node, k), depth + 1) for k in sockets)


def _plain(node) -> bool:
    """A Principled BSDF none of whose inputs is linked (the plain Material is exact)."""
    return node.type == "BSDF_PRINCIPLED" and not any(s.is_linked for s in node.inputs)


def _socket(node, *names):
    return next((node.inputs[n] for n in names if n in node.inputs), None)


class _Reader:
    """One material's nodes into graph nodes, noting what is approximated."""

    def __init__(self, label: str, report: ExportReport, images: dict, viewport_color=(0.8, 0.8, 0.8)):
        self.label, self.report, self.images, self.viewport_color = label, report, images, viewport_color

    def shader(self, node):
        m = rtcore.materials
        kind = node.type
        if kind == "REROUTE":
            return self.linked_shader(node, 0)
        if kind == "BSDF_PRINCIPLED":
            return m.Principled(**{field: self.value(_socket(node, *names)) for field, names in PRINCIPLED_SOCKETS.items()
                                   if _socket(node, *names) is not None}, distribution=node.distribution)
        if kind == "BSDF_DIFFUSE":
            return m.Diffuse(self.value(node.inputs["Color"]))
        if kind in ("BSDF_GLOSSY", "BSDF_METALLIC"):
            return m.Glossy(self.value(_socket(node, "Color", "Base Color")), self.value(_socket(node, "Roughness")),
                            distribution=getattr(node, "distribution", "MULTI_GGX"))
        if kind == "BSDF_GLASS":
            return m.Glass(self.value(node.inputs["Color"]), self.value(node.inputs["IOR"]),
                           self.value(_socket(node, "Roughness")), distribution=node.distribution)
        if kind == "BSDF_TRANSPARENT":
            return m.Transparent(self.value(node.inputs["Color"]))
        if kind == "EMISSION":
            return m.Emission(self.value(node.inputs["Color"]), self.value(node.inputs["Strength"]))
        if kind in ("MIX_SHADER", "ADD_SHADER"):
            parts = [self.linked_shader(node, k) for k in ((1, 2) if kind == "MIX_SHADER" else (0, 1))]
            if kind == "ADD_SHADER":
                return m.Add(*parts)
            return m.Mix(self.value(node.inputs[0]), *parts)
        if kind in VOLUME_NODES:  # no surface closure (black, adds nothing)
            return m.Diffuse(m.Constant((0.0, 0.0, 0.0)))
        if kind == "HOLDOUT":
            # Cycles' holdout: no light, and alpha cleared (a surface all Holdout: see cutout.is_holdout)
            self.report.add(self.label, "approximated", f"{node.name}: shaded black (Cycles also clears the "
                                                        "alpha where it is a holdout)")
            return m.Diffuse(m.Constant((0.0, 0.0, 0.0)))
        self.report.add(self.label, "approximated", f"shader node {node.name} ({kind}) is not supported: "
                                                    "the material's viewport colour used")
        return m.Diffuse(m.Constant(self.viewport_color))

    def linked_shader(self, node, index):
        link = input_link(node, index)
        if link is None:  # an unlinked shader socket is black (no closure)
            return rtcore.materials.Diffuse(rtcore.materials.Constant((0.0, 0.0, 0.0)))
        return self.shader(link.from_node)

    def value(self, socket):
        """A graph input for ``socket``: constant, image, colour attribute (else its own value)."""
        m = rtcore.materials
        if socket is None:
            return m.Constant(0.0)
        own = socket.default_value
        own = tuple(own[:3]) if hasattr(own, "__len__") else float(own)
        link = socket.links[0] if socket.is_linked else None
        while link is not None and link.from_node.type == "REROUTE":
            link = link.from_node.inputs[0].links[0] if link.from_node.inputs[0].is_linked else None
        if link is None:
            return m.Constant(own)
        source = link.from_node
        output = "Alpha" if link.from_socket.name == "Alpha" else "Color"
        if source.type == "TEX_IMAGE":
            if source.inputs["Vector"].is_linked:
                self.report.add(self.label, "approximated", f"{source.name}: its Vector input is ignored (UV map used)")
            return m.Image(self.texture(source), output)
        if source.type == "VERTEX_COLOR":
            return m.ColorAttribute(source.layer_name, output)
        self.report.add(self.label, "approximated", f"input {socket.name} is driven by {source.name}: "
                                                    "its own value used")
        return m.Constant(own)

    def texture(self, node):
        """The node's image as an :class:`rtcore.textures.ImageTexture` (magenta when missing)."""
        image = node.image
        key = (image.name if image else None, node.interpolation, node.extension)
        if key not in self.images:
            self.images[key] = image_texture(image, node, self.label, self.report)
        return self.images[key]


def image_texture(image, node, label: str, report: ExportReport):
    """Blender ``image`` read through bpy (files and packed data alike), as Cycles samples it."""
    textures = rtcore.textures
    name = image.name if image is not None else "(none)"
    width, height = (tuple(image.size) if image is not None else (0, 0))
    if image is None or width * height == 0 or not image.has_data and not _load(image):
        report.add(label, "approximated", f"{node.name}: image {name} is missing (could not be read): rendered magenta")
        return textures.missing(name)
    width, height = tuple(image.size)
    pixels = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(pixels)
    space = image.colorspace_settings.name
    if image.is_float or space in ("Non-Color", "Linear Rec.709", "Linear", "Raw"):
        space = "Linear"
    elif space != "sRGB":
        report.add(label, "approximated", f"image {name}: colour space {space} read as sRGB")
        space = "sRGB"
    interpolation = node.interpolation if node.interpolation in textures.INTERPOLATIONS else "Linear"
    return textures.ImageTexture(pixels.reshape(height, width, 4), interpolation, node.extension, space, name)


def _load(image) -> bool:
    """Make Blender read ``image``'s pixels; False if it cannot."""
    try:
        image.pixels[0]
    except (IndexError, RuntimeError):
        return False
    return bool(image.has_data)


def corner_colors(mesh, tris) -> dict:
    """Every colour attribute of ``mesh`` per triangle corner: name -> (F, 3, 4) float64 (linear)."""
    out = {}
    attributes = getattr(mesh, "color_attributes", None)
    if attributes is None or not len(tris):
        return out
    loops = np.empty(len(tris) * 3, np.int32)
    tris.foreach_get("loops", loops)
    verts = np.empty(len(tris) * 3, np.int32)
    tris.foreach_get("vertices", verts)
    for attribute in attributes:
        size = len(attribute.data)
        if attribute.domain == "CORNER":
            index = loops
        elif attribute.domain == "POINT":
            index = verts
        else:
            continue
        values = np.empty(size * 4, np.float32)
        if size == 0 or index.max(initial=0) >= size:
            continue
        attribute.data.foreach_get("color", values)
        out[attribute.name] = values.reshape(size, 4)[index].reshape(-1, 3, 4).astype(np.float64)
    return out
