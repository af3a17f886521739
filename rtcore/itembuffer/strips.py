"""The item buffer's frame on several worker processes: the region in vertical strips, joined.

A frame's camera rays through the item buffer (:func:`rtcore.itembuffer.frame_hits`) are one
process's work. With ``workers > 1`` the region is cut into vertical strips, one frame each on
the render's worker processes (forked, or spawned with the scene in shared memory, as the
tiles go: :mod:`rtcore.workers`), and the strips' frames are joined into the region's. A pixel's
hit does not depend on the region around it (its candidates hold every triangle its ray could
hit first, whatever the window), so the joined frame is the one process's, bit for bit
(``tests/test_item_buffer_render.py``). Each strip projects only the members (instances, rows of
instance arrays) whose screen windows reach into it (:mod:`.members`).
"""

from __future__ import annotations

import time

import numpy as np

from .. import tolerances
from .. import workers as process_pool
from ..rays import Hits
from . import Frame, exact, frame_hits, triangles


def strips(region: tuple, count: int) -> list[tuple[int, int, int, int]]:
    """``region`` (x0, y0, x1, y1) cut into at most ``count`` vertical strips of about equal width."""
    x0, y0, x1, y1 = region
    cuts = np.unique(np.linspace(x0, x1, max(1, min(count, x1 - x0)) + 1).round().astype(np.int64))
    return [(int(a), y0, int(b), y1) for a, b in zip(cuts[:-1], cuts[1:])]


def frame_hits_on(scene, camera, options, region=None, check=None, workers: int = 1,
                  start_method: str | None = None, lean: bool = False) -> Frame:
    """:func:`rtcore.itembuffer.frame_hits` of ``region`` (default the whole image) on ``workers``
    processes (``start_method`` as :func:`rtcore.render.render`'s); ``check()`` is called while
    they work (Esc). The joined :class:`Frame` has no ``rays`` (None). A frame of fewer than
    :data:`rtcore.tolerances.ITEM_BUFFER_STRIPS_MIN_TRIANGLES` triangles stays in this process
    (the workers' start and the hits' way back cost more than they save); ``lean`` as
    :func:`rtcore.itembuffer.frame_hits`', for that frame only (the strips' records are full)."""
    region = tuple(region) if region is not None else (0, 0, camera.width, camera.height)
    parts = strips(region, workers * tolerances.ITEM_BUFFER_STRIPS_PER_WORKER)
    if workers <= 1 or len(parts) < 2 or triangles(scene) < tolerances.ITEM_BUFFER_STRIPS_MIN_TRIANGLES:
        return frame_hits(scene, camera, options, region, check, lean)
    began = time.perf_counter()
    if process_pool.start_method(start_method) == "fork":  # the workers inherit the scene
        done = process_pool.forked_map(lambda strip: _bare(frame_hits(scene, camera, options, strip)), parts,
                                       workers, check)
    else:
        done = process_pool.spawned_map(_strip_shared, (scene, camera, options), parts, workers, check)
    try:
        found = dict(done)
    finally:
        done.close()
    frame = join([found[strip] for strip in parts], region)
    frame.counts["seconds"] = time.perf_counter() - began
    return frame


def _strip_shared(job, strip) -> Frame:
    """One strip's frame in a spawned worker (``job``: the scene, camera and options)."""
    scene, camera, options = job
    return _bare(frame_hits(scene, camera, options, strip))


def _bare(frame: Frame) -> Frame:
    """``frame`` without its rays (the parent makes its own: only the hits travel back)."""
    frame.rays = None
    return frame


def join(frames: list[Frame], region: tuple) -> Frame:
    """One :class:`Frame` of ``region`` from the frames of its vertical strips, left to right."""
    x0, y0, x1, y1 = region
    rows, hit_of, records, offset = [], [], [], 0
    for f in frames:
        fx0, _, fx1, _ = f.region
        ys, xs = np.divmod(f.rows, fx1 - fx0)
        rows.append(ys * (x1 - x0) + xs + (fx0 - x0))
        hit_of.append(np.where(f.hit_of >= 0, f.hit_of + offset, -1))
        records.append(f.hits)
        offset += len(f.hits)
    rows, hit_of = np.concatenate(rows), np.concatenate(hit_of)
    order = np.argsort(rows, kind="stable")
    hits = Hits(*(np.concatenate([getattr(h, name) for h in records]) for name in exact.FIELDS))
    counts = {key: sum(f.counts[key] for f in frames) for key in frames[0].counts if key != "members"}
    counts["members"] = frames[0].counts.get("members", 0)
    heat = np.concatenate([f.pairs for f in frames], axis=1) if all(f.pairs is not None for f in frames) else None
    return Frame(region, rows[order], None, hit_of[order], hits, counts, heat)
