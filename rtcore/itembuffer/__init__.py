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
from ..camera import Camera
from ..passes import COUNTER_PASSES
from ..rays import CAMERA_RAYS, Hits, Rays, TraceOptions
from . import clusters, exact, items, members, raster
from .screen import Screen

__all__ = ["CAMERA_RAYS", "Frame", "choose", "frame_hits", "needs_structures", "projective", "triangles", "warm"]


@dataclass
class Frame:
    """The camera rays' nearest hits of one frame's region, found by the item buffer.

    Attributes
    ----------
    region : (x0, y0, x1, y1)
    rows : (M,) int64
        The region's pixels (row-major positions) that had anything to test, ascending; the
        others see nothing.
    rays : Rays
        Their camera rays (M; the very rays :meth:`Camera.rays` gives a tile).
    hit_of : (M,) int64
        Each one's record in :attr:`hits`, ``-1`` where it sees nothing.
    hits : Hits
        The nearest hits found.
    counts : dict
        ``candidates`` (pairs kept for the re-test), ``tested`` (pairs re-tested),
        ``fallback`` (pixels whose sure bound was broken and went to the traversal: 0 when
        the margins hold), ``members`` (of the mesh batches: instances, rows of instance
        arrays), ``members_seen`` (their screen windows hold a pixel), ``members_culled`` (wholly
        behind the sure depths of the waves before theirs), ``seconds``.
    pairs : (H', W') int64
        Pairs re-tested per pixel of the region (mesh candidates and other objects' own
        tests): the item buffer's cost heatmap.
    """

    region: tuple
    rows: NDArray
    rays: Rays
    hit_of: NDArray
    hits: Hits
    counts: dict = field(default_factory=dict)
    pairs: NDArray | None = None

    def at(self, xs: NDArray, ys: NDArray) -> Hits:
        """The hits (N,) of pixels ``(xs, ys)`` (N,) of the region."""
        x0, y0, x1, _ = self.region
        rows = (np.asarray(ys) - y0) * (x1 - x0) + (np.asarray(xs) - x0)
        out = Hits.miss(len(rows))
        if not len(self.rows):
            return out
        where = np.minimum(np.searchsorted(self.rows, rows), len(self.rows) - 1)
        record = np.where(self.rows[where] == rows, self.hit_of[where], -1)
        found = np.flatnonzero(record >= 0)
        exact.put(out, found, self.hits.subset(record[found]))
        return out


def projective(camera) -> bool:
    """Whether ``camera`` sends its rays from one eye or along one direction through a view
    plane (:class:`rtcore.camera.Camera`; a :class:`~rtcore.camera.PanoramicCamera` has none)."""
    return isinstance(camera, Camera) and not camera.panoramic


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
    per_pixel = triangles(scene) / max(1, (x1 - x0) * (y1 - y0))
    return "item-buffer" if per_pixel <= tolerances.ITEM_BUFFER_MAX_TRIANGLES_PER_PIXEL else "traverse"


def triangles(scene) -> int:
    """The triangles the item buffer projects for ``scene``, every instance's counted."""
    batches, _ = items.gather(scene.objects)
    return int(sum(len(b.mesh.faces) * len(b.objects) for b in batches))


def warm(scene) -> None:
    """Build the clusters of every mesh the item buffer projects for ``scene`` (kept with the
    meshes, :func:`.clusters.of`): before worker processes fork, so that none builds its own."""
    accel.tune_malloc()
    batches, _ = items.gather(scene.objects)
    for batch in batches:
        clusters.of(batch.mesh)


def needs_structures(passes, mode: str, samples: int) -> bool:
    """Whether a frame traces rays other than the first sample's camera rays (then the
    structures are built before it: shadow, reflected, refracted rays, jittered samples)."""
    return mode != "cast" or (int(samples) > 1 and "combined" in passes)


def frame_hits(scene, camera, options: TraceOptions, region=None, check=None, lean: bool = False) -> Frame:
    """The nearest hits of the camera rays of ``region`` (default: the whole image);
    ``check()`` (Esc: it raises to stop) is called between chunks of the work. ``lean``: the
    records hold ``t``, ``prim``, ``obj`` and ``instance`` only (``uv`` and the normals None, not computed),
    for passes that read nothing else (depth, index...: :func:`rtcore.render.frame_images`);
    :meth:`Frame.at` needs full records.

    Returns
    -------
    Frame
        Hits of the region's pixels, bit for bit the traversal's.
    """
    began = time.perf_counter()
    check = check or (lambda: None)
    accel.tune_malloc()  # its temporaries of a few MB, as the structures' (glibc's mmap threshold)
    screen = Screen.of(camera, region)
    x0, y0, x1, y1 = screen.region
    batches, others = items.gather(scene.objects)
    zcut = np.full(camera.width * camera.height, np.inf)
    tally = {"members": int(sum(len(b.objects) for b in batches)), "members_seen": 0, "members_culled": 0}
    pix, bat, item = _candidates(screen, batches, zcut, check, tally)
    # The pixels with anything to test, their rays, and each candidate's place among them
    width, n_pixels = x1 - x0, (x1 - x0) * (y1 - y0)
    rows = pix if (x0, y0, x1, y1) == (0, 0, camera.width, camera.height) else (
        (pix // camera.width - y0) * width + (pix % camera.width - x0))
    windows = [_other_rows(scene, screen, other.object, zcut) for other in others]
    count = np.bincount(rows, minlength=n_pixels)
    heat = count + sum(np.bincount(w, minlength=n_pixels) for w in windows) if windows else count
    need = np.flatnonzero(heat)
    lookup = np.cumsum(heat > 0) - 1 if others or len(batches) > 1 else None  # pixel -> place in need
    ys, xs = np.divmod(need, width)
    rays = screen.rays(xs + x0, ys + y0)
    # The exact re-test, batch by batch in ascending pixels, then the other objects by their own tests
    order = exact.by_row(rows, count)
    if len(batches) > 1:
        order = order[np.argsort(bat[order].astype(np.int32), kind="stable")]
    item = np.take(item, order)
    if len(batches) > 1:
        bat = np.take(bat, order)
        local = np.take(lookup, np.take(rows, order))
    else:  # the need pixels' positions, each repeated by its pairs
        local = np.repeat(np.arange(len(need)), count[need])
    cuts = np.searchsorted(bat, np.arange(len(batches) + 1)) if len(batches) > 1 else [0, len(item)]
    parts = []
    for b, batch in enumerate(batches):
        check()
        part = slice(cuts[b], cuts[b + 1])
        parts.append(exact.batch_nearest(batch, rays, local[part], item[part], options, lean))
    for other, window in zip(others, windows):
        check()
        parts.append(exact.object_nearest(scene, other.object, rays, lookup[window], options, lean))
    win_rows, hits = exact.fold(len(need), parts)
    hit_of = np.full(len(need), -1, dtype=np.int64)
    hit_of[win_rows] = np.arange(len(win_rows))
    whole = (x0, y0, x1, y1) == (0, 0, camera.width, camera.height)
    cap = np.take(zcut, need if whole else (ys + y0) * camera.width + (xs + x0))
    hits, fallback = _fallback(scene, screen, rays, cap, hit_of, hits, options)
    heat = heat.reshape(y1 - y0, width)
    counts = {"candidates": int(len(pix)), "tested": int(len(pix) + sum(len(w) for w in windows)),
              "fallback": fallback, **tally, "seconds": time.perf_counter() - began}
    return Frame(screen.region, need, rays, hit_of, hits, counts, heat)


def _candidates(screen: Screen, batches, zcut: NDArray, check, tally: dict):
    """Every batch's candidate pairs not beyond their pixel's sure bound: ``(pix, batch, item)``.
    Members go in depth waves (:mod:`.members`), each culled by the sure depths of those before
    (``tally``'s ``members_seen`` and ``members_culled`` count them)."""
    pairs = raster.Pairs([], [], [], [])
    for k, wave in enumerate(members.waves(screen, batches)):
        check()
        levels = raster.max_pyramid(screen, zcut) if k else None
        for part in wave:
            live = members.live(part, levels)
            tally["members_seen"] += len(part.members)
            tally["members_culled"] += len(part.members) - len(live)
            if len(live):
                batch = batches[part.batch]
                found = raster.Pairs([], [], [], [])
                _batch_pairs(screen, members.subset(batch, live), part.batch, zcut, check, found)
                pairs.pix += found.pix
                pairs.batch += found.batch
                pairs.lower += found.lower
                pairs.item += [members.to_batch_items(item, live, len(batch.mesh.faces)) for item in found.item]
    pix, bat, item, lower = pairs.arrays()
    keep = ~(lower > zcut[pix])
    return pix[keep], bat[keep], item[keep]


def _batch_pairs(screen: Screen, batch, b: int, zcut: NDArray, check, pairs) -> None:
    """The candidate pairs of ``batch`` (number ``b``), its members a chunk at a time, appended to ``pairs``."""
    chunk, n_faces = tolerances.ITEM_BUFFER_TRIANGLES_CHUNK, len(batch.mesh.faces)
    step = max(1, chunk // n_faces)
    found = clusters.of(batch.mesh)
    for start in range(0, len(batch.objects), step):
        check()
        chosen = slice(start, min(start + step, len(batch.objects)))
        cam = raster.project(screen, batch, chosen)
        for levels, g, at in _live_triangles(screen, batch, chosen, found, zcut):
            for first in range(0, len(at), chunk):  # a big mesh in parts
                check()
                part = slice(first, first + chunk)
                triangles = raster.visible(screen, batch, chosen, cam, g[part], at[part], found, levels)
                if triangles is not None:
                    raster.add_pairs(screen, raster.setup(screen, triangles), b, zcut, pairs)


def _live_triangles(screen: Screen, batch, members: slice, found, zcut: NDArray):
    """The triangles of ``batch``'s ``members`` in depth batches of its clusters ``found``,
    nearest first: ``(pyramid, g, at)`` per batch (members' positions in ``members`` and the
    triangles' places in ``found.faces``, each (T,)), made when the batch before has lowered ``zcut``. A cluster off the screen, or
    (after the first batch) wholly behind the sure depths of its window, is left out before
    any per-triangle work; ``pyramid`` (None for the first) culls the rest triangle by triangle."""
    x0, x1, y0, y1, zmin = raster.cluster_windows(screen, batch, members, found)
    seen = np.flatnonzero((x1 > x0) & (y1 > y0))
    seen = seen[np.argsort(np.nan_to_num(zmin[seen], nan=-np.inf), kind="stable")]
    cuts = np.linspace(0, len(seen), tolerances.ITEM_BUFFER_DEPTH_BATCHES + 1).astype(np.int64)
    size = len(batch.mesh.faces) / max(1, len(found))
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])):
        part, levels = seen[a:b], None
        if k and len(part) * size >= tolerances.ITEM_BUFFER_CULL_MIN:
            levels = raster.max_pyramid(screen, zcut)
            part = part[~(raster.window_max(levels, x0[part], x1[part], y0[part], y1[part]) < zmin[part])]
        if len(part):
            g, cluster = np.divmod(part, len(found))
            which, at = found.members(cluster)
            yield levels, g[which], at


def _other_rows(scene, screen: Screen, k: int, zcut: NDArray) -> NDArray:
    """The region's pixels (row-major positions) object ``k``'s screen bounds cover, but for
    those whose sure bound its box lies beyond."""
    (wx0, wx1, wy0, wy1), depth_lo = screen.box_window(np.asarray(scene.objects[k].shape.bounds()))
    if wx1 <= wx0 or wy1 <= wy0:
        return np.zeros(0, dtype=np.int64)
    ys, xs = np.mgrid[wy0:wy1, wx0:wx1]
    xs, ys = xs.ravel(), ys.ravel()
    near = ~(depth_lo > zcut[ys * screen.camera.width + xs])
    x0, y0, x1, _ = screen.region
    return ((ys - y0) * (x1 - x0) + (xs - x0))[near]


def _fallback(scene, screen: Screen, rays: Rays, cap: NDArray, hit_of: NDArray, hits: Hits, options):
    """The safety net: rays (M) whose nearest hit lies beyond their sure bound ``cap`` (M,) (a
    margin too small) are traced by the traversal, their records appended to ``hits`` and
    ``hit_of`` (M,) pointed at them. Returns ``(hits, count)`` (count 0 when the margins hold)."""
    record = hit_of
    t = np.where(record >= 0, np.take(hits.t, np.maximum(record, 0)) if len(hits) else 0.0, 0.0)
    # Depth of the hit point, the third camera coordinate only
    row = screen.frame[2]
    depth = (rays.origins @ row[:3]) + row[3] + t * (rays.directions @ row[:3])
    with np.errstate(invalid="ignore"):
        broken = np.flatnonzero(np.isfinite(cap) & ~((record >= 0) & (depth <= cap + 1e-7 * np.abs(cap))))
    if not len(broken):
        return hits, 0
    traced = scene.intersect(rays.subset(broken), options)
    found = np.flatnonzero(traced.hit)
    hit_of[broken] = -1
    hit_of[broken[found]] = len(hits) + np.arange(len(found))
    extra = traced.subset(found)
    hits = Hits(*(exact.join((getattr(hits, f), getattr(extra, f))) for f in exact.FIELDS))
    return hits, int(len(broken))
