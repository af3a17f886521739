"""The colour and number nodes between a texture and a shader's input, as Cycles' SVM evaluates them.

A shader input (:mod:`rtcore.materials`) may be the result of a small graph of value nodes:
a Mix (Blender's Mix node and the legacy MixRGB, every blend of Cycles' ``svm_mix`` except
the four HSV ones: ``kernel/svm/color_util.h``), Math (``kernel/svm/math_util.h``), Invert,
Gamma, Bright/Contrast, RGB to BW, Separate and Combine RGB, Clamp, Map Range (linear) and
Color Ramp. Each node gives its natural width (a colour (N, 3) or a number (N, 1)); the
reader of an input converts as Cycles does (a colour into a number: its luminance; a number
into a colour: grey). :func:`evaluate` is the one place they are computed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: The blends of Cycles' ``svm_mix`` rtcore computes (Blender's ``blend_type`` names)
BLENDS = ("MIX", "ADD", "MULTIPLY", "SUBTRACT", "SCREEN", "DIVIDE", "DIFFERENCE", "EXCLUSION", "DARKEN",
          "LIGHTEN", "OVERLAY", "DODGE", "BURN", "SOFT_LIGHT", "LINEAR_LIGHT")


@dataclass(frozen=True)
class MixColor:
    """Mix (colour) of ``a`` and ``b`` by ``factor``: ``blend`` one of :data:`BLENDS`; the
    factor clamped to [0, 1] with ``clamp_factor``, the result with ``clamp_result``."""

    blend: str
    factor: object
    a: object
    b: object
    clamp_factor: bool = True
    clamp_result: bool = False


@dataclass(frozen=True)
class MixFloat:
    """Mix (float or vector): ``a + factor (b − a)``, of width ``width`` (1 or 3)."""

    factor: object
    a: object
    b: object
    clamp_factor: bool = True
    width: int = 1


#: The Math node's operations rtcore computes, with their number of inputs
MATH = {"ADD": 2, "SUBTRACT": 2, "MULTIPLY": 2, "DIVIDE": 2, "MULTIPLY_ADD": 3, "POWER": 2, "MINIMUM": 2,
        "MAXIMUM": 2, "ABSOLUTE": 1, "SQRT": 1, "INVERSE_SQRT": 1, "LESS_THAN": 2, "GREATER_THAN": 2,
        "ROUND": 1, "FLOOR": 1, "CEIL": 1, "FRACT": 1, "TRUNC": 1, "MODULO": 2, "FLOORED_MODULO": 2,
        "SINE": 1, "COSINE": 1, "SIGN": 1, "EXPONENT": 1, "LOGARITHM": 2, "SNAP": 2, "WRAP": 3, "PINGPONG": 2,
        "COMPARE": 3, "SMOOTH_MIN": 3, "SMOOTH_MAX": 3, "TANGENT": 1, "ARCSINE": 1, "ARCCOSINE": 1,
        "ARCTANGENT": 1, "ARCTAN2": 2, "SINH": 1, "COSH": 1, "TANH": 1, "RADIANS": 1, "DEGREES": 1}


@dataclass(frozen=True)
class Math:
    """Math node: ``operation`` (:data:`MATH`) of ``a``, ``b``, ``c``; ``clamp``: to [0, 1]."""

    operation: str
    a: object
    b: object
    c: object
    clamp: bool = False


@dataclass(frozen=True)
class Invert:
    factor: object
    color: object


@dataclass(frozen=True)
class Gamma:
    color: object
    gamma: object


@dataclass(frozen=True)
class BrightContrast:
    color: object
    bright: object
    contrast: object


@dataclass(frozen=True)
class ToBW:
    """RGB to BW: the colour's luminance."""

    color: object


@dataclass(frozen=True)
class Separate:
    """Separate RGB (or Color in RGB mode): channel ``channel`` (0, 1, 2) of the colour."""

    color: object
    channel: int


@dataclass(frozen=True)
class Combine:
    """Combine RGB (or Color in RGB mode; Combine XYZ): a colour of three numbers."""

    r: object
    g: object
    b: object


@dataclass(frozen=True)
class Clamp:
    """Clamp: ``MINMAX`` (``min(max(v, lo), hi)``) or ``RANGE`` (the bounds in either order)."""

    value: object
    lo: object
    hi: object
    kind: str = "MINMAX"


@dataclass(frozen=True)
class MapRange:
    """Map Range (float): ``value`` from [from_lo, from_hi] to [to_lo, to_hi], ``interpolation`` one of
    :data:`MAP_RANGE_TYPES` (``steps`` the Stepped one's input; None: 4, Blender's default)."""

    value: object
    from_lo: object
    from_hi: object
    to_lo: object
    to_hi: object
    clamp: bool = True
    interpolation: str = "LINEAR"
    steps: object = None


#: The Map Range node's interpolations (Blender's ``interpolation_type``)
MAP_RANGE_TYPES = ("LINEAR", "STEPPED", "SMOOTHSTEP", "SMOOTHERSTEP")


@dataclass(frozen=True)
class ColorRamp:
    """Color Ramp: ``positions`` (K,) and ``colors`` (K, 4) of its stops, ``interpolation``
    ``LINEAR``, ``CONSTANT`` or ``EASE``; ``output`` ``Color`` or ``Alpha``."""

    factor: object
    positions: tuple
    colors: tuple
    interpolation: str = "LINEAR"
    output: str = "Color"


#: The Vector Math node's operations rtcore computes: those whose result is a number (its Value
#: output; the others' is a vector)
VECTOR_MATH_VALUES = ("DOT_PRODUCT", "DISTANCE", "LENGTH")
VECTOR_MATH = ("ADD", "SUBTRACT", "MULTIPLY", "DIVIDE", "MULTIPLY_ADD", "CROSS_PRODUCT", "PROJECT", "REFLECT",
               "REFRACT", "FACEFORWARD", "SCALE", "NORMALIZE", "ABSOLUTE", "MINIMUM", "MAXIMUM", "FLOOR", "CEIL",
               "FRACTION", "MODULO", "WRAP", "SNAP", "SINE", "COSINE", "TANGENT") + VECTOR_MATH_VALUES


@dataclass(frozen=True)
class VectorMath:
    """Vector Math node: ``operation`` (:data:`VECTOR_MATH`) of vectors ``a``, ``b``, ``c`` and the
    number ``scale``; ``output`` ``Vector`` or ``Value`` (Cycles' ``svm_vector_math``: the output an
    operation does not make is 0)."""

    operation: str
    a: object
    b: object
    c: object
    scale: object
    output: str = "Vector"


@dataclass(frozen=True)
class Average:
    """A vector read as a number, as Cycles converts a vector socket into a float one: the mean of
    its three components (a colour's is its luminance, :func:`rtcore.materials.value`)."""

    vector: object


#: Fresnel and Layer Weight outputs (``kind`` of :class:`Facing`)
FACINGS = ("FRESNEL", "LAYER_FRESNEL", "LAYER_FACING")


@dataclass(frozen=True)
class Facing:
    """The Fresnel node (``FRESNEL``: ``value`` its IOR) and the Layer Weight node's Fresnel and
    Facing outputs (``value`` its Blend), of ``normal`` seen from ``incoming`` (vectors) on a face
    ``backfacing`` (a number): Cycles' ``svm_node_fresnel`` and ``svm_node_layer_weight``."""

    kind: str
    value: object
    normal: object
    incoming: object
    backfacing: object


@dataclass(frozen=True)
class Checker:
    """Checker Texture of the vector ``vector`` times ``scale``: ``color1`` where the cell indices'
    parities say so, else ``color2`` (Cycles' ``svm_checker``); ``output`` ``Color`` or ``Fac``."""

    vector: object
    color1: object
    color2: object
    scale: object
    output: str = "Color"


def checker(p: NDArray) -> NDArray:
    """(N, 1) Cycles' ``svm_checker`` of points ``p`` (N, 3): 1 or 0 by the parities of the cells."""
    cell = np.abs(np.floor((p + 0.000001) * 0.999999).astype(np.int64)) % 2
    return ((cell[:, 0] == cell[:, 1]) == cell[:, 2]).astype(np.float64)[:, None]


#: The Mapping node's types (Blender's ``vector_type``)
MAPPINGS = ("POINT", "TEXTURE", "VECTOR", "NORMAL")


@dataclass(frozen=True)
class Mapping:
    """Mapping node of the vector ``vector``: ``kind`` one of :data:`MAPPINGS`, ``placement`` its
    constant ``(location, rotation, scale)`` (:func:`map_points`); ``location``, ``rotation``,
    ``scale``, where given, value graphs read per hit instead (linked inputs)."""

    kind: str
    vector: object
    placement: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    location: object = None
    rotation: object = None
    scale: object = None


def mapped(mapping: tuple, uv: NDArray) -> NDArray:
    """(N, 2) texture coordinates ``uv`` (N, 2), as the point ``(u, v, 0)``, through a Mapping node
    ``(type, location (3,), rotation (3,) Euler XYZ, scale (3,))`` (:func:`map_points`)."""
    point = np.concatenate((uv, np.zeros((len(uv), 1))), axis=1)
    return map_points(*mapping, point)[:, :2]


def euler_matrices(rotation, n: int) -> NDArray:
    """(n, 3, 3) Cycles' ``euler_to_transform`` (Rz · Ry · Rx) of Euler angles ``rotation`` (3,) or (n, 3)."""
    x, y, z = np.asarray(rotation, dtype=np.float64).T
    cx, cy, cz, sx, sy, sz = np.cos(x), np.cos(y), np.cos(z), np.sin(x), np.sin(y), np.sin(z)
    R = np.array([[cy * cz, sy * sx * cz - cx * sz, sy * cx * cz + sx * sz],
                  [cy * sz, sy * sx * sz + cx * cz, sy * cx * sz - sx * cz],
                  [-sy, cy * sx, cy * cx]])
    return np.broadcast_to(np.moveaxis(R, (0, 1), (-2, -1)), (n, 3, 3))  # (a row's matrix each)


def map_points(kind: str, location, rotation, scale, point: NDArray) -> NDArray:
    """(N, 3) vectors ``point`` (N, 3) through a Mapping node: Cycles' ``svm_mapping``
    (``kernel/svm/mapping_util.h``; the rotation :func:`euler_matrices`). ``location``, ``rotation``
    and ``scale`` are (3,) or, per point, (N, 3)."""
    R = euler_matrices(rotation, len(point))
    turn = lambda v: np.einsum("nij,nj->ni", R, v)  # noqa: E731 (R v)
    back = lambda v: np.einsum("nji,nj->ni", R, v)  # noqa: E731 (Rᵀ v)
    scale, location = np.asarray(scale, dtype=np.float64), np.asarray(location, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        safe = lambda a, b: np.where(b != 0, a / np.where(b != 0, b, 1.0), 0.0)  # noqa: E731 (safe_divide)
        if kind == "POINT":
            out = turn(point * scale) + location
        elif kind == "TEXTURE":
            out = safe(back(point - location), scale)
        elif kind == "VECTOR":
            out = turn(point * scale)
        else:
            out = turn(safe(point, scale))
            out = out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)
    return out


#: The Vector Rotate node's types (Blender's ``rotation_type``)
VECTOR_ROTATIONS = ("AXIS_ANGLE", "X_AXIS", "Y_AXIS", "Z_AXIS", "EULER_XYZ")


@dataclass(frozen=True)
class VectorRotate:
    """Vector Rotate node: ``vector`` turned about ``center``, ``kind`` one of :data:`VECTOR_ROTATIONS`
    (by ``angle`` about ``axis`` or a fixed axis, or by the Euler ``rotation``), the other way round
    if ``invert`` (:func:`vector_rotate`)."""

    kind: str
    vector: object
    center: object
    axis: object
    angle: object
    rotation: object
    invert: bool = False


def vector_rotate(kind: str, invert: bool, vector: NDArray, center: NDArray, axis: NDArray, angle: NDArray,
                  rotation: NDArray) -> NDArray:
    """(N, 3) Cycles' ``svm_node_vector_rotate`` of vectors (N, 3): Rodrigues' rotation about a unit
    axis (an axis of length 0 leaves the vector as it is), or the Euler matrix (its transpose if
    ``invert``); ``angle`` (N,)."""
    p = vector - center
    if kind == "EULER_XYZ":
        R = euler_matrices(rotation, len(p))
        return np.einsum("nji,nj->ni" if invert else "nij,nj->ni", R, p) + center
    fixed = {"X_AXIS": (1.0, 0.0, 0.0), "Y_AXIS": (0.0, 1.0, 0.0), "Z_AXIS": (0.0, 0.0, 1.0)}
    axis = np.broadcast_to(np.asarray(fixed.get(kind, axis), dtype=np.float64), p.shape)
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    k = axis / np.where(length != 0.0, length, 1.0)
    theta = (-angle if invert else angle)[:, None]
    cos, sin = np.cos(theta), np.sin(theta)
    turned = p * cos + np.cross(k, p) * sin + k * np.sum(k * p, axis=1, keepdims=True) * (1.0 - cos)
    return np.where(length != 0.0, turned + center, vector)


@dataclass(frozen=True)
class HueSaturation:
    """Hue/Saturation/Value: the colour's hue shifted by ``hue − 0.5``, saturation and value scaled,
    mixed with the colour by ``factor`` (Cycles' ``svm_node_hsv``)."""

    hue: object
    saturation: object
    value: object
    factor: object
    color: object


@dataclass(frozen=True)
class RGBCurves:
    """RGB Curves: ``table`` (256, 3) the curves as Cycles bakes them (each channel's curve of the
    combined one, over ``[min_x, max_x]``), read per channel, linear beyond the ends with
    ``extrapolate``; mixed with the colour by ``factor`` (Cycles' ``svm_node_curves``)."""

    factor: object
    color: object
    table: tuple = ()
    min_x: float = 0.0
    max_x: float = 1.0
    extrapolate: bool = False


#: Every value node type of this module.
NODE_TYPES = (MixColor, MixFloat, Math, Invert, Gamma, BrightContrast, ToBW, Separate, Combine, Clamp, MapRange,
              ColorRamp, VectorMath, Average, Facing, Mapping, Checker, HueSaturation, RGBCurves, VectorRotate)

#: Their fields that are settings, not inputs.
SETTINGS = ("blend", "clamp_factor", "clamp_result", "width", "operation", "clamp", "channel", "kind",
            "positions", "colors", "interpolation", "output", "placement", "table", "min_x", "max_x", "extrapolate",
            "space", "uv_map", "invert")

#: Rec.709 luminance weights of a colour read as a number (Cycles' ``linear_rgb_to_gray``)
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def evaluate(node, read) -> NDArray:
    """(N, 3) or (N, 1) the node's value at the hits; ``read(input, width)`` gives an input's
    (N, width) value (:func:`rtcore.materials.value`)."""
    if isinstance(node, MixColor):
        t = read(node.factor, 1)
        t = np.clip(t, 0.0, 1.0) if node.clamp_factor else t
        out = mix(node.blend, t, read(node.a, 3), read(node.b, 3))
        return np.clip(out, 0.0, 1.0) if node.clamp_result else out
    if isinstance(node, MixFloat):
        t = read(node.factor, 1)
        t = np.clip(t, 0.0, 1.0) if node.clamp_factor else t
        a = read(node.a, node.width)
        return a + t * (read(node.b, node.width) - a)
    if isinstance(node, Math):
        out = math(node.operation, read(node.a, 1), read(node.b, 1), read(node.c, 1))
        return np.clip(out, 0.0, 1.0) if node.clamp else out
    if isinstance(node, Invert):
        color = read(node.color, 3)
        return color + read(node.factor, 1) * (1.0 - 2.0 * color)
    if isinstance(node, Gamma):
        # Cycles' svm_node_gamma: only positive channels are raised
        color, gamma = read(node.color, 3), read(node.gamma, 1)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            return np.where(color > 0, np.power(np.maximum(color, 1e-300), gamma), color)
    if isinstance(node, BrightContrast):
        contrast = read(node.contrast, 1)
        return np.maximum((1.0 + contrast) * read(node.color, 3) + read(node.bright, 1) - 0.5 * contrast, 0.0)
    if isinstance(node, ToBW):
        return read(node.color, 3) @ LUMINANCE[:, None]
    if isinstance(node, Separate):
        return read(node.color, 3)[:, node.channel:node.channel + 1]
    if isinstance(node, Combine):
        return np.concatenate((read(node.r, 1), read(node.g, 1), read(node.b, 1)), axis=1)
    if isinstance(node, Clamp):
        lo, hi = read(node.lo, 1), read(node.hi, 1)
        if node.kind == "RANGE":
            lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        return np.minimum(np.maximum(read(node.value, 1), lo), hi)
    if isinstance(node, MapRange):
        return _map_range(node, read)
    if isinstance(node, ColorRamp):
        return _ramp(node, read(node.factor, 1)[:, 0])
    if isinstance(node, VectorMath):
        return vector_math(node.operation, read(node.a, 3), read(node.b, 3), read(node.c, 3), read(node.scale, 1),
                           node.output)
    if isinstance(node, Checker):
        f = checker(read(node.vector, 3) * read(node.scale, 1))
        return f if node.output == "Fac" else np.where(f == 1.0, read(node.color1, 3), read(node.color2, 3))
    if isinstance(node, Mapping):
        placement = [p if graph is None else read(graph, 3)
                     for p, graph in zip(node.placement, (node.location, node.rotation, node.scale))]
        return map_points(node.kind, *placement, read(node.vector, 3))
    if isinstance(node, VectorRotate):
        return vector_rotate(node.kind, node.invert, read(node.vector, 3), read(node.center, 3), read(node.axis, 3),
                             read(node.angle, 1)[:, 0], read(node.rotation, 3))
    if isinstance(node, HueSaturation):
        return hue_saturation(read(node.color, 3), read(node.hue, 1), read(node.saturation, 1), read(node.value, 1),
                              read(node.factor, 1))
    if isinstance(node, RGBCurves):
        return rgb_curves(node, read(node.color, 3), read(node.factor, 1))
    if isinstance(node, Average):
        return read(node.vector, 3).mean(axis=1, keepdims=True)
    if isinstance(node, Facing):
        return facing(node.kind, read(node.value, 1)[:, 0], read(node.normal, 3), read(node.incoming, 3),
                      read(node.backfacing, 1)[:, 0] > 0.5)[:, None]
    raise TypeError(f"material input: unsupported node {type(node).__name__}")


def rgb_to_hsv(rgb: NDArray) -> NDArray:
    """(N, 3) Cycles' ``rgb_to_hsv`` of colours (N, 3) (``util/color.h``)."""
    cmax, cmin = rgb.max(axis=1), rgb.min(axis=1)
    delta = cmax - cmin
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(cmax != 0.0, delta / np.where(cmax != 0.0, cmax, 1.0), 0.0)
        c = (cmax[:, None] - rgb) / np.where(delta != 0.0, delta, 1.0)[:, None]
    r, g = rgb[:, 0] == cmax, rgb[:, 1] == cmax
    h = np.where(r, c[:, 2] - c[:, 1], np.where(g, 2.0 + c[:, 0] - c[:, 2], 4.0 + c[:, 1] - c[:, 0])) / 6.0
    h = np.where(h < 0.0, h + 1.0, h)
    return np.stack([np.where(s != 0.0, h, 0.0), s, cmax], axis=1)


def hsv_to_rgb(hsv: NDArray) -> NDArray:
    """(N, 3) Cycles' ``hsv_to_rgb`` of (hue, saturation, value) (N, 3)."""
    h, s, v = hsv[:, 0], hsv[:, 1], hsv[:, 2]
    h = np.where(h == 1.0, 0.0, h) * 6.0
    i = np.floor(h)
    f = h - i
    p, q, t = v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f))
    sextants = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)]
    rgb = np.stack(sextants[5], axis=1)
    for k in range(4, -1, -1):  # Cycles' if-chain: i == 0 .. 4, else the last
        rgb = np.where((i == k)[:, None], np.stack(sextants[k], axis=1), rgb)
    return np.where((s != 0.0)[:, None], rgb, np.stack([v, v, v], axis=1))


def hue_saturation(color: NDArray, hue: NDArray, saturation: NDArray, value: NDArray, factor: NDArray) -> NDArray:
    """(N, 3) Cycles' ``svm_node_hsv``: colours (N, 3), the other inputs (N, 1)."""
    hsv = rgb_to_hsv(color)
    shifted = hsv[:, :1] + hue + 0.5
    hsv = np.concatenate((shifted - np.floor(shifted), np.clip(hsv[:, 1:2] * saturation, 0.0, 1.0),
                          hsv[:, 2:3] * value), axis=1)
    out = factor * hsv_to_rgb(hsv) + (1.0 - factor) * color
    return np.maximum(out, 0.0)


def rgb_curves(node: RGBCurves, color: NDArray, factor: NDArray) -> NDArray:
    """(N, 3) Cycles' ``svm_node_curves`` of colours (N, 3): each channel looked up in its column of
    the baked table (``rgb_ramp_lookup`` interpolating, extrapolating with ``node.extrapolate``)."""
    table = np.asarray(node.table, dtype=np.float64).reshape(-1, 3)
    size = len(table)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = (color - node.min_x) / (node.max_x - node.min_x)
    out = np.empty_like(color)
    for ch in range(3):
        f, column = rel[:, ch], table[:, ch]
        x = np.clip(np.nan_to_num(f, nan=0.0), 0.0, 1.0) * (size - 1)
        i = np.clip(x.astype(np.int64), 0, size - 1)
        t = x - i
        inside = np.where(t > 0.0, (1.0 - t) * column[i] + t * column[np.minimum(i + 1, size - 1)], column[i])
        if node.extrapolate:
            below = column[0] + (column[0] - column[1]) * (-f) * (size - 1)
            above = column[-1] + (column[-1] - column[-2]) * (f - 1.0) * (size - 1)
            inside = np.where(f < 0.0, below, np.where(f > 1.0, above, inside))
        out[:, ch] = inside
    return (1.0 - factor) * color + factor * out


def mix(blend: str, t: NDArray, c1: NDArray, c2: NDArray) -> NDArray:
    """Cycles' ``svm_mix`` of colours ``c1``, ``c2`` (N, 3) by ``t`` (N, 1)."""
    tm = 1.0 - t
    if blend == "MIX":
        return c1 + t * (c2 - c1)
    if blend in ("ADD", "MULTIPLY", "SUBTRACT", "DIFFERENCE", "DARKEN", "LIGHTEN", "EXCLUSION"):
        target = {"ADD": lambda: c1 + c2, "MULTIPLY": lambda: c1 * c2, "SUBTRACT": lambda: c1 - c2,
                  "DIFFERENCE": lambda: np.abs(c1 - c2), "DARKEN": lambda: np.minimum(c1, c2),
                  "LIGHTEN": lambda: np.maximum(c1, c2), "EXCLUSION": lambda: c1 + c2 - 2.0 * c1 * c2}[blend]()
        out = c1 + t * (target - c1)
        return np.maximum(out, 0.0) if blend == "EXCLUSION" else out
    if blend == "SCREEN":
        return 1.0 - (tm + t * (1.0 - c2)) * (1.0 - c1)
    if blend == "OVERLAY":
        return np.where(c1 < 0.5, c1 * (tm + 2.0 * t * c2), 1.0 - (tm + 2.0 * t * (1.0 - c2)) * (1.0 - c1))
    if blend == "DIVIDE":
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(c2 != 0, tm * c1 + t * c1 / np.where(c2 != 0, c2, 1.0), c1)
    if blend == "DODGE":
        below = 1.0 - t * c2
        with np.errstate(divide="ignore", invalid="ignore"):
            dodged = np.where(below <= 0, 1.0, np.minimum(c1 / np.where(below > 0, below, 1.0), 1.0))
        return np.where(c1 != 0, dodged, c1)
    if blend == "BURN":
        below = tm + t * c2
        with np.errstate(divide="ignore", invalid="ignore"):
            burnt = np.clip(1.0 - (1.0 - c1) / np.where(below > 0, below, 1.0), 0.0, 1.0)
        return np.where(below <= 0, 0.0, burnt)
    if blend == "SOFT_LIGHT":
        screen = 1.0 - (1.0 - c2) * (1.0 - c1)
        return tm * c1 + t * ((1.0 - c1) * c2 * c1 + c1 * screen)
    if blend == "LINEAR_LIGHT":
        return c1 + t * (2.0 * c2 - 1.0)
    raise ValueError(f"Mix: blend {blend!r} is not computed (expected one of {', '.join(BLENDS)})")


def math(op: str, a: NDArray, b: NDArray, c: NDArray) -> NDArray:
    """Cycles' ``svm_math`` of (N, 1) numbers (the safe variants: a division by 0 gives 0)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        nonzero_b = np.where(b != 0, b, 1.0)
        table = {
            "ADD": lambda: a + b, "SUBTRACT": lambda: a - b, "MULTIPLY": lambda: a * b,
            "DIVIDE": lambda: np.where(b != 0, a / nonzero_b, 0.0), "MULTIPLY_ADD": lambda: a * b + c,
            "POWER": lambda: _safe_power(a, b), "MINIMUM": lambda: np.minimum(a, b),
            "MAXIMUM": lambda: np.maximum(a, b), "ABSOLUTE": lambda: np.abs(a),
            "SQRT": lambda: np.where(a > 0, np.sqrt(np.maximum(a, 0.0)), 0.0),
            "INVERSE_SQRT": lambda: np.where(a > 0, 1.0 / np.sqrt(np.where(a > 0, a, 1.0)), 0.0),
            "LESS_THAN": lambda: (a < b).astype(np.float64), "GREATER_THAN": lambda: (a > b).astype(np.float64),
            "ROUND": lambda: np.floor(a + 0.5), "FLOOR": lambda: np.floor(a), "CEIL": lambda: np.ceil(a),
            "FRACT": lambda: a - np.floor(a), "TRUNC": lambda: np.trunc(a),
            "MODULO": lambda: np.where(b != 0, np.fmod(a, nonzero_b), 0.0),
            "FLOORED_MODULO": lambda: np.where(b != 0, a - np.floor(a / nonzero_b) * b, 0.0),
            "SINE": lambda: np.sin(a), "COSINE": lambda: np.cos(a), "SIGN": lambda: np.sign(a),
            "EXPONENT": lambda: np.exp(a),
            "LOGARITHM": lambda: np.where((a > 0) & (b > 0) & (b != 1), np.log(np.maximum(a, 1e-300))
                                          / np.log(np.where((b > 0) & (b != 1), b, 2.0)), 0.0),
            "SNAP": lambda: np.where(b != 0, np.floor(a / nonzero_b) * b, 0.0),
            "WRAP": lambda: _wrap(a, b, c),
            "PINGPONG": lambda: np.where(b != 0, np.abs(_fract((a - b) / (2.0 * nonzero_b)) * 2.0 * b - b), 0.0),
            "COMPARE": lambda: (np.abs(a - b) <= np.maximum(c, 1e-5)).astype(np.float64),
            "SMOOTH_MIN": lambda: _smooth_min(a, b, c), "SMOOTH_MAX": lambda: -_smooth_min(-a, -b, c),
            "TANGENT": lambda: np.tan(a), "ARCSINE": lambda: np.arcsin(np.clip(a, -1.0, 1.0)),
            "ARCCOSINE": lambda: np.arccos(np.clip(a, -1.0, 1.0)), "ARCTANGENT": lambda: np.arctan(a),
            "ARCTAN2": lambda: np.arctan2(a, b), "SINH": lambda: np.sinh(a), "COSH": lambda: np.cosh(a),
            "TANH": lambda: np.tanh(a), "RADIANS": lambda: np.radians(a), "DEGREES": lambda: np.degrees(a),
        }
        if op not in table:
            raise ValueError(f"Math: operation {op!r} is not computed (expected one of {', '.join(MATH)})")
        return table[op]()


def _dot(a: NDArray, b: NDArray) -> NDArray:
    return np.einsum("ij,ij->i", a, b)[:, None]


def _safe_normalize(a: NDArray) -> NDArray:
    length = np.sqrt(_dot(a, a))
    return np.where(length > 0, a / np.where(length > 0, length, 1.0), 0.0)


def vector_math(op: str, a: NDArray, b: NDArray, c: NDArray, scale: NDArray, output: str = "Vector") -> NDArray:
    """Cycles' ``svm_vector_math`` of (N, 3) vectors and the (N, 1) ``scale``: the (N, 3) ``Vector``
    or the (N, 1) ``Value`` output (0 for the one the operation does not make)."""
    if op in VECTOR_MATH_VALUES:
        number = {"DOT_PRODUCT": lambda: _dot(a, b), "DISTANCE": lambda: np.sqrt(_dot(a - b, a - b)),
                  "LENGTH": lambda: np.sqrt(_dot(a, a))}[op]()
        return number if output == "Value" else np.zeros_like(a)
    if output == "Value":
        return np.zeros((len(a), 1))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        safe = lambda x, y: np.where(y != 0, x / np.where(y != 0, y, 1.0), 0.0)  # noqa: E731 (safe_divide)
        table = {
            "ADD": lambda: a + b, "SUBTRACT": lambda: a - b, "MULTIPLY": lambda: a * b, "DIVIDE": lambda: safe(a, b),
            "MULTIPLY_ADD": lambda: a * b + c, "CROSS_PRODUCT": lambda: np.cross(a, b),
            "PROJECT": lambda: np.where(_dot(b, b) > 0, b * safe(_dot(a, b), _dot(b, b)), 0.0),
            "REFLECT": lambda: a - 2.0 * _dot(_safe_normalize(b), a) * _safe_normalize(b),
            "REFRACT": lambda: _refract(a, _safe_normalize(b), scale),
            "FACEFORWARD": lambda: np.where(_dot(c, b) < 0, a, -a), "SCALE": lambda: a * scale,
            "NORMALIZE": lambda: _safe_normalize(a), "ABSOLUTE": lambda: np.abs(a),
            "MINIMUM": lambda: np.minimum(a, b), "MAXIMUM": lambda: np.maximum(a, b), "FLOOR": lambda: np.floor(a),
            "CEIL": lambda: np.ceil(a), "FRACTION": lambda: a - np.floor(a),
            "MODULO": lambda: np.where(b != 0, np.fmod(a, np.where(b != 0, b, 1.0)), 0.0),
            "WRAP": lambda: _wrap(a, b, c), "SNAP": lambda: np.floor(safe(a, b)) * b, "SINE": lambda: np.sin(a),
            "COSINE": lambda: np.cos(a), "TANGENT": lambda: np.tan(a),
        }
        if op not in table:
            raise ValueError(f"Vector Math: operation {op!r} is not computed (expected one of {', '.join(VECTOR_MATH)})")
        return table[op]()


def _refract(incident: NDArray, normal: NDArray, eta: NDArray) -> NDArray:
    """Cycles' ``refract`` (0 on total internal reflection)."""
    d = _dot(normal, incident)
    k = 1.0 - eta * eta * (1.0 - d * d)
    return np.where(k < 0, 0.0, eta * incident - (eta * d + np.sqrt(np.maximum(k, 0.0))) * normal)


def _wrap(value: NDArray, hi: NDArray, lo: NDArray) -> NDArray:
    """Cycles' ``wrapf`` per component: ``value`` into [lo, hi) (``lo`` where the range is empty)."""
    span = hi - lo
    return np.where(span != 0, value - span * np.floor((value - lo) / np.where(span != 0, span, 1.0)), lo)


def fresnel_dielectric_cos(cosi: NDArray, eta: NDArray) -> NDArray:
    """Cycles' ``fresnel_dielectric_cos``: the unpolarised dielectric Fresnel reflectance (1 on total
    internal reflection) at cosine ``cosi`` for relative IOR ``eta``."""
    c = np.abs(cosi)
    g = eta * eta - 1.0 + c * c
    root = np.sqrt(np.maximum(g, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        A = (root - c) / (root + c)
        B = (c * (root + c) - 1.0) / (c * (root - c) + 1.0)
    return np.where(g > 0, 0.5 * A * A * (1.0 + B * B), 1.0)


def facing(kind: str, value: NDArray, normal: NDArray, incoming: NDArray, backfacing: NDArray) -> NDArray:
    """(N,) a :class:`Facing` output: ``value`` (N,) the IOR or the Blend, ``normal`` and
    ``incoming`` (N, 3), ``backfacing`` (N,) bool."""
    cosi = _dot(incoming, normal)[:, 0]
    if kind == "FRESNEL":
        eta = np.maximum(value, 1e-5)
        return fresnel_dielectric_cos(cosi, np.where(backfacing, 1.0 / eta, eta))
    if kind == "LAYER_FRESNEL":
        eta = np.maximum(1.0 - value, 1e-5)
        return fresnel_dielectric_cos(cosi, np.where(backfacing, eta, 1.0 / eta))
    if kind != "LAYER_FACING":
        raise ValueError(f"Facing: kind {kind!r}: expected one of {', '.join(FACINGS)}")
    f = np.abs(cosi)
    blend = np.clip(value, 0.0, 1.0 - 1e-5)
    blend = np.where(blend < 0.5, 2.0 * blend, 0.5 / (1.0 - blend))
    return 1.0 - np.where(value != 0.5, np.power(f, blend), f)


def _fract(x):
    return x - np.floor(x)


def _smooth_min(a, b, c):
    """Cycles' ``smoothminf``: the minimum rounded over a width ``c`` (the plain minimum for c = 0)."""
    h = np.maximum(c - np.abs(a - b), 0.0) / np.where(c != 0, c, 1.0)
    return np.where(c != 0, np.minimum(a, b) - h * h * h * c * (1.0 / 6.0), np.minimum(a, b))


def _safe_power(a, b):
    """Cycles' ``safe_powf``: 0 for a negative base with a fractional exponent."""
    integral = b == np.floor(b)
    out = np.power(np.abs(a), b) * np.where((a < 0) & integral & (np.mod(b, 2) == 1), -1.0, 1.0)
    return np.where((a < 0) & ~integral, 0.0, out)


def _smooth(lo: NDArray, hi: NDArray, x: NDArray, smoother: bool) -> NDArray:
    """Cycles' ``smoothstep`` (0 below ``lo``, 1 from ``hi``) or ``smootherstep`` (of the clamped
    safe-divided ratio) of ``x`` between ``lo`` < ``hi``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(hi != lo, (x - lo) / np.where(hi != lo, hi - lo, 1.0), 0.0)
    if smoother:
        t = np.clip(t, 0.0, 1.0)
        return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
    return np.where(x < lo, 0.0, np.where(x >= hi, 1.0, (3.0 - 2.0 * t) * t * t))


def _map_range(node: MapRange, read) -> NDArray:
    """Map Range: Cycles' ``svm_node_map_range`` (0 where the source range is empty), then its clamp
    to the target range (``MapRangeNode::expand``'s Clamp node)."""
    lo, hi, x = read(node.from_lo, 1), read(node.from_hi, 1), read(node.value, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = (x - lo) / np.where(hi != lo, hi - lo, 1.0)
    kind = node.interpolation
    if kind == "STEPPED":
        steps = read(node.steps, 1) if node.steps is not None else np.full_like(f, 4.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(steps > 0.0, np.floor(f * (steps + 1.0)) / np.where(steps > 0.0, steps, 1.0), 0.0)
    elif kind in ("SMOOTHSTEP", "SMOOTHERSTEP"):
        smoother = kind == "SMOOTHERSTEP"
        f = np.where(lo > hi, 1.0 - _smooth(hi, lo, x, smoother), _smooth(lo, hi, x, smoother))
    to_lo, to_hi = read(node.to_lo, 1), read(node.to_hi, 1)
    out = np.where(hi != lo, to_lo + f * (to_hi - to_lo), 0.0)
    if node.clamp:
        out = np.clip(out, np.minimum(to_lo, to_hi), np.maximum(to_lo, to_hi))
    return out


#: Cycles bakes a Color Ramp into a table of this many entries (``kernel/svm/ramp.h``)
RAMP_TABLE_SIZE = 256


def _ramp(node: ColorRamp, f: NDArray) -> NDArray:
    """A Color Ramp node at factors ``f`` (N,): its colour or its alpha (:func:`ramp_lookup`)."""
    rgba = ramp_lookup(ramp_table(node.positions, node.colors, node.interpolation), f, node.interpolation)
    return rgba[:, 3:4] if node.output == "Alpha" else rgba[:, :3]


def ramp_table(positions, colors, interpolation: str) -> NDArray:
    """(RAMP_TABLE_SIZE, 4) a Color Ramp as Cycles bakes it: the colour band of stops ``positions``
    (K,) ascending and ``colors`` (K, 4) (Blender's ``BKE_colorband_evaluate``) at
    :data:`RAMP_TABLE_SIZE` points of [0, 1]."""
    return band(positions, colors, interpolation, np.linspace(0.0, 1.0, RAMP_TABLE_SIZE))


def ramp_lookup(table: NDArray, f: NDArray, interpolation: str) -> NDArray:
    """(N, 4) Cycles' ``rgb_ramp_lookup`` of a baked ``table`` at factors ``f`` (N,): clamped to
    [0, 1], linear between entries (the entry below for CONSTANT)."""
    x = np.clip(f, 0.0, 1.0) * (RAMP_TABLE_SIZE - 1)
    i = np.clip(x.astype(np.int64), 0, RAMP_TABLE_SIZE - 1)
    t = (x - i)[:, None] if interpolation != "CONSTANT" else np.zeros((len(x), 1))
    return (1.0 - t) * table[i] + t * table[np.minimum(i + 1, RAMP_TABLE_SIZE - 1)]


def band(positions, colors, interpolation: str, f: NDArray) -> NDArray:
    """(M, 4) the colour band at ``f`` (M,) in [0, 1]: its stops interpolated."""
    positions = np.asarray(positions, dtype=np.float64)
    colors = np.asarray(colors, dtype=np.float64).reshape(-1, 4)
    k = np.clip(np.searchsorted(positions, f, side="right") - 1, 0, len(positions) - 1)
    k1 = np.minimum(k + 1, len(positions) - 1)
    span = positions[k1] - positions[k]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(span > 0, (f - positions[k]) / np.where(span > 0, span, 1.0), 0.0)
    s = np.clip(np.where(f < positions[0], 0.0, s), 0.0, 1.0)
    if interpolation == "CONSTANT":
        s = np.zeros_like(s)
    elif interpolation == "EASE":
        s = s * s * (3.0 - 2.0 * s)
    return colors[k] + s[:, None] * (colors[k1] - colors[k])
