"""The limits of what one input may ask for, checked before any work or allocation.

A small file must not ask for unbounded work or memory. The limits, and why
(docs/robustness.md, "Limits"):

* :data:`MAX_MAGNITUDE`, :data:`MIN_POSITIVE`: every number of a scene file
  within +-1e15, every positive size at least 1e-12; object indices up to 2^24.
* :data:`MAX_IMAGE_SIDE`: 65536 pixels a side, Blender's own limit of a render's
  resolution (``RenderSettings.resolution_x``).
* :data:`FRAME_MIN`, :data:`FRAME_MAX`: Blender's frame range (``MINAFRAME`` /
  ``MAXFRAME``, -1048574 .. 1048574); a frame list is checked before it is built.
* :data:`MAX_SHAPE_DEPTH`: instances and CSG nodes nested at most 100 deep.
* :data:`MAX_SHAPE_NODES`: one object's shape tree, expanded (a subtree used
  twice counts twice, as the evaluator visits it twice per ray), holds at most
  10,000 nodes; a file that shares a subtree to double the work per level is
  refused in one line, whatever its size on disk.
* :func:`render_memory`: the bytes a render's images need, compared with the
  memory the machine has (:func:`check_render_memory`) before anything is traced.
"""

from __future__ import annotations

import os

import numpy as np

from .passes import PASSES

#: Every number of a scene file lies within +-MAX_MAGNITUDE (a square, a product of four
#: still fits a float64, so no computation overflows), and a positive size is at least
#: MIN_POSITIVE (its square is a normal float64).
MAX_MAGNITUDE = 1e15
MIN_POSITIVE = 1e-12
#: Shader inputs that are ratios (> 0): an IOR of 0 divides by zero.
POSITIVE_INPUTS = ("ior", "coat_ior")
#: The largest object index: what the EXR's float32 IndexOB channel holds exactly (2^24).
MAX_PASS_INDEX = 2**24
#: The largest scene file's JSON (the arrays go to its .npz).
MAX_SCENE_BYTES = 256 * 2**20
MAX_IMAGE_SIDE = 65536
#: The most worker processes a scene file's render options may ask for.
MAX_WORKERS = 1024
FRAME_MIN, FRAME_MAX = -1048574, 1048574
MAX_SHAPE_DEPTH = 100
MAX_SHAPE_NODES = 10_000
#: Working memory of one tile in flight per worker, per pixel (rays, hits, events; measured
#: peaks of 0.3-1.5 KB a pixel on the test scenes, with a margin).
TILE_BYTES_PER_PIXEL = 4096
#: Bytes a pixel takes while a file is encoded: per channel of an EXR (its float32 planes,
#: their concatenation and a margin, measured 8), and for a PNG (the float64 sRGB encoding
#: of three channels and its temporaries).
EXR_WRITE_BYTES_PER_CHANNEL = 12
PNG_WRITE_BYTES = 96


class LimitError(ValueError):
    """An input beyond a stated limit (one line naming the field and the limit)."""


# -- shape trees ---------------------------------------------------------------------------


def shape_tree(shape, known: dict[int, tuple[int, int]]) -> tuple[int, int]:
    """``(depth, nodes)`` of ``shape``'s tree: its nesting depth and its node count
    with every shared subtree counted each time it is used.

    Parameters
    ----------
    shape : Shape
    known : dict
        ``id(shape) -> (depth, nodes)`` of shapes already measured (a scene file's
        earlier entries); filled in here. Children not in it are measured
        without recursion, so any depth is safe.
    """
    stack = [(shape, False)]
    while stack:
        node, expanded = stack.pop()
        if id(node) in known:
            continue
        children = node.children()
        if expanded or not children:
            sizes = [known[id(c)] for c in children]
            known[id(node)] = (1 + max((d for d, _ in sizes), default=0), 1 + sum(n for _, n in sizes))
        else:
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in known)
    return known[id(shape)]


def check_shape_tree(depth: int, nodes: int) -> None:
    """Raise :class:`LimitError` for a tree beyond :data:`MAX_SHAPE_DEPTH` or :data:`MAX_SHAPE_NODES`."""
    if depth > MAX_SHAPE_DEPTH:
        raise LimitError(f"instances and CSG nodes nested {depth} deep; the limit is {MAX_SHAPE_DEPTH}")
    if nodes > MAX_SHAPE_NODES:
        shown = f"2^{nodes.bit_length() - 1}" if nodes > 10**9 else f"{nodes:,}"
        raise LimitError(f"the shape tree expands to {shown} nodes per ray (shared subtrees count each time they "
                         f"are used); the limit is {MAX_SHAPE_NODES:,}")


# -- sizes and frames ----------------------------------------------------------------------


def check_image_size(width: int, height: int, what: str = "image") -> None:
    """Raise :class:`LimitError` unless both sides are 1 .. :data:`MAX_IMAGE_SIDE`."""
    for name, side in (("width", width), ("height", height)):
        if not 1 <= side <= MAX_IMAGE_SIDE:
            raise LimitError(f"{what} {name} {side}: expected 1 to {MAX_IMAGE_SIDE} pixels (Blender's limit)")


def check_frame(frame: int) -> int:
    """``frame`` if it lies in Blender's frame range, else :class:`LimitError`."""
    if not FRAME_MIN <= frame <= FRAME_MAX:
        raise LimitError(f"frame {frame}: expected {FRAME_MIN} to {FRAME_MAX} (Blender's frame range)")
    return frame


# -- memory --------------------------------------------------------------------------------


def render_memory(width: int, height: int, passes, *, tile_size: int = 128, workers: int = 1,
                  suffix: str = ".exr") -> int:
    """Bytes a render of ``width x height`` pixels needs at its peak (an estimate).

    The full-size image of every pass (its channels times its dtype), the
    encoding of the output file (:data:`EXR_WRITE_BYTES_PER_CHANNEL`,
    :data:`PNG_WRITE_BYTES`), and one tile in flight
    per worker (:data:`TILE_BYTES_PER_PIXEL`).
    """
    per_pixel = sum(len(PASSES[name].channels) * np.dtype(PASSES[name].dtype).itemsize for name in passes)
    channels = sum(len(PASSES[name].channels) for name in passes)
    per_pixel += PNG_WRITE_BYTES if suffix.lower() == ".png" else EXR_WRITE_BYTES_PER_CHANNEL * channels
    return width * height * per_pixel + max(1, workers) * tile_size * tile_size * TILE_BYTES_PER_PIXEL


def available_memory() -> int | None:
    """Bytes this machine can give a new allocation (Linux ``MemAvailable``), or None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def gib(n: int) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.0f} MiB"


def check_render_memory(width: int, height: int, passes, **kwargs) -> int:
    """The estimate of :func:`render_memory`; :class:`LimitError` if it exceeds the
    memory available (one line with both figures)."""
    need = render_memory(width, height, passes, **kwargs)
    have = available_memory()
    if have is not None and need > have:
        raise LimitError(f"a {width}x{height} render of {', '.join(passes)} needs about {gib(need)} of memory; "
                         f"{gib(have)} is available (render smaller, with fewer passes, or with --split tiles "
                         "on a cluster)")
    return need
