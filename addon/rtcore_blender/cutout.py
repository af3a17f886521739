"""Alpha cut-outs: the parts of a textured surface Cycles' data passes see.

A material whose opacity comes from an image (a Mix Shader between a
Transparent BSDF and another shader with the image's Alpha as factor, or the
Principled BSDF's Alpha input, also inside Add Shaders; the image's Alpha or
Color, possibly through a Separate Color and Math Multiplies by constants, as
the glTF importer builds) is transparent where the opacity is below the
view layer's ``pass_alpha_threshold``. Cycles sums the transparency of the
surface's closures (:func:`transparency`; a volume node in the Surface socket
makes none). Cycles' Depth, IndexOB and Normal see
through there (a ray through a transparent surface goes on). rtcore has no
texture lookup in its ray queries, so the exporter traces what Cycles
sees instead: :func:`cutout_mesh` turns each triangle into the texels of its
UV triangle whose opacity reaches the threshold, one quad per run of opaque
texels along a texel row, mapped to 3D by the triangle's own UV → position
map. With Closest interpolation the mask is exact (texel squares); with
Linear or Cubic its edges differ from Cycles' interpolated ones by less than
a texel.

When the opacity is a Color Attribute node's Alpha (or its Color, times constants), it
is interpolated across each triangle: :func:`vertex_cutout` clips each triangle along the
line where it reaches the threshold (:mod:`.alpha_clip`), exactly what Cycles always sees
(below the threshold its one sample still stops at random: measured, tests/blender/test_vertex_alpha.py).
A node with no layer name reads the mesh's default colour attribute (Cycles' ``geom:vertex_color``).

:func:`find_alpha_mask` reads a material (bpy); :func:`cutout_mesh` and :func:`vertex_cutout`
are NumPy only, tested without Blender.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .alpha_clip import clip_triangles, interpolate
from .nodes import active_output, input_link, linked_node, node_tree

#: The words of a cut-out's report line when its texture is Linear or Cubic (edges within a texel
#: of Cycles' interpolated ones): what ``rtcore compare`` reads to allow those edges (``cutout_fringe``).
INTERPOLATED_EDGES = "interpolation: edges within a texel"
#: Texel centres tested per block of triangles (bounds the memory of one block to ~100 MB).
CUTOUT_BLOCK_TEXELS = 4_000_000
#: Texel centres a cut-out may test in all (above it the surface is traced solid, with a note).
CUTOUT_MAX_TEXELS = 64_000_000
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
        return (self.material, image.name, tuple(image.size), self.invert, self.threshold, self.extension,
                self.uv_map, self.channel)

    def opaque(self) -> NDArray:
        """``(H, W)`` bool: the texels (row 0 at the bottom, as UV v = 0) opaque enough."""
        image = self.image
        width, height = image.size
        channels = image.channels
        pixels = np.empty(width * height * channels, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        pixels = pixels.reshape(height, width, channels)
        if self.channel != "alpha":
            value = colour_value(pixels, self.channel, linear_pixels(image))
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
    """A material left out (measured, bpy 4.5, one sample: Cycles' data passes do not see a
    Transparent BSDF at all; a dense volume they do see, and rtcore cannot trace it), and why."""

    reason: str

    @property
    def key(self) -> tuple:
        return ("invisible", self.reason)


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


#: Volume shader nodes: in the Surface socket they make no closure (Cycles evaluates volume closures
#: only for a material's Volume), so they add no transparency (and no colour).
VOLUME_NODES = ("VOLUME_ABSORPTION", "VOLUME_SCATTER", "PRINCIPLED_VOLUME", "VOLUME_COEFFICIENTS")


@dataclass(frozen=True)
class Transparency:
    """A surface's transparency as Cycles sums it over its closures (a Transparent BSDF's weight,
    ``1 − Alpha`` of a Principled BSDF): ``offset + scale · value``, ``value`` what ``link``
    carries (no link: the constant ``offset``); ``note`` when it is not followed."""

    offset: float = 0.0
    scale: float = 0.0
    link: object = None
    note: str | None = None


def find_alpha_mask(material, threshold: float) -> tuple[AlphaMask | VertexAlphaMask | Invisible | None, str | None]:
    """The material's alpha mask, and a note when its transparency cannot be followed.

    The surface's opacity is ``1 − transparency`` (:func:`transparency`), where Cycles' data
    passes see the surface when it reaches ``threshold``.

    Returns
    -------
    (AlphaMask, VertexAlphaMask, Invisible or None; str or None)
        :class:`Invisible` for a material the data passes see through
        everywhere (a Transparent BSDF, a constant opacity below the threshold),
        or cannot trace (a volume with no surface); None when it is opaque (or transparent in a
        way rtcore does not follow: the note says how).
    """
    tree = node_tree(material) if material is not None else None
    output = active_output(tree, "OUTPUT_MATERIAL") if tree is not None else None
    shader = linked_node(output, "Surface")
    if shader is None:
        if linked_node(output, "Volume") is not None:
            return Invisible("a volume with no surface shader: volumes cannot be traced by rtcore "
                             "(Cycles' passes show what is behind only where the volume is thin)"), None
        return None, None
    if shader.type == "BSDF_TRANSPARENT":
        return Invisible("its material is a Transparent BSDF: Cycles' data passes see through it"), None
    found = transparency(shader)
    if found.note is not None:
        return None, found.note
    if found.link is None or found.scale == 0.0:
        return _constant_mask(found, threshold)
    return _linked_mask(material, found, threshold)


def transparency(node, depth: int = 0) -> Transparency:
    """The transparency of a shader node's closures (see :class:`Transparency`)."""
    if node is None or node.type in VOLUME_NODES:
        return Transparency()  # an unlinked shader socket, or a volume: no surface closure
    if depth > 64:
        return Transparency(note=f"shader tree deeper than 64 nodes at {node.name}: traced opaque")
    kind = node.type
    if kind == "REROUTE":
        return transparency(linked_node(node, 0), depth + 1)
    if kind == "BSDF_TRANSPARENT":
        return Transparency(1.0)
    if kind == "BSDF_PRINCIPLED" and "Alpha" in node.inputs:
        return _principled_transparency(node)
    if kind == "ADD_SHADER":
        return _add_transparency(node, depth)
    if kind == "MIX_SHADER":
        return _mix_transparency(node, depth)
    return Transparency()  # any other BSDF, emission, holdout: opaque


def _principled_transparency(node) -> Transparency:
    """A Principled BSDF is transparent by ``1 − Alpha`` (Cycles clamps Alpha to [0, 1])."""
    link = input_link(node, "Alpha")
    if link is not None:
        return Transparency(1.0, -1.0, link)
    return Transparency(1.0 - min(max(float(node.inputs["Alpha"].default_value), 0.0), 1.0))


def _add_transparency(node, depth: int) -> Transparency:
    """An Add Shader sums its closures' transparencies: followed while at most one of them varies."""
    first, second = (transparency(linked_node(node, k), depth + 1) for k in (0, 1))
    for part in (first, second):
        if part.note is not None:
            return part
    if first.link is not None and second.link is not None:
        return Transparency(note=f"opacity of {node.name} (Add Shader) adds two textured transparencies: "
                                 "not followed, traced opaque")
    varying = first if first.link is not None else second
    return Transparency(first.offset + second.offset, varying.scale, varying.link)


def _mix_transparency(node, depth: int) -> Transparency:
    """A Mix Shader blends its closures' transparencies, ``(1 − Fac)·first + Fac·second``
    (Fac clamped to [0, 1]): followed when Fac is constant and at most one side varies, or
    when Fac varies and both sides are constant."""
    first, second = (transparency(linked_node(node, k), depth + 1) for k in (1, 2))
    for part in (first, second):
        if part.note is not None:
            return part
    fac_link = input_link(node, 0)
    if fac_link is None:
        fac = min(max(float(node.inputs[0].default_value), 0.0), 1.0)
        if first.link is not None and second.link is not None:
            return Transparency(note=f"opacity of {node.name} (Mix Shader) mixes two textured transparencies: "
                                     "not followed, traced opaque")
        varying, weight = (first, 1.0 - fac) if first.link is not None else (second, fac)
        return Transparency((1.0 - fac) * first.offset + fac * second.offset, weight * varying.scale, varying.link)
    if first.link is not None or second.link is not None:
        return Transparency(note=f"opacity of {node.name} (Mix Shader) has a textured Fac and a textured "
                                 "transparency: not followed, traced opaque")
    if first.offset == second.offset:
        return Transparency(first.offset)
    return Transparency(first.offset, second.offset - first.offset, fac_link)


def holdout_weight(node, depth: int = 0) -> float | None:
    """The Holdout weight a shader node's closure carries (Cycles sums it over the closures:
    1 for a Holdout, mixed by a constant Fac, added by an Add Shader), or None when it
    depends on a linked Fac (varies over the surface) or the tree is too deep to follow."""
    if node is None:
        return 0.0  # an unlinked shader socket: no closure
    if depth > 64:
        return None
    kind = node.type
    if kind == "HOLDOUT":
        return 1.0
    if kind == "REROUTE":
        return holdout_weight(linked_node(node, 0), depth + 1)
    if kind == "ADD_SHADER":
        parts = [holdout_weight(linked_node(node, k), depth + 1) for k in (0, 1)]
        return None if None in parts else parts[0] + parts[1]
    if kind == "MIX_SHADER":
        parts = [holdout_weight(linked_node(node, k), depth + 1) for k in (1, 2)]
        if None in parts or parts[0] == parts[1]:
            return None if None in parts else parts[0]
        if input_link(node, 0) is not None:
            return None
        fac = min(max(float(node.inputs[0].default_value), 0.0), 1.0)  # Cycles clamps it
        return (1.0 - fac) * parts[0] + fac * parts[1]
    return 0.0


def is_holdout(material) -> bool:
    """Whether ``material``'s surface is a Holdout wherever it is hit (its Holdout weight is
    exactly 1: Cycles then writes the background to the data passes, as for a holdout object).
    A partial or texture-driven holdout is not: Cycles writes the surface's data there."""
    tree = node_tree(material) if material is not None else None
    output = active_output(tree, "OUTPUT_MATERIAL") if tree is not None else None
    shader = linked_node(output, "Surface")
    return shader is not None and holdout_weight(shader) == 1.0


def _linked_mask(material, found: Transparency, threshold: float) -> tuple[AlphaMask | None, str | None]:
    """The mask where ``1 − offset − scale · value ≥ threshold``, ``value`` = ``k · sample`` what
    the link carries (:func:`image_sample`), as an :class:`AlphaMask` (or :class:`VertexAlphaMask`)
    on the sample."""
    sample, note = image_sample(found.link)
    if sample is None:
        return None, note
    node, channel, k = sample
    c = found.scale * k
    if c == 0.0:
        return _constant_mask(Transparency(found.offset), threshold)
    if c < 0:  # opaque where sample ≥ (threshold − (1 − offset)) / −c
        invert, limit = False, (threshold + (found.offset - 1.0)) / -c
    else:  # opaque where sample ≤ (1 − offset − threshold) / c, i.e. 1 − sample ≥ ...
        invert, limit = True, ((found.offset - 1.0 + c) + threshold) / c
    if node.type == "VERTEX_COLOR":
        return VertexAlphaMask(material.name, node.layer_name, channel, invert, float(limit), float(threshold)), None
    mask, note = _image_mask(material, node, channel, invert, limit)
    if mask is not None and limit > 1.0 and not mask.image.is_float:  # a byte image's values are at most 1
        base = 1.0 - found.offset
        sign = "+" if c < 0 else "-"
        opacity = f"{abs(c):g} x" if base == 0.0 and c < 0 else f"{base:g} {sign} {abs(c):g} x"
        return Invisible(f"its opacity ({opacity} the {channel} of {mask.image.name}) never reaches the alpha "
                         f"threshold {threshold:g}: Cycles' data passes see through it"), None
    return mask, note


def _constant_mask(found: Transparency, threshold: float) -> tuple[Invisible | None, None]:
    """A constant transparency: opaque (None), or :class:`Invisible` below the threshold."""
    opacity = min(max(1.0 - found.offset, 0.0), 1.0)
    if opacity >= threshold:
        return None, None
    return Invisible(f"constant opacity {opacity:g} below the alpha threshold {threshold:g}: Cycles' data "
                     f"passes see through it (but where its single sample stops there, at random)"), None


def image_sample(link, depth: int = 0) -> tuple[tuple | None, str | None]:
    """``(Image Texture or Color Attribute node, channel, k)``: the link carries ``k ·`` the node's
    ``channel`` (see :attr:`AlphaMask.channel`); or ``(None, note)`` when it carries something else."""
    node = link.from_node
    if depth > 64:
        return None, f"opacity from {node.name}: chain deeper than 64 nodes, traced opaque"
    if node.type == "REROUTE":
        inner = input_link(node, 0)
        return (None, f"opacity from {node.name} is not linked: traced opaque") if inner is None else \
            image_sample(inner, depth + 1)
    if node.type == "TEX_IMAGE":
        return _texture_output(node, link.from_socket.name)
    if node.type == "VERTEX_COLOR":  # a Color Attribute's Alpha, or its Color read as a value
        return (node, "alpha" if link.from_socket.name == "Alpha" else "luminance", 1.0), None
    if node.type == "MATH" and node.operation == "MULTIPLY":
        return _multiply_by_constant(node, depth)
    if node.type == "SEPARATE_COLOR":
        return _separated_channel(node, link.from_socket.name)
    return None, f"opacity from {node.name} ({node.type}) is not followed: traced opaque"


def _texture_output(node, output: str) -> tuple[tuple | None, str | None]:
    """An Image Texture's Alpha, or its Color read as a value (Cycles: its luminance)."""
    if output == "Alpha":
        return (node, "alpha", 1.0), None
    return (node, "luminance", 1.0), None


def _multiply_by_constant(node, depth: int) -> tuple[tuple | None, str | None]:
    """A Math Multiply of one linked value by a constant ``k`` (the glTF importer's image alpha ×
    alpha factor): the same sample, scaled by ``k``."""
    linked = [s for s in node.inputs[:2] if s.is_linked]
    if len(linked) != 1:
        return None, (f"opacity from {node.name} (Multiply of {len(linked)} linked values) is not followed: "
                      "traced opaque")
    constant = next(s for s in node.inputs[:2] if not s.is_linked)
    sample, note = image_sample(linked[0].links[0], depth + 1)
    if sample is None:
        return None, note
    texture, channel, k = sample
    return (texture, channel, k * float(constant.default_value)), None


def _separated_channel(node, output: str) -> tuple[tuple | None, str | None]:
    """One channel of a Separate Color (RGB mode) of an Image Texture's Color."""
    source = input_link(node, 0)
    if getattr(node, "mode", "RGB") != "RGB" or source is None or source.from_node.type != "TEX_IMAGE" \
            or source.from_socket.name != "Color" or output not in ("Red", "Green", "Blue"):
        return None, f"opacity from {node.name} (Separate Color) is not followed: traced opaque"
    return (source.from_node, output.lower(), 1.0), None


def _image_mask(material, node, channel: str, invert: bool, threshold: float) -> tuple[AlphaMask | None, str | None]:
    """The mask of an Image Texture's ``channel`` at ``threshold``, or a note why not."""
    image = node.image
    if image is None or not image.has_data and not _loads(image):
        return None, f"opacity image of {node.name} has no pixels (missing file?): traced opaque"
    if channel != "alpha" and linear_pixels(image) is None:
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
    return AlphaMask(material.name, image, invert, float(threshold), node.extension, uv_map, node.interpolation,
                     channel), None


#: Cycles turns a colour into a value by its luminance, Rec. 709 weights in Blender's scene linear space.
LUMINANCE = (0.2126, 0.7152, 0.0722)


def linear_pixels(image) -> bool | None:
    """Whether ``image.pixels`` hold scene-linear colours (float images, Non-Color, Linear), False
    for sRGB ones (decoded by :func:`colour_value`), None for another colour space."""
    space = image.colorspace_settings.name
    if image.is_float or space in ("Non-Color", "Linear Rec.709", "Linear", "Raw"):
        return True
    return False if space == "sRGB" else None


def colour_value(pixels: NDArray, channel: str, linear: bool) -> NDArray:
    """``(H, W)`` float32: the luminance (or a channel) of ``pixels`` (H, W, C) in linear colour."""
    rgb = pixels[..., :3] if pixels.shape[-1] >= 3 else np.repeat(pixels[..., :1], 3, axis=-1)
    if not linear:
        # The sRGB transfer function undone, as Cycles reads an sRGB image's colour
        rgb = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    if channel == "luminance":
        return (rgb @ np.array(LUMINANCE, dtype=np.float32)).astype(np.float32)
    return rgb[..., ("red", "green", "blue").index(channel)].astype(np.float32)


def _loads(image) -> bool:
    """Whether the image has pixels once asked for them (packed and file images load lazily)."""
    return bool(image.size[0] and image.size[1] and len(image.pixels))


def uv_layer(mesh, name: str):
    """The UV map a mask reads: ``name``, or the active render one, or the active one."""
    if name:
        return mesh.uv_layers.get(name)
    for layer in mesh.uv_layers:
        if layer.active_render:
            return layer
    return mesh.uv_layers.active


# -- the cut-out geometry (NumPy) ----------------------------------------------------------


def cutout_mesh(vertices, faces, uvs, opaque, extension: str = "REPEAT") -> tuple[NDArray, NDArray]:
    """The parts of the triangles whose texels are opaque, as a triangle mesh.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    uvs : (F, 3, 2) float
        Corner UVs of each triangle.
    opaque : (H, W) bool
        Texels (row 0 at v = 0) where the surface is opaque.
    extension : {"REPEAT", "EXTEND", "CLIP", "MIRROR"}
        How texels outside the image are found (the Image Texture's setting).

    Returns
    -------
    (vertices (4R, 3) float64, faces (2R, 3) int64) or None
        One quad per run of opaque texels along a row inside a triangle
        (a texel belongs to the triangle its centre lies in); None when the
        triangles' UV boxes hold more than :data:`CUTOUT_MAX_TEXELS` texels.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    opaque = np.asarray(opaque, dtype=bool)
    H, W = opaque.shape
    # Corner UVs in texel units (u along columns, v along rows)
    T = np.asarray(uvs, dtype=np.float64).reshape(-1, 3, 2) * (W, H)
    lo = np.ceil(T.min(axis=1) - 0.5).astype(np.int64)
    hi = np.floor(T.max(axis=1) - 0.5).astype(np.int64)
    counts = np.maximum(hi - lo + 1, 0).prod(axis=1)
    # Triangles with no UV area show no texel (and have no UV -> position map)
    e1, e2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    counts[np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) < 1e-12] = 0
    if counts.sum() > CUTOUT_MAX_TEXELS:
        return None
    quads = []
    # Blocks of triangles, each testing at most about CUTOUT_BLOCK_TEXELS texel centres
    edges = np.concatenate(([0], np.cumsum(counts)))
    start = 0
    while start < len(F):
        stop = int(np.searchsorted(edges, edges[start] + CUTOUT_BLOCK_TEXELS, side="right")) - 1
        stop = max(stop, start + 1)
        quads.append(_block_quads(V, F, T, lo, hi, counts, opaque, extension, start, min(stop, len(F))))
        start = stop
    corners = np.concatenate(quads) if quads else np.zeros((0, 4, 3))
    n = len(corners)
    base = 4 * np.arange(n)[:, None]
    tris = np.concatenate((base + (0, 1, 2), base + (0, 2, 3)), axis=1).reshape(-1, 3)
    return corners.reshape(-1, 3), tris


def _block_quads(V, F, T, lo, hi, counts, opaque, extension, start, stop) -> NDArray:
    """``(R, 4, 3)`` corners of the opaque runs of triangles ``start:stop``."""
    tri, row, col = _texels_inside(T, lo, hi, np.arange(start, stop))
    keep = _lookup(opaque, row, col, extension)
    tri, row, col = tri[keep], row[keep], col[keep]
    if not len(tri):
        return np.zeros((0, 4, 3))
    # Runs along a row: a new run wherever the triangle, the row or the column sequence breaks
    first = np.ones(len(tri), dtype=bool)
    first[1:] = (tri[1:] != tri[:-1]) | (row[1:] != row[:-1]) | (col[1:] != col[:-1] + 1)
    starts = np.flatnonzero(first)
    ends = np.concatenate((starts[1:], [len(tri)])) - 1
    t, r, c0, c1 = tri[starts], row[starts], col[starts], col[ends] + 1
    # Each run's quad in texel units, mapped by its triangle's UV -> position map
    u = np.stack((c0, c1, c1, c0), axis=1).astype(np.float64)
    v = np.stack((r, r, r + 1, r + 1), axis=1).astype(np.float64)
    return _to_positions(V, F, T, t, u, v)


def _texels_inside(T, lo, hi, tris) -> tuple[NDArray, NDArray, NDArray]:
    """``(tri, row, col)`` of the texels whose centres lie in triangles ``tris``, in
    triangle, row, column order. Each texel row's span across the triangle comes from
    its edges; only the two texels at either end of a span are tested exactly."""
    # One entry per (triangle, texel row) of the triangle's UV box
    heights = np.maximum(hi[tris, 1] - lo[tris, 1] + 1, 0)
    tri = np.repeat(tris, heights)
    row = lo[tri, 1] + np.arange(len(tri)) - np.repeat(np.cumsum(heights) - heights, heights)
    y = row + 0.5
    # Where the row's centre line crosses the triangle's edges: the span [xl, xr]
    xl, xr = np.full(len(tri), np.inf), np.full(len(tri), -np.inf)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        pa, pb = T[tri, a], T[tri, b]
        dy = pb[:, 1] - pa[:, 1]
        crosses = ((pa[:, 1] - y) * (pb[:, 1] - y) <= 0) & (dy != 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = pa[:, 0] + (y - pa[:, 1]) * (pb[:, 0] - pa[:, 0]) / dy
        xl, xr = np.where(crosses, np.minimum(xl, x), xl), np.where(crosses, np.maximum(xr, x), xr)
    # Columns a texel wider on either side, within the box; the exact test decides the ends
    c_lo = np.maximum(np.ceil(np.where(np.isfinite(xl), xl, 0) - 0.5).astype(np.int64) - 1, lo[tri, 0])
    c_hi = np.minimum(np.floor(np.where(np.isfinite(xr), xr, -1) - 0.5).astype(np.int64) + 1, hi[tri, 0])
    widths = np.where(np.isfinite(xl), np.maximum(c_hi - c_lo + 1, 0), 0)
    span = np.repeat(np.arange(len(tri)), widths)
    col = c_lo[span] + np.arange(len(span)) - np.repeat(np.cumsum(widths) - widths, widths)
    tri, row = tri[span], row[span]
    edge = (col <= c_lo[span] + 1) | (col >= c_hi[span] - 1)
    keep = np.ones(len(col), dtype=bool)
    keep[edge] = _inside(T[tri[edge]], col[edge] + 0.5, row[edge] + 0.5)
    return tri[keep], row[keep], col[keep]


def _inside(T: NDArray, x: NDArray, y: NDArray) -> NDArray:
    """Whether points ``(x, y)`` lie in the triangles ``T`` (N, 3, 2), a point on an edge
    two triangles share in exactly one of them (the top-left rule, either winding)."""
    e1, e2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    winding = np.sign(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    inside = np.ones(len(T), dtype=bool)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        # Edge a -> b as it runs counter-clockwise; the point left of it, or on it for a top-left edge
        dx, dy = winding * (T[:, b, 0] - T[:, a, 0]), winding * (T[:, b, 1] - T[:, a, 1])
        base_x, base_y = T[:, a, 0], T[:, a, 1]
        side = dx * (y - base_y) - dy * (x - base_x)
        inside &= (side > 0) | ((side == 0) & ((dy < 0) | ((dy == 0) & (dx > 0))))
    return inside


def _lookup(image: NDArray, row: NDArray, col: NDArray, extension: str) -> NDArray:
    """``image[row, col]`` with texels outside the image found as ``extension`` says
    (CLIP: False, or 0, outside)."""
    H, W = image.shape
    if extension == "CLIP":
        inside = (row >= 0) & (row < H) & (col >= 0) & (col < W)
        return np.where(inside, image[np.clip(row, 0, H - 1), np.clip(col, 0, W - 1)], 0).astype(image.dtype)
    if extension == "EXTEND":
        return image[np.clip(row, 0, H - 1), np.clip(col, 0, W - 1)]
    if extension == "MIRROR":
        row, col = row % (2 * H), col % (2 * W)
        row, col = np.where(row < H, row, 2 * H - 1 - row), np.where(col < W, col, 2 * W - 1 - col)
        return image[row, col]
    return image[row % H, col % W]


def bilinear_upsample(values: NDArray, scale: int, extension: str = "REPEAT") -> NDArray:
    """``(H·scale, W·scale)``: ``values`` (H, W) interpolated bilinearly between texel
    centres (as a Linear Image Texture is) at the centres of a grid ``scale`` times finer."""
    H, W = values.shape
    if scale == 1:
        return values
    # Fine centres in texel coordinates, their lower-left texel and the weights
    fine_y = (np.arange(H * scale) + 0.5) / scale - 0.5
    fine_x = (np.arange(W * scale) + 0.5) / scale - 0.5
    y0, x0 = np.floor(fine_y).astype(np.int64), np.floor(fine_x).astype(np.int64)
    fy, fx = (fine_y - y0)[:, None], (fine_x - x0)[None, :]
    r0, c0 = y0[:, None], x0[None, :]

    def at(dr, dc):
        rows, cols = np.broadcast_arrays(r0 + dr, c0 + dc)
        return _lookup(values, rows, cols, extension)

    return ((1 - fy) * ((1 - fx) * at(0, 0) + fx * at(0, 1)) + fy * ((1 - fx) * at(1, 0) + fx * at(1, 1))).astype(values.dtype)


def _to_positions(V, F, T, t, u, v) -> NDArray:
    """``(R, 4, 3)`` positions of the texel-space points ``(u, v)`` (R, 4) on triangles ``t``."""
    P0, P1, P2 = V[F[t, 0]], V[F[t, 1]], V[F[t, 2]]
    T0, T1, T2 = T[t, 0], T[t, 1], T[t, 2]
    # Solve (u, v) = T0 + a (T1 − T0) + b (T2 − T0) for (a, b)
    e1, e2 = T1 - T0, T2 - T0
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    du, dv = u - T0[:, :1], v - T0[:, 1:]
    a = (du * e2[:, 1:] - dv * e2[:, :1]) / det[:, None]
    b = (dv * e1[:, :1] - du * e1[:, 1:]) / det[:, None]
    return P0[:, None] + a[..., None] * (P1 - P0)[:, None] + b[..., None] * (P2 - P0)[:, None]


# -- the vertex-alpha cut-out (NumPy) -----------------------------------------------------------


def vertex_cutout(arrays: dict, mask: VertexAlphaMask) -> tuple[dict | None, str]:
    """The mesh ``arrays`` (:func:`.meshes.mesh_arrays`, plus ``default_color``, the mesh's default
    colour attribute) clipped to where ``mask``'s interpolated opacity reaches its limit.

    Each triangle is kept whole, left out, or cut along the opacity's iso-line
    (:func:`.alpha_clip.clip_triangles`); the pieces' positions, corner normals, UVs and colours
    are interpolated from their triangle's, so they shade as the part of it they are.

    Returns
    -------
    (dict or None, str or None)
        The clipped arrays (no faces: transparent everywhere) and a line for the report; None
        (traced as it is) when the attribute is not there, the line saying so, or (no line) when
        every corner's opacity reaches the limit.
    """
    name = mask.layer or arrays.get("default_color") or ""
    rgba = (arrays.get("colors") or {}).get(name)
    if rgba is None:
        return None, f"opacity of {mask.material} from colour attribute {name!r}, which the mesh has not: traced opaque"
    # The opacity at each triangle corner, and the pieces where it reaches the limit
    value = rgba[..., 3] if mask.channel == "alpha" else colour_value(rgba, "luminance", True)
    opacity = 1.0 - value if mask.invert else value
    if (opacity >= mask.limit).all():
        return None, None  # opaque enough everywhere: the mesh as it is
    source, bary = clip_triangles(opacity, mask.limit)
    corners = arrays["vertices"][arrays["faces"]]  # (F, 3, 3)
    pieces = len(source)
    out = {"vertices": interpolate(corners, source, bary).reshape(-1, 3),
           "faces": np.arange(3 * pieces, dtype=np.int64).reshape(pieces, 3)}
    for key in ("normals", "uvs"):
        out[key] = None if arrays.get(key) is None else interpolate(arrays[key], source, bary)
    for key in ("material_index", "smooth"):
        out[key] = None if arrays.get(key) is None else arrays[key][source]
    out["colors"] = {k: interpolate(v, source, bary) for k, v in (arrays.get("colors") or {}).items()}
    whole = int(np.count_nonzero((opacity >= mask.limit).all(axis=1)))
    if not pieces:
        return out, (f"its opacity (the {mask.channel} of colour attribute {name}) is below the alpha threshold "
                     f"{mask.threshold:g} everywhere: fully transparent")
    return out, (f"vertex-alpha cut-out: {whole} of {len(opacity)} triangles kept whole, {pieces - whole} pieces "
                 f"cut where the interpolated {mask.channel} of colour attribute {name} reaches the alpha "
                 f"threshold {mask.threshold:g}")
