"""The scene camera as an :class:`rtcore.Camera` (Cycles' pixel mapping), the render size and border."""

from __future__ import annotations

import numpy as np

from .core import rtcore


def render_resolution(render) -> tuple[int, int]:
    """The pixel size F12 renders: resolution × percentage (Blender's integer rule)."""
    return (
        max(1, render.resolution_x * render.resolution_percentage // 100),
        max(1, render.resolution_y * render.resolution_percentage // 100),
    )


def border_region(render, width: int, height: int):
    """``(x0, y0, x1, y1)`` (row 0 at the top) of the render border, or None."""
    if not render.use_border:
        return None
    f = np.float32
    # Blender truncates border × size to integers, rows counted from the bottom
    x0 = int(f(render.border_min_x) * f(width))
    x1 = int(f(render.border_max_x) * f(width))
    y0 = int(f(render.border_min_y) * f(height))
    y1 = int(f(render.border_max_y) * f(height))
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, height - y1, x1, height - y0


def export_camera(camera_object, render, resolution=None):
    """An evaluated camera object as :meth:`rtcore.Camera.blender` (Cycles' pixel mapping)."""
    data = camera_object.data
    if data.type not in ("PERSP", "ORTHO"):
        kind = {"PANO": "panoramic"}.get(data.type, data.type.lower())
        raise ValueError(f"camera {camera_object.name}: {kind} cameras are not supported")
    res_x, res_y = resolution or render_resolution(render)
    return rtcore.Camera.blender(
        np.array(camera_object.matrix_world, dtype=np.float64),
        res_x=res_x,
        res_y=res_y,
        type=data.type,
        lens=data.lens,
        sensor_width=data.sensor_width,
        sensor_height=data.sensor_height,
        sensor_fit=data.sensor_fit,
        ortho_scale=data.ortho_scale,
        shift_x=data.shift_x,
        shift_y=data.shift_y,
        pixel_aspect_x=render.pixel_aspect_x,
        pixel_aspect_y=render.pixel_aspect_y,
        clip_start=data.clip_start,
        clip_end=data.clip_end,
        sample_offset=rtcore.CYCLES_SAMPLE_OFFSET,
    )
