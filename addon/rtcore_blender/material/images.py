"""Images as the material reads them: pixels through bpy, and the one colour-space rule.

:func:`colour_space` says how Cycles reads an image's pixels (scene linear, or
sRGB decoded after the lookup); :func:`image_texture` turns an Image Texture
node's image into an :class:`rtcore.textures.ImageTexture` for the shader graph,
and :func:`opacity_values` reads a channel of it for the cut-out masks, both
with that rule.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..core import rtcore

#: Colour spaces whose pixels are scene linear as stored.
LINEAR_SPACES = ("Non-Color", "Linear Rec.709", "Linear", "Raw")

#: Cycles turns a colour into a value by its luminance, Rec. 709 weights in Blender's scene linear space.
LUMINANCE = (0.2126, 0.7152, 0.0722)


def colour_space(image) -> str | None:
    """``"Linear"`` (float images and the linear spaces), ``"sRGB"``, or None for another space."""
    space = image.colorspace_settings.name
    if image.is_float or space in LINEAR_SPACES:
        return "Linear"
    return "sRGB" if space == "sRGB" else None


def has_pixels(image) -> bool:
    """Whether ``image`` has pixels, once Blender is asked to read them (packed and file images
    load lazily)."""
    if image is None or not (image.size[0] and image.size[1]):
        return False
    if image.has_data:
        return True
    try:
        image.pixels[0]
    except (IndexError, RuntimeError):
        return False
    return bool(image.has_data)


def pixels_of(image) -> NDArray:
    """``(H, W, C)`` float32 pixels as stored (row 0 at the bottom)."""
    width, height = image.size
    channels = image.channels
    pixels = np.empty(width * height * channels, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(height, width, channels)


def image_texture(image, node, notes: list[str]):
    """Blender ``image`` read through bpy (files and packed data alike), as Cycles samples it
    (magenta when it cannot be read, with a note)."""
    textures = rtcore.textures
    name = image.name if image is not None else "(none)"
    if not has_pixels(image):
        notes.append(f"{node.name}: image {name} is missing (could not be read): rendered magenta")
        return textures.missing(name)
    space = colour_space(image)
    if space is None:
        notes.append(f"image {name}: colour space {image.colorspace_settings.name} read as sRGB")
        space = "sRGB"
    pixels = pixels_of(image)
    interpolation = node.interpolation if node.interpolation in textures.INTERPOLATIONS else "Linear"
    tiles = udim_tiles(image, notes) if image.source == "TILED" else None
    return textures.ImageTexture(pixels, interpolation, node.extension, space, name, alpha_mode(image), tiles)


def udim_tiles(image, notes: list[str]) -> dict | None:
    """A UDIM image's tiles, number -> ``(H, W, C)`` float32 pixels as stored (row 0 at the bottom),
    each read from its file with OpenImageIO (bpy's pixels hold one tile); None, noted, when a tile
    cannot be read (the image is then read as its first tile)."""
    import bpy
    import OpenImageIO as oiio

    pattern = bpy.path.abspath(image.filepath_raw or image.filepath, library=image.library)
    tiles = {}
    for tile in image.tiles:
        path = pattern.replace("<UDIM>", str(tile.number))
        found = oiio.ImageInput.open(path)
        if found is None:
            notes.append(f"image {image.name}: UDIM tile {tile.number} ({path}) could not be read: the image is "
                         "read as its first tile")
            return None
        try:
            pixels = found.read_image(format="float")
        finally:
            found.close()
        tiles[int(tile.number)] = np.ascontiguousarray(np.asarray(pixels, dtype=np.float32)[::-1])
    return tiles


def alpha_mode(image) -> str:
    """How Cycles associates the image's colour with its alpha (:mod:`rtcore.textures`): a float
    buffer is premultiplied as Blender holds it, non-colour data is never associated."""
    if image.colorspace_settings.name == "Non-Color":
        return "CHANNEL_PACKED"
    if image.is_float:
        return "PREMUL" if image.alpha_mode != "NONE" else "NONE"
    mode = getattr(image, "alpha_mode", "STRAIGHT")
    return mode if mode in rtcore.textures.ALPHA_MODES else "STRAIGHT"


def colour_value(pixels: NDArray, channel: str, linear: bool) -> NDArray:
    """``(H, W)`` float32: the luminance (or a channel) of ``pixels`` (H, W, C) in linear colour."""
    rgb = pixels[..., :3] if pixels.shape[-1] >= 3 else np.repeat(pixels[..., :1], 3, axis=-1)
    if not linear:
        # The sRGB transfer function undone, as Cycles reads an sRGB image's colour
        rgb = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    if channel == "luminance":
        return (rgb @ np.array(LUMINANCE, dtype=np.float32)).astype(np.float32)
    return rgb[..., ("red", "green", "blue").index(channel)].astype(np.float32)
