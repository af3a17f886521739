"""Where a material is opaque for Cycles' data passes: transparency, cut-out masks, holdout.

A material whose opacity comes from an image (a Mix Shader between a
Transparent BSDF and another shader with the image's Alpha as factor, or the
Principled BSDF's Alpha input, also inside Add Shaders; the image's Alpha or
Color, possibly through a Separate Color and Math Multiplies by constants, as
the glTF importer builds) is transparent where the opacity is below the
view layer's ``pass_alpha_threshold``. Cycles sums the transparency of the
surface's closures (a volume node in the Surface socket makes none, nor does a
node only EEVEE evaluates: Cycles drops it), and their Holdout weights: the
reader (:mod:`.reader`) walks the tree once and combines them node by node with
the rules here (:func:`own_transparency`, :func:`mix_transparency`, ...,
:func:`mix_holdout`). Cycles' Depth, IndexOB and Normal see through there.
:func:`alpha_mask` says where (an :class:`AlphaMask` of an image's texels, a
:class:`VertexAlphaMask` of a colour attribute, :class:`Invisible`, or opaque);
the exporter cuts the geometry (:mod:`..cutout`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..core import rtcore
from ..cutout import bilinear_upsample
from .graph import GraphNodes
from .images import colour_space, colour_value, has_pixels, pixels_of
from .nodes import VOLUME_NODES, input_link, linked_node
from .value_nodes import by_identifier, group_output, own_value
from .volume import NOT_DRAWN

#: A Linear (or Cubic) texture is cut where its bilinearly interpolated opacity crosses the
#: threshold: the mask is resampled finer, up to this many texels along its long side ...
FINE_MASK_SIZE = 1024
#: ... and at most this many times finer than the image (measured, a 48 × 32 mask magnified
#: to 96 × 72 px: IoU against Cycles 0.94 at the image's texels, see tests/blender/test_cutout.py).
FINE_MASK_MAX_SCALE = 8


@dataclass(frozen=True)
class AlphaMask:
    """Where a material is opaque for the data passes: ``opacity ≥ threshold``,
    the opacity an image's alpha (``1 − alpha`` when ``invert``)."""

    material: str
    image: object  # bpy.types.Image
    invert: bool
    threshold: float
    extension: str  # the Image Texture's REPEAT, EXTEND, CLIP or MIRROR
    uv_map: str  # "" for the mesh's active render UV map
    interpolation: str
    channel: str = "alpha"  # the image's Alpha, or its Color as "luminance", "red", "green", "blue"

    @property
    def key(self) -> tuple:
        """What the cut-out shape depends on (part of the shape cache key)."""
        image = self.image
        return (self.material, getattr(image, "name_full", image.name), tuple(image.size), self.invert, self.threshold, self.extension,
                self.uv_map, self.channel)

    def opaque(self) -> NDArray:
        """``(H, W)`` bool: the texels (row 0 at the bottom, as UV v = 0) opaque enough."""
        image = self.image
        width, height = image.size
        pixels = pixels_of(image)
        channels = pixels.shape[2]
        if self.channel != "alpha":
            value = colour_value(pixels, self.channel, colour_space(image) == "Linear")
        elif channels < 4 or image.alpha_mode == "NONE":
            value = np.ones((height, width), dtype=np.float32)
        else:
            value = pixels[..., 3]
        opacity = 1.0 - value if self.invert else value
        if self.interpolation != "Closest":
            scale = int(np.clip(np.ceil(FINE_MASK_SIZE / max(width, height)), 1, FINE_MASK_MAX_SCALE))
            opacity = bilinear_upsample(opacity, scale, self.extension)
        return opacity >= np.float32(self.threshold)


@dataclass(frozen=True)
class Invisible:
    """A material the data passes see through everywhere (measured, bpy 4.5, one sample: Cycles'
    data passes do not see a Transparent BSDF at all; a dense volume they do see, and rtcore cannot
    trace it), and why. ``drawn``: Combined and the colour passes still draw it (an opacity above
    0 that never reaches the threshold, a tinted Transparent BSDF): exported for them only
    (:attr:`rtcore.scene.SceneObject.data_faces` "none"); else left out."""

    reason: str
    drawn: bool = False

    @property
    def key(self) -> tuple:
        return ("invisible", self.reason, self.drawn)


@dataclass(frozen=True)
class VertexAlphaMask:
    """Where a material is opaque for the data passes by a Color Attribute node: ``opacity ≥ limit``,
    the opacity the attribute's ``channel`` (``1 −`` it when ``invert``), interpolated across each
    triangle (:func:`vertex_cutout`). ``layer`` "" reads the mesh's default colour attribute (Cycles'
    ``geom:vertex_color``, Blender's render colour)."""

    material: str
    layer: str
    channel: str  # "alpha", or "luminance" of the Color
    invert: bool
    limit: float
    threshold: float  # the view layer's pass_alpha_threshold (for the report)

    @property
    def key(self) -> tuple:
        """What the cut-out shape depends on (part of the shape cache key)."""
        return ("vertex", self.material, self.layer, self.channel, self.invert, self.limit)



@dataclass(frozen=True)
class Transparency:
    """A surface's transparency as Cycles sums it over its closures (a Transparent BSDF's weight,
    ``1 − Alpha`` of a Principled BSDF): ``offset + scale · value``, ``value`` what ``link``
    carries (no link: the constant ``offset``) inside the node groups ``groups`` (the group nodes
    the link is in, innermost last: a Group Input there reads their inputs); ``note`` when it is
    not followed."""

    offset: float = 0.0
    scale: float = 0.0
    link: object = None
    note: str | None = None
    groups: tuple = ()
    #: the back faces' transparency where it differs from the front's (a single-sided material: a
    #: Mix by a Fac that only reads Geometry's Backfacing, as the glTF importer's); None: the same
    back: "Transparency | None" = None

    @property
    def front(self) -> "Transparency":
        """The front faces' transparency."""
        return self if self.back is None else dataclasses.replace(self, back=None)

    @property
    def behind(self) -> "Transparency":
        """The back faces' transparency."""
        return self.front if self.back is None else self.back


#: What rtcore approximates on a single-sided surface (it has no transparent shadows)
SHADOWS_BOTH_SIDES = "its shadow is cast whichever side the light is on"


@dataclass(frozen=True)
class OneSided:
    """A single-sided material: the data passes see the faces ``faces`` (``"front"`` or ``"back"``)
    as ``mask`` says (None: opaque) and see through the others (Cycles' glTF materials with
    DoubleSided off are transparent from behind: a Mix by ``1 − Backfacing``)."""

    mask: object
    faces: str
    reason: str

    @property
    def key(self) -> tuple:
        return ("one-sided", self.faces, None if self.mask is None else self.mask.key)


@dataclass(frozen=True)
class Sample:
    """What an opacity link carries: ``offset + scale · base``, ``base`` the ``channel`` of ``node``
    (an Image Texture or a Color Attribute, see :attr:`AlphaMask.channel`), or, when ``cut`` is set,
    the step ``channel < cut`` (``below``) or ``channel > cut`` as 0 or 1 (a Math Less Than or
    Greater Than of the channel by a constant: an alpha cut-out at that threshold)."""

    node: object
    channel: str
    scale: float = 1.0
    offset: float = 0.0
    cut: float | None = None
    below: bool = False

    def affine(self, scale: float, offset: float = 0.0) -> "Sample":
        """``offset + scale ·`` this sample."""
        return Sample(self.node, self.channel, self.scale * scale, self.offset * scale + offset, self.cut, self.below)


def alpha_mask(name: str, output, shader, found: Transparency, threshold: float) -> tuple[AlphaMask | VertexAlphaMask | Invisible | None, str | None]:
    """The alpha mask of a material whose Material Output is ``output`` and whose Surface is
    fed by ``shader`` (a node, or None), of transparency ``found`` (the reader's, summed over the
    surface's closures), and a note when its transparency cannot be followed.

    The surface's opacity is ``1 − transparency``, where Cycles' data passes see the surface
    when it reaches ``threshold``.

    Returns
    -------
    (AlphaMask, VertexAlphaMask, Invisible or None; str or None)
        :class:`Invisible` for a material the data passes see through
        everywhere (a Transparent BSDF, a constant opacity below the threshold),
        or cannot trace (a volume with no surface); None when it is opaque (or transparent in a
        way rtcore does not follow: the note says how).
    """
    if shader is None:
        if linked_node(output, "Volume") is not None:
            return Invisible(NOT_DRAWN), None
        return None, None
    if shader.type == "BSDF_TRANSPARENT":
        if linked_node(output, "Volume") is not None:  # the data passes see through, into the volume
            return Invisible(NOT_DRAWN), None
        return Invisible("its material is a Transparent BSDF: Cycles' data passes see through it",
                         drawn=_tinted(shader)), None
    return transparency_mask(name, found, threshold)


def transparency_mask(name: str, found: Transparency, threshold: float):
    """:func:`alpha_mask` of a surface's summed transparency ``found``."""
    if found.note is not None:
        return None, found.note
    if found.back is not None:
        return _sided_mask(name, found, threshold)
    if found.link is None or found.scale == 0.0:
        return _constant_mask(found, threshold)
    return _linked_mask(name, found, threshold)


def _sided_mask(name: str, found: Transparency, threshold: float):
    """The mask of a transparency that differs between front and back faces: :class:`OneSided` when
    the data passes see through one side everywhere, else the front's (noted)."""
    masks = [transparency_mask(name, side, threshold) for side in (found.front, found.behind)]
    notes = [note for _, note in masks if note is not None]
    (front, _), (back, _) = masks
    see_through = [isinstance(mask, Invisible) for mask in (front, back)]
    if all(see_through):
        return front, None
    if see_through[1] and not notes:
        return OneSided(front, "front", f"single-sided: the data passes see through its back faces, and so does "
                        f"the picture ({SHADOWS_BOTH_SIDES})"), None
    if see_through[0] and not notes:
        return OneSided(back, "back", f"single-sided: the data passes see through its front faces, and so does "
                        f"the picture ({SHADOWS_BOTH_SIDES})"), None
    return front, (notes[0] if notes else f"opacity of {name} differs between front and back faces: traced as "
                   "the front's from both sides")


# -- one shader node's transparency and Holdout weight, from its closures' (the reader walks) --


def too_deep_transparency(node) -> Transparency:
    """The transparency of a node deeper than the reader follows (a volume still makes none)."""
    if node.type in VOLUME_NODES:
        return Transparency()
    return Transparency(note=f"shader tree deeper than 64 nodes at {node.name}: traced opaque")


def own_transparency(node, groups: tuple = ()) -> Transparency:
    """The transparency of a shader node that has no shader inputs: a Transparent BSDF is
    transparent, a Principled BSDF by ``1 − Alpha``; any other BSDF, emission, holdout or
    volume is opaque (a volume in the Surface makes no surface closure). ``groups``: the group
    nodes ``node`` is in (innermost last)."""
    if node.type == "BSDF_TRANSPARENT":
        return Transparency(1.0)
    if node.type == "BSDF_PRINCIPLED" and "Alpha" in node.inputs:
        return _principled_transparency(node, groups)
    return Transparency()


def own_holdout(node) -> float:
    """The Holdout weight of a shader node that has no shader inputs: 1 for a Holdout."""
    return 1.0 if node.type == "HOLDOUT" else 0.0


def _principled_transparency(node, groups: tuple) -> Transparency:
    """A Principled BSDF is transparent by ``1 − Alpha`` (Cycles clamps Alpha to [0, 1])."""
    link = input_link(node, "Alpha")
    if link is not None:
        return Transparency(1.0, -1.0, link, groups=groups)
    return Transparency(1.0 - min(max(float(node.inputs["Alpha"].default_value), 0.0), 1.0))


def add_transparency(node, first: Transparency, second: Transparency) -> Transparency:
    """An Add Shader sums its closures' transparencies: followed while at most one of them varies."""
    for part in (first, second):
        if part.note is not None:
            return part
    if first.back is not None or second.back is not None:  # each side on its own
        return _sides(add_transparency(node, first.front, second.front),
                      add_transparency(node, first.behind, second.behind))
    if first.link is not None and second.link is not None:
        return Transparency(note=f"opacity of {node.name} (Add Shader) adds two textured transparencies: "
                                 "not followed, traced opaque")
    varying = first if first.link is not None else second
    return Transparency(first.offset + second.offset, varying.scale, varying.link, groups=varying.groups)


def mix_transparency(node, first: Transparency, second: Transparency, fac=None, groups: tuple = ()) -> Transparency:
    """A Mix Shader blends its closures' transparencies, ``(1 − Fac)·first + Fac·second``
    (Fac clamped to [0, 1]): followed when Fac is constant and at most one side varies, or
    when Fac varies and both sides are constant. ``fac`` is the graph value of a linked Fac
    (:class:`.graph.GraphNodes`): one that does not vary (:func:`folded`) is a constant;
    ``groups`` the group nodes ``node`` is in (innermost last)."""
    for part in (first, second):
        if part.note is not None:
            return part
    fac_link = input_link(node, 0)
    by_side = None if fac_link is None else side_values(fac)
    if by_side is not None or first.back is not None or second.back is not None:  # each side on its own
        front, back = by_side if by_side is not None else (None, None)
        return _sides(_mixed(node, first.front, second.front, fac, groups, front),
                      _mixed(node, first.behind, second.behind, fac, groups, back))
    return _mixed(node, first, second, fac, groups)


def _sides(front: Transparency, back: Transparency) -> Transparency:
    """One transparency of the two sides' (a note of either wins)."""
    for part in (front, back):
        if part.note is not None:
            return part
    return front if back == front else dataclasses.replace(front, back=back)


def side_values(graph) -> tuple[float, float] | None:
    """``(front, back)`` the numbers a value graph always is on front and back faces (clamped to
    [0, 1], as a Fac), when it reads nothing per hit but the side (:func:`reads_only_side`) and
    they differ; else None."""
    m = rtcore.materials
    if graph is None or not m.varies(graph) or not reads_only_side(graph):
        return None
    both = m.value(graph, m.HitContext(2, backfacing=np.array([False, True])), 1)[:, 0]
    front, back = (min(max(float(v), 0.0), 1.0) for v in both)
    return None if front == back else (front, back)


def _mixed(node, first: Transparency, second: Transparency, fac, groups: tuple,
           constant: float | None = None) -> Transparency:
    """:func:`mix_transparency` of one side's transparencies (``constant``: the Fac there, if known)."""
    fac_link = input_link(node, 0)
    if constant is None:
        constant = _constant_fac(node) if fac_link is None else _clamped(folded(fac))
    if constant is not None:
        if constant in (0.0, 1.0):  # only one side is mixed in (the glTF group's alpha mode switch)
            first, second = (first, Transparency()) if constant == 0.0 else (Transparency(), second)
        if first.link is not None and second.link is not None:
            return Transparency(note=f"opacity of {node.name} (Mix Shader) mixes two textured transparencies: "
                                     "not followed, traced opaque")
        varying, weight = (first, 1.0 - constant) if first.link is not None else (second, constant)
        return Transparency((1.0 - constant) * first.offset + constant * second.offset, weight * varying.scale,
                            varying.link, groups=varying.groups)
    if first.link is not None or second.link is not None:
        return Transparency(note=f"opacity of {node.name} (Mix Shader) has a textured Fac and a textured "
                                 "transparency: not followed, traced opaque")
    if first.offset == second.offset:
        return Transparency(first.offset)
    return Transparency(first.offset, second.offset - first.offset, fac_link, groups=groups)


def add_holdout(first: float | None, second: float | None) -> float | None:
    """An Add Shader sums its closures' Holdout weights (None: one of them varies)."""
    return None if None in (first, second) else first + second


def mix_holdout(node, first: float | None, second: float | None, fac=None) -> float | None:
    """A Mix Shader blends its closures' Holdout weights by a constant Fac (None: it varies,
    by a linked Fac or a varying side); ``fac`` as in :func:`mix_transparency`."""
    if None in (first, second) or first == second:
        return None if None in (first, second) else first
    constant = _constant_fac(node) if input_link(node, 0) is None else _clamped(folded(fac))
    if constant is None:
        return None
    return (1.0 - constant) * first + constant * second


def _constant_fac(node) -> float:
    """A Mix Shader's unlinked Fac, clamped to [0, 1] as Cycles does."""
    return min(max(float(node.inputs[0].default_value), 0.0), 1.0)


def _clamped(fac: float | None) -> float | None:
    return None if fac is None else min(max(fac, 0.0), 1.0)


# -- values that do not vary per hit: the graph reader's value, folded by rtcore's evaluator --


def folded(graph) -> float | None:
    """The number a value graph (:mod:`rtcore.materials`, None: none) always is where Cycles'
    data passes look (camera rays), or None when it varies per hit. A Light Path's camera-ray
    outputs are their camera-ray values; a graph that reads which side is hit (a Geometry node's
    Backfacing, as the glTF importer's double-sided switch) is that number when both sides give it."""
    m = rtcore.materials
    if graph is None:
        return None
    if not m.varies(graph):
        return float(m.value(graph, m.HitContext(1), 1)[0, 0])
    if not reads_only_side(graph):
        return None
    both = m.value(graph, m.HitContext(2, backfacing=np.array([False, True])), 1)[:, 0]
    return float(both[0]) if both[0] == both[1] else None


#: Value nodes that read the hit itself (its texture coordinates, attributes, object, normal): a graph
#: holding one varies per hit whatever side is seen
PER_HIT = (rtcore.materials.Image, rtcore.materials.ColorAttribute, rtcore.materials.UVMap,
           rtcore.procedural.TextureCoordinate, rtcore.procedural.ObjectInfo, rtcore.procedural.VectorTransform,
           rtcore.materials.NormalMap, rtcore.materials.Bump)


def reads_only_side(graph) -> bool:
    """Whether the only per-hit inputs of ``graph`` are Geometry's Backfacing and a Light Path's
    camera-ray outputs (what a camera ray's first hit makes constant but for its side)."""
    m = rtcore.materials
    stack = [graph]
    while stack:
        node = stack.pop()
        if isinstance(node, m.Geometry) and node.output != "Backfacing" or \
                isinstance(node, m.LightPath) and node.output not in m.LIGHT_PATH_CAMERA or \
                isinstance(node, PER_HIT):
            return False
        if dataclasses.is_dataclass(node) and not isinstance(node, (m.Constant, m.Geometry, m.LightPath)):
            stack.extend(getattr(node, f.name) for f in dataclasses.fields(node)
                         if f.name not in rtcore.material_nodes.SETTINGS + rtcore.procedural.SETTINGS)
    return True


def _constant_input(node, index: int, groups: tuple) -> float | None:
    """The number input ``index`` of ``node`` always is (linked through nodes, node groups, ...:
    the graph reader's value of it, :func:`folded`), or None when it varies per hit."""
    graph = GraphNodes([], {}).source(node, index, groups, "alpha")
    if graph is None:
        own = own_value(node.inputs[index])
        return float(own) if isinstance(own, float) else None
    return folded(graph)


def _linked_mask(name: str, found: Transparency, threshold: float) -> tuple[AlphaMask | None, str | None]:
    """The mask where ``1 − offset − scale · value ≥ threshold``, ``value`` what the link carries
    (:func:`image_sample`: affine in a sample, or a step of it), as an :class:`AlphaMask` (or
    :class:`VertexAlphaMask`) on the sample; a link that does not vary is that constant."""
    sample, note = image_sample(found.link, found.groups)
    if sample is None:
        graph = GraphNodes([], {}).output_value(found.link.from_node, found.link.from_socket, found.groups, "alpha", 0)
        constant = folded(graph)
        if constant is not None:
            return _constant_mask(Transparency(found.offset + found.scale * constant), threshold)
        if graph is not None and reads_only_side(graph):
            return None, (f"opacity from {found.link.from_node.name} differs between front and back faces (Backfacing: "
                          "a single-sided material, whose back Cycles' data passes may see through): traced opaque")
        return None, note
    offset, c = found.offset + found.scale * sample.offset, found.scale * sample.scale
    if c == 0.0:
        return _constant_mask(Transparency(offset), threshold)
    if sample.cut is not None:
        return _step_mask(name, sample, offset, c, threshold)
    if c < 0:  # opaque where sample ≥ (threshold − (1 − offset)) / −c
        invert, limit = False, (threshold + (offset - 1.0)) / -c
    else:  # opaque where sample ≤ (1 − offset − threshold) / c, i.e. 1 − sample ≥ ...
        invert, limit = True, ((offset - 1.0 + c) + threshold) / c
    mask, note = _sample_mask(name, sample, invert, limit, threshold)
    if isinstance(mask, AlphaMask) and limit > 1.0 and not mask.image.is_float:  # a byte image's values are at most 1
        base = 1.0 - offset
        sign = "+" if c < 0 else "-"
        opacity = f"{abs(c):g} x" if base == 0.0 and c < 0 else f"{base:g} {sign} {abs(c):g} x"
        return Invisible(f"its opacity ({opacity} the {sample.channel} of {mask.image.name}) never reaches the alpha "
                         f"threshold {threshold:g}: Cycles' data passes see through it", drawn=True), None
    return mask, note


def _step_mask(name: str, sample: Sample, offset: float, c: float, threshold: float):
    """The mask of a transparency ``offset + c · step``, the step 1 where the sample's channel is
    below (or above) its cut: opaque on one side of the cut, or on both or neither (a constant)."""
    opaque_on, opaque_off = 1.0 - offset - c >= threshold, 1.0 - offset >= threshold
    if opaque_on == opaque_off:
        return _constant_mask(Transparency(offset if opaque_off else offset + c), threshold)
    # opaque where channel ≥ cut (invert False) or where channel ≤ cut, i.e. 1 − channel ≥ 1 − cut
    above = opaque_off if sample.below else opaque_on
    invert, limit = (False, sample.cut) if above else (True, 1.0 - sample.cut)
    return _sample_mask(name, sample, invert, limit, threshold)


def _sample_mask(name: str, sample: Sample, invert: bool, limit: float, threshold: float):
    """The :class:`AlphaMask` or :class:`VertexAlphaMask` where ``channel`` (``1 −`` it when
    ``invert``) ≥ ``limit``."""
    if sample.node.type == "VERTEX_COLOR":
        return VertexAlphaMask(name, sample.node.layer_name, sample.channel, invert, float(limit),
                               float(threshold)), None
    return _image_mask(name, sample.node, sample.channel, invert, limit)


def _constant_mask(found: Transparency, threshold: float) -> tuple[Invisible | None, None]:
    """A constant transparency: opaque (None), or :class:`Invisible` below the threshold."""
    opacity = min(max(1.0 - found.offset, 0.0), 1.0)
    if opacity >= threshold:
        return None, None
    return Invisible(f"constant opacity {opacity:g} below the alpha threshold {threshold:g}: Cycles' data "
                     f"passes see through it (but where its single sample stops there, at random)",
                     drawn=opacity > 0.0), None


def _tinted(node) -> bool:
    """Whether a Transparent BSDF changes what is seen through it (its Color linked, or not white)."""
    color = node.inputs.get("Color") if hasattr(node.inputs, "get") else None
    if color is None:
        return False
    return bool(color.is_linked or tuple(color.default_value)[:3] != (1.0, 1.0, 1.0))


def image_sample(link, groups: tuple = (), depth: int = 0) -> tuple[Sample | None, str | None]:
    """The :class:`Sample` ``link`` carries, inside the node groups ``groups`` (innermost last);
    or ``(None, note)`` when it carries something else."""
    node = link.from_node
    if depth > 64:
        return None, f"opacity from {node.name}: chain deeper than 64 nodes, traced opaque"
    if node.type in ("REROUTE", "GROUP_INPUT", "GROUP"):
        return _through(link, groups, depth)
    if node.type == "TEX_IMAGE":
        return _texture_output(node, link.from_socket.name)
    if node.type == "VERTEX_COLOR":  # a Color Attribute's Alpha, or its Color read as a value
        return Sample(node, "alpha" if link.from_socket.name == "Alpha" else "luminance"), None
    if node.type == "MATH" and node.operation in _SAMPLE_MATH:
        return _math_of_sample(node, groups, depth)
    if node.type == "SEPARATE_COLOR":
        return _separated_channel(node, link.from_socket.name)
    return None, f"opacity from {node.name} ({node.type}) is not followed: traced opaque"


def _through(link, groups: tuple, depth: int) -> tuple[Sample | None, str | None]:
    """What a Reroute passes on, a node group's output receives (inside it) or a Group Input
    socket is fed (the innermost group node's input, outside it)."""
    node = link.from_node
    if node.type == "REROUTE":
        inner, inside = input_link(node, 0), groups
    elif node.type == "GROUP":
        output = group_output(node)
        at = None if output is None else by_identifier(output, link.from_socket.identifier)
        inner, inside = (None, groups) if at is None else (input_link(output, at), groups + (node,))
    else:
        at = by_identifier(groups[-1], link.from_socket.identifier) if groups else None
        inner, inside = (None, groups) if at is None else (input_link(groups[-1], at), groups[:-1])
    if inner is None:
        return None, f"opacity from {node.name} is not linked: traced opaque"
    return image_sample(inner, inside, depth + 1)


#: Math operations of a sample by a constant followed: affine ones, and steps (a cut-out).
_SAMPLE_MATH = ("MULTIPLY", "ADD", "SUBTRACT", "LESS_THAN", "GREATER_THAN")


def _math_of_sample(node, groups: tuple, depth: int) -> tuple[Sample | None, str | None]:
    """A Math node of one sample and a constant (the glTF importer's image alpha × alpha factor,
    ``1 −`` it, or its alpha cut-off: ``alpha < cutoff``): the same sample, scaled, offset or cut."""
    found = [image_sample(s.links[0], groups, depth + 1) if s.is_linked else (None, None) for s in node.inputs[:2]]
    sampled = [i for i, (sample, _) in enumerate(found) if sample is not None]
    if len(sampled) != 1:
        notes = [note for _, note in found if note is not None]
        return None, notes[0] if notes and not sampled else (
            f"opacity from {node.name} ({node.operation} of {len(sampled)} textured values) is not followed: "
            "traced opaque")
    at = sampled[0]
    sample, constant = found[at][0], _constant_input(node, 1 - at, groups)
    if constant is None:
        return None, f"opacity from {node.name} ({node.operation} of two varying values) is not followed: traced opaque"
    op = node.operation
    if op == "MULTIPLY":
        return sample.affine(constant), None
    if op == "ADD" or op == "SUBTRACT" and at == 0:
        return sample.affine(1.0, constant if op == "ADD" else -constant), None
    if op == "SUBTRACT":
        return sample.affine(-1.0, constant), None
    # a step: sample < constant (Less Than with the sample first, Greater Than with it second) or >
    below = (op == "LESS_THAN") == (at == 0)
    if sample.cut is not None or sample.scale == 0.0:
        return None, f"opacity from {node.name} ({op} of a step) is not followed: traced opaque"
    cut = (constant - sample.offset) / sample.scale  # offset + scale·x < constant ⇔ x < cut (scale > 0)
    return Sample(sample.node, sample.channel, cut=cut, below=below if sample.scale > 0 else not below), None


def _texture_output(node, output: str) -> tuple[Sample | None, str | None]:
    """An Image Texture's Alpha, or its Color read as a value (Cycles: its luminance)."""
    return Sample(node, "alpha" if output == "Alpha" else "luminance"), None


def _separated_channel(node, output: str) -> tuple[Sample | None, str | None]:
    """One channel of a Separate Color (RGB mode) of an Image Texture's Color."""
    source = input_link(node, 0)
    if getattr(node, "mode", "RGB") != "RGB" or source is None or source.from_node.type != "TEX_IMAGE" \
            or source.from_socket.name != "Color" or output not in ("Red", "Green", "Blue"):
        return None, f"opacity from {node.name} (Separate Color) is not followed: traced opaque"
    return Sample(source.from_node, output.lower()), None


def _image_mask(name: str, node, channel: str, invert: bool, threshold: float) -> tuple[AlphaMask | None, str | None]:
    """The mask of an Image Texture's ``channel`` at ``threshold``, or a note why not."""
    image = node.image
    if not has_pixels(image):
        return None, f"opacity image of {node.name} has no pixels (missing file?): traced opaque"
    if channel != "alpha" and colour_space(image) is None:
        return None, (f"opacity from the colour of {node.name}: colour space {image.colorspace_settings.name} "
                      "not read: traced opaque")
    uv_map = ""
    vector = input_link(node, "Vector")
    if vector is not None:
        source = vector.from_node
        if source.type == "UVMAP":
            uv_map = source.uv_map
        elif not (source.type == "TEX_COORD" and vector.from_socket.name == "UV"):
            return None, f"opacity texture {node.name} is mapped by {source.name}: traced opaque"
    return AlphaMask(name, image, invert, float(threshold), node.extension, uv_map, node.interpolation,
                     channel), None
