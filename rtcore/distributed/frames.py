"""Frame numbers and the file names they give: ``1-8,12`` and ``out/f_####.exr``."""

from __future__ import annotations

import os
import re
from pathlib import Path

from ..limits import FRAME_MAX, FRAME_MIN

_RANGE = re.compile(r"\s*(-?\d+)\s*(?:(?:-|\.\.|:)\s*(-?\d+)\s*)?")


def parse_frames(text: str) -> list[int]:
    """``"1-4,7,10..12"`` -> ``[1, 2, 3, 4, 7, 10, 11, 12]`` (sorted, each once).

    Raises
    ------
    ValueError
        Naming the part that is not a frame or a range ``A-B`` with ``A <= B``.
    """
    frames: set[int] = set()
    for part in str(text).split(","):
        match = _RANGE.fullmatch(part)
        if not match:
            raise ValueError(f"expected frames such as 1-250 or 1,3,5-9, got {text!r}")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        if last < first:
            raise ValueError(f"frame range {part.strip()!r}: the end comes before the start")
        if first < FRAME_MIN or last > FRAME_MAX:  # checked before the list is built
            raise ValueError(f"frame range {part.strip()[:40]!r}: frames go from {FRAME_MIN} to {FRAME_MAX} "
                             "(Blender's range)")
        frames.update(range(first, last + 1))
    return sorted(frames)


def has_frame_marks(path: str | os.PathLike) -> bool:
    """Whether the file name holds ``#`` for a frame number."""
    return "#" in Path(path).name


def frame_path(pattern: str | os.PathLike, frame: int) -> Path:
    """Blender's frame numbering: the last run of ``#`` in the file name becomes
    the zero-padded frame; without ``#``, four digits go before the extension.

    >>> str(frame_path("out/f_####.exr", 7)), str(frame_path("out.exr", 12))
    ('out/f_0007.exr', 'out0012.exr')
    """
    path = Path(pattern)
    name = path.name
    runs = list(re.finditer(r"#+", name))
    if runs:
        run = runs[-1]
        return path.with_name(f"{name[: run.start()]}{frame:0{len(run.group())}d}{name[run.end():]}")
    return path.with_name(f"{path.stem}{frame:04d}{path.suffix}")
