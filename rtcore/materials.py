"""Materials: shader node graphs, and the surface they make at a set of hits.

A material is a graph (``Scene.materials`` maps a name to one): a tree of
frozen (immutable: to change a material, give its name a new graph)
shader nodes (:class:`Principled`, :class:`Diffuse`, :class:`Glossy`,
:class:`Glass`, :class:`Transparent`, :class:`Emission`, :class:`Mix`,
:class:`Add`) whose inputs are values: a :class:`Constant`, an :class:`Image`
texture or a :class:`ColorAttribute` (a mesh's corner colours). A plain
material is a Principled of constants (:func:`Material`).

:func:`evaluate` turns a graph into a :class:`Surface` at N hits: the closure
weights the Whitted model reads (the diffuse albedo, which the DiffCol pass
holds, the mirror colour, the transmission weight, colour and IOR, the emission
and the straight-through colour) and the closure parameters a BSDF reads
(roughness, metallic, specular, coat, sheen, alpha). Mixes blend the weights
linearly with their factor, as Cycles' closures do; Add sums them. Cycles'
Principled BSDF gives ``diffuse = base · (1 − metallic) · (1 − transmission)``
(without the dielectric specular layer over it, exact with Specular IOR Level
0), ``mirror = base · metallic`` and transmission ``(1 − metallic) ·
transmission`` of colour ``base``; roughness is ignored (Whitted).
:func:`rtcore.shade.surfaces` is the one caller every mode and pass goes
through. A BSDF's ``normal`` (None: the shading normal) is a value graph, usually a
:class:`~rtcore.normal_map.NormalMap` or :class:`~rtcore.normal_map.Bump`; :func:`shading_normal`
averages the BSDFs' normals at hits (:func:`rtcore.shade.material_normals`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import NDArray

from . import material_nodes, normal_map, procedural
from .normal_map import Bump, NormalMap
from .textures import ImageTexture

# -- values -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Constant:
    """A constant input: a float or an RGB(A) tuple."""

    value: object = 0.0


@dataclass(frozen=True)
class Image:
    """An Image Texture node's ``Color`` (RGB) or ``Alpha`` output, at the hit's UV map.
    ``alpha_linked``: whether the node's Alpha output is used at all (Cycles then divides
    the colour by the alpha; else its Color is premultiplied: :mod:`rtcore.textures`)."""

    texture: ImageTexture
    output: str = "Color"
    alpha_linked: bool = True
    #: a Mapping node of the UV map (:func:`rtcore.material_nodes.mapped`): ``(type, location,
    #: rotation, scale)``, or None
    mapping: tuple | None = None
    #: the node's Vector input, a value graph whose x and y are the texture coordinates (a
    #: :class:`UVMap`, through Mapping, Vector Math, Separate/Combine XYZ ...), or None: the UV map
    vector: object = None


@dataclass(frozen=True)
class UVMap:
    """A UV map's coordinates ``(u, v, 0)`` at the hit (a Texture Coordinate node's UV, a UV Map
    node): the map ``name``, or the mesh's default (render) one for an empty name."""

    name: str = ""


@dataclass(frozen=True)
class ColorAttribute:
    """A Color Attribute node's ``Color`` or ``Alpha`` (an Attribute node's also ``Fac``, the
    average of the colour): the mesh's corner colours ``name``, interpolated with the hit's
    barycentrics (0 where the mesh has no such attribute, as Cycles)."""

    name: str
    output: str = "Color"


#: The Geometry node's outputs rtcore reads (:class:`Geometry`)
GEOMETRY_OUTPUTS = ("Normal", "True Normal", "Incoming", "Backfacing")


@dataclass(frozen=True)
class Geometry:
    """A Geometry node's output at the hit, as Cycles' ``ShaderData`` holds it: ``Normal`` (the
    shading normal) and ``True Normal`` (the geometric one), both turned to the side the ray
    comes from, ``Incoming`` (towards the viewer, ``sd->wi``) and ``Backfacing`` (1 on a back face)."""

    output: str = "Normal"


#: The Light Path node's outputs and their values on a camera ray's first hit (Cycles' passes are
#: written there): ``Ray Length`` is the hit's distance (:attr:`HitContext.ray_length`)
LIGHT_PATH_CAMERA = {"Is Camera Ray": 1.0, "Is Shadow Ray": 0.0, "Is Diffuse Ray": 0.0, "Is Glossy Ray": 0.0,
                     "Is Singular Ray": 0.0, "Is Reflection Ray": 0.0, "Is Transmission Ray": 0.0,
                     "Is Volume Scatter Ray": 0.0, "Ray Depth": 0.0, "Diffuse Depth": 0.0, "Glossy Depth": 0.0,
                     "Transparent Depth": 0.0, "Transmission Depth": 0.0, "Portal Depth": 0.0}


@dataclass(frozen=True)
class LightPath:
    """A Light Path node's output at the hit: the ray's kind and depths where the context gives
    them (:attr:`HitContext.light_path`: path mode's later bounces), else a camera ray's first hit
    (the data passes, Whitted's surfaces), the values of :data:`LIGHT_PATH_CAMERA`; and ``Ray
    Length`` the hit's distance (0 where the context does not give it)."""

    output: str = "Is Camera Ray"


# -- shaders ------------------------------------------------------------------------------


def _c(value):
    return field(default_factory=lambda: Constant(value))


#: Blender's default IOR of the Principled and Glass BSDFs (4.0 to 5.x; 3.x had 1.45; measured
#: bpy 4.5.18 and 5.3.1). The Refraction BSDF's stays 1.45 (not read by rtcore).
DEFAULT_IOR = 1.5


@dataclass(frozen=True)
class Principled:
    """Principled BSDF: every input Blender's (defaults Blender's 4.x/5.x), those the Whitted
    model does not use yet kept for a BSDF that does (:class:`Surface`). The one owner of
    the node's inputs and their defaults: :class:`rtcore.bsdf.PrincipledInputs` takes them
    from here (their widths: :data:`PRINCIPLED_WIDTHS`)."""

    base_color: object = _c((0.8, 0.8, 0.8))
    metallic: object = _c(0.0)
    roughness: object = _c(0.5)
    transmission: object = _c(0.0)
    ior: object = _c(DEFAULT_IOR)
    emission: object = _c((1.0, 1.0, 1.0))  # Blender's Emission Color (times a Strength of 0)
    emission_strength: object = _c(0.0)
    alpha: object = _c(1.0)
    specular_ior_level: object = _c(0.5)
    specular_tint: object = _c((1.0, 1.0, 1.0))
    coat_weight: object = _c(0.0)
    coat_roughness: object = _c(0.03)
    coat_ior: object = _c(1.5)
    coat_tint: object = _c((1.0, 1.0, 1.0))
    sheen_weight: object = _c(0.0)
    sheen_roughness: object = _c(0.5)
    sheen_tint: object = _c((1.0, 1.0, 1.0))
    #: its Subsurface Weight: that share of the diffuse is Cycles' BSSRDF of the base colour clamped to
    #: 1, in DiffCol as the diffuse (shaded as a diffuse: the light under the surface is not traced)
    subsurface_weight: object = _c(0.0)
    #: the node's microfacet distribution, Blender's names: ``MULTI_GGX`` preserves energy, ``GGX`` not
    distribution: str = "MULTI_GGX"
    #: its Normal input (a value graph, e.g. a :class:`~rtcore.normal_map.NormalMap`), None: the shading normal
    normal: object = None
    #: its Coat Normal input (a value graph), None: the Normal input's normal (Cycles' default for it)
    coat_normal: object = None


def Material(base_color=(0.8, 0.8, 0.8), metallic=0.0, roughness=0.5, transmission=0.0, ior=DEFAULT_IOR,
             emission=(1.0, 1.0, 1.0), emission_strength=0.0, **inputs) -> Principled:
    """A plain material: a :class:`Principled` BSDF of constants (the graph every material is).

    Keyword arguments are the Principled's inputs (numbers or colours), e.g.
    ``Material(base_color=(0.8, 0.1, 0.1), metallic=1.0)``.
    """
    values = dict(base_color=tuple(base_color), metallic=metallic, roughness=roughness, transmission=transmission,
                  ior=ior, emission=tuple(emission), emission_strength=emission_strength, **inputs)
    known = {f.name for f in fields(Principled)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise TypeError(f"Material: unknown input {unknown[0]!r} (the Principled's are {', '.join(sorted(known))})")
    return Principled(**{k: v if isinstance(v, str) else Constant(tuple(v) if isinstance(v, (list, tuple)) else v)
                         for k, v in values.items()})


@dataclass(frozen=True)
class Diffuse:
    color: object = _c((0.8, 0.8, 0.8))
    roughness: object = _c(0.0)
    normal: object = None


#: The material of an object without one: Cycles' default surface, a grey Diffuse BSDF
#: (``ShaderManager::add_default``; a new Blender material is a Principled, no material is not)
DEFAULT_MATERIAL = Diffuse(Constant((0.8, 0.8, 0.8)))


@dataclass(frozen=True)
class Glossy:
    """Glossy or Metallic BSDF: a mirror of its colour (roughness kept for a BSDF, ignored by Whitted)."""

    color: object = _c((0.8, 0.8, 0.8))
    roughness: object = _c(0.5)
    distribution: str = "MULTI_GGX"
    normal: object = None


@dataclass(frozen=True)
class Glass:
    color: object = _c((1.0, 1.0, 1.0))
    ior: object = _c(DEFAULT_IOR)
    roughness: object = _c(0.0)
    distribution: str = "MULTI_GGX"
    normal: object = None


@dataclass(frozen=True)
class Transparent:
    color: object = _c((1.0, 1.0, 1.0))


@dataclass(frozen=True)
class Translucent:
    """Translucent BSDF: diffuse transmission of its colour (in Cycles' DiffCol)."""

    color: object = _c((0.8, 0.8, 0.8))
    normal: object = None


#: The Sheen BSDF node's distributions (Blender's names)
SHEEN_DISTRIBUTIONS = ("MICROFIBER", "ASHIKHMIN")


@dataclass(frozen=True)
class Sheen:
    """Sheen BSDF: ``MICROFIBER`` (a diffuse closure of its colour times its albedo, as the
    Principled's sheen) or ``ASHIKHMIN`` (Velvet: a glossy closure of its colour, albedo 1)."""

    color: object = _c((0.8, 0.8, 0.8))
    roughness: object = _c(0.5)
    distribution: str = "MICROFIBER"
    normal: object = None


@dataclass(frozen=True)
class Emission:
    color: object = _c((1.0, 1.0, 1.0))
    strength: object = _c(1.0)


@dataclass(frozen=True)
class Mix:
    """Mix Shader: ``(1 − factor) · a + factor · b``."""

    factor: object
    a: object
    b: object


@dataclass(frozen=True)
class Add:
    a: object
    b: object


@dataclass(frozen=True)
class Rows:
    """Values given per hit, (N, width): the inputs of many constant graphs at once
    (:func:`evaluate_constants`); not a node of a material."""

    rows: NDArray


#: The width of each Principled input (1: a number, 3: a colour).
PRINCIPLED_WIDTHS = {"base_color": 3, "metallic": 1, "roughness": 1, "transmission": 1, "ior": 1, "emission": 3,
                     "emission_strength": 1, "alpha": 1, "specular_ior_level": 1, "specular_tint": 3,
                     "coat_weight": 1, "coat_roughness": 1, "coat_ior": 1, "coat_tint": 3, "sheen_weight": 1,
                     "sheen_roughness": 1, "sheen_tint": 3, "subsurface_weight": 1}


#: Every shader node type (what a graph's root, and a Mix's or an Add's inputs, may be).
SHADER_TYPES = (Principled, Diffuse, Glossy, Glass, Transparent, Translucent, Sheen, Emission, Mix, Add)

#: Every value node type (what a shader's inputs may be; the colour and number nodes between:
#: :mod:`rtcore.material_nodes`).
VALUE_TYPES = ((Constant, Image, ColorAttribute, Geometry, LightPath, UVMap, procedural.TextureCoordinate,
                procedural.ObjectInfo, procedural.VectorTransform, NormalMap, Bump)
               + material_nodes.NODE_TYPES + procedural.NODE_TYPES)


def varies(shader) -> bool:
    """Whether a graph reads anything per hit (an image or a colour attribute), so that
    it must be evaluated at every hit rather than once per material."""
    stack = [shader]
    while stack:
        node = stack.pop()
        if node is None or isinstance(node, Constant) or not dataclasses.is_dataclass(node):
            continue
        if isinstance(node, (Image, ColorAttribute, Geometry, LightPath, UVMap, procedural.TextureCoordinate,
                             procedural.ObjectInfo, procedural.VectorTransform, NormalMap, Bump)):
            return True
        stack.extend(getattr(node, f.name) for f in fields(node)
                     if f.name not in material_nodes.SETTINGS + procedural.SETTINGS)
    return False


def may_be_transparent(shader) -> bool:
    """Whether a graph may let light straight through (a Transparent BSDF, or a Principled BSDF
    whose Alpha is not a constant 1): Cycles' ``SD_HAS_TRANSPARENT_SHADOW``, its shadow rays then
    pass the surface, dimmed by its transparency (:func:`rtcore.see_through.shadow_transmission`)."""
    stack = [shader]
    while stack:
        node = stack.pop()
        if node is None or isinstance(node, Constant) or not dataclasses.is_dataclass(node):
            continue
        if isinstance(node, Transparent):
            return True
        if isinstance(node, Principled) and not (isinstance(node.alpha, Constant) and node.alpha.value == 1.0):
            return True
        stack.extend(getattr(node, f.name) for f in fields(node)
                     if f.name not in material_nodes.SETTINGS + procedural.SETTINGS)
    return False


# -- evaluation ---------------------------------------------------------------------------

#: Surface fields that are closure weights: a Mix scales them, an Add sums them.
WEIGHTS = ("diffuse", "mirror", "transmission", "emission", "transparent", "base_color", "weight", "alpha")

#: Surface fields of the refraction (colour, IOR, its reflection's tint): blended by transmission weight.
REFRACTION = ("tint", "ior", "reflect_tint")

#: Surface fields that are closure parameters: blended by BSDF weight (a BSDF's inputs).
PARAMETERS = ("roughness", "metallic", "specular_ior_level", "specular_tint", "coat_weight",
              "coat_roughness", "coat_ior", "coat_tint", "sheen_weight", "sheen_roughness", "sheen_tint")

#: The value of every field where a hit has no closure (:meth:`Surface.zeros`): a colour or a number.
EMPTY = {"diffuse": (0.0,) * 3, "mirror": (0.0,) * 3, "transmission": 0.0, "emission": (0.0,) * 3,
         "transparent": (0.0,) * 3, "base_color": (0.0,) * 3, "weight": 0.0, "tint": (1.0,) * 3, "ior": DEFAULT_IOR,
         "reflect_tint": (1.0,) * 3, "roughness": 0.0, "metallic": 0.0, "alpha": 1.0, "specular_ior_level": 0.0,
         "specular_tint": (1.0,) * 3, "coat_weight": 0.0, "coat_roughness": 0.03, "coat_ior": 1.5,
         "coat_tint": (1.0,) * 3, "sheen_weight": 0.0, "sheen_roughness": 0.5, "sheen_tint": (1.0,) * 3}


@dataclass
class Surface:
    """What a surface is at N hits: its closures' weights and parameters, one row per hit.

    The Whitted model (:mod:`rtcore.shade`, :mod:`rtcore.forward`) reads the weights
    ``diffuse``, ``mirror``, ``transmission`` (with ``tint``, ``ior``,
    ``reflect_tint``), ``emission`` and ``transparent``; the headlight reads
    ``base_color``; the DiffCol pass ``diffuse``. The parameters (``roughness``,
    ``metallic``, ``specular_ior_level`` ...) are the Principled BSDF's inputs at
    the hits, for a BSDF that evaluates them (Whitted ignores them); ``alpha`` is
    the opacity the graph gives (the add-on cuts the transparent parts out of the
    geometry), ``normal`` the shading normal (set by :func:`rtcore.shade.surfaces`).
    """

    diffuse: NDArray                 # (N, 3) diffuse albedo (the DiffCol pass)
    mirror: NDArray                  # (N, 3) perfect-mirror colour
    transmission: NDArray            # (N,) refraction weight (Fresnel splits it)
    tint: NDArray                    # (N, 3) refraction colour
    ior: NDArray                     # (N,)
    emission: NDArray                # (N, 3) emitted radiance
    transparent: NDArray             # (N, 3) colour passed straight through
    reflect_tint: NDArray = None     # (N, 3) tint of the transmission's Fresnel reflection (Glass: its colour)
    base_color: NDArray = None       # (N, 3) the surface's colour (Principled's Base Color; what the headlight shows)
    weight: NDArray = None           # (N,) total BSDF weight (1 for one BSDF; Mix factors scale it; emission and
    #                                  transparency are no BSDF)
    roughness: NDArray = None        # (N,)
    metallic: NDArray = None         # (N,)
    alpha: NDArray = None            # (N,) opacity (a weight: a Transparent BSDF adds none; at most 1)
    specular_ior_level: NDArray = None  # (N,)
    specular_tint: NDArray = None    # (N, 3)
    coat_weight: NDArray = None      # (N,)
    coat_roughness: NDArray = None   # (N,)
    coat_ior: NDArray = None         # (N,)
    coat_tint: NDArray = None        # (N, 3)
    sheen_weight: NDArray = None     # (N,)
    sheen_roughness: NDArray = None  # (N,)
    sheen_tint: NDArray = None       # (N, 3)
    normal: NDArray = None           # (N, 3) shading normal, or None

    def __post_init__(self):
        n = len(self.transmission)
        for name in WEIGHTS + REFRACTION + PARAMETERS:
            if getattr(self, name) is None:
                setattr(self, name, _filled(EMPTY[name], n))

    @classmethod
    def zeros(cls, n: int) -> "Surface":
        """No closure at ``n`` hits (black, opaque)."""
        return cls(**{name: _filled(EMPTY[name], n) for name in ("diffuse", "mirror", "transmission", "tint", "ior",
                                                                 "emission", "transparent")})

    def __len__(self) -> int:
        return len(self.transmission)

    def scaled(self, f: NDArray) -> "Surface":
        """The closures' weights times ``f`` (N,), their parameters as they are."""
        out = dataclasses.replace(self)
        for name in WEIGHTS:
            value = getattr(self, name)
            setattr(out, name, value * (f[:, None] if value.ndim == 2 else f))
        return out

    def plus(self, other: "Surface") -> "Surface":
        """Both surfaces' closures: weights summed, parameters blended by weight."""
        out = dataclasses.replace(self)
        for name in WEIGHTS:
            setattr(out, name, getattr(self, name) + getattr(other, name))
        for names, a, b in ((REFRACTION, self.transmission, other.transmission), (PARAMETERS, self.weight, other.weight)):
            # Each side's share of the blended parameters, by its weight
            total = a + b
            with np.errstate(invalid="ignore", divide="ignore"):
                share = np.where(total > 0, a / total, 1.0)
            for name in names:
                x, y = getattr(self, name), getattr(other, name)
                s = share[:, None] if x.ndim == 2 else share
                setattr(out, name, x * s + y * (1 - s))
        return out

    def take(self, rows: NDArray) -> "Surface":
        """The surface at hits ``rows`` (an index or a bool array)."""
        return Surface(**{f.name: None if getattr(self, f.name) is None else getattr(self, f.name)[rows]
                          for f in fields(self)})

    def put(self, rows: NDArray, other: "Surface") -> None:
        """Write ``other`` (one row per entry of ``rows``) into hits ``rows``, in place."""
        for f in fields(self):
            if getattr(other, f.name) is not None and getattr(self, f.name) is not None:
                getattr(self, f.name)[rows] = getattr(other, f.name)


def _filled(value, n: int) -> NDArray:
    """(N,) or (N, 3) filled with a number or a colour."""
    return np.full(n if np.ndim(value) == 0 else (n, len(value)), value, dtype=np.float64)


@dataclass
class HitContext:
    """What graph inputs read at ``n`` hits: texture coordinates, corner attributes and how the
    hit is seen (:class:`Geometry`; without them a front face seen head-on along its normal)."""

    n: int
    uv: NDArray | None = None                   # (N, 2) of the hit's UV map
    attribute: object = None                    # name -> (N, 4) interpolated corner colours, or None
    uv_map: object = None                       # name -> (N, 2) of that UV map (None: only ``uv``)
    normal: NDArray | None = None               # (N, 3) shading normal on the viewer's side
    true_normal: NDArray | None = None          # (N, 3) geometric normal on the viewer's side
    incoming: NDArray | None = None             # (N, 3) unit direction towards the viewer
    backfacing: NDArray | None = None           # (N,) bool: a back face is hit
    ray_length: NDArray | None = None           # (N,) distance from the ray's origin to the hit
    light_path: dict | None = None              # Light Path output -> (N,) of the ray (None: a camera ray's)
    #: the hit in object space (N, 3), its Generated coordinates (N, 3) and the object's 4x4
    #: ``world_from_object`` (:class:`rtcore.procedural.TextureCoordinate`; None: not known)
    object_position: NDArray | None = None
    generated: NDArray | None = None
    world_from_object: NDArray | None = None
    #: the hit object's Object Info values: ``{"color": (4,), "random": float, "index": int}`` (None: defaults)
    object_info: dict | None = None
    #: UV map name -> ``(T, sign, n, to_world)`` of a tangent-space Normal Map (:mod:`rtcore.normal_map`), or None
    tangent_frame: object = None
    #: object-space normals (N, 3) -> unit world normals (the object's normal transform), or None: the identity
    to_world: object = None
    #: ``(du, dv)`` -> ``(context, offset)``: the context at the hits' barycentrics moved by ``(du, dv)``
    #: and the world offset (N, 3) of those points (a Bump's height differences), or None: no triangles
    moved: object = None

    def seen(self, normal: NDArray, true_normal: NDArray, incoming: NDArray, backfacing: NDArray,
             ray_length: NDArray | None = None, light_path: dict | None = None) -> "HitContext":
        """This context with how the hits are seen (each as in :class:`Geometry`), from how far
        and by what ray (``light_path``: :class:`LightPath` output names to (N,) values)."""
        return dataclasses.replace(self, normal=normal, true_normal=true_normal, incoming=incoming,
                                   backfacing=backfacing, ray_length=ray_length, light_path=light_path)

    def geometry(self, output: str) -> NDArray:
        """(N, 3) or (N, 1) a :class:`Geometry` output at the hits."""
        if output == "Backfacing":
            back = self.backfacing if self.backfacing is not None else np.zeros(self.n, bool)
            return np.asarray(back, dtype=np.float64).reshape(-1, 1)
        if output not in GEOMETRY_OUTPUTS:
            raise ValueError(f"Geometry: output {output!r} is not computed (expected one of "
                             f"{', '.join(GEOMETRY_OUTPUTS)})")
        found = {"Normal": self.normal, "True Normal": self.true_normal if self.true_normal is not None
                 else self.normal, "Incoming": self.incoming}[output]
        return np.tile([0.0, 0.0, 1.0], (self.n, 1)) if found is None else np.asarray(found, dtype=np.float64)


def value(node, ctx: HitContext, width: int) -> NDArray:
    """(N, width) an input's value at the hits (width 1 for scalars, 3 for colours)."""
    if isinstance(node, Constant):
        v = np.atleast_1d(np.asarray(node.value, dtype=np.float64))
        v = np.repeat(v[:1], width) if len(v) < width else v[:width]
        return np.broadcast_to(v, (ctx.n, width)).copy()
    if isinstance(node, Rows):
        return node.rows
    if isinstance(node, material_nodes.NODE_TYPES):
        v = material_nodes.evaluate(node, lambda source, w: value(source, ctx, w))
        return _width(v, width)
    if isinstance(node, procedural.NODE_TYPES):
        return _width(procedural.evaluate(node, lambda source, w: value(source, ctx, w)), width)
    if isinstance(node, procedural.TextureCoordinate):
        return _width(texture_coordinate(node, ctx), width)
    if isinstance(node, procedural.ObjectInfo):
        return _width(object_info(node.output, ctx), width)
    if isinstance(node, procedural.VectorTransform):
        M = ctx.world_from_object if ctx.world_from_object is not None else np.eye(4)
        return _width(procedural.vector_transform(node, value(node.vector, ctx, 3), M), width)
    if isinstance(node, NormalMap):
        return _width(normal_map.evaluate(node, ctx, lambda source, w: value(source, ctx, w)), width)
    if isinstance(node, Bump):
        return _width(normal_map.bump(node, ctx, lambda source, w: value(source, ctx, w),
                                      lambda at, source, w: value(source, at, w)), width)
    if isinstance(node, Geometry):
        return _width(ctx.geometry(node.output), width)
    if isinstance(node, LightPath):
        if node.output == "Ray Length":
            length = ctx.ray_length if ctx.ray_length is not None else np.zeros(ctx.n)
            return np.repeat(np.asarray(length, dtype=np.float64).reshape(-1, 1), width, axis=1)
        if node.output not in LIGHT_PATH_CAMERA:
            raise ValueError(f"Light Path: output {node.output!r} is not computed (expected one of "
                             f"{', '.join(LIGHT_PATH_CAMERA)}, Ray Length)")
        if ctx.light_path is not None and node.output in ctx.light_path:
            found = np.asarray(ctx.light_path[node.output], dtype=np.float64).reshape(-1, 1)
            return np.repeat(found, width, axis=1)
        return np.full((ctx.n, width), LIGHT_PATH_CAMERA[node.output])
    if isinstance(node, UVMap):
        uv = ctx.uv_map(node.name) if node.name and ctx.uv_map is not None else ctx.uv
        uv = uv if uv is not None else np.zeros((ctx.n, 2))
        return _width(np.concatenate((uv, np.zeros((ctx.n, 1))), axis=1), width)
    if isinstance(node, Image):
        uv = ctx.uv if ctx.uv is not None else np.zeros((ctx.n, 2))
        if node.vector is not None:
            uv = value(node.vector, ctx, 3)[:, :2]
        if node.mapping is not None:
            uv = material_nodes.mapped(node.mapping, uv)
        rgba = node.texture.sample(uv, unassociate=node.alpha_linked)
    elif isinstance(node, ColorAttribute):
        rgba = ctx.attribute(node.name) if ctx.attribute is not None else None
        if rgba is None:
            rgba = np.zeros((ctx.n, 4))
    else:
        raise TypeError(f"material input: unsupported node {type(node).__name__}")
    if node.output == "Alpha":
        return np.repeat(rgba[:, 3:4], width, axis=1)
    if node.output == "Fac":
        return np.repeat(rgba[:, :3].mean(axis=1, keepdims=True), width, axis=1)
    return _width(rgba[:, :3], width)


def texture_coordinate(node, ctx: HitContext) -> NDArray:
    """(N, 3) a :class:`rtcore.procedural.TextureCoordinate` output at the hits, as Cycles'
    ``svm_node_tex_coord``: Object is the object-space hit (through the node's object: the world
    hit in that object's space), Camera the world hit in the camera's space, Window its projection
    (:func:`rtcore.procedural.window`), Reflection the incoming direction mirrored about the
    shading normal, Normal the shading normal (on the viewer's side) by the transpose of
    ``world_from_object``, normalised, Position the world hit, Tangent the Geometry node's
    (:func:`rtcore.procedural.radial_tangent`). Unknown parts read 0."""
    zeros = np.zeros((ctx.n, 3))
    local = ctx.object_position if ctx.object_position is not None else zeros
    M = ctx.world_from_object if ctx.world_from_object is not None else np.eye(4)
    if node.output == "Generated":
        return ctx.generated if ctx.generated is not None else zeros
    # (M: one matrix, or one per hit: an instance array's rows')
    world = local @ M[:3, :3].T + M[:3, 3] if M.ndim == 2 else np.einsum("nij,nj->ni", M[:, :3, :3], local) + M[:, :3, 3]
    if node.output == "Position":
        return world
    if node.output in ("Object", "Camera", "Window"):
        if node.object_from_world is None:
            return local if node.output == "Object" else zeros
        T = np.asarray(node.object_from_world, dtype=np.float64)
        found = world @ T[:3, :3].T + T[:3, 3]
        return procedural.window(found, node.window) if node.output == "Window" else found
    if node.output == "Tangent":
        return procedural.radial_tangent(ctx.generated if ctx.generated is not None else zeros,
                                         ctx.geometry("Normal"), M)
    if node.output == "Reflection":  # −reflect(I, N) = 2 (N·I) N − I, I towards the viewer
        N, I = ctx.geometry("Normal"), ctx.geometry("Incoming")
        return 2.0 * np.einsum("ij,ij->i", N, I)[:, None] * N - I
    if node.output == "Normal":
        N = ctx.geometry("Normal") @ M[:3, :3] if M.ndim == 2 else np.einsum("nj,nji->ni", ctx.geometry("Normal"),
                                                                              M[:, :3, :3])
        return N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    raise ValueError(f"Texture Coordinate: output {node.output!r} is not computed (expected one of "
                     f"{', '.join(procedural.COORDINATES)})")


def object_info(output: str, ctx: HitContext) -> NDArray:
    """(N, 3) or (N, 1) an Object Info output at the hits (:class:`rtcore.procedural.ObjectInfo`); the
    values (and ``ctx.world_from_object``) one for all hits or one per hit (an instance array's rows)."""
    info = ctx.object_info or {}
    if output == "Location":
        M = ctx.world_from_object if ctx.world_from_object is not None else np.eye(4)
        return np.broadcast_to(M[..., :3, 3], (ctx.n, 3)).astype(np.float64)
    color = np.broadcast_to(np.asarray(info.get("color", (1.0, 1.0, 1.0, 1.0)), dtype=np.float64), (ctx.n, 4))
    found = {"Color": color[:, :3], "Alpha": color[:, 3:], "Object Index": np.full((ctx.n, 1), float(info.get("index", 0))),
             "Random": np.broadcast_to(np.asarray(info.get("random", 0.0), dtype=np.float64), (ctx.n,))[:, None]}
    if output not in found:
        raise ValueError(f"Object Info: output {output!r} is not computed (expected one of "
                         f"{', '.join(procedural.OBJECT_INFO)})")
    return np.array(found[output], dtype=np.float64)


def _width(v: NDArray, width: int) -> NDArray:
    """(N, width) of a colour (N, 3) or a number (N, 1) as Cycles converts between sockets: a colour
    into a number is its luminance (Rec.709 weights), a number into a colour is grey."""
    if v.shape[1] == width:
        return v
    if width == 3:
        return np.repeat(v[:, :1], 3, axis=1)
    return 0.2126 * v[:, :1] + 0.7152 * v[:, 1:2] + 0.0722 * v[:, 2:3]


def _scalar(node, ctx: HitContext) -> NDArray:
    return value(node, ctx, 1)[:, 0]


def evaluate(shader, ctx: HitContext) -> Surface:
    """The :class:`Surface` of a shader graph at ``ctx.n`` hits (``None``: no closure,
    black and opaque, as Cycles).

    The Principled rule (the one place it is written): ``diffuse = base · (1 −
    metallic) · (1 − transmission)``, ``mirror = base · metallic``, transmission
    ``(1 − metallic) · transmission`` of colour ``base``.
    """
    out = _closures(shader, ctx)
    out.alpha = np.minimum(out.alpha, 1.0)
    return out


def _closures(shader, ctx: HitContext) -> Surface:
    """:func:`evaluate` of one node and, recursively, what it mixes or adds."""
    if isinstance(shader, Mix):
        f = np.clip(_scalar(shader.factor, ctx), 0.0, 1.0)
        return _closures(shader.a, ctx).scaled(1 - f).plus(_closures(shader.b, ctx).scaled(f))
    if isinstance(shader, Add):
        return _closures(shader.a, ctx).plus(_closures(shader.b, ctx))
    out = Surface.zeros(ctx.n)
    if shader is None:
        return out
    out.weight = np.ones(ctx.n)
    if isinstance(shader, Principled):
        _principled(shader, ctx, out)
    elif isinstance(shader, Diffuse):
        out.diffuse = out.base_color = value(shader.color, ctx, 3)
        out.roughness = _scalar(shader.roughness, ctx)
    elif isinstance(shader, Glossy):
        out.mirror = out.base_color = value(shader.color, ctx, 3)
        out.roughness, out.metallic = _scalar(shader.roughness, ctx), np.ones(ctx.n)
    elif isinstance(shader, Glass):
        out.transmission, out.tint = np.ones(ctx.n), value(shader.color, ctx, 3)
        out.reflect_tint = out.base_color = out.tint  # Cycles tints a Glass BSDF's reflection too
        out.ior, out.roughness = _scalar(shader.ior, ctx), _scalar(shader.roughness, ctx)
    elif isinstance(shader, Transparent):
        out.transparent = value(shader.color, ctx, 3)
        out.alpha, out.weight = np.zeros(ctx.n), np.zeros(ctx.n)
    elif isinstance(shader, Translucent):  # Whitted: a diffuse of its colour
        out.diffuse = out.base_color = value(shader.color, ctx, 3)
    elif isinstance(shader, Sheen):  # Whitted: no lobe it traces (its colour for the headlight)
        out.base_color = value(shader.color, ctx, 3)
    elif isinstance(shader, Emission):
        out.emission = value(shader.color, ctx, 3) * value(shader.strength, ctx, 1)
        out.weight = np.zeros(ctx.n)
    else:
        raise TypeError(f"material: unsupported shader node {type(shader).__name__}")
    return out


def evaluate_constants(graphs: list) -> Surface:
    """The :class:`Surface` of constant graphs (no :func:`varies`), one row per graph: every
    Principled of constants at once (their inputs as :class:`Rows`: the same arithmetic, row by
    row, as :func:`evaluate` of each), the other graphs one by one."""
    out = Surface.zeros(len(graphs))
    plain = [i for i, g in enumerate(graphs) if isinstance(g, Principled)
             and all(isinstance(getattr(g, name), Constant) for name in PRINCIPLED_WIDTHS)]
    if plain:
        columns = {name: Rows(np.array([_constant_row(getattr(graphs[i], name).value, width) for i in plain]))
                   for name, width in PRINCIPLED_WIDTHS.items()}
        out.put(np.array(plain), evaluate(Principled(**columns), HitContext(len(plain))))
    for i in sorted(set(range(len(graphs))) - set(plain)):
        out.put(np.array([i]), evaluate(graphs[i], HitContext(1)))
    return out


def _constant_row(v, width: int) -> list[float]:
    """A constant's value as :func:`value` makes it: ``width`` numbers (a number repeated, a colour cut)."""
    v = [float(x) for x in v] if isinstance(v, (tuple, list, np.ndarray)) else [float(v)]
    return v[:1] * width if len(v) < width else v[:width]


def _principled(shader: Principled, ctx: HitContext, out: Surface) -> None:
    """The Principled BSDF's closures and parameters into ``out`` (in place)."""
    base = value(shader.base_color, ctx, 3)
    m = np.clip(_scalar(shader.metallic, ctx), 0, 1)
    t = np.clip(_scalar(shader.transmission, ctx), 0, 1)
    out.diffuse = base * ((1 - m) * (1 - t))[:, None]
    out.mirror = base * m[:, None]
    out.transmission, out.tint = (1 - m) * t, base
    out.ior = _scalar(shader.ior, ctx)
    out.emission = value(shader.emission, ctx, 3) * value(shader.emission_strength, ctx, 1)
    out.base_color, out.metallic = base, m
    out.alpha = np.clip(_scalar(shader.alpha, ctx), 0, 1)
    for name in ("roughness", "specular_ior_level", "coat_weight", "coat_roughness", "coat_ior", "sheen_weight",
                 "sheen_roughness"):
        setattr(out, name, _scalar(getattr(shader, name), ctx))
    for name in ("specular_tint", "coat_tint", "sheen_tint"):
        setattr(out, name, value(getattr(shader, name), ctx, 3))


#: The shader nodes with a Normal input (their ``normal`` field); the others (Emission, Transparent) have none
NORMAL_SHADERS = (Principled, Diffuse, Glossy, Glass, Translucent, Sheen)


def reads_normal(shader) -> bool:
    """Whether a BSDF of the graph has a Normal input (so its normal may differ from the shading normal)."""
    if isinstance(shader, (Mix, Add)):
        return reads_normal(shader.a) or reads_normal(shader.b)
    return isinstance(shader, NORMAL_SHADERS) and shader.normal is not None


def shading_normal(shader, ctx: HitContext) -> NDArray:
    """(N, 3) the unit normal the graph's closures shade with at ``ctx.n`` hits, on the viewer's side:
    each BSDF's Normal input (:func:`rtcore.normal_map.bsdf_normal`; none: ``ctx.normal``) averaged
    with its share of the Mix Shaders above it, as Cycles' ``surface_shader_average_normal`` averages
    its closures' normals (its Normal pass); ``ctx.normal`` where no BSDF is."""
    Ns = ctx.geometry("Normal")
    total = _normal_sum(shader, ctx, np.ones(ctx.n), Ns)
    length = np.sqrt(np.einsum("ij,ij->i", total, total))
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = total / length[:, None]
    return np.where((length > 1e-12)[:, None], unit, Ns)


def _normal_sum(shader, ctx: HitContext, share: NDArray, Ns: NDArray) -> NDArray:
    """(N, 3) the sum of the graph's BSDF normals, each times its ``share`` (N,) of the mix."""
    if isinstance(shader, Mix):
        f = np.clip(_scalar(shader.factor, ctx), 0.0, 1.0)
        return _normal_sum(shader.a, ctx, share * (1 - f), Ns) + _normal_sum(shader.b, ctx, share * f, Ns)
    if isinstance(shader, Add):
        return _normal_sum(shader.a, ctx, share, Ns) + _normal_sum(shader.b, ctx, share, Ns)
    if not isinstance(shader, NORMAL_SHADERS):
        return np.zeros((ctx.n, 3))
    N = None if shader.normal is None else value(shader.normal, ctx, 3)
    return share[:, None] * normal_map.bsdf_normal(N, Ns)
