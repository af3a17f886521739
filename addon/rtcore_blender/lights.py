"""Blender lights as rtcore lights (kind, size, colour and power as Cycles reads them), and the world's light.

The unit conversions and the settings beyond colour and power are in
:mod:`.light_units`; the Emission node of a light's node tree and the world's
Background node are read by :mod:`.material`.
"""

from __future__ import annotations

from .camera import blender_version
from .core import rtcore
from .light_units import light_exposure, light_notes, light_shape_extras, light_tint, unnormalized_factor
from .material import export_world, light_emission


def add_light(scene, report, obj, name, matrix):
    """Add light object ``obj`` as ``name`` at ``matrix`` (4, 4) to ``scene``, or a report line saying why not."""
    light = obj.data
    kind = light.type.lower()
    extra = {}
    if light.type in ("POINT", "SPOT"):
        extra["size"] = float(light.shadow_soft_size)
    if light.type == "SPOT":
        extra.update(spot_size=float(light.spot_size), spot_blend=float(light.spot_blend))
    if light.type == "AREA":
        extra.update(size=float(light.size), size_y=float(light.size_y), shape=light.shape)
    if kind not in rtcore.scene.LIGHT_KINDS:
        report.add(name, "skipped", f"light type {light.type} is not supported")
        return
    if getattr(getattr(light, "cycles", None), "is_portal", False):
        report.add(name, "skipped", "a Cycles light portal emits no light")
        return
    extra.update(light_shape_extras(light))
    extra.update(ray_visibility(obj))
    for note in light_notes(light):
        report.add(name, "approximated", note)
    color, energy = light_emission(light, report)
    color = tuple(c * t for c, t in zip(color, light_tint(light)))
    energy *= light_exposure(light) * unnormalized_factor(light, matrix)
    scene.lights.append(rtcore.Light(kind=kind, name=name, color=color, energy=energy, matrix=matrix, **extra))
    report.count("lights")


def ray_visibility(obj) -> dict:
    """rtcore.Light keyword arguments for the light object's Ray Visibility (Cycles honours camera,
    diffuse, glossy and transmission rays: seen by them, and lighting those closures)."""
    return {f"visible_{kind}": bool(getattr(obj, f"visible_{kind}", True))
            for kind in ("camera", "diffuse", "glossy", "transmission")}


def world_light(world, report, scene=None):
    """The scene's ``world`` as an :class:`rtcore.World` that lights the surfaces, as Cycles'
    background light does (black without a world); ``report`` receives what was approximated.
    ``scene`` gives Film > Transparent, Filter Glossy (path mode's blur of glossy lobes after bounces),
    Clamp Direct / Indirect, Film > Pixel Filter and the Transparent bounces."""
    if world is None:
        out = rtcore.World(color=(0.0, 0.0, 0.0), strength=1.0)
    else:
        out = export_world(world, report)
        out.lights_surfaces = True  # Cycles' background light
        settings = getattr(world, "light_settings", None)
        out.ao_distance = float(getattr(settings, "distance", out.ao_distance))
    out.film_transparent = bool(getattr(getattr(scene, "render", None), "film_transparent", False))
    out.blur_glossy = max(float(getattr(getattr(scene, "cycles", None), "blur_glossy", rtcore.path.BLUR_GLOSSY)), 0.0)
    for kind in ("direct", "indirect"):  # Clamp Direct / Indirect (path mode's per-contribution clamp)
        setattr(out, f"clamp_{kind}", max(float(getattr(getattr(scene, "cycles", None), f"sample_clamp_{kind}", 0.0)), 0.0))
    out.pixel_filter, out.filter_width = pixel_filter(scene)
    out.transparent_bounces = transparent_bounces(scene, out.transparent_bounces)
    return out


#: The first Blender whose Cycles ends a camera ray at the surface after its Transparent bounces'
#: last pass (``scene/integrator.cpp``, "Inconsistency in transparent bounces"); before it the kernel's
#: limit was the setting plus one (one more surface shaded): measured on bpy 4.5.18 (plus one) and
#: 5.0.1, 5.1.2, 5.3.1 (the setting)
TRANSPARENT_BOUNCES_AS_SET_FROM = (5, 0, 0)


def transparent_bounces(scene, default: int) -> int:
    """rtcore.World's ``transparent_bounces`` (the kernel's limit, :func:`rtcore.see_through.surfaces`)
    of the file's Light Paths > Max Bounces > Transparent (``scene.cycles.transparent_max_bounces``):
    the setting, plus one before Blender :data:`TRANSPARENT_BOUNCES_AS_SET_FROM`."""
    cycles = getattr(scene, "cycles", None)
    if cycles is None or not hasattr(cycles, "transparent_max_bounces"):
        return default
    setting = max(int(cycles.transparent_max_bounces), 0)
    return setting if blender_version() >= TRANSPARENT_BOUNCES_AS_SET_FROM else setting + 1


def pixel_filter(scene) -> tuple[str, float]:
    """Film > Pixel Filter (``scene.cycles.pixel_filter_type``, ``filter_width``) as rtcore.World's
    ``pixel_filter``, ``filter_width``; a box one pixel wide without Cycles' settings."""
    cycles = getattr(scene, "cycles", None)
    kind = str(getattr(cycles, "pixel_filter_type", "BOX"))
    width = float(getattr(cycles, "filter_width", 1.0))
    if kind not in rtcore.pixel_filter.PIXEL_FILTERS or not width > 0.0:
        return "BOX", 1.0
    return kind, width
