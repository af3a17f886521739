"""Materials as small node graphs (what the add-on reads from Blender's shader nodes).

A graph is a tree of shader nodes (:class:`Principled`, :class:`Diffuse`,
:class:`Glossy`, :class:`Glass`, :class:`Transparent`, :class:`Emission`,
:class:`Mix`, :class:`Add`) whose inputs are values: a :class:`Constant`, an
:class:`Image` texture or a :class:`ColorAttribute` (vertex colours). A
:class:`rtcore.Material` with a ``shader`` uses it instead of its plain inputs.

:func:`evaluate` turns a graph into per-hit closure weights, a :class:`Surface`:
the diffuse albedo (what the DiffCol pass holds), the mirror colour, the
transmission weight, colour and IOR, the emission and the straight-through
(transparent) colour. Mixes blend the weights linearly with their factor, as
Cycles' closures do; Add sums them. Cycles' Principled BSDF gives
``diffuse = base · (1 − metallic) · (1 − transmission)`` (without the
dielectric specular layer over it, exact with Specular IOR Level 0),
``mirror = base · metallic`` and transmission ``(1 − metallic) · transmission``
of colour ``base``; roughness is ignored (Whitted).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .textures import ImageTexture

# -- values -------------------------------------------------------------------------------


@dataclass
class Constant:
    """A constant input: a float or an RGB(A) tuple."""

    value: object = 0.0


@dataclass
class Image:
    """An Image Texture node's ``Color`` (RGB) or ``Alpha`` output, at the hit's UV map."""

    texture: ImageTexture
    output: str = "Color"


@dataclass
class ColorAttribute:
    """A Color Attribute node's ``Color`` or ``Alpha``: the mesh's corner colours ``name``,
    interpolated with the hit's barycentrics."""

    name: str
    output: str = "Color"


# -- shaders ------------------------------------------------------------------------------


def _c(value):
    return field(default_factory=lambda: Constant(value))


@dataclass
class Principled:
    base_color: object = _c((0.8, 0.8, 0.8))
    metallic: object = _c(0.0)
    transmission: object = _c(0.0)
    ior: object = _c(1.45)
    emission: object = _c((0.0, 0.0, 0.0))
    emission_strength: object = _c(0.0)


@dataclass
class Diffuse:
    color: object = _c((0.8, 0.8, 0.8))


@dataclass
class Glossy:
    """Glossy or Metallic BSDF: a mirror of its colour (roughness ignored)."""

    color: object = _c((0.8, 0.8, 0.8))


@dataclass
class Glass:
    color: object = _c((1.0, 1.0, 1.0))
    ior: object = _c(1.45)


@dataclass
class Transparent:
    color: object = _c((1.0, 1.0, 1.0))


@dataclass
class Emission:
    color: object = _c((1.0, 1.0, 1.0))
    strength: object = _c(1.0)


@dataclass
class Mix:
    """Mix Shader: ``(1 − factor) · a + factor · b``."""

    factor: object
    a: object
    b: object


@dataclass
class Add:
    a: object
    b: object


# -- evaluation ---------------------------------------------------------------------------


@dataclass
class Surface:
    """Per-hit closure weights; every array has one row per hit."""

    diffuse: NDArray        # (N, 3) diffuse albedo
    mirror: NDArray         # (N, 3) perfect-mirror colour
    transmission: NDArray   # (N,) refraction weight (Fresnel splits it)
    tint: NDArray           # (N, 3) refraction colour
    ior: NDArray            # (N,)
    emission: NDArray       # (N, 3)
    transparent: NDArray    # (N, 3) colour passed straight through
    reflect_tint: NDArray = None  # (N, 3) colour of the transmission's Fresnel reflection (Glass: its colour)

    def __post_init__(self):
        if self.reflect_tint is None:
            self.reflect_tint = np.ones_like(self.tint)

    @classmethod
    def zeros(cls, n: int) -> "Surface":
        z3 = np.zeros((n, 3))
        return cls(z3, z3.copy(), np.zeros(n), np.ones((n, 3)), np.full(n, 1.45), z3.copy(), z3.copy())

    def scaled(self, f: NDArray) -> "Surface":
        f3 = f[:, None]
        return Surface(self.diffuse * f3, self.mirror * f3, self.transmission * f, self.tint, self.ior,
                       self.emission * f3, self.transparent * f3, self.reflect_tint)

    def plus(self, other: "Surface") -> "Surface":
        # Tint and IOR of the transmissions, weighted by them
        total = self.transmission + other.transmission
        with np.errstate(invalid="ignore", divide="ignore"):
            share = np.where(total > 0, self.transmission / total, 1.0)
        tint = self.tint * share[:, None] + other.tint * (1 - share)[:, None]
        reflect_tint = self.reflect_tint * share[:, None] + other.reflect_tint * (1 - share)[:, None]
        ior = self.ior * share + other.ior * (1 - share)
        return Surface(self.diffuse + other.diffuse, self.mirror + other.mirror, total, tint, ior,
                       self.emission + other.emission, self.transparent + other.transparent, reflect_tint)


@dataclass
class HitContext:
    """What graph inputs read at ``n`` hits: texture coordinates and corner attributes."""

    n: int
    uv: NDArray | None = None                   # (N, 2) of the hit's UV map
    attribute: object = None                    # name -> (N, 4) interpolated corner colours, or None


def value(node, ctx: HitContext, width: int) -> NDArray:
    """(N, width) an input's value at the hits (width 1 for scalars, 3 for colours)."""
    if isinstance(node, Constant):
        v = np.atleast_1d(np.asarray(node.value, dtype=np.float64))
        v = np.repeat(v[:1], width) if len(v) < width else v[:width]
        return np.broadcast_to(v, (ctx.n, width)).copy()
    if isinstance(node, Image):
        uv = ctx.uv if ctx.uv is not None else np.zeros((ctx.n, 2))
        rgba = node.texture.sample(uv)
    elif isinstance(node, ColorAttribute):
        rgba = ctx.attribute(node.name) if ctx.attribute is not None else None
        if rgba is None:
            rgba = np.zeros((ctx.n, 4))
    else:
        raise TypeError(f"material input: unsupported node {type(node).__name__}")
    if node.output == "Alpha":
        return np.repeat(rgba[:, 3:4], width, axis=1)
    rgb = rgba[:, :3]
    # A colour into a scalar input: Cycles' conversion is the colour's luminance (Rec.709 weights)
    return rgb if width == 3 else (0.2126 * rgb[:, :1] + 0.7152 * rgb[:, 1:2] + 0.0722 * rgb[:, 2:3])


def evaluate(shader, ctx: HitContext) -> Surface:
    """The :class:`Surface` of a shader graph at ``ctx.n`` hits."""
    n = ctx.n
    out = Surface.zeros(n)
    if isinstance(shader, Mix):
        f = np.clip(value(shader.factor, ctx, 1)[:, 0], 0.0, 1.0)
        return evaluate(shader.a, ctx).scaled(1 - f).plus(evaluate(shader.b, ctx).scaled(f))
    if isinstance(shader, Add):
        return evaluate(shader.a, ctx).plus(evaluate(shader.b, ctx))
    if isinstance(shader, Principled):
        base = value(shader.base_color, ctx, 3)
        m = np.clip(value(shader.metallic, ctx, 1)[:, 0], 0, 1)
        t = np.clip(value(shader.transmission, ctx, 1)[:, 0], 0, 1)
        out.diffuse = base * ((1 - m) * (1 - t))[:, None]
        out.mirror = base * m[:, None]
        out.transmission, out.tint = (1 - m) * t, base
        out.ior = value(shader.ior, ctx, 1)[:, 0]
        out.emission = value(shader.emission, ctx, 3) * value(shader.emission_strength, ctx, 1)
    elif isinstance(shader, Diffuse):
        out.diffuse = value(shader.color, ctx, 3)
    elif isinstance(shader, Glossy):
        out.mirror = value(shader.color, ctx, 3)
    elif isinstance(shader, Glass):
        out.transmission, out.tint = np.ones(n), value(shader.color, ctx, 3)
        out.reflect_tint = out.tint  # Cycles tints a Glass BSDF's reflection too
        out.ior = value(shader.ior, ctx, 1)[:, 0]
    elif isinstance(shader, Transparent):
        out.transparent = value(shader.color, ctx, 3)
    elif isinstance(shader, Emission):
        out.emission = value(shader.color, ctx, 3) * value(shader.strength, ctx, 1)
    elif shader is not None:
        raise TypeError(f"material: unsupported shader node {type(shader).__name__}")
    return out


def plain(material, n: int) -> Surface:
    """The :class:`Surface` of a :class:`rtcore.Material`'s plain Principled inputs at ``n`` hits."""
    shader = Principled(Constant(tuple(material.base_color[:3])), Constant(material.metallic),
                        Constant(material.transmission), Constant(material.ior),
                        Constant(tuple(material.emission[:3])), Constant(material.emission_strength))
    return evaluate(shader, HitContext(n))
