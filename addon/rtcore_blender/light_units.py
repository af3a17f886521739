"""Blender light settings Cycles reads beyond colour and power: sun angle, soft falloff, exposure.

Cycles (``intern/cycles/blender/light.cpp``) multiplies the strength by
``2^exposure`` (Blender 4.0+) and the temperature colour (when used, Blender
4.4+); a point or spot light with Soft Falloff off is a sphere, with it on (the
default) a disk facing the shaded point.
"""

from __future__ import annotations


def light_shape_extras(light) -> dict:
    """rtcore.Light keyword arguments for the sun's angle, the soft falloff and Cast Shadow."""
    extra = {}
    if light.type == "SUN":
        extra["angle"] = float(getattr(light, "angle", 0.0))
    if light.type in ("POINT", "SPOT"):
        extra["soft_falloff"] = bool(getattr(light, "use_soft_falloff", True))
    extra["cast_shadow"] = bool(getattr(light, "use_shadow", True))
    return extra


def light_exposure(light) -> float:
    """The factor ``2^exposure`` Cycles applies to a light's power (1 before Blender 4.0)."""
    return float(2.0 ** float(getattr(light, "exposure", 0.0)))


def light_tint(light) -> tuple:
    """The blackbody colour Cycles multiplies a light's colour by when it uses a temperature (4.5+)."""
    if getattr(light, "use_temperature", False):
        return tuple(float(c) for c in light.temperature_color)
    return (1.0, 1.0, 1.0)


def unnormalized_factor(light, matrix) -> float:
    """The power factor of a light whose ``normalize`` is off: Cycles then skips its
    ``1 / area`` (``Light::area``: 4π r² or 4 for points and spots, the scaled area
    for area lights, π sin²(angle/2) or 1 for suns), so the power is multiplied by it."""
    import math

    import numpy as np

    if getattr(light, "normalize", True):
        return 1.0
    if light.type in ("POINT", "SPOT"):
        r = float(light.shadow_soft_size)
        return 4.0 * math.pi * r * r if r > 0 else 4.0
    if light.type == "AREA":
        size_y = light.size if light.shape in ("SQUARE", "DISK") else light.size_y
        m = np.asarray(matrix, dtype=np.float64)
        area = np.linalg.norm(m[:3, 0] * light.size) * np.linalg.norm(m[:3, 1] * size_y)
        return float(area * (math.pi / 4 if light.shape in ("DISK", "ELLIPSE") else 1.0))
    if light.type == "SUN":
        half = float(light.angle) / 2
        return math.pi * math.sin(half) ** 2 if half > 0 else 1.0
    return 1.0


def light_notes(light) -> list[str]:
    """What rtcore traces differently from Cycles for this light (export report lines)."""
    import math

    notes = []
    if light.type == "AREA" and float(getattr(light, "spread", math.pi)) < math.pi - 1e-6:
        notes.append(f"spread {math.degrees(light.spread):.0f}° is traced as 180°")
    return notes
