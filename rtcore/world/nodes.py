"""Cycles' world nodes as a graph evaluated per ray direction (``kernel/svm/*.h``).

A world graph is a tree of the node classes below: its root is a shader (:class:`Background`,
:class:`AddShader`, :class:`MixShader`) whose :meth:`evaluate` gives the radiance (N, 3) seen
along the rays of a :class:`WorldRays`. A node's input is a number, a colour (3 numbers), or a
:class:`Socket`: another node's named output. Cycles' implicit conversions apply between sockets
(colour to number: the luminance of Rec.709 linear, ``kernel/svm/convert.h``; number to colour:
three times the number; vector to number: the mean of its components).

What a world shader sees of a ray (``kernel/geom/shader_data.h``, ``shader_setup_from_background``):
its position is its unit direction ``D`` and its normal ``−D``, so the Texture Coordinate node's
Generated, Object and Reflection outputs are ``D``, Normal is ``−D``; the Light Path node's
Is Camera Ray is 1 on camera rays (and on what they see through transparent surfaces) and 0 on
every ray that has scattered and on light sampling.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .. import material_nodes
from ..procedural import GRADIENTS, gradient
from ..material_nodes import LUMINANCE



@dataclass
class WorldRays:
    """What the world's nodes see of ``N`` rays.

    Attributes
    ----------
    D : (N, 3) float64
        Unit directions.
    camera : (N,) bool
        Camera rays (Light Path's Is Camera Ray).
    """

    D: NDArray
    camera: NDArray = None

    def __post_init__(self):
        self.D = np.asarray(self.D, dtype=np.float64).reshape(-1, 3)
        self.camera = np.zeros(len(self.D), bool) if self.camera is None else np.broadcast_to(
            np.asarray(self.camera, bool), (len(self.D),))
        self.cache: dict = {}

    def __len__(self) -> int:
        return len(self.D)


@dataclass
class Socket:
    """A node's output used as another's input."""

    node: object
    output: str = "Color"


def color(value, rays: WorldRays) -> NDArray:
    """(N, 3) an input read as a colour (a number: grey)."""
    v = _raw(value, rays)
    if v.ndim == 1:
        return np.repeat(v[:, None], 3, axis=1)
    return v[:, :3]


def number(value, rays: WorldRays) -> NDArray:
    """(N,) an input read as a number (a colour: its luminance; a vector: the mean of its components)."""
    v = _raw(value, rays)
    if v.ndim == 1:
        return v
    kind = getattr(getattr(value, "node", None), "OUTPUT_KINDS", {}).get(getattr(value, "output", None), "color")
    return v[:, :3].mean(axis=1) if kind == "vector" else v[:, :3] @ LUMINANCE


def vector(value, rays: WorldRays) -> NDArray:
    """(N, 3) an input read as a vector (None: the default coordinate, the direction)."""
    return rays.D if value is None else color(value, rays)


def _raw(value, rays: WorldRays) -> NDArray:
    """(N,) or (N, 3): a constant broadcast, or a socket's output (each node output once per rays)."""
    if isinstance(value, Socket):
        key = (id(value.node), value.output)
        if key not in rays.cache:
            rays.cache[key] = np.asarray(value.node.evaluate(rays, value.output), dtype=np.float64)
        return rays.cache[key]
    v = np.asarray(value, dtype=np.float64)
    if v.ndim == 0:
        return np.full(len(rays), float(v))
    return np.broadcast_to(v[:3], (len(rays), 3))


# -- shaders ----------------------------------------------------------------------------------


@dataclass
class Background:
    """Cycles' Background shader: ``color × strength`` (N, 3)."""

    color: object = (0.8, 0.8, 0.8)
    strength: object = 1.0
    SHADER = True

    def evaluate(self, rays: WorldRays, output: str = "Background") -> NDArray:
        return color(self.color, rays) * number(self.strength, rays)[:, None]


@dataclass
class AddShader:
    """The sum of two world shaders (None: black)."""

    a: object = None
    b: object = None
    SHADER = True

    def evaluate(self, rays: WorldRays, output: str = "Shader") -> NDArray:
        return shader_radiance(self.a, rays) + shader_radiance(self.b, rays)


@dataclass
class MixShader:
    """``(1 − fac)·a + fac·b`` of two world shaders, ``fac`` clamped to [0, 1] (``svm_node_mix_closure``)."""

    fac: object = 0.5
    a: object = None
    b: object = None
    SHADER = True

    def evaluate(self, rays: WorldRays, output: str = "Shader") -> NDArray:
        t = np.clip(number(self.fac, rays), 0.0, 1.0)[:, None]
        return (1.0 - t) * shader_radiance(self.a, rays) + t * shader_radiance(self.b, rays)


def shader_radiance(shader, rays: WorldRays) -> NDArray:
    """(N, 3) a shader's radiance (None: black)."""
    return np.zeros((len(rays), 3)) if shader is None else shader.evaluate(rays)


def as_shader(world):
    """The world's graph as one shader: its ``texture`` if that is a shader, else a
    :class:`Background` of its texture's colour (or its colour) and its strength."""
    texture = getattr(world, "texture", None)
    if getattr(texture, "SHADER", False):
        return texture
    source = tuple(world.color[:3]) if texture is None else Socket(texture, "Color")
    return Background(source, float(world.strength))



# -- inputs -----------------------------------------------------------------------------------


@dataclass
class TextureCoordinate:
    """The Texture Coordinate node on the world: Generated, Object, Reflection: ``D``; Normal: ``−D``."""

    OUTPUTS = ("Generated", "Object", "Reflection", "Normal")
    OUTPUT_KINDS = {name: "vector" for name in OUTPUTS}

    def evaluate(self, rays: WorldRays, output: str) -> NDArray:
        return -rays.D if output == "Normal" else rays.D


@dataclass
class LightPath:
    """The Light Path node's Is Camera Ray (1 on camera rays, else 0)."""

    OUTPUTS = ("Is Camera Ray",)

    def evaluate(self, rays: WorldRays, output: str = "Is Camera Ray") -> NDArray:
        return rays.camera.astype(np.float64)


@dataclass
class Mapping:
    """The Mapping node: ``matrix`` (4, 4) applied to the vector as a point (type POINT, TEXTURE:
    the inverse is given) or without its translation (VECTOR), or a NORMAL's normalised
    inverse transpose (the exporter builds ``matrix`` for the node's type)."""

    vector: object = None
    matrix: NDArray = field(default_factory=lambda: np.eye(4))
    translate: bool = True
    normalize: bool = False
    OUTPUT_KINDS = {"Vector": "vector"}

    def __post_init__(self):
        self.matrix = np.asarray(self.matrix, dtype=np.float64).reshape(4, 4)

    def evaluate(self, rays: WorldRays, output: str = "Vector") -> NDArray:
        co = vector(self.vector, rays) @ self.matrix[:3, :3].T
        if self.translate:
            co = co + self.matrix[:3, 3]
        if self.normalize:
            co = co / np.maximum(np.linalg.norm(co, axis=1, keepdims=True), 1e-300)
        return co


# -- colours ----------------------------------------------------------------------------------


@dataclass
class GradientTexture:
    """Cycles' Gradient Texture of a vector (None: the direction); ``Fac`` and ``Color`` clamped to [0, 1]."""

    gradient_type: str = "LINEAR"
    vector: object = None
    OUTPUT_KINDS = {"Fac": "number", "Color": "color"}

    def __post_init__(self):
        if self.gradient_type not in GRADIENTS:
            raise ValueError(f"gradient texture: type {self.gradient_type!r}: expected one of {', '.join(GRADIENTS)}")

    def evaluate(self, rays: WorldRays, output: str = "Fac") -> NDArray:
        f = gradient(vector(self.vector, rays), self.gradient_type)  # (the surfaces' own, Cycles' svm_gradient)
        return f if output == "Fac" else np.repeat(f[:, None], 3, axis=1)


@dataclass
class CheckerTexture:
    """Cycles' Checker Texture of a vector (None: the direction, the world's Generated) times ``scale``:
    ``color1`` on the even cells, ``color2`` on the odd (``Fac`` 1 and 0; the surfaces' own
    :func:`rtcore.material_nodes.checker`)."""

    vector: object = None
    color1: object = (0.8, 0.8, 0.8)
    color2: object = (0.2, 0.2, 0.2)
    scale: object = 5.0
    OUTPUT_KINDS = {"Color": "color", "Fac": "number", "Factor": "number"}  # (5.x names Fac "Factor")

    def evaluate(self, rays: WorldRays, output: str = "Color") -> NDArray:
        f = material_nodes.checker(vector(self.vector, rays) * number(self.scale, rays)[:, None])
        f = f.reshape(-1)
        return f if output in ("Fac", "Factor") else np.where((f == 1.0)[:, None], color(self.color1, rays), color(self.color2, rays))


#: The colour ramp's interpolations read exactly (B-spline and Cardinal are not)
RAMP_INTERPOLATIONS = ("LINEAR", "EASE", "CONSTANT")



@dataclass
class ColorRamp:
    """The Color Ramp node as Cycles evaluates it: Blender's colour band evaluated at
    :data:`rtcore.material_nodes.RAMP_TABLE_SIZE` points of [0, 1], then looked up linearly (CONSTANT: the nearest
    entry below) at the clamped factor (``kernel/svm/ramp.h``, ``rgb_ramp_lookup``).

    Attributes
    ----------
    positions : (K,) float
        The stops, ascending.
    colors : (K, 4) float
        Their RGBA.
    """

    positions: object = (0.0, 1.0)
    colors: object = ((0.0, 0.0, 0.0, 1.0), (1.0, 1.0, 1.0, 1.0))
    interpolation: str = "LINEAR"
    fac: object = 0.5
    OUTPUT_KINDS = {"Color": "color", "Alpha": "number"}

    def __post_init__(self):
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(-1)
        self.colors = np.asarray(self.colors, dtype=np.float64).reshape(len(self.positions), 4)
        if not len(self.positions):
            raise ValueError("color ramp: expected at least one stop")
        if self.interpolation not in RAMP_INTERPOLATIONS:
            raise ValueError(f"color ramp: interpolation {self.interpolation!r}: expected one of "
                             f"{', '.join(RAMP_INTERPOLATIONS)}")
        order = np.argsort(self.positions, kind="stable")
        self.positions, self.colors = self.positions[order], self.colors[order]
        self.table = material_nodes.ramp_table(self.positions, self.colors, self.interpolation)

    def band(self, t: NDArray) -> NDArray:
        """(M, 4) Blender's colour band at ``t`` (M,) (``BKE_colorband_evaluate``)."""
        return material_nodes.band(self.positions, self.colors, self.interpolation, t)

    def evaluate(self, rays: WorldRays, output: str = "Color") -> NDArray:
        rgba = material_nodes.ramp_lookup(self.table, number(self.fac, rays), self.interpolation)
        return rgba[:, 3] if output == "Alpha" else rgba[:, :3]


#: The Mix colour blend types read exactly (``kernel/svm/color_util.h``): the material nodes' own
BLENDS = material_nodes.BLENDS


@dataclass
class MixColor:
    """The Mix node (colour, or the older MixRGB): ``blend_type`` of ``a`` and ``b`` by ``fac``
    (clamped to [0, 1] when ``clamp_factor``), the result clamped to [0, 1] when ``clamp_result``.
    ``data_type`` FLOAT or VECTOR mixes linearly (numbers: their ``Result`` is a number)."""

    blend_type: str = "MIX"
    fac: object = 0.5
    a: object = (0.5, 0.5, 0.5)
    b: object = (0.5, 0.5, 0.5)
    clamp_factor: bool = True
    clamp_result: bool = False
    data_type: str = "RGBA"
    OUTPUT_KINDS = {"Result": "color", "Color": "color"}

    def __post_init__(self):
        if self.blend_type not in BLENDS:
            raise ValueError(f"mix: blend type {self.blend_type!r}: expected one of {', '.join(BLENDS)}")
        if self.data_type not in ("RGBA", "FLOAT", "VECTOR"):
            raise ValueError(f"mix: data type {self.data_type!r}: expected RGBA, FLOAT or VECTOR")
        if self.data_type == "VECTOR":
            self.OUTPUT_KINDS = {"Result": "vector"}

    def evaluate(self, rays: WorldRays, output: str = "Result") -> NDArray:
        t = number(self.fac, rays)
        if self.clamp_factor:
            t = np.clip(t, 0.0, 1.0)
        if self.data_type == "FLOAT":
            a, b = number(self.a, rays), number(self.b, rays)
            return (1.0 - t) * a + t * b
        a, b, t = color(self.a, rays), color(self.b, rays), t[:, None]
        out = material_nodes.mix(self.blend_type, t, a, b) if self.data_type == "RGBA" else (1.0 - t) * a + t * b
        return np.clip(out, 0.0, 1.0) if self.clamp_result and self.data_type == "RGBA" else out


def walk(node):
    """Every node of a graph below (and including) ``node``, each once, depth first."""
    import dataclasses

    seen, stack = set(), [node]
    while stack:
        n = stack.pop()
        if isinstance(n, Socket):
            n = n.node
        if n is None or id(n) in seen or not dataclasses.is_dataclass(n):
            continue
        seen.add(id(n))
        yield n
        stack.extend(getattr(n, fd.name) for fd in dataclasses.fields(n))
