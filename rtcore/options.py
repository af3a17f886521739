"""The render options' one door: each declared once for every command line, merged one way, built into TraceOptions here.

Every command that renders or explains (``rtcore render``, ``rtcore explain``,
the .blend commands of the add-on's headless package, the distributed render)
adds its options with :func:`add_options`, naming the ones it takes; none
declares ``--accel`` (or any option of :data:`OPTIONS`) itself, which
``tests/test_layout.py`` checks. A command's settings are then one merge,
lowest first (:func:`merge`)::

    DEFAULTS  <  the input's own settings (a scene file's "render", a .blend's)  <  the flags given

and the :class:`~rtcore.rays.TraceOptions` of those settings come from
:func:`trace_options` (which checks the structure's name against the
registry of :mod:`rtcore.accel`: an unknown name is an error naming the known
ones).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from . import accel, tolerances
from .commandline import bounce_limits, bounces, count, image_side, pass_list, positive_int
from .rays import CAMERA_RAYS, MODES, SHADOW_RAYS, SPHERE_METHODS, TRIANGLE_TESTS, TraceOptions

#: The fields of :class:`~rtcore.rays.TraceOptions`, in its order.
TRACE_FIELDS = tuple(f.name for f in dataclasses.fields(TraceOptions))


@dataclass(frozen=True)
class Option:
    """One command-line option: its flag, the settings key it fills, and argparse's words for it.

    ``choices`` is a callable (so that a structure registered after import is offered);
    every option's argparse default is None, so that :func:`merge` can tell a flag
    given from one left out.
    """

    flag: str
    key: str
    help: str
    type: object = None
    metavar: str | None = None
    choices: object = None


def _passes_help() -> str:
    from .passes import EXR_PASSES

    return (f"passes to render (EXR default: {','.join(EXR_PASSES)}; PNG: combined, or a heatmap of visits "
            "or tests)")


#: Every render option a command line may take, by settings key.
OPTIONS = {option.key: option for option in (
    Option("--width", "width", "image width in pixels (height follows if not given)", image_side, "W"),
    Option("--height", "height", "image height in pixels (width follows if not given)", image_side, "H"),
    Option("--accel", "accel", "acceleration structure (default bvh)", choices=accel.available),
    Option("--camera-rays", "camera_rays", "camera rays through the item buffer, the traversal of --accel, or "
           "either by an estimate of the work (default auto; the same images either way)",
           choices=lambda: CAMERA_RAYS),
    Option("--shadow-rays", "shadow_rays", "shadow rays to point and spot lights through the light buffer, the "
           "traversal of --accel, or either by an estimate of the work (default auto; the same images either way)",
           choices=lambda: SHADOW_RAYS),
    Option("--sphere", "sphere", "sphere test, §7 or §8 (default algebraic)", choices=lambda: SPHERE_METHODS),
    Option("--triangle", "triangle", "triangle test (default lecture)", choices=lambda: TRIANGLE_TESTS),
    Option("--mode", "mode", "ray casting, ray tracing (backward), forward tracing from the lights (lecture §1), or path "
           "tracing (default cast)", choices=lambda: MODES),
    Option("--passes", "passes", _passes_help, pass_list, "P,P,..."),
    Option("--samples", "samples", "samples per pixel of combined (soft shadows, the world's light; default 1 or "
           "the input's)", positive_int, "N"),
    Option("--max-depth", "max_depth", "bounces (trace, forward; default 4 or the input's)", bounces, "N"),
    Option("--bounces", "bounces", "path mode's bounce limits max,diffuse,glossy,transmission (default Cycles' "
           "12,4,4,12 or the input's)", bounce_limits, "M,D,G,T"),
    Option("--photons", "photons", "photons in forward mode (default 1000000); where they went goes to "
           "OUT.photons.json", positive_int, "N"),
    Option("--workers", "workers", "processes (0: every core; default 1)", count, "N"),
    Option("--tile-size", "tile_size", "tile edge in pixels (soft lights sample per tile)", positive_int, "N"),
)}

#: The value of each option nobody gave (``passes``: None, the output's own list; ``tile_size``:
#: None here, :data:`rtcore.tolerances.TILE_SIZE` as it is when :func:`merge` runs).
DEFAULTS = {**{name: getattr(TraceOptions(), name) for name in TRACE_FIELDS},
            "width": None, "height": None, "camera_rays": "auto", "mode": "cast", "passes": None, "samples": 1, "max_depth": 4, "bounces": (12, 4, 4, 12),
            "photons": 1_000_000, "workers": 1, "tile_size": None}


def add_options(parser, *keys: str, modes: tuple[str, ...] | None = None) -> None:
    """Add the options ``keys`` (of :data:`OPTIONS`) to ``parser`` (or an argument group).

    ``modes`` narrows ``--mode``'s choices (``rtcore explain`` follows a pixel's rays:
    cast or trace)."""
    for key in keys:
        option = OPTIONS[key]
        choices = modes if key == "mode" and modes else (option.choices() if option.choices else None)
        words = option.help() if callable(option.help) else option.help
        kwargs = {"type": option.type, "metavar": option.metavar, "choices": choices}
        parser.add_argument(option.flag, dest=key, default=None, help=words,
                            **{k: v for k, v in kwargs.items() if v is not None})


def given(args) -> dict:
    """The options of :data:`OPTIONS` that the parsed ``args`` carry a value for (the flags given)."""
    return {key: getattr(args, key) for key in OPTIONS if getattr(args, key, None) is not None}


def merge(args=None, *layers: dict | None) -> dict:
    """The settings: :data:`DEFAULTS`, then each of ``layers`` (the input's own settings,
    lowest first; None values skipped), then the flags given in ``args``."""
    settings = dict(DEFAULTS, tile_size=tolerances.TILE_SIZE)
    for layer in layers:
        settings.update({k: v for k, v in (layer or {}).items() if v is not None})
    if args is not None:
        settings.update(given(args))
    return settings


def trace_options(settings: dict) -> TraceOptions:
    """The :class:`~rtcore.rays.TraceOptions` of ``settings`` (missing fields: the defaults).

    Raises
    ------
    ValueError
        For a structure name the registry does not know (naming the known ones), or
        another field out of its choices.
    """
    fields = {name: settings[name] for name in TRACE_FIELDS if settings.get(name) is not None}
    if "accel" in fields:
        accel.check(fields["accel"])
    return TraceOptions(**fields)


def workers(settings: dict) -> int | None:
    """The worker count ``rtcore.render`` takes: None (every core) for 0."""
    return settings.get("workers") or None


__all__ = ["OPTIONS", "DEFAULTS", "TRACE_FIELDS", "Option", "add_options", "given", "merge", "trace_options",
           "workers"]
