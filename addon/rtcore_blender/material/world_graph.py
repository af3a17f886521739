"""A world's node tree into an :mod:`rtcore.world.nodes` graph, as Cycles reads it.

Read: Background, Add Shader, Mix Shader, RGB, Value, Texture Coordinate (Generated, Object,
Normal, Reflection), Light Path (Is Camera Ray), Mapping, Environment Texture, Sky Texture
(every model: Nishita, Blender 5's Single and Multiple Scattering, Preetham, Hosek / Wilkie), Gradient Texture, Color Ramp, Mix (colour, float,
vector) and the older MixRGB; reroutes and muted nodes pass their input on. Anything else gets
one line in the export report naming the world and the node, and its socket's own value is used.
"""

from __future__ import annotations

import numpy as np

from ..core import rtcore
from ..report import ExportReport
from .nodes import input_link, linked_node

#: Node types (``node.type``) the reader turns into world graph nodes
READ = ("BACKGROUND", "EMISSION", "ADD_SHADER", "MIX_SHADER", "RGB", "VALUE", "TEX_COORD", "LIGHT_PATH", "MAPPING",
        "TEX_ENVIRONMENT", "TEX_SKY", "TEX_GRADIENT", "TEX_CHECKER", "VALTORGB", "MIX", "MIX_RGB")

#: The world shaders (an Emission is a Background to Cycles' background)
SHADERS = ("BACKGROUND", "EMISSION", "ADD_SHADER", "MIX_SHADER")

#: The Sky Texture's models rtcore computes (Blender 4.x's, Blender 5.x's, both's)
SKY_MODELS = ("NISHITA", "SINGLE_SCATTERING", "MULTIPLE_SCATTERING", "PREETHAM", "HOSEK_WILKIE")


class WorldGraphReader:
    """Reads the nodes of one world's tree, each node once (a node feeding two inputs is one node)."""

    def __init__(self, world, report: ExportReport):
        self.world, self.report, self.label = world, report, f"world {world.name}"
        self.made: dict[str, object] = {}

    def note(self, node, what: str) -> None:
        self.report.add(self.label, "approximated", f"node {node.name} ({node.bl_idname}): {what}")

    def shader(self, node, socket):
        """The world shader linked into ``node``'s input ``socket`` (None: nothing, black)."""
        link = self._link(node, socket)
        if link is None:
            return None
        source = link.from_node
        if source.type not in ("BACKGROUND", "EMISSION", "ADD_SHADER", "MIX_SHADER"):
            self.note(source, "not a world shader Cycles' background evaluates: black used")
            return None
        return self._node(source)

    def value(self, node, socket):
        """The input ``socket`` of ``node``: a constant (its own value) or a :class:`rtcore.world.nodes.Socket`."""
        link = self._link(node, socket)
        own = _socket(node, socket)
        if link is None:
            return _constant(own)
        source = link.from_node
        if source.type not in READ or source.type in SHADERS:
            self.note(source, f"not read: {node.name}'s {own.name} uses its own value")
            return _constant(own)
        if source.type in ("RGB", "VALUE"):
            return _constant(source.outputs[0])
        made = self._node(source)
        return rtcore.world.nodes.Socket(made, self._output(source, link.from_socket))

    def _link(self, node, socket):
        """The link into ``socket`` as Cycles follows it, through reroutes."""
        link = input_link(node, socket)
        for _ in range(64):
            if link is None or link.from_node.type != "REROUTE":
                return link
            link = input_link(link.from_node, 0)
        return None

    def _output(self, source, socket) -> str:
        name = socket.name
        if source.type == "TEX_COORD" and name not in rtcore.world.nodes.TextureCoordinate.OUTPUTS:
            self.note(source, f"output {name} is not read: Generated (the direction) used")
            return "Generated"
        if source.type == "LIGHT_PATH" and name != "Is Camera Ray":
            self.note(source, f"output {name} is not read: Is Camera Ray used")
            return "Is Camera Ray"
        return name

    def _node(self, node):
        if node.name not in self.made:
            self.made[node.name] = getattr(self, "_" + node.type.lower())(node)
        return self.made[node.name]

    # -- one method per node type -------------------------------------------------------------

    def _background(self, node):
        return rtcore.world.nodes.Background(self.value(node, "Color"), self.value(node, "Strength"))

    _emission = _background

    def _add_shader(self, node):
        return rtcore.world.nodes.AddShader(self.shader(node, 0), self.shader(node, 1))

    def _mix_shader(self, node):
        return rtcore.world.nodes.MixShader(self.value(node, "Fac"), self.shader(node, 1), self.shader(node, 2))

    def _tex_coord(self, node):
        return rtcore.world.nodes.TextureCoordinate()

    def _light_path(self, node):
        return rtcore.world.nodes.LightPath()

    def _mapping(self, node):
        matrix, translate, normalize = mapping_matrix(node, self)
        return rtcore.world.nodes.Mapping(self.value(node, "Vector") if _linked(self, node, "Vector") else None,
                                          matrix, translate, normalize)

    def _tex_environment(self, node):
        texture = environment_texture(node, self.world, self.report, with_mapping=False)
        texture.vector = self.value(node, "Vector") if _linked(self, node, "Vector") else None
        return texture

    def _tex_sky(self, node):
        """The Sky Texture of the file's Blender: 4.x offers Preetham, Hosek / Wilkie and Nishita;
        5.x Single and Multiple Scattering (a 4.x file's Nishita opens as Single Scattering, its
        Dust as Aerosol), Preetham and Hosek / Wilkie."""
        vector = self.value(node, "Vector") if _linked(self, node, "Vector") else None
        if node.sky_type == "PREETHAM":
            return rtcore.world.PreethamSky(tuple(node.sun_direction), float(node.turbidity), vector)
        if node.sky_type == "HOSEK_WILKIE":
            return rtcore.world.HosekWilkieSky(tuple(node.sun_direction), float(node.turbidity),
                                               float(node.ground_albedo), vector)
        if node.sky_type not in SKY_MODELS:
            self.note(node, f"sky type {node.sky_type} is not computed by rtcore: black used")
            return rtcore.world.nodes.MixColor("MIX", 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        dust = getattr(node, "dust_density", None)
        dust = getattr(node, "aerosol_density", 1.0) if dust is None else dust
        return rtcore.world.SkyTexture(
            sun_elevation=float(node.sun_elevation), sun_rotation=float(node.sun_rotation),
            sun_size=float(node.sun_size), sun_intensity=float(node.sun_intensity), sun_disc=bool(node.sun_disc),
            altitude=float(node.altitude), air_density=float(node.air_density), dust_density=float(dust),
            ozone_density=float(node.ozone_density), vector=vector,
            layout="BLENDER4" if node.sky_type == "NISHITA" else "BLENDER5",
            scattering="MULTIPLE" if node.sky_type == "MULTIPLE_SCATTERING" else "SINGLE")

    def _tex_gradient(self, node):
        return rtcore.world.nodes.GradientTexture(
            node.gradient_type, self.value(node, "Vector") if _linked(self, node, "Vector") else None)

    def _tex_checker(self, node):
        return rtcore.world.nodes.CheckerTexture(self.value(node, "Vector") if _linked(self, node, "Vector") else None,
                                                 self.value(node, "Color1"), self.value(node, "Color2"),
                                                 self.value(node, "Scale"))

    def _valtorgb(self, node):
        ramp = node.color_ramp
        interpolation = ramp.interpolation
        if interpolation not in rtcore.world.nodes.RAMP_INTERPOLATIONS:
            self.note(node, f"interpolation {interpolation} read as Linear")
            interpolation = "LINEAR"
        if ramp.color_mode != "RGB":
            self.note(node, f"colour mode {ramp.color_mode} read as RGB")
        return rtcore.world.nodes.ColorRamp([e.position for e in ramp.elements],
                                            [tuple(e.color) for e in ramp.elements], interpolation,
                                            self.value(node, "Fac"))

    def _mix(self, node):
        data_type = node.data_type
        if data_type not in ("RGBA", "FLOAT", "VECTOR"):
            self.note(node, f"data type {data_type} is not read: mixed as a colour")
            data_type = "RGBA"
        if data_type == "VECTOR" and getattr(node, "factor_mode", "UNIFORM") != "UNIFORM":
            self.note(node, "a non-uniform factor is read as its mean")
        inputs = [s for s in node.inputs if s.enabled]
        fac, a, b = (list(node.inputs).index(s) for s in inputs[:3])
        return self._blend(node, node.blend_type if data_type == "RGBA" else "MIX", fac, a, b,
                           bool(getattr(node, "clamp_factor", True)), bool(getattr(node, "clamp_result", False)),
                           data_type)

    def _mix_rgb(self, node):
        return self._blend(node, node.blend_type, "Fac", "Color1", "Color2", True, bool(node.use_clamp), "RGBA")

    def _blend(self, node, blend_type, fac, a, b, clamp_factor, clamp_result, data_type):
        if blend_type not in rtcore.world.nodes.BLENDS:
            self.note(node, f"blend type {blend_type} is not read: Mix used")
            blend_type = "MIX"
        return rtcore.world.nodes.MixColor(blend_type, self.value(node, fac), self.value(node, a),
                                           self.value(node, b), clamp_factor, clamp_result, data_type)


def _socket(node, socket):
    return node.inputs[socket] if isinstance(socket, int) else node.inputs[socket]


def _linked(reader, node, socket) -> bool:
    return reader._link(node, socket) is not None


def _constant(socket):
    """A socket's own value: a number, or its first three components."""
    value = getattr(socket, "default_value", 0.0)
    try:
        return tuple(float(v) for v in value[:3])
    except TypeError:
        return float(value)


def mapping_matrix(node, reader=None) -> tuple[np.ndarray, bool, bool]:
    """``(matrix (4, 4), translate, normalize)`` of a Mapping node of its type as Cycles applies
    it (``kernel/svm/mapping_util.h``): Point ``T·R·S``, Texture its inverse, Vector ``R·S``
    without translation, Normal ``R·S⁻¹`` normalised. A linked Location, Rotation or Scale is
    noted (by ``reader``) and its own value used."""
    from mathutils import Euler, Matrix

    for k in ("Location", "Rotation", "Scale"):
        if k in node.inputs and node.inputs[k].is_linked and reader is not None:
            reader.note(node, f"its linked {k} is not read: its own value used")
    get = lambda k: node.inputs[k].default_value if k in node.inputs else (0.0, 0.0, 0.0)  # noqa: E731
    location, rotation = get("Location"), get("Rotation")
    scale = node.inputs["Scale"].default_value if "Scale" in node.inputs else (1.0, 1.0, 1.0)
    R = Euler(rotation, "XYZ").to_matrix().to_4x4()
    S = Matrix.Diagonal((*scale, 1.0))
    kind = node.vector_type
    if kind == "TEXTURE":
        return np.linalg.inv(np.array(Matrix.Translation(location) @ R @ S, dtype=np.float64)), True, False
    if kind == "VECTOR":
        return np.array(R @ S, dtype=np.float64), False, False
    if kind == "NORMAL":
        inverse_scale = np.diag([1.0 / s if s != 0 else 0.0 for s in scale] + [1.0])
        return np.array(R, dtype=np.float64) @ inverse_scale, False, True
    return np.array(Matrix.Translation(location) @ R @ S, dtype=np.float64), True, False


def environment_texture(node, world, report: ExportReport, with_mapping: bool = True):
    """An Environment Texture node (its image, projection, interpolation) fed by the default
    direction or a Mapping node of it (``with_mapping``; else the graph reader feeds its vector),
    as Cycles samples it; a missing image renders magenta (and a report line), as Blender's."""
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
    mapping = _mapping(node, label, report) if with_mapping else np.eye(4)
    return rtcore.world.EnvironmentTexture(texture, node.projection, mapping)


def _mapping(node, label, report):
    """(4, 4) the point transform of a Mapping node (type Point) between the direction and ``node``."""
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
