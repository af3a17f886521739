"""The scene's rtcore settings (``scene.rtcore``) as the arguments rtcore takes.

Shared by F12 (:mod:`.engine`) and the rendered viewport (:mod:`.viewport`),
which is why it is a module of its own: neither imports the other. Reads only
plain attributes, so any object with the same fields (a ``SimpleNamespace``
in a test) will do.
"""

from __future__ import annotations

from .core import rtcore


def trace_options(settings) -> rtcore.TraceOptions:
    """The :class:`rtcore.TraceOptions` of the scene's rtcore settings (:func:`rtcore.options.trace_options`)."""
    return rtcore.options.trace_options({"sphere": settings.sphere, "triangle": settings.triangle,
                                         "accel": settings.accel, "threshold": float(settings.threshold),
                                         "shadow_rays": getattr(settings, "shadow_rays", "auto")})


def render_arguments(settings) -> dict:
    """Keyword arguments of ``rtcore.render`` for the mode, samples, max depth and camera rays settings."""
    return {"mode": settings.mode.lower(), "samples": int(settings.samples), "max_depth": int(settings.max_depth),
            "camera_rays": getattr(settings, "camera_rays", "auto")}


#: Cycles' Light Paths settings path mode reads (``scene.cycles``), and their defaults
CYCLES_BOUNCES = (("max_bounces", 12), ("diffuse_bounces", 4), ("glossy_bounces", 4), ("transmission_bounces", 12))


def cycles_bounces(scene) -> tuple[int, int, int, int]:
    """Path mode's (max, diffuse, glossy, transmission) bounce limits: the scene's Cycles Light
    Paths settings (``scene.cycles.max_bounces`` ...), Cycles' defaults where there are none."""
    cycles = getattr(scene, "cycles", None)
    return tuple(int(getattr(cycles, name, default)) for name, default in CYCLES_BOUNCES)


def viewport_scale(settings) -> int:
    """The viewport's pixel size N (it renders at 1/N of the region), at least 1."""
    return max(1, int(settings.viewport_scale))


def viewport_settings(settings) -> tuple:
    """What of the settings changes the viewport's picture (part of its cache key)."""
    options = trace_options(settings)
    return (options.sphere, options.triangle, options.accel, options.threshold, viewport_scale(settings))
