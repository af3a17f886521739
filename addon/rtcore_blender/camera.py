"""The scene camera as an :class:`rtcore.Camera` (Cycles' pixel mapping), the render size and border."""

from __future__ import annotations

import math

import numpy as np

from .core import rtcore

#: Blender camera types rtcore renders: rtcore.Camera.blender, and PANO as rtcore.PanoramicCamera
#: (custom OSL cameras are refused).
CAMERA_TYPES = ("PERSP", "ORTHO", "PANO")
#: The panoramic settings Cycles reads, by their Blender names (on the Camera from Blender 4.x; the
#: central cylinder's only from Blender 4.3: read where they exist).
PANORAMA_SETTINGS = ("fisheye_fov", "fisheye_lens", "latitude_min", "latitude_max", "longitude_min",
                     "longitude_max")
POLYNOMIAL = tuple(f"fisheye_polynomial_k{k}" for k in range(5))
CYLINDER = tuple(f"central_cylindrical_range_{k}" for k in ("u_min", "u_max", "v_min", "v_max"))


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


#: Cycles' camera for an object that is not a camera (``BlenderCamera``'s defaults in
#: intern/cycles/blender/camera.cpp, which ``blender_camera_from_object`` keeps for an Empty or a mesh).
CYCLES_DEFAULT_CAMERA = {
    "type": "PERSP", "lens": 50.0, "sensor_width": 36.0, "sensor_height": 24.0, "sensor_fit": "AUTO",
    "ortho_scale": 1.0, "shift_x": 0.0, "shift_y": 0.0, "clip_start": 1e-5, "clip_end": 1e5,
}
#: The lens Cycles gives such an object from Blender 5.1 on (measured against Cycles' render: 50 mm
#: with bpy 4.2, 4.5 and 5.0, 35 mm with bpy 5.3; Cycles 5.1.2 and 5.2.4 crash (SIGSEGV) rendering
#: through an Empty; sensor, clipping and a spot light's lens unchanged).
CYCLES_DEFAULT_LENS_5 = 35.0
#: The first Blender whose Cycles renders a non-camera object through :data:`CYCLES_DEFAULT_LENS_5`.
CYCLES_DEFAULT_LENS_5_FROM = (5, 1, 0)
#: Blender's spot size of a light that has none in Python (``DNA_light_defaults.h``: 45°), which
#: Cycles still reads through a point, sun or area light.
DEFAULT_SPOT_SIZE = math.radians(45.0)


def blender_version() -> tuple:
    import bpy

    return tuple(bpy.app.version)


def camera_settings(camera_object) -> dict:
    """The :meth:`rtcore.Camera.blender` keywords of the object rendered through: its camera
    data, or Cycles' defaults for any other object (a light: the lens of its spot cone)."""
    data = camera_object.data
    if camera_object.type != "CAMERA":
        settings = dict(CYCLES_DEFAULT_CAMERA)
        if blender_version() >= CYCLES_DEFAULT_LENS_5_FROM:
            settings["lens"] = CYCLES_DEFAULT_LENS_5
        if camera_object.type == "LIGHT":
            # Cycles: "can also look through spot light", lens = 16 / tan(spot_size / 2) in float32
            f = np.float32
            lens = float(f(16.0) / np.tan(f(getattr(data, "spot_size", DEFAULT_SPOT_SIZE)) * f(0.5)))
            settings["lens"] = lens if lens > 0.0 else settings["lens"]
        return settings
    if data.type not in CAMERA_TYPES:
        kind = {"PANO": "panoramic"}.get(data.type, data.type.lower())
        raise ValueError(f"camera {camera_object.name}: {kind} cameras are not supported")
    if data.type == "PANO":
        return panoramic_settings(camera_object)
    names = ("lens", "sensor_width", "sensor_height", "sensor_fit", "ortho_scale", "shift_x", "shift_y",
             "clip_start", "clip_end")
    return {"type": data.type, **{name: getattr(data, name) for name in names}}


def panoramic_settings(camera_object) -> dict:
    """The :meth:`rtcore.PanoramicCamera.blender` keywords of a panoramic camera (Blender 4.x and 5.x
    hold them on the Camera; older files' Cycles settings are read where the Camera has none)."""
    data = camera_object.data
    source = data if hasattr(data, "panorama_type") else data.cycles
    kind = source.panorama_type
    if kind not in rtcore.camera.PANORAMA_TYPES:
        raise ValueError(f"camera {camera_object.name}: the {kind.lower()} panorama is not supported")
    settings = {"type": "PANO", "panorama_type": kind, "shift": (data.shift_x, data.shift_y),
                **{name: getattr(data, name) for name in ("sensor_width", "sensor_height", "sensor_fit",
                                                          "clip_start", "clip_end")},
                **{name: getattr(source, name) for name in PANORAMA_SETTINGS},
                "polynomial": tuple(getattr(source, name) for name in POLYNOMIAL)}
    if kind == "CENTRAL_CYLINDRICAL":  # Blender 4.3 on: the type exists only where its settings do
        settings["central_cylindrical_range"] = tuple(getattr(source, name) for name in CYLINDER)
        settings["central_cylindrical_radius"] = source.central_cylindrical_radius
    return settings


def camera_notes(camera_object, render, report) -> None:
    """Report lines for what Cycles renders through this camera and rtcore does not trace."""
    data = camera_object.data if camera_object.type == "CAMERA" else None
    if data is not None and data.dof.use_dof:
        report.add(camera_object.name, "approximated",
                   "depth of field is not traced: a pinhole camera, everything in focus")
    if render.use_motion_blur:
        report.add("scene", "approximated", "motion blur is not traced: the frame's instant")
    if getattr(render, "use_multiview", False):
        report.add("scene", "approximated",
                   f"stereoscopy (multiview) is not rendered: the mono view of {camera_object.name} only")


def export_camera(camera_object, render, resolution=None, report=None):
    """An evaluated object as :meth:`rtcore.Camera.blender` (Cycles' pixel mapping), seen
    through as Cycles sees through it (:func:`camera_settings`: any object can be the camera);
    ``report`` gets :func:`camera_notes`."""
    settings = camera_settings(camera_object)
    if report is not None:
        camera_notes(camera_object, render, report)
    res_x, res_y = resolution or render_resolution(render)
    kind = settings.pop("type")
    if kind == "PANO":
        return rtcore.PanoramicCamera.blender(
            np.array(camera_object.matrix_world, dtype=np.float64), res_x=res_x, res_y=res_y,
            pixel_aspect_x=render.pixel_aspect_x, pixel_aspect_y=render.pixel_aspect_y,
            sample_offset=rtcore.CYCLES_SAMPLE_OFFSET, **settings)
    return rtcore.Camera.blender(
        np.array(camera_object.matrix_world, dtype=np.float64),
        res_x=res_x,
        res_y=res_y,
        pixel_aspect_x=render.pixel_aspect_x,
        pixel_aspect_y=render.pixel_aspect_y,
        sample_offset=rtcore.CYCLES_SAMPLE_OFFSET,
        type=kind,
        **settings,
    )
