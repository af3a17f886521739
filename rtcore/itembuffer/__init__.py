"""Camera rays through the item buffer (Weghorst, Hooper and Greenberg 1984; Glassner ch. 6).

All camera rays leave one eye (or, orthographic, run along one direction) through a pixel
grid, so their first hits need no structure: each item of the scene is projected into the
image and tested only against the pixels its screen bounds cover, keeping per pixel what is
nearest. Here the projection only *proposes*: :mod:`.raster` finds, with margins that bound
every rounding, the candidates of each pixel (every triangle its ray could hit at or before
the nearest hit), and :mod:`.exact` re-tests them with the selected triangle test and folds
them by the traversal's tie rules. The frame's hits are the BVH traversal's, bit for bit
(``tests/test_item_buffer.py`` compares them per pixel), and no structure is built for them.

Items: the triangles of meshes and of instance chains over meshes, a batch per shared mesh
(:mod:`.items`); every other object (analytic shapes, point clouds, curves, CSG) by its screen
bounds through its own test. Items crossing the eye's plane are clipped at the near plane
before their screen bounds are taken (:mod:`.screen`).

``camera_rays`` (``render(..., camera_rays=)``, ``--camera-rays``, the add-on's panel):
``"item-buffer"``, ``"traverse"`` (the structure of ``options.accel``, the slow twin), or
``"auto"``: the item buffer unless its estimated work (triangles per pixel) is larger than
:data:`rtcore.tolerances.ITEM_BUFFER_MAX_TRIANGLES_PER_PIXEL`. Cameras other than the
perspective and orthographic ones, and the counter passes (which count the traversal's
steps), always take the traversal.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .. import accel, tolerances
from ..passes import COUNTER_PASSES
from ..rays import CAMERA_RAYS, Hits, Rays, TraceOptions
from . import exact, items, raster
from .screen import Screen

__all__ = ["CAMERA_RAYS", "Frame", "choose", "frame_hits", "needs_structures", "projective"]


@dataclass
class Frame:
    """The camera rays' nearest hits of one frame's region, found by the item buffer.

    Attributes
    ----------
    region : (x0, y0, x1, y1)
    rays : Rays
        The region's camera rays, row-major (the very rays :meth:`Camera.rays` gives a tile).
    hits : Hits
        Their nearest hits.
    counts : dict
        ``candidates`` (pairs kept for the re-test), ``tested`` (pairs re-tested),
        ``fallback`` (pixels whose sure bound was broken and went to the traversal: 0 when
        the margins hold), ``seconds``.
    pairs : (H', W') int64
        Candidate pairs per pixel of the region (the item buffer's cost heatmap).
    """

    region: tuple
    rays: Rays
    hits: Hits
    counts: dict = field(default_factory=dict)
    pairs: NDArray | None = None

    def at(self, xs: NDArray, ys: NDArray) -> Hits:
        """The hits (N,) of pixels ``(xs, ys)`` (N,) of the region."""
        x0, y0, x1, _ = self.region
        return self.hits.subset((np.asarray(ys) - y0) * (x1 - x0) + (np.asarray(xs) - x0))


def projective(camera) -> bool:
    """Whether ``camera`` sends its rays from one eye or along one direction (not panoramic)."""
    kind = str(getattr(camera, "panorama_type", "") or getattr(camera, "type", "PERSP") or "PERSP").upper()
    return kind in ("PERSP", "ORTHO") and not getattr(camera, "panoramic", False)


def choose(scene, camera, passes, camera_rays: str = "auto", region=None) -> str:
    """``"item-buffer"`` or ``"traverse"``: what casts this frame's camera rays.

    Parameters
    ----------
    camera_rays : {"auto", "item-buffer", "traverse"}
    region : (x0, y0, x1, y1), optional
    """
    if camera_rays not in CAMERA_RAYS:
        raise ValueError(f"camera_rays={camera_rays!r}: expected one of {', '.join(CAMERA_RAYS)}")
    if camera_rays == "traverse" or not projective(camera) or any(p in COUNTER_PASSES for p in passes):
        return "traverse"
    if camera_rays == "item-buffer":
        return "item-buffer"
    # Auto: the item buffer's cost is per triangle per frame, the traversal's per ray
    x0, y0, x1, y1 = region if region is not None else (0, 0, camera.width, camera.height)
    batches, _ = items.gather(scene.objects)
    triangles = sum(len(b.mesh.faces) * len(b.objects) for b in batches)
    per_pixel = triangles / max(1, (x1 - x0) * (y1 - y0))
    return "item-buffer" if per_pixel <= tolerances.ITEM_BUFFER_MAX_TRIANGLES_PER_PIXEL else "traverse"


def needs_structures(passes, mode: str, samples: int) -> bool:
    """Whether a frame traces rays other than the first sample's camera rays (then the
    structures are built before it: shadow, reflected, refracted rays, jittered samples)."""
    return mode != "cast" or (int(samples) > 1 and "combined" in passes)


def frame_hits(scene, camera, options: TraceOptions, region=None, check=None) -> Frame:
    """The nearest hits of the camera rays of ``region`` (default: the whole image);
    ``check()`` (Esc: it raises to stop) is called between chunks of the work.

    Returns
    -------
    Frame
        Hits of the region's pixels, row-major, bit for bit the traversal's.
    """
    began = time.perf_counter()
    check = check or (lambda: None)
    accel.tune_malloc()  # its temporaries of a few MB, as the structures' (glibc's mmap threshold)
    screen = Screen.of(camera, region)
    x0, y0, x1, y1 = screen.region
    ys, xs = np.mgrid[y0:y1, x0:x1]
    rays = camera.rays(xs.ravel(), ys.ravel())
    batches, others = items.gather(scene.objects)
    zcut = np.full(camera.width * camera.height, np.inf)
    pairs = raster.Pairs([], [], [], [])
    # Candidates of every triangle of every batch, chunks of members at a time
    for b, batch in enumerate(batches):
        step = max(1, tolerances.ITEM_BUFFER_TRIANGLES_CHUNK // len(batch.mesh.faces))
        for start in range(0, len(batch.objects), step):
            check()
            s = raster.setup(screen, batch, slice(start, min(start + step, len(batch.objects))))
            if s is not None:
                raster.add_pairs(screen, s, b, zcut, pairs)
    pix, bat, item, lower = pairs.arrays()
    keep = ~(lower > zcut[pix])
    pix, bat, item = pix[keep], bat[keep], item[keep]
    width = x1 - x0
    rows = (pix // camera.width - y0) * width + (pix % camera.width - x0)
    best = Hits.miss(len(rays))
    # The exact re-test, batch by batch, then the other objects by their own tests
    order = np.argsort(bat, kind="stable")
    cuts = np.searchsorted(bat[order], np.arange(len(batches) + 1))
    for b, batch in enumerate(batches):
        part = order[cuts[b] : cuts[b + 1]]
        check()
        exact.batch_nearest(batch, rays, rows[part], item[part], best, options)
    tested = len(pix)
    for other in others:
        check()
        tested += _other(scene, screen, other.object, rays, zcut, best, options)
    fallback = _fallback(scene, camera, rays, rows_zcut(screen, zcut), best, options)
    heat = np.bincount(rows, minlength=len(rays)).reshape(y1 - y0, width)
    counts = {"candidates": int(len(pix)), "tested": int(tested), "fallback": fallback,
              "seconds": time.perf_counter() - began}
    return Frame(screen.region, rays, best, counts, heat)


def rows_zcut(screen: Screen, zcut: NDArray) -> NDArray:
    """(N,) the sure depth bound of each pixel of the region, row-major."""
    x0, y0, x1, y1 = screen.region
    return zcut.reshape(screen.camera.height, screen.camera.width)[y0:y1, x0:x1].ravel()


def _other(scene, screen: Screen, k: int, rays: Rays, zcut: NDArray, best: Hits, options) -> int:
    """Object ``k``'s own test over the pixels of its screen bounds (those whose sure bound
    its box does not lie beyond); returns the rays tested."""
    (wx0, wx1, wy0, wy1), depth_lo = screen.box_window(np.asarray(scene.objects[k].shape.bounds()))
    if wx1 <= wx0 or wy1 <= wy0:
        return 0
    ys, xs = np.mgrid[wy0:wy1, wx0:wx1]
    xs, ys = xs.ravel(), ys.ravel()
    near = ~(depth_lo > zcut[ys * screen.camera.width + xs])
    x0, y0, x1, _ = screen.region
    rows = ((ys - y0) * (x1 - x0) + (xs - x0))[near]
    exact.object_nearest(scene, k, rays, rows, best, options)
    return len(rows)


def _fallback(scene, camera, rays: Rays, cap: NDArray, best: Hits, options) -> int:
    """The safety net: pixels whose nearest hit lies beyond their sure bound (a margin too
    small) are traced by the traversal. Returns their count (0 when the margins hold)."""
    depth = camera.planar_depth(rays, best.t)
    broken = np.flatnonzero(np.isfinite(cap) & ~(depth <= cap * (1 + 1e-9)))
    if len(broken):
        best.assign(broken, scene.intersect(rays.subset(broken), options))
    return int(len(broken))
