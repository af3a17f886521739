"""Blender light settings Cycles reads beyond colour and power: sun angle, soft falloff, exposure.

Cycles (``intern/cycles/blender/light.cpp``) multiplies the strength by
``2^exposure`` (Blender 4.0+) and the temperature colour (when used, Blender
4.4+); a point or spot light with Soft Falloff off is a sphere, with it on (the
default) a disk facing the shaded point.
"""

from __future__ import annotations


def light_shape_extras(light) -> dict:
    """rtcore.Light keyword arguments for the sun's angle and the soft falloff."""
    extra = {}
    if light.type == "SUN":
        extra["angle"] = float(getattr(light, "angle", 0.0))
    if light.type in ("POINT", "SPOT"):
        extra["soft_falloff"] = bool(getattr(light, "use_soft_falloff", True))
    return extra


def light_exposure(light) -> float:
    """The factor ``2^exposure`` Cycles applies to a light's power (1 before Blender 4.0)."""
    return float(2.0 ** float(getattr(light, "exposure", 0.0)))
