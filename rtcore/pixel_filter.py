"""The film's pixel filter: where in (and around) a pixel path mode's camera samples fall.

Cycles (``scene/film.cpp``) does filter importance sampling: it tabulates the inverted CDF of
the 1-D filter (``filter_func_box``, ``filter_func_gaussian``, ``filter_func_blackman_harris``)
once, and each camera sample's raster position is the pixel's corner plus the table read at the
sample's two uniform numbers, separably in x and y (``kernel/camera/camera.h``, ``camera_sample``;
``lookup_table_read``). No weights: the samples themselves have the filter's distribution.
Blender's Film > Pixel Filter: ``scene.cycles.pixel_filter_type`` and ``filter_width`` (pixels;
default Blackman-Harris 1.5). A Blackman-Harris filter of width ``w`` reaches ``w`` pixels from the
pixel's centre, a Gaussian ``1.5 w`` (its sigma ``w / 4``), a box ``w / 2``.

This module builds that table as Cycles does (float32, its quirks included: the CDF of 1023 steps,
the symmetric inversion, the last entry left 0) and reads it (:func:`sample`). The box one pixel
wide is the identity (the offsets are the uniform numbers themselves), as rtcore always had it.
"""

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

#: Blender's Film > Pixel Filter types (``scene.cycles.pixel_filter_type``)
PIXEL_FILTERS = ("BOX", "GAUSSIAN", "BLACKMAN_HARRIS")
#: The inverted CDF's entries (Cycles' ``FILTER_TABLE_SIZE``, ``kernel/types.h``)
FILTER_TABLE_SIZE = 1024


def check(kind: str, width: float):
    """Raise ValueError unless ``kind`` is one of :data:`PIXEL_FILTERS` and ``width`` is positive."""
    if kind not in PIXEL_FILTERS:
        raise ValueError(f"pixel_filter {kind!r}: expected one of {', '.join(PIXEL_FILTERS)}")
    if not float(width) > 0.0:
        raise ValueError(f"filter_width {width!r}: expected a positive width in pixels")


def is_unit_box(kind: str, width: float) -> bool:
    """Whether the filter is the box one pixel wide (the samples are the uniform numbers)."""
    return kind == "BOX" and float(width) == 1.0


def weight(kind: str, v: NDArray, width: float) -> NDArray:
    """Cycles' ``filter_func_*`` at distances ``v`` (any shape, float32) from the pixel's centre,
    for the table's ``width`` (already scaled: x3 for Gaussian, x2 for Blackman-Harris)."""
    v = np.asarray(v, np.float32)
    w = np.float32(width)
    if kind == "GAUSSIAN":
        v = v * (np.float32(6.0) / w)
        return np.exp(np.float32(-2.0) * v * v)
    if kind == "BLACKMAN_HARRIS":
        v = np.float32(2.0 * np.pi) * (v / w + np.float32(0.5))
        return (np.float32(0.35875) - np.float32(0.48829) * np.cos(v) + np.float32(0.14128) * np.cos(2 * v)
                - np.float32(0.01168) * np.cos(3 * v))
    return np.ones_like(v)


@lru_cache(maxsize=8)
def table(kind: str, width: float) -> NDArray:
    """The (FILTER_TABLE_SIZE,) float32 inverted CDF of the filter: entry ``i`` is the raster
    offset from the pixel's corner of the uniform number ``i / (FILTER_TABLE_SIZE - 1)``
    (Cycles' ``filter_table``: ``util_cdf_inverted(..., make_symmetric=true)``). Built once
    per filter and kept (read-only)."""
    check(kind, width)
    w = np.float32(width) * np.float32({"BOX": 1.0, "GAUSSIAN": 3.0, "BLACKMAN_HARRIS": 2.0}[kind])
    reach = w * np.float32(0.5)  # the CDF over [0, reach]: half the filter
    # The CDF of |filter| at `steps` points (util_cdf_evaluate(resolution - 1, ...)), normalised
    steps = FILTER_TABLE_SIZE - 1
    x = reach * np.arange(steps, dtype=np.float32) / np.float32(steps - 1)
    cdf = np.concatenate(([np.float32(0.0)], np.cumsum(np.abs(weight(kind, x, w)), dtype=np.float32)))
    cdf = (cdf * (np.float32(1.0) / cdf[-1])).astype(np.float32)
    cdf[-1] = 1.0
    # Its inverse at the uniform numbers of the half table, mirrored (util_cdf_invert, symmetric)
    half = (FILTER_TABLE_SIZE - 1) // 2
    u = np.arange(half + 1, dtype=np.float32) / np.float32(half)
    index = np.searchsorted(cdf, u, side="right")  # std::upper_bound
    inside = index < len(cdf) - 1
    safe = np.minimum(index, len(cdf) - 2)
    with np.errstate(divide="ignore", invalid="ignore"):  # a flat step (outside) is not used
        t = np.where(inside, (u - cdf[safe]) / (cdf[safe + 1] - cdf[safe]), np.float32(0.0)).astype(np.float32)
    index = np.where(inside, index, len(cdf) - 1).astype(np.float32)
    y = ((index + t) / np.float32(FILTER_TABLE_SIZE - 1)) * (np.float32(2.0) * reach)
    out = np.zeros(FILTER_TABLE_SIZE, np.float32)  # entry FILTER_TABLE_SIZE - 1 stays 0, as Cycles'
    out[half:2 * half + 1] = np.float32(0.5) * (np.float32(1.0) + y)
    out[half - np.arange(half + 1)] = np.float32(0.5) * (np.float32(1.0) - y)
    out.flags.writeable = False
    return out


def sample(kind: str, width: float, u: NDArray) -> NDArray:
    """Raster offsets from the pixel's corner (same shape as ``u``, float64) of uniform numbers
    ``u`` in [0, 1): ``u`` itself for the box one pixel wide, else the filter's table read with
    linear interpolation (Cycles' ``lookup_table_read``)."""
    u = np.asarray(u, np.float64)
    if is_unit_box(kind, width):
        return u
    values = table(kind, float(width)).astype(np.float64)
    x = np.clip(u, 0.0, 1.0) * (FILTER_TABLE_SIZE - 1)
    index = np.minimum(x.astype(np.int64), FILTER_TABLE_SIZE - 1)
    following = np.minimum(index + 1, FILTER_TABLE_SIZE - 1)
    t = x - index
    return (1.0 - t) * values[index] + t * values[following]


def pixel_offsets(kind: str, width: float, u: NDArray) -> NDArray:
    """Camera samples' offsets (N, 2) from their pixel's top left corner (rtcore's rows run down)
    of uniform numbers ``u`` (N, 2): :func:`sample` of each column, the rows' read upwards from
    the pixel's bottom edge, as Cycles' raster y runs up (the table is symmetric but for its last
    entry). The box one pixel wide returns ``u`` itself."""
    if is_unit_box(kind, width):
        return np.asarray(u, np.float64)
    offsets = sample(kind, width, u)
    offsets[:, 1] = 1.0 - offsets[:, 1]
    return offsets
