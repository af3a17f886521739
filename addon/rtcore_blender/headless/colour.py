"""Headless PNGs as Blender writes them: the scene's colour management through Blender's own OCIO config.

Blender turns a render's linear Combined into a PNG's display values with its
display processor: scale by ``2^exposure`` in scene-linear, the look, the view
transform (Standard, Filmic, AgX, ...) to the display device, then the power
``1 / gamma``. :func:`display_pixels` does the same steps with OpenImageIO's
``ociodisplay`` and the ``config.ocio`` bpy ships (its
``datafiles/colormanagement``); :func:`view_settings` reads them from a scene
(in the Blender child), :func:`write_output` writes a render with them.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


def blender_config() -> str:
    """Path of Blender's OCIO configuration (inside bpy's datafiles)."""
    import bpy

    return os.path.join(bpy.utils.resource_path("LOCAL"), "datafiles", "colormanagement", "config.ocio")


def view_settings(scene) -> dict:
    """The colour management a render of ``scene`` is saved with (plain values, picklable)."""
    view = scene.view_settings
    return {
        "config": blender_config(),
        "display": scene.display_settings.display_device,
        "view": view.view_transform,
        "look": "" if view.look in ("None", "NONE", "") else view.look,
        "exposure": float(view.exposure),
        "gamma": float(view.gamma),
        "curve_mapping": bool(getattr(view, "use_curve_mapping", False)),
    }


def display_values(combined: NDArray, settings: dict) -> NDArray:
    """(H, W, 3) float32 display values in [0, 1] of a linear Combined (H, W, 3 or 4).

    Parameters
    ----------
    combined : (H, W, 3) or (H, W, 4) float
        Scene-linear RGB(A) (Linear Rec.709, Blender's scene_linear role).
    settings : dict
        :func:`view_settings`.
    """
    import OpenImageIO as oiio

    rgb = np.ascontiguousarray(np.asarray(combined, dtype=np.float32)[..., :3])
    rgb = rgb * np.float32(2.0 ** settings["exposure"])
    H, W, _ = rgb.shape
    source = oiio.ImageBuf(oiio.ImageSpec(W, H, 3, "float"))
    source.set_pixels(oiio.ROI(0, W, 0, H, 0, 1, 0, 3), rgb)
    space = "scene_linear"
    if settings["look"]:
        # As Blender: the look from scene-linear to its process space, then the view from there
        space = look_process_space(settings["config"], settings["look"])
        source = oiio.ImageBufAlgo.ociolook(source, settings["look"], "scene_linear", space, False,
                                            colorconfig=settings["config"])
    shown = oiio.ImageBufAlgo.ociodisplay(source, settings["display"], settings["view"], space, "", False,
                                          colorconfig=settings["config"])
    if shown.has_error:
        raise ValueError(f"colour management {settings['view']!r} / {settings['display']!r}: {shown.geterror()}")
    out = np.asarray(shown.get_pixels(oiio.FLOAT), dtype=np.float32).reshape(H, W, 3)
    gamma = settings["gamma"]
    if gamma != 1.0:
        out = np.power(np.maximum(out, 0.0), np.float32(1.0 / max(gamma, 1e-5)))
    return np.clip(np.nan_to_num(out, nan=0.0), 0.0, 1.0)


def look_process_space(config: str, look: str) -> str:
    """The ``process_space`` of the look named ``look`` in the OCIO config file ``config``."""
    import re

    text = Path(config).read_text()
    found = re.search(r"-\s*!<Look>\s*\n\s*name:\s*" + re.escape(look) + r"\s*\n\s*process_space:\s*(.+)", text)
    if found is None:
        raise ValueError(f"colour management: look {look!r} is not in {config}")
    return found.group(1).strip()


def display_pixels(combined: NDArray, settings: dict) -> NDArray:
    """(H, W, 3) uint8: :func:`display_values` rounded to 8 bits (no dither)."""
    return np.floor(display_values(combined, settings) * 255.0 + 0.5).astype(np.uint8)


def write_output(path, images: dict, settings: dict | None) -> Path:
    """Write a render: a PNG of Combined through ``settings`` (Blender's view), anything else
    as :func:`rtcore.io.images.write_passes` does."""
    from rtcore.io import images as image_io

    path = Path(path)
    if settings is None or path.suffix.lower() != ".png" or "combined" not in images:
        return image_io.write_passes(path, images)
    return write_png(path, display_pixels(images["combined"], settings))


def write_png(path, pixels: NDArray) -> Path:
    """Write (H, W, 3) uint8 display pixels (row 0 at the top) as a PNG, whole or not at all."""
    from rtcore.io.images import write_uint8

    return write_uint8(path, pixels, colorspace="sRGB")
