"""Image textures sampled as Cycles samples them (``kernel/device/cpu/image.h``).

An :class:`ImageTexture` holds its pixels as the file stores them (row 0 at the
bottom, as Blender's images), in the image's colour space; :meth:`sample`
looks up texture coordinates ``(u, v)`` with Cycles' rules:

- ``Closest``: the texel ``floor(u·W), floor(v·H)``;
- ``Linear``: bilinear between the four texels around ``u·W − ½, v·H − ½``;
- ``Cubic`` (and ``Smart``): the uniform cubic B-spline over 4 × 4 texels;
- extension ``REPEAT`` wraps, ``EXTEND`` clamps to the edge texels, ``CLIP``
  gives transparent black outside [0, 1]² (and reads 0 beyond the edge when
  interpolating), ``MIRROR`` reflects.

An sRGB image is interpolated as stored and converted to linear after the
lookup (as Cycles does for 8-bit sRGB textures); linear and non-colour data are
used as they are. Alpha as Cycles (``ImageManager`` associates a straight image's alpha
when it loads it, ``kernel/svm/image.h`` ``svm_image_texture``): the texels of an image
whose ``alpha_mode`` is ``STRAIGHT`` are premultiplied by their alpha as stored (before the
sRGB decoding), ``PREMUL`` ones are so already; the lookup interpolates them and, when the
node's Alpha is used (``unassociate``), divides the colour by the interpolated alpha (where
it is neither 0 nor 1), before the sRGB decoding. So an image's Color output is
premultiplied when its Alpha is not used. ``CHANNEL_PACKED`` and ``NONE`` keep the colour as
stored (``NONE`` reads alpha 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

INTERPOLATIONS = ("Linear", "Closest", "Cubic", "Smart")
EXTENSIONS = ("REPEAT", "EXTEND", "CLIP", "MIRROR")
#: Blender's image alpha modes (``Image.alpha_mode``)
ALPHA_MODES = ("STRAIGHT", "PREMUL", "CHANNEL_PACKED", "NONE")

#: The colour a missing image renders in (Blender's and Cycles' magenta).
MISSING_COLOR = (1.0, 0.0, 1.0, 1.0)


def srgb_to_linear(x: NDArray) -> NDArray:
    """The sRGB decoding (IEC 61966-2-1) of encoded values ``x``."""
    x = np.asarray(x, dtype=np.float64)
    return np.where(x <= 0.04045, x / 12.92, np.power(np.maximum(x + 0.055, 0.0) / 1.055, 2.4))


def _wrap(i: NDArray, size: int, extension: str) -> NDArray:
    """Texel indices ``i`` mapped into ``[0, size)`` by the extension (CLIP: clamped, masked elsewhere)."""
    if extension == "REPEAT":
        return np.mod(i, size)
    if extension == "MIRROR":
        period = np.mod(i, 2 * size)
        return np.where(period < size, period, 2 * size - 1 - period)
    return np.clip(i, 0, size - 1)


@dataclass
class ImageTexture:
    """An image's texels and how Cycles reads them.

    Attributes
    ----------
    pixels : (H, W, 4) float32
        RGBA as stored, row 0 at the bottom (Blender's order).
    interpolation : str
        One of :data:`INTERPOLATIONS`.
    extension : str
        One of :data:`EXTENSIONS`.
    colorspace : str
        ``"sRGB"`` (decoded after the lookup) or anything else (used as is).
    name : str
        The image's name (for messages).
    alpha_mode : str
        One of :data:`ALPHA_MODES` (how Cycles associates the colour with the alpha).
    """

    pixels: NDArray
    interpolation: str = "Linear"
    extension: str = "REPEAT"
    colorspace: str = "sRGB"
    name: str = ""
    alpha_mode: str = "STRAIGHT"
    #: a UDIM image's tiles: number (1001 + u + 10 v) -> (H, W, C) pixels, each read as ``pixels``
    #: is (``pixels`` itself is unused then); None for a single image
    tiles: dict | None = None

    def __post_init__(self):
        pixels = np.asarray(self.pixels, dtype=np.float32)
        if pixels.ndim == 2:
            pixels = pixels[..., None]
        if pixels.ndim != 3 or pixels.shape[2] not in (1, 3, 4) or 0 in pixels.shape:
            raise ValueError(f"image {self.name!r}: expected (H, W, 1, 3 or 4) pixels, got {pixels.shape}")
        if pixels.shape[2] == 1:
            pixels = np.repeat(pixels, 3, axis=2)
        if pixels.shape[2] == 3:
            pixels = np.concatenate((pixels, np.ones(pixels.shape[:2] + (1,), np.float32)), axis=2)
        self.pixels = pixels
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"image {self.name!r}: interpolation {self.interpolation!r}: expected one of "
                             f"{', '.join(INTERPOLATIONS)}")
        if self.extension not in EXTENSIONS:
            raise ValueError(f"image {self.name!r}: extension {self.extension!r}: expected one of {', '.join(EXTENSIONS)}")
        if self.alpha_mode not in ALPHA_MODES:
            raise ValueError(f"image {self.name!r}: alpha mode {self.alpha_mode!r}: expected one of "
                             f"{', '.join(ALPHA_MODES)}")
        self._texels = None
        self._tiles = None if self.tiles is None else {
            int(number): ImageTexture(tile, self.interpolation, self.extension, self.colorspace,
                                      f"{self.name} tile {number}", self.alpha_mode)
            for number, tile in self.tiles.items()}

    @property
    def texels(self) -> NDArray:
        """(H, W, 4) float32 what the lookups interpolate: the pixels with their alpha associated
        as Cycles loads them (a straight image premultiplied; ``NONE``: alpha 1)."""
        if self._texels is None:
            texels = self.pixels
            if self.alpha_mode == "STRAIGHT" and (texels[..., 3] != 1).any():
                texels = np.concatenate((texels[..., :3] * texels[..., 3:], texels[..., 3:]), axis=2)
            elif self.alpha_mode == "NONE":
                texels = np.concatenate((texels[..., :3], np.ones_like(texels[..., 3:])), axis=2)
            self._texels = texels
        return self._texels

    def sample(self, uv: NDArray, unassociate: bool = True) -> NDArray:
        """(N, 4) linear RGBA at texture coordinates ``uv`` (N, 2); with ``unassociate`` (the
        node's Alpha is used) the colour divided by the alpha, else premultiplied (Cycles' rule,
        see the module's notes)."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        if self._tiles is not None:
            return self._sample_tiles(uv, unassociate)
        if self.interpolation == "Closest":
            rgba = self._closest(uv)
        elif self.interpolation == "Linear":
            rgba = self._filtered(uv, _linear_weights, 2)
        else:
            rgba = self._filtered(uv, _bspline_weights, 4)
        if self.extension == "CLIP" and self.interpolation == "Closest":
            outside = (uv < 0).any(axis=1) | (uv > 1).any(axis=1)
            rgba = np.where(outside[:, None], 0.0, rgba)
        if unassociate and self.alpha_mode in ("STRAIGHT", "PREMUL"):
            alpha = rgba[:, 3:]
            partial = (alpha != 0) & (alpha != 1)
            rgba = np.concatenate((np.where(partial, rgba[:, :3] / np.where(partial, alpha, 1.0), rgba[:, :3]),
                                   alpha), axis=1)
        if self.colorspace == "sRGB":
            rgba = np.concatenate((srgb_to_linear(rgba[:, :3]), rgba[:, 3:]), axis=1)
        return rgba

    def _sample_tiles(self, uv: NDArray, unassociate: bool) -> NDArray:
        """(N, 4) a UDIM image as Cycles reads it (``svm_image_texture``): the tile ``1001 + 10
        floor(v) + floor(u)`` (u in [0, 10), v >= 0) at the coordinates within it; magenta where
        there is no such tile (Cycles' missing image)."""
        tx, ty = np.floor(uv[:, 0]), np.floor(uv[:, 1])
        number = np.where((tx >= 0) & (ty >= 0) & (tx < 10), 1001 + 10 * ty + tx, -1).astype(np.int64)
        out = np.tile(np.asarray(MISSING_COLOR, dtype=np.float64), (len(uv), 1))
        # One lookup per tile the hits fall in (a loop over tiles)
        for tile in np.unique(number):
            rows = number == tile
            if int(tile) in self._tiles:
                out[rows] = self._tiles[int(tile)].sample(uv[rows] - np.stack((tx[rows], ty[rows]), axis=1),
                                                          unassociate)
        return out

    def _closest(self, uv: NDArray) -> NDArray:
        H, W, _ = self.pixels.shape
        ix = _wrap(np.floor(uv[:, 0] * W).astype(np.int64), W, self.extension)
        iy = _wrap(np.floor(uv[:, 1] * H).astype(np.int64), H, self.extension)
        return self.texels[iy, ix].astype(np.float64)

    def _filtered(self, uv: NDArray, weights, taps: int) -> NDArray:
        """Separable filter over ``taps × taps`` texels starting ``taps/2 − 1`` before the one below."""
        H, W, _ = self.pixels.shape
        fx, fy = uv[:, 0] * W - 0.5, uv[:, 1] * H - 0.5
        x0, y0 = np.floor(fx), np.floor(fy)
        wx, wy = weights(fx - x0), weights(fy - y0)
        first = 1 - taps // 2
        out = np.zeros((len(uv), 4))
        # Weighted sum over the taps (a loop over 2 or 4 offsets, vectorised over the points)
        for j in range(taps):
            iy = y0.astype(np.int64) + first + j
            inside_y = (iy >= 0) & (iy < H)
            row = _wrap(iy, H, self.extension)
            for i in range(taps):
                ix = x0.astype(np.int64) + first + i
                texel = self.texels[row, _wrap(ix, W, self.extension)].astype(np.float64)
                if self.extension == "CLIP":  # beyond the edge reads transparent black
                    texel = np.where((inside_y & (ix >= 0) & (ix < W))[:, None], texel, 0.0)
                out += (wx[:, i] * wy[:, j])[:, None] * texel
        return out


def _linear_weights(t: NDArray) -> NDArray:
    """(N, 2) bilinear weights of fractions ``t`` (N,)."""
    return np.stack((1 - t, t), axis=1)


def _bspline_weights(t: NDArray) -> NDArray:
    """(N, 4) Cycles' uniform cubic B-spline weights (``SET_CUBIC_SPLINE_WEIGHTS``) of fractions ``t``."""
    return np.stack((
        ((-1.0 / 6.0 * t + 0.5) * t - 0.5) * t + 1.0 / 6.0,
        ((0.5 * t - 1.0) * t) * t + 2.0 / 3.0,
        ((-0.5 * t + 0.5) * t + 0.5) * t + 1.0 / 6.0,
        (1.0 / 6.0) * t * t * t,
    ), axis=1)


def missing(name: str) -> ImageTexture:
    """The 1 × 1 magenta texture a missing image ``name`` renders as."""
    return ImageTexture(np.array([[MISSING_COLOR]], np.float32), "Closest", "REPEAT", "Linear", name)
