"""Pass images to files: a multilayer EXR as Blender writes it, and a PNG of Combined.

The EXR layout follows what Blender's own multilayer writer produces (measured
with bpy 4.5.17 and 5.3.1, Cycles, read back with OpenImageIO 3.0):

* bpy 4.5 writes ONE part holding every pass, channels named
  ``<view layer>.<pass>.<channel>``: ``ViewLayer.Combined.R/G/B/A``,
  ``ViewLayer.Depth.Z``, ``ViewLayer.IndexOB.X``, ``ViewLayer.Normal.X/Y/Z``,
  ``ViewLayer.Position.X/Y/Z``, all 32-bit float, ZIP compression, with the
  header attribute ``BlenderMultiChannel = "Blender V2.55.1 and newer"`` (by
  which Blender recognises its multilayer files).
* bpy 5.x writes one part (OIIO subimage) per pass, named
  ``ViewLayer.Combined``, ``ViewLayer.Depth``, ... with the same channel names,
  except that the object index pass is called ``Object Index``
  (``ViewLayer.Object Index.X``).
* Row 0 of every array is the top row of the image. Background depth is
  ``1e10`` (:data:`DEPTH_BACKGROUND`), background object index 0.

Pass names, channel letters and backgrounds come from :data:`rtcore.passes.PASSES`.

:func:`write_exr` writes the bpy 4.5 layout (single part); :func:`read_exr`
reads both layouts, and plain ``R/G/B/A`` files as Combined. Every write is
atomic (:mod:`rtcore.io.atomic`) and verified before it is installed: the
temporary file is read back whole (:func:`check_image`), so a full disk never
replaces a good image with a short one. :func:`is_whole_image` is the same
check for files already on disk (``--resume``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..passes import (
    DEFAULT_LAYER, DEPTH_BACKGROUND, EXR_PASSES, HEATMAP_PASSES, PASSES, PNG_PASSES, Pass, by_blender_name,
)
from .atomic import ShortWriteError, atomic_path

#: Header attribute by which Blender recognises its multilayer EXR files.
BLENDER_MULTICHANNEL = ("BlenderMultiChannel", "Blender V2.55.1 and newer")

_CHANNEL_ORDER = "RGBAXYZUVW"


class ImageFileError(ValueError):
    """An image file that cannot be read or written (one-line message naming the file)."""


def _oiio():
    import OpenImageIO as oiio

    return oiio


# -- EXR ----------------------------------------------------------------------------------


def exr_channels(passes: dict[str, NDArray], layer: str | None = DEFAULT_LAYER):
    """Channel names and the ``(H, W, C)`` float32 pixels of a multilayer EXR.

    Parameters
    ----------
    passes : dict
        rtcore pass name -> ``(H, W)`` or ``(H, W, C)`` array, as
        :func:`rtcore.render` returns (``combined`` ``(H, W, 4)``, ``depth``
        ``(H, W)``, ...). Unknown names are written as ``<Name>.X/Y/Z...``.
    layer : str or None
        View layer prefix (Blender's default ``"ViewLayer"``); None or ``""``
        writes ``Combined.R`` etc. without one.

    Returns
    -------
    names : tuple of str
    pixels : (H, W, C) float32
        An infinite background becomes the pass's ``file_background``
        (depth and distance: :data:`DEPTH_BACKGROUND`).
    """
    names, planes, size = [], [], None
    for name, image in passes.items():
        image = np.asarray(image)
        row = PASSES.get(name) or _unknown_pass(name)
        # One (H, W, C) block per pass
        block = image[..., None] if image.ndim == 2 else image
        if block.ndim != 3 or block.shape[2] > len(row.channels):
            raise ImageFileError(f"pass {name!r}: expected (H, W) or (H, W, <={len(row.channels)}), got {image.shape}")
        if size is None:
            size = block.shape[:2]
        elif block.shape[:2] != size:
            raise ImageFileError(f"pass {name!r}: size {block.shape[:2]} differs from {size} of the other passes")
        names += row.channel_names(layer, block.shape[2])
        planes.append(row.to_file(block))
    if not planes:
        raise ImageFileError("no passes to write")
    return tuple(names), np.ascontiguousarray(np.concatenate(planes, axis=2))


def _unknown_pass(name: str) -> Pass:
    """A row for a pass rtcore does not know: ``<Name>.X/Y/Z/W``, written as is."""
    return Pass(name, name.capitalize(), "XYZW", np.float32, 0.0, None, "VALUE")


def write_exr(
    path: str | os.PathLike,
    passes: dict[str, NDArray],
    *,
    layer: str | None = DEFAULT_LAYER,
    attributes: dict | None = None,
) -> Path:
    """Write the passes as one multilayer EXR (Blender 4.5's single-part layout).

    Parameters
    ----------
    path : path-like
        The ``.exr`` file; written atomically.
    passes : dict
        rtcore pass name -> image (see :func:`exr_channels`).
    layer : str or None
        View layer prefix of the channel names.
    attributes : dict, optional
        Extra string/number header attributes.

    Returns
    -------
    Path
    """
    oiio = _oiio()
    path = Path(path)
    names, pixels = exr_channels(passes, layer)
    H, W, C = pixels.shape
    spec = oiio.ImageSpec(W, H, C, "float")
    spec.channelnames = names
    spec.attribute("compression", "zip")
    spec.attribute(*BLENDER_MULTICHANNEL)
    spec.attribute("PixelAspectRatio", 1.0)
    spec.attribute("Software", "rtcore")
    for key, value in (attributes or {}).items():
        spec.attribute(key, value)
    with atomic_path(path, verify=lambda tmp: check_image(tmp, (H, W, C), path)) as tmp:
        _write_oiio(oiio, tmp, spec, pixels, path)
    return path


def _write_oiio(oiio, tmp: Path, spec, pixels: NDArray, path: Path) -> None:
    out = oiio.ImageOutput.create(str(tmp))
    if out is None:
        raise ImageFileError(f"{path}: cannot create an image writer: {oiio.geterror()}")
    try:
        if not out.open(str(tmp), spec):
            raise OSError(f"{path}: cannot open for writing: {out.geterror()}")
        if not out.write_image(pixels):
            raise OSError(f"{path}: cannot write: {out.geterror()}")
    finally:
        if not out.close():
            raise OSError(f"{path}: cannot write: {out.geterror()}")


def _split_channel(name: str) -> tuple[str, str, str]:
    """``"ViewLayer.Depth.Z"`` -> ``("ViewLayer", "Depth", "Z")``; bare ``"R"`` is Combined's."""
    parts = name.rsplit(".", 2)
    if len(parts) == 1:
        return "", "Combined", parts[0]
    if len(parts) == 2:
        return "", parts[0], parts[1]
    return parts[0], parts[1], parts[2]


def read_exr(path: str | os.PathLike, *, names: str = "rtcore", layer: str | None = None) -> dict[str, NDArray]:
    """Read the passes of a multilayer EXR: Blender's (either layout) or ours.

    Parameters
    ----------
    path : path-like
    names : {"rtcore", "blender"}
        Key the result by rtcore pass names (``"combined"``, ``"depth"``,
        ``"index"``, ``"normal"``, ``"position"``, ...; passes rtcore does not
        know keep their Blender name) or by Blender pass names (``"Combined"``,
        ``"Depth"``, ``"IndexOB"``, ...). ``"Object Index"`` (bpy 5) is ``IndexOB``.
    layer : str, optional
        View layer to read; default the first one in the file.

    Returns
    -------
    dict
        Pass -> float32 array ``(H, W)`` for one channel, else ``(H, W, C)``
        (channels in ``RGBA`` / ``XYZ`` order), row 0 at the top, values as
        stored (background depth ``1e10``).
    """
    if names not in ("rtcore", "blender"):
        raise ValueError(f"read_exr names={names!r}: expected 'rtcore' or 'blender'")
    oiio = _oiio()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        reason = " ".join(oiio.geterror().split()) or "unknown format"
        raise ImageFileError(f"{path}: cannot read as an image: {reason}")
    try:
        found = _channels_by_pass(inp, path)
    finally:
        inp.close()
    layers = list(dict.fromkeys(lay for lay, _ in found))
    if layer is None:
        layer = layers[0] if layers else ""
    elif layer not in layers:
        raise ImageFileError(f"{path}: no view layer {layer!r} (found {', '.join(map(repr, layers))})")
    out = {}
    for (lay, blender), channels in found.items():
        if lay == layer:
            row = by_blender_name(blender)
            key = row.name if names == "rtcore" and row is not None else blender
            out[key] = _stack_channels(channels)
    return out


def _channels_by_pass(inp, path: Path) -> dict[tuple[str, str], dict[str, NDArray]]:
    """Every channel of every subimage: ``(layer, Blender pass) -> {letter: (H, W) float32}``,
    Blender's other names of a pass (bpy 5's ``Object Index``) folded into the table's."""
    found: dict[tuple[str, str], dict[str, NDArray]] = {}
    k = 0
    while inp.seek_subimage(k, 0):
        spec = inp.spec()
        # The explicit form: the short one returns zeros after the first subimage (OIIO 3.0)
        pixels = inp.read_image(k, 0, 0, spec.nchannels, "float")
        if pixels is None:
            raise ImageFileError(f"{path}: subimage {k}: cannot read: {inp.geterror()}")
        pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
        for c, channel in enumerate(spec.channelnames):
            lay, blender, letter = _split_channel(channel)
            row = by_blender_name(blender)
            blender = row.blender if row is not None else blender
            found.setdefault((lay, blender), {})[letter] = pixels[:, :, c]
        k += 1
    return found


def _stack_channels(channels: dict[str, NDArray]) -> NDArray:
    """One pass's channels as ``(H, W)`` (one) or ``(H, W, C)`` in ``RGBA`` / ``XYZ`` order."""
    def order(letter):
        return (_CHANNEL_ORDER.find(letter) if letter in _CHANNEL_ORDER else len(_CHANNEL_ORDER), letter)

    image = np.stack([channels[c] for c in sorted(channels, key=order)], axis=2)
    return image[:, :, 0] if image.shape[2] == 1 else image


# -- PNG ----------------------------------------------------------------------------------


def srgb_encode(linear: NDArray) -> NDArray:
    """The sRGB transfer function (IEC 61966-2-1) of linear values clipped to [0, 1].

    Parameters
    ----------
    linear : (...) float

    Returns
    -------
    (...) float64 in [0, 1]; NaN becomes 0.
    """
    x = np.clip(np.nan_to_num(np.asarray(linear, dtype=np.float64), nan=0.0), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def png_pixels(combined: NDArray, alpha: bool = False) -> NDArray:
    """(H, W, 3 or 4) uint8: Combined sRGB-encoded (alpha, if kept, stays linear)."""
    combined = np.asarray(combined)
    if combined.ndim != 3 or combined.shape[2] not in (3, 4):
        raise ImageFileError(f"combined pass: expected (H, W, 3) or (H, W, 4), got {combined.shape}")
    rgb = srgb_encode(combined[..., :3])
    if alpha and combined.shape[2] == 4:
        a = np.clip(np.nan_to_num(combined[..., 3:4].astype(np.float64), nan=0.0), 0.0, 1.0)
        rgb = np.concatenate((rgb, a), axis=2)
    return np.floor(rgb * 255.0 + 0.5).astype(np.uint8)


def write_png(path: str | os.PathLike, combined: NDArray, *, alpha: bool = False) -> Path:
    """Write the Combined pass as an 8-bit sRGB PNG (atomically).

    Parameters
    ----------
    path : path-like
    combined : (H, W, 3) or (H, W, 4) float
        Linear RGB(A), as :func:`rtcore.render` returns.
    alpha : bool
        Keep the alpha channel (RGBA PNG); default RGB, as Blender with an
        opaque film. The sRGB curve is Blender's "Standard" view transform.
    """
    return write_uint8(path, png_pixels(combined, alpha), colorspace="sRGB")


def write_uint8(path: str | os.PathLike, pixels: NDArray, colorspace: str | None = None) -> Path:
    """Write ``(H, W, C)`` uint8 pixels (row 0 at the top) atomically, by OIIO."""
    oiio = _oiio()
    path = Path(path)
    pixels = np.ascontiguousarray(pixels)
    H, W, C = pixels.shape
    spec = oiio.ImageSpec(W, H, C, "uint8")
    if colorspace:
        spec.attribute("oiio:ColorSpace", colorspace)
    spec.attribute("Software", "rtcore")
    with atomic_path(path, verify=lambda tmp: check_image(tmp, (H, W, C), path)) as tmp:
        _write_oiio(oiio, tmp, spec, pixels, path)
    return path


def read_png(path: str | os.PathLike) -> NDArray:
    """(H, W, C) uint8 pixels of a PNG, row 0 at the top."""
    oiio = _oiio()
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        reason = " ".join(oiio.geterror().split()) or "unknown format"
        raise ImageFileError(f"{path}: cannot read as an image: {reason}")
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, spec.nchannels, "uint8")
    finally:
        inp.close()
    return np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels)


# -- checks of written files ---------------------------------------------------------------

#: The last 12 bytes of every whole PNG: the IEND chunk (length 0, type, CRC).
PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"


def check_image(path: str | os.PathLike, shape: tuple[int, int, int] | None = None,
                target: str | os.PathLike | None = None) -> None:
    """Raise :class:`ShortWriteError` unless ``path`` reads back whole.

    Parameters
    ----------
    path : path-like
        A PNG or EXR just written (or found on disk).
    shape : (H, W, C), optional
        The size it must have.
    target : path-like, optional
        The name the message gives (the output the user asked for, not the
        hidden temporary file).

    Every pixel is decoded (OpenImageIO reports a truncated EXR or PNG only
    then) and a PNG must end with its ``IEND`` chunk.
    """
    oiio = _oiio()
    path, name = Path(path), Path(target if target is not None else path)
    if path.suffix.lower() == ".png":
        with open(path, "rb") as f:
            f.seek(max(0, path.stat().st_size - len(PNG_END)))
            if f.read() != PNG_END:
                raise ShortWriteError(f"{name}: the written PNG is truncated (disk full?); nothing was installed")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ShortWriteError(f"{name}: the written file does not read back as an image "
                              f"({' '.join(oiio.geterror().split()) or 'unknown format'}); nothing was installed")
    try:
        spec = inp.spec()
        found = (spec.height, spec.width, spec.nchannels)
        if shape is not None and found != tuple(shape):
            raise ShortWriteError(f"{name}: the written image reads back as {found}, not {tuple(shape)}")
        k = 0
        while inp.seek_subimage(k, 0):
            pixels = inp.read_image(k, 0, 0, inp.spec().nchannels, "float")
            if pixels is None:
                raise ShortWriteError(f"{name}: the written image is truncated ({' '.join(inp.geterror().split())})")
            k += 1
    finally:
        inp.close()


def is_whole_image(path: str | os.PathLike) -> bool:
    """Whether ``path`` is an image file that reads back whole (:func:`check_image`)."""
    path = Path(path)
    if not path.is_file() or path.stat().st_size == 0:
        return False
    try:
        check_image(path)
    except OSError:
        return False
    return True


# -- heatmaps ----------------------------------------------------------------------------

#: Anchor colours of the heatmap (black, purple, red, orange, pale yellow), evenly spaced.
HEATMAP_COLORS = np.array(
    [[0.0, 0.0, 0.0], [0.34, 0.06, 0.43], [0.80, 0.20, 0.28], [0.98, 0.55, 0.04], [0.99, 1.0, 0.64]]
)


def heatmap_pixels(counts: NDArray, vmax: float | None = None) -> NDArray:
    """(H, W, 3) uint8 colours of per-pixel counts (the ``visits`` or ``tests`` pass),
    on a logarithmic scale: ``log(1 + count) / log(1 + vmax)``.

    Parameters
    ----------
    counts : (H, W) int or float
    vmax : float, optional
        The count shown brightest (default: the image's 99.5th percentile, so
        that a few extreme pixels do not darken the rest); give one value to
        put heatmaps of several structures on one scale.
    """
    counts = np.asarray(counts, dtype=np.float64)
    if counts.ndim != 2:
        raise ImageFileError(f"heatmap: expected an (H, W) count image, got {counts.shape}")
    top = float(vmax) if vmax is not None else float(np.percentile(counts, 99.5)) if counts.size else 0.0
    x = np.clip(np.log1p(counts) / np.log1p(top), 0.0, 1.0) if top > 0 else np.zeros_like(counts)
    # Piecewise-linear ramp through the anchor colours
    position = x * (len(HEATMAP_COLORS) - 1)
    k = np.minimum(position.astype(int), len(HEATMAP_COLORS) - 2)
    f = (position - k)[..., None]
    rgb = HEATMAP_COLORS[k] * (1 - f) + HEATMAP_COLORS[k + 1] * f
    return np.floor(rgb * 255.0 + 0.5).astype(np.uint8)


def write_heatmap(path: str | os.PathLike, counts: NDArray, vmax: float | None = None) -> Path:
    """Write per-pixel counts as a heatmap PNG (atomically); see :func:`heatmap_pixels`."""
    return write_uint8(path, heatmap_pixels(counts, vmax))


# -- by extension -------------------------------------------------------------------------

OUTPUT_FORMATS = (".exr", ".png")

#: The pass a PNG shows as the picture itself (Combined), and the words for the heatmap ones.
_PNG_IMAGE = next(name for name, row in PASSES.items() if row.png == "image")
_HEATMAPS = " or ".join(HEATMAP_PASSES)


def passes_for(path: str | os.PathLike, requested=None) -> tuple[str, ...]:
    """The passes to render for the output ``path``.

    An EXR holds ``requested`` (default :data:`EXR_PASSES`); a PNG holds one
    image: Combined, or a heatmap of ``visits`` or ``tests`` (the first asked for).
    """
    path = Path(path)
    if path.suffix.lower() == ".exr":
        return tuple(requested or EXR_PASSES)
    if path.suffix.lower() != ".png":
        raise ImageFileError(f"{path}: unsupported output format {path.suffix or '(none)'!r} (expected .exr or .png)")
    shown = [name for name in (requested or (_PNG_IMAGE,)) if name in PNG_PASSES]
    if not shown:
        raise ImageFileError(f"{path}: a PNG shows the {_PNG_IMAGE} pass (or {_HEATMAPS}, as a heatmap); "
                             f"--passes {','.join(requested)} has none of them")
    return (_PNG_IMAGE,) if _PNG_IMAGE in shown else (shown[0],)


def write_passes(path: str | os.PathLike, passes: dict[str, NDArray], **kwargs) -> Path:
    """Write ``passes`` to ``path`` by its extension: ``.exr`` all of them,
    ``.png`` the Combined pass (or, without it, a heatmap of ``visits`` or ``tests``)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".exr":
        return write_exr(path, passes, **kwargs)
    if suffix == ".png":
        if _PNG_IMAGE in passes:
            return write_png(path, passes[_PNG_IMAGE], **kwargs)
        for name in HEATMAP_PASSES:
            if name in passes:
                return write_heatmap(path, passes[name])
        raise ImageFileError(f"{path}: a PNG needs the {_PNG_IMAGE} pass (or {_HEATMAPS}, as a heatmap)")
    raise ImageFileError(f"{path}: unsupported output format {suffix or '(none)'!r} (expected .exr or .png)")
