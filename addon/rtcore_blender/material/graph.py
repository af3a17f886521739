"""A Blender material's shader nodes as rtcore shader graph nodes (:mod:`rtcore.materials`).

:class:`GraphNodes` makes the graph of the surface Cycles renders, node by node
as the reader (:mod:`.reader`) walks the tree: Principled, Diffuse,
Glossy/Metallic, Glass, Transparent, Translucent, Sheen, Emission, Subsurface Scattering (a
Diffuse of its Color, noted), Holdout (black), Mix Shader and
Add Shader, whose inputs are constants, Image Texture nodes (through the mesh's
UV map) or Color Attribute nodes. As Cycles: a material without a node tree is a
Diffuse BSDF of its viewport colour; a surface socket with nothing Cycles
evaluates in it (unlinked, a volume node, a node only EEVEE evaluates such as
the Specular BSDF) is no closure, black and opaque; an input fed by a node Cycles
skips keeps its own value. A shader node Cycles evaluates and rtcore does not
(Toon, Hair, a node group, ...) becomes its viewport colour with a note.
An image that is missing renders magenta, as in Blender, and is named in the notes.
"""

from __future__ import annotations

from ..camera import blender_version
from ..core import rtcore
from .images import image_texture
from .procedural_nodes import coordinate_node
from .value_nodes import by_identifier, group_output, own_value, value_node
from .nodes import SHADER_SOCKETS, VOLUME_NODES, input_link, skipped_source

#: Inputs the Whitted model shades with: a link rtcore cannot follow into one of them is noted (the
#: others are closure parameters kept for a BSDF, and the Alpha the cut-out masks read).
SHADED_FIELDS = ("base_color", "metallic", "transmission", "ior", "emission", "emission_strength", "color",
                 "strength", "factor")

#: Graph node of each shader node type rtcore reads.
GRAPH_NODES = {"BSDF_PRINCIPLED": "Principled", "BSDF_DIFFUSE": "Diffuse", "BSDF_GLOSSY": "Glossy",
               "BSDF_METALLIC": "Glossy", "BSDF_GLASS": "Glass", "BSDF_TRANSPARENT": "Transparent",
               "BSDF_TRANSLUCENT": "Translucent", "BSDF_SHEEN": "Sheen", "EMISSION": "Emission",
               "SUBSURFACE_SCATTERING": "Diffuse"}


def note_untraced(material, output, notes: list[str]) -> None:
    """Notes for what Cycles renders of the material that rtcore leaves out: a volume shader
    behind a surface, and true displacement (the surface moved, not only its normals)."""
    if input_link(output, "Surface") is not None and input_link(output, "Volume") is not None:
        notes.append("its volume shader is not drawn (the surface is: Cycles' data passes stop on it)")
    method = getattr(material, "displacement_method", None) or getattr(getattr(material, "cycles", None),
                                                                        "displacement_method", "BUMP")
    if input_link(output, "Displacement") is not None and method in ("DISPLACEMENT", "BOTH"):
        notes.append("true displacement is not traced: the undisplaced surface is")


def uv_attribute(name: str) -> bool:
    """Whether the attribute ``name`` is a 2D vector (a UV map) on some mesh: the exporter writes it
    as a UV map, which an Attribute node reads as ``(u, v, 0)`` (Cycles' ``float2`` attributes)."""
    import bpy

    return any(getattr(mesh.attributes.get(name), "data_type", "") in ("FLOAT2", "INT32_2D") for mesh in bpy.data.meshes)


def _socket(node, names):
    return next((node.inputs[n] for n in names if n in node.inputs), None)


class GraphNodes:
    """One material's shader nodes as graph nodes, noting what is approximated (the reader,
    :mod:`.reader`, walks the tree and gives each node its shaders' graphs)."""

    def __init__(self, notes: list[str], images: dict, viewport_color=(0.8, 0.8, 0.8), camera=None):
        self.notes, self.images, self.viewport_color = notes, images, viewport_color
        #: the render's rtcore camera (a Texture Coordinate's Camera and Window outputs), or None
        self.camera = camera
        #: the group nodes the reader is inside (innermost last): their inputs feed Group Input sockets
        self.groups: list = []
        #: how many node outputs were not evaluated so far (an image's Vector with one is the UV map)
        self.unread = 0

    def leaf(self, node):
        """The graph node of a shader node without shader inputs (a BSDF, Emission, Holdout, a volume, ...)."""
        m = rtcore.materials
        kind = node.type
        if kind in GRAPH_NODES:
            inputs = {field: self.value(node, _socket(node, names), field)
                      for field, names in SHADER_SOCKETS[kind].items() if _socket(node, names) is not None}
            if hasattr(node, "distribution"):  # GGX or MULTI_GGX: whether its lobes preserve energy (rtcore.bsdf);
                inputs["distribution"] = node.distribution  # a Sheen's MICROFIBER or ASHIKHMIN
            normal = self.normal(node)
            if normal is not None:
                inputs["normal"] = normal
            coat_normal = self.normal(node, "Coat Normal") if kind == "BSDF_PRINCIPLED" else None
            if coat_normal is not None:
                inputs["coat_normal"] = coat_normal
            if kind == "SUBSURFACE_SCATTERING":  # Cycles' BSSRDF of weight Color: DiffCol is its Color
                self.notes.append(f"{node.name}: shaded as a Diffuse BSDF of its Color (a Subsurface Scattering node: "
                                  "the light under the surface is not traced; DiffCol as Cycles writes it)")
                inputs.pop("distribution", None)  # (its falloff: RANDOM_WALK, BURLEY, ...)
            return getattr(m, GRAPH_NODES[kind])(**inputs)
        if kind in VOLUME_NODES:  # no surface closure (black, adds nothing)
            return None
        if kind == "HOLDOUT":
            # Cycles' holdout: no light, and alpha cleared (a surface all Holdout: MaterialRead.holdout)
            self.notes.append(f"{node.name}: shaded black (Cycles also clears the alpha where it is a holdout)")
            return None
        if kind == "GROUP" and not any(n.type == "GROUP_OUTPUT" for n in getattr(node.node_tree, "nodes", ())):
            # A group with no tree or no output (a missing linked library leaves an empty one, even
            # where the evaluated copy no longer says is_missing): Cycles makes no closure of it
            self.notes.append(f"{node.name}: its node group is missing or has no output: no closure (black), "
                              "as in Cycles")
            return None
        self.notes.append(f"shader node {node.name} ({kind}) is not supported: the material's viewport colour used")
        return m.Diffuse(m.Constant(self.viewport_color))

    def normal(self, node, name: str = "Normal"):
        """The value graph of a BSDF's linked Normal input (or its ``name``: a Principled's Coat Normal; a
        Normal Map, ...), or None: unlinked (Cycles shades with the smooth normal; a Coat Normal with the
        Normal's), or fed by a node rtcore does not evaluate (noted)."""
        socket = node.inputs.get(name)
        if socket is None or input_link(node, name) is None or GRAPH_NODES.get(node.type) == "Emission":
            return None
        return self.source(node, list(node.inputs).index(socket), tuple(self.groups), "normal")

    def normal_map(self, node, groups: tuple, depth: int):
        """A Normal Map node (:class:`rtcore.normal_map.NormalMap`): its Color and Strength, space and UV map."""
        if node.space not in rtcore.normal_map.SPACES:
            self.notes.append(f"{node.name}: Normal Map space {node.space} is not evaluated (the smooth normal used)")
            return None
        return rtcore.normal_map.NormalMap(self.input(node, "Color", groups, "normal", depth),
                                           self.input(node, "Strength", groups, "normal", depth),
                                           node.space, getattr(node, "uv_map", "") or "")

    def bump(self, node, groups: tuple, depth: int):
        """A Bump node (:class:`rtcore.normal_map.Bump`): its Height graph, Strength, Distance, Invert and
        Normal (unlinked: the shading normal)."""
        normal = None
        if input_link(node, "Normal") is not None:
            normal = self.source(node, by_identifier(node, "Normal"), groups, "normal", depth)
        return rtcore.normal_map.Bump(self.input(node, "Height", groups, "normal", depth),
                                      self.input(node, "Strength", groups, "normal", depth),
                                      self.input(node, "Distance", groups, "normal", depth),
                                      bool(getattr(node, "invert", False)), normal)

    def mix(self, node, first, second):
        """A Mix Shader of the graphs ``first`` and ``second`` (its Fac read from ``node``)."""
        m = rtcore.materials
        return m.Mix(self.value(node, node.inputs[0], "factor"), first, second)

    @staticmethod
    def add(first, second):
        """An Add Shader of the graphs ``first`` and ``second``."""
        return rtcore.materials.Add(first, second)

    def too_deep(self, node):
        """No graph below a node deeper than the reader follows (noted)."""
        self.notes.append(f"shader tree deeper than 64 nodes at {node.name}: no closure below it")
        return None

    def skipped(self, node, index) -> None:
        """Note the node only EEVEE evaluates that feeds shader socket ``index`` of ``node``, if one does."""
        skipped = skipped_source(node, index)
        if skipped is not None:
            self.notes.append(f"{skipped.name} ({skipped.bl_idname}) is a node only EEVEE evaluates: Cycles "
                              "makes no closure of it (black, opaque), and so does rtcore")

    def value(self, node, socket, field: str):
        """A graph input for ``socket``: constant, image, colour attribute, the colour and number
        nodes between (:mod:`rtcore.material_nodes`, through node groups), else its own value."""
        m = rtcore.materials
        index = list(node.inputs).index(socket)
        found = self.source(node, index, tuple(self.groups), field)
        return m.Constant(own_value(socket)) if found is None else found

    def source(self, node, index, groups: tuple, field: str, depth: int = 0):
        """The graph value feeding input ``index`` of ``node`` (None: the socket's own value);
        ``groups`` are the group nodes the walk is inside (innermost last)."""
        link = input_link(node, index)
        if link is None:
            skipped = skipped_source(node, index)
            if skipped is not None and field in SHADED_FIELDS:
                self.notes.append(f"input {node.inputs[index].name} is driven by {skipped.name} "
                                  f"({skipped.bl_idname}), a node only EEVEE evaluates: its own value used, as Cycles")
            return None
        if depth > 64:
            self.notes.append(f"input {node.inputs[index].name}: nodes deeper than 64: its own value used")
            return None
        found = self.output_value(link.from_node, link.from_socket, groups, field, depth + 1)
        if found is not None and link.from_socket.type == "VECTOR" and node.inputs[index].type == "VALUE":
            return rtcore.material_nodes.Average(found)  # Cycles' vector-to-float conversion
        return found

    def output_value(self, source, output, groups: tuple, field: str, depth: int):
        """The graph value of output socket ``output`` of node ``source`` (None: not followed)."""
        m = rtcore.materials
        kind = source.type
        if kind == "REROUTE":  # an unlinked one: Cycles' proxy node of no input, zero (Blender 4.x; from 5.x, measured
            found = self.source(source, 0, groups, field, depth)  # on 5.3, the socket it feeds keeps its own value)
            zero = (0.0, 0.0, 0.0) if hasattr(getattr(source.outputs[0], "default_value", 0.0), "__len__") else 0.0
            unlinked = found is None and input_link(source, 0) is None and blender_version() < (5, 0, 0)
            return m.Constant(zero) if unlinked else found
        if kind == "GROUP":
            inner = group_output(source)
            at = by_identifier(inner, output.identifier) if inner is not None else None
            if at is None:
                return None
            found = self.source(inner, at, groups + (source,), field, depth)
            return m.Constant(own_value(inner.inputs[at])) if found is None else found
        if kind == "GROUP_INPUT":
            if not groups:
                return None
            outer = groups[-1]
            at = by_identifier(outer, output.identifier)
            if at is None:
                return None
            found = self.source(outer, at, groups[:-1], field, depth)
            return m.Constant(own_value(outer.inputs[at])) if found is None else found
        if kind == "TEX_IMAGE":
            alpha = source.outputs.get("Alpha")
            used = alpha is not None and any(not getattr(k, "is_muted", False) for k in alpha.links)
            return m.Image(self.texture(source), "Alpha" if output.name == "Alpha" else "Color", used, None,
                           self.coordinates(source, groups, depth))
        if kind == "TEX_COORD" and output.name == "UV" or kind == "UVMAP":
            return self.uv_map(getattr(source, "uv_map", ""))
        if kind == "VERTEX_COLOR":
            return m.ColorAttribute(source.layer_name, "Alpha" if output.name == "Alpha" else "Color")
        if kind == "ATTRIBUTE" and getattr(source, "attribute_type", "GEOMETRY") == "GEOMETRY":
            if not source.attribute_name:  # Cycles finds no attribute of no name (unlike a Color Attribute node)
                return m.Constant((0.0, 0.0, 0.0) if output.name == "Color" else 0.0)
            name = {"Alpha": "Alpha", "Fac": "Fac"}.get(output.identifier, "Color")  # 5.x names Fac "Factor"
            if uv_attribute(source.attribute_name):  # Fac its u, Alpha 1 (svm_node_attr of a float2)
                uv = m.UVMap(source.attribute_name)
                return {"Color": uv, "Fac": rtcore.material_nodes.Separate(uv, 0)}.get(name, m.Constant(1.0))
            return m.ColorAttribute(source.attribute_name, name)  # colour and generic attributes alike
        if kind == "NEW_GEOMETRY" and output.name in m.GEOMETRY_OUTPUTS:
            return m.Geometry(output.name)
        if kind == "LIGHT_PATH" and (output.name in m.LIGHT_PATH_CAMERA or output.name == "Ray Length"):
            return m.LightPath(output.name)
        coordinate = coordinate_node(source, output, self.notes, self.camera) if kind in ("TEX_COORD", "NEW_GEOMETRY",
                                                                                     "OBJECT_INFO") else None
        if coordinate is not None:
            return coordinate
        if kind == "AMBIENT_OCCLUSION":
            self.notes.append(f"{source.name}: ambient occlusion taken as 1 (unoccluded): its Color input passed on")
        if kind in ("RGB", "VALUE"):
            return m.Constant(own_value(output))
        if kind == "NORMAL_MAP":
            return self.normal_map(source, groups, depth)
        if kind == "BUMP":
            return self.bump(source, groups, depth)
        read = lambda at: self.input(source, at, groups, field, depth)  # noqa: E731
        found = self.mapping_node(source, read) if kind == "MAPPING" else value_node(source, output, read, self.camera)
        self.unread += found is None
        if found is None and field in SHADED_FIELDS + ("vector", "normal"):
            self.notes.append(f"input driven by {source.name} ({source.bl_idname}): not evaluated, its own value used")
        return found

    def coordinates(self, image, groups: tuple, depth: int):
        """The value graph of ``image``'s Vector input (None: the default UV map, as unlinked)."""
        if input_link(image, "Vector") is None:
            return None
        unread = self.unread
        found = self.source(image, by_identifier(image, "Vector"), groups, "vector", depth)
        if found is None or self.unread > unread:
            self.notes.append(f"{image.name}: its Vector input ({input_link(image, 'Vector').from_node.name}) "
                              "is not read (the UV map used)")
            return None
        return found

    def mapping_node(self, node, read):
        """A Mapping node: its constant Location, Rotation and Scale, and those linked as value graphs."""
        get = {s.identifier: tuple(s.default_value) for s in node.inputs if s.identifier != "Vector"}
        linked = {name.lower(): read(name) for name in ("Location", "Rotation", "Scale")
                  if name in node.inputs and input_link(node, name) is not None}
        return rtcore.material_nodes.Mapping(node.vector_type, read(0), (get.get("Location", (0.0,) * 3),
                                             get.get("Rotation", (0.0,) * 3), get.get("Scale", (1.0,) * 3)),
                                             **linked)

    def uv_map(self, name: str):
        """A UV Map node's map, by name (the exporter writes every map a node names; a mesh without
        it reads its render map)."""
        return rtcore.materials.UVMap(name)

    def input(self, node, at, groups: tuple, field: str, depth: int):
        """The graph value of ``node``'s input ``at`` (an index or an identifier): linked or its own."""
        index = by_identifier(node, at) if isinstance(at, str) else at
        found = self.source(node, index, groups, field, depth)
        return rtcore.materials.Constant(own_value(node.inputs[index])) if found is None else found

    def texture(self, node):
        """The node's image as an :class:`rtcore.textures.ImageTexture` (magenta when missing), read once."""
        image = node.image
        key = (image, node.interpolation, node.extension)
        if key not in self.images:
            self.images[key] = image_texture(image, node, self.notes)
        return self.images[key]
