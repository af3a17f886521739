"""Ray casting (lecture §1): one primary ray per pixel, and the passes a user looks at.

Passes (one row each in :data:`rtcore.passes.PASSES`, which gives their
shapes, dtypes and backgrounds):

``combined``  (H, W, 4) float32 RGBA: headlight shading, ``base_color · |N·D|``,
              the world colour where nothing is hit (alpha 0 there).
``depth``     (H, W) float64 planar depth along the camera's view axis (as
              Cycles' Depth), ``inf`` where nothing is hit.
``index``     (H, W) int64 the object's pass index, 0 for the background.
``normal``    (H, W, 3) float64 world-space shading normal, facing the camera
              (as Cycles' Normal pass), 0 for the background.
``position``  (H, W, 3) float64 world-space hit point, 0 for the background.
``distance``  (H, W) float64 distance from the camera's location to the hit.
``object``    (H, W) int64 position of the object in ``scene.objects``, -1 for the background.
``visits``    (H, W) int64 acceleration-structure nodes (and top-level objects) visited
              by the pixel's primary ray (:mod:`rtcore.stats`).
``tests``     (H, W) int64 ray-primitive intersection tests made for it.

The image is rendered tile by tile (:data:`rtcore.tolerances.TILE_SIZE`), so
memory is bounded by the tile, not the image; tiles go to several processes
when ``workers > 1``.
"""

from __future__ import annotations

from typing import Callable, Iterator

import numpy as np
from numpy.typing import NDArray

from . import accel, forward, itembuffer, pass_values, see_through, stats, tolerances
from . import workers as process_pool
from .itembuffer import strips
from .camera import Camera
from .passes import COUNTER_PASSES, DEFAULT_PASSES, PASSES, check_names
from .rays import MODES, Hits, TraceOptions
from .scene import Scene


class Cancelled(Exception):
    """Raised by :func:`render` when its ``cancel`` event is set."""


def tiles(camera: Camera, size: int | None = None, region=None) -> list[tuple[int, int, int, int]]:
    """Tiles ``(x0, y0, x1, y1)`` (pixels, row 0 at the top) of ``size`` pixels (default
    :data:`rtcore.tolerances.TILE_SIZE`) covering ``region`` (default: the whole image),
    row by row from the top."""
    size = tolerances.TILE_SIZE if size is None else size
    x0, y0, x1, y1 = region if region is not None else (0, 0, camera.width, camera.height)
    if not (0 <= x0 < x1 <= camera.width and 0 <= y0 < y1 <= camera.height):
        raise ValueError(f"render region {region}: must lie inside the {camera.width}x{camera.height} image")
    return [
        (x, y, min(x + size, x1), min(y + size, y1))
        for y in range(y0, y1, size)
        for x in range(x0, x1, size)
    ]


def cast_tile(scene: Scene, camera: Camera, options: TraceOptions, tile, passes, **settings) -> dict[str, NDArray]:
    """Cast the primary rays of one tile and compute its passes; ``settings`` are
    :func:`cast_tiles`' (``mode``, ``samples``, ``max_depth``, ``record``, ``primary``).

    The data passes come from the first sample, at the camera's
    ``sample_offset`` (as Cycles' do); ``combined`` averages ``samples``
    samples, the others at stratified positions jittered with a seed made of
    the tile's corner (so images do not depend on how tiles are shared out).
    ``mode`` is ``"cast"``, ``"trace"`` or ``"eye"`` (forward mode's tiles: only
    what the camera sees directly, the world and emission; :func:`render` adds
    the photons). ``record`` (a list) receives, in trace mode, the first sample's
    bounces as :func:`rtcore.shade.trace` records them (for :mod:`rtcore.explain`).
    ``primary``: the frame's camera-ray hits found by the item buffer
    (:func:`rtcore.itembuffer.frame_hits`), used instead of tracing them.

    Returns
    -------
    dict
        Pass name -> array shaped ``(tile height, tile width, ...)``.
    """
    return cast_tiles(scene, camera, options, [tile], passes, **settings)[0]


def cast_tiles(
    scene: Scene,
    camera: Camera,
    options: TraceOptions,
    batch,
    passes,
    mode: str = "cast",
    samples: int = 1,
    max_depth: int = 4,
    record: list | None = None,
    primary: itembuffer.Frame | None = None,
    bounces: tuple = (12, 4, 4, 12),
    seed: int = 0,
) -> list[dict[str, NDArray]]:
    """:func:`cast_tile` for each tile of ``batch``, their primary rays traced in one call.

    One trace call pays its per-call and per-chunk set-up once for the batch
    (issue 13: 16k-ray tiles traced one by one cost up to 1.3x the frame traced
    at once). Each ray's hit does not depend on the rays traced with it, and each
    tile's passes and samples are its own, so images do not depend on batches.

    Returns
    -------
    list of dict
        One :func:`cast_tile` result per tile of ``batch``, in order.
    """
    if mode == "forward":
        raise ValueError("mode 'forward' traces photons over the whole image, not tile by tile: use render()")
    # The batch's pixels, tile after tile, row-major within each tile
    grids = [np.mgrid[y0:y1, x0:x1] for x0, y0, x1, y1 in batch]
    ys = np.concatenate([g[0].ravel() for g in grids])
    xs = np.concatenate([g[1].ravel() for g in grids])
    rays = camera.rays(xs, ys)
    counted = {}
    if any(name in COUNTER_PASSES for name in passes):
        rays.ids = np.arange(len(rays))
        with stats.collect(len(rays)) as counters:
            hits = scene.intersect(rays, options)
        rays.ids = None
        counted = {name: getattr(counters, name) for name in COUNTER_PASSES}
    elif primary is not None:  # the item buffer found them for the whole frame
        hits = primary.at(xs, ys)
    else:
        with accel.coherent():  # a camera's rays: packets (same hits, bit for bit)
            hits = scene.intersect(rays, options)
    # What the data passes see: past the objects below the alpha threshold (none: the same hits)
    data = see_through.data_hits(scene, rays, hits, options)
    out, start = [], 0
    for tile in batch:
        x0, y0, x1, y1 = tile
        part = slice(start, start + (x1 - x0) * (y1 - y0))
        start = part.stop
        context = pass_values.Tile(scene, camera, options, tile, rays.subset(part), data.subset(part), xs[part],
                                   ys[part], {name: values[part] for name, values in counted.items()}, mode,
                                   samples, max_depth, record, tuple(bounces), int(seed),
                                   any(PASSES[name].light for name in passes),
                                   None if data is hits else hits.subset(part))
        out.append({name: pass_values.compute(name, context) for name in passes})
    return out


# -- tiles over processes -----------------------------------------------------------------


def iter_tiles(
    scene: Scene,
    camera: Camera,
    options: TraceOptions,
    passes,
    tile_list,
    workers: int = 1,
    start_method: str | None = None,
    check=None,
    **settings,
) -> Iterator[tuple[tuple, dict]]:
    """Yield ``(tile, passes)`` as tiles finish, on ``workers`` processes, forked or
    spawned (:func:`rtcore.workers.start_method`; closing this generator early stops
    them at once; ``check()`` is called while they start and trace, see
    :func:`rtcore.workers.forked_map`); ``settings`` go to :func:`cast_tile`.
    ``scene`` is prepared. Tiles are cast in batches (:func:`tile_batches`), yielded
    tile by tile."""
    batches = tile_batches(tile_list, passes, workers if len(tile_list) >= 2 else 1, **settings)
    if workers <= 1 or len(tile_list) < 2:
        for batch in batches:
            yield from zip(batch, cast_tiles(scene, camera, options, batch, passes, **settings))
        return
    if process_pool.start_method(start_method) == "fork":  # the workers inherit the built structures
        done = process_pool.forked_map(
            lambda batch: cast_tiles(scene, camera, options, batch, passes, **settings), batches, workers, check)
    else:
        # Spawned workers map the built structures from one shared-memory block
        job = (scene, camera, options, tuple(passes), settings)
        done = process_pool.spawned_map(_cast_shared, job, batches, workers, check)
    try:
        for batch, results in done:
            yield from zip(batch, results)
    finally:
        done.close()  # closing this generator early stops the workers at once


def _cast_shared(job, batch) -> list[dict[str, NDArray]]:
    """:func:`cast_tiles` in a spawned worker: ``job`` is what :func:`iter_tiles` shared."""
    scene, camera, options, passes, settings = job
    return cast_tiles(scene, camera, options, batch, passes, **settings)


def tile_batches(tile_list, passes, workers: int = 1, mode: str = "cast", samples: int = 1,
                 **_) -> list[tuple[tuple, ...]]:
    """Neighbouring tiles grouped to be cast together (:func:`cast_tiles`).

    A batch is a block of ``rows x columns`` tiles of the tile grid, as square as
    its count allows (a compact patch of the image: the packets of
    :mod:`rtcore.accel` are cut from a grid over the batch's rays, which a batch of
    two distant strips would leave half empty). It holds up to
    :data:`rtcore.tolerances.TILE_BATCH_RAYS` camera rays (divided by ``samples``
    when ``combined`` is rendered), and at least one tile; ray tracing's
    ``combined`` goes one tile a batch (its shading, not the trace call's set-up,
    costs most). With several ``workers`` there are at least
    :data:`rtcore.tolerances.TILE_BATCHES_PER_WORKER` batches a worker where the
    tiles allow, so that processes share the frame evenly.

    Returns
    -------
    list of tuple
        Batches of ``(x0, y0, x1, y1)`` tiles, block row by block row; each
        block's tiles in the order of ``tile_list``.
    """
    if not tile_list:
        return []
    budget = tolerances.TILE_BATCH_RAYS
    if "combined" in passes:
        budget = 0 if mode in ("trace", "path") else budget // max(1, int(samples))
    most = len(tile_list)
    if workers > 1:
        most = max(1, len(tile_list) // (tolerances.TILE_BATCHES_PER_WORKER * workers))
    largest = max((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in tile_list)
    count = max(1, min(budget // largest, most))
    rows = max(1, int(np.sqrt(count)))
    columns = max(1, count // rows)
    # Each tile's place in the tile grid, then its block's
    column_of = {x: k for k, x in enumerate(sorted({tile[0] for tile in tile_list}))}
    row_of = {y: k for k, y in enumerate(sorted({tile[1] for tile in tile_list}))}
    blocks: dict[tuple[int, int], list] = {}
    for tile in tile_list:
        blocks.setdefault((row_of[tile[1]] // rows, column_of[tile[0]] // columns), []).append(tile)
    return [tuple(blocks[key]) for key in sorted(blocks)]


def render(
    scene: Scene,
    camera: Camera,
    passes=DEFAULT_PASSES,
    *,
    options: TraceOptions | None = None,
    workers: int | None = 1,
    start_method: str | None = None,
    tile_size: int | None = None,
    region=None,
    mode: str = "cast",
    samples: int = 1,
    max_depth: int = 4,
    progress: Callable[[int, int, tuple, dict], None] | None = None,
    cancel=None,
    photons: int = 1_000_000,
    seed: int = 0,
    report: dict | None = None, camera_rays: str = "auto", bounces: tuple = (12, 4, 4, 12),
) -> dict[str, NDArray]:
    """Render ``scene`` through ``camera``.

    Parameters
    ----------
    scene : Scene
    camera : Camera
    passes : sequence of str
        Any of :data:`PASSES`.
    options : TraceOptions, optional
        The algorithm choices (defaults: algebraic sphere, the lecture's triangle
        test, BVH): ``options=TraceOptions(accel="none")``; the one way to pass them.
    workers : int or None
        Processes to render on (None or 0: every core); see :func:`_tile_workers`.
    start_method : {"fork", "spawn"}, optional
        How workers start; default: :func:`rtcore.workers.start_method`'s safe choice.
    region : (x0, y0, x1, y1), optional
        Render only this pixel window (row 0 at the top); the rest is background.
    mode : {"cast", "trace", "forward", "path"}
        Ray casting with a headlight, Whitted ray tracing (:mod:`rtcore.shade`),
        forward tracing from the lights (:mod:`rtcore.forward`), or path tracing (:mod:`rtcore.path`).
    bounces : (max, diffuse, glossy, transmission)
        Path mode's bounce limits (Cycles' defaults 12, 4, 4, 12).
    samples : int
        Samples per pixel for ``combined`` (data passes use the first).
    max_depth : int
        Bounces of reflected and refracted rays in ``trace`` mode (of photons in ``forward`` mode).
    photons, seed : int
        Photons emitted in ``forward`` mode (shared by the lights in proportion to
        their power), and the seed of their random numbers (and of path mode's paths:
        another seed, an independent image; 0 the default).
    report : dict, optional
        Filled in ``forward`` mode with where the photons went
        (:class:`rtcore.forward.ForwardReport`: ``through_pinhole``, ``offscreen``, ...).
    camera_rays : {"auto", "item-buffer", "traverse"} camera rays by :mod:`rtcore.itembuffer` or traversal.
    progress : callable, optional
        ``progress(done, total, tile, tile_passes)`` after each tile.
    cancel : threading.Event, optional
        Or any object with ``is_set()``: checked between tiles (and while worker
        processes start up or trace, :data:`rtcore.workers.CHECK_SECONDS`); once it
        is set, :class:`Cancelled` is raised and worker processes are stopped.

    Returns
    -------
    dict
        Pass name -> image array (shapes in the module docstring).
    """
    options = options or TraceOptions()
    accel.check(options.accel)  # before any structure is built, or none is (the item buffer)
    passes = check_names(passes)
    _check_settings(mode, samples, max_depth, photons, camera.panoramic, bounces)
    workers = workers or process_pool.every_core()
    tile_list = tiles(camera, tile_size, region)
    tile_mode = "eye" if mode == "forward" else mode
    done = 0

    def check():  # Esc: between tiles, and while worker processes start up or trace
        if cancel is not None and cancel.is_set():
            raise Cancelled(f"render cancelled after {done} of {len(tile_list)} tiles")

    settings = dict(mode=tile_mode, samples=int(samples), max_depth=int(max_depth),
                    bounces=tuple(int(b) for b in bounces), seed=int(seed))
    work = _work(scene, camera, options, passes, tile_list, camera_rays, region, check, workers, start_method,
                 settings)
    images = _background(scene, camera, passes)
    try:
        for done, (tile, result) in enumerate(work, 1):
            x0, y0, x1, y1 = tile
            for name, value in result.items():
                images[name][y0:y1, x0:x1] = value
            if progress is not None:
                progress(done, len(tile_list), tile, result)
            check()
    finally:
        work.close()  # a cancelled or failed render stops its workers here, not at garbage collection
    if mode == "forward" and "combined" in images:
        _add_photons(images["combined"], scene, camera, options, int(photons), int(max_depth), seed, region, report,
                     workers, start_method, cancel)
    return images


def _work(scene, camera, options, passes, tile_list, camera_rays, region, check, workers, start_method,
          settings) -> Iterator[tuple[tuple, dict]]:
    """The frame's ``(tile, passes)`` as they come: in strips on forked workers (:func:`strip_tiles`),
    from the item buffer's frame in this process (:func:`frame_tiles`), or tiles traced (:func:`iter_tiles`)."""
    mode, samples = ("forward" if settings["mode"] == "eye" else settings["mode"]), settings["samples"]
    if _in_strips(scene, camera, passes, mode, samples, camera_rays, region, tile_list, workers, start_method):
        return strip_tiles(scene, camera, options, passes, tile_list, workers, check, **settings)
    primary = _camera_hits(scene, camera, options, passes, mode, samples, camera_rays, region, check, workers,
                           start_method)
    tile_workers = _tile_workers(primary, passes, mode, samples, workers)
    if tile_workers == 1 and primary is not None:
        return (done for done in frame_tiles(scene, camera, options, passes, tile_list, primary, settings))
    return iter_tiles(scene, camera, options, passes, tile_list, tile_workers, start_method, check, primary=primary,
                      **settings)


#: Whether a frame of camera rays alone through the item buffer goes on forked workers in strips
#: of tile columns, each its strip's frame and tiles (:func:`strip_tiles`); False: the frame in
#: this process, then its tiles (the slow twin, same images bit for bit).
STRIP_FRAMES = True


def _in_strips(scene, camera, passes, mode, samples, camera_rays, region, tile_list, workers, start_method) -> bool:
    """Whether :func:`strip_tiles` renders this frame: the item buffer finds its camera rays, no
    other ray is traced, the tiles make several columns of at least
    :data:`rtcore.tolerances.ITEM_BUFFER_STRIP_FRAMES_MIN_PIXELS` pixels in all, and the workers
    fork (spawned ones take about a second to start: the frame stays in this process)."""
    if not STRIP_FRAMES or workers <= 1 or itembuffer.needs_structures(passes, mode, samples):
        return False
    if len({tile[0] for tile in tile_list}) < 2 or process_pool.start_method(start_method) != "fork":
        return False
    pixels = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in tile_list)
    if pixels < tolerances.ITEM_BUFFER_STRIP_FRAMES_MIN_PIXELS:
        return False
    return itembuffer.choose(scene, camera, passes, camera_rays, region) == "item-buffer"


def strip_tiles(scene: Scene, camera: Camera, options: TraceOptions, passes, tile_list, workers: int, check=None,
                **settings) -> Iterator[tuple[tuple, dict]]:
    """Yield ``(tile, passes)`` for every tile of ``tile_list``, the frame's camera rays through
    the item buffer strip by strip: the tiles in vertical strips of whole tile columns
    (:data:`rtcore.tolerances.ITEM_BUFFER_STRIPS_PER_WORKER` a worker), each strip's frame
    (:func:`rtcore.itembuffer.frame_hits` of its region) and tiles cast on one of ``workers``
    forked processes; only the tiles' passes travel back. A pixel's hit does not depend on the
    region around it, so every pass is the one-process frame's, bit for bit
    (``tests/test_item_buffer_render.py``). ``settings`` as :func:`cast_tiles`' (no ``primary``)."""
    itembuffer.warm(scene)  # the clusters, built once here for every worker
    groups = column_groups(tile_list, workers * tolerances.ITEM_BUFFER_STRIPS_PER_WORKER)
    done = process_pool.forked_map(lambda group: _cast_strip(scene, camera, options, passes, group, settings),
                                   groups, workers, check)
    try:
        for _, results in done:
            yield from results
    finally:
        done.close()


def column_groups(tile_list, count: int) -> list[tuple[tuple, ...]]:
    """``tile_list`` in at most ``count`` groups of whole tile columns of about equal width,
    left to right (each group's tiles in the order of ``tile_list``)."""
    # Each column to the group its centre falls in, the region's width in ``count`` equal parts
    left, right = min(tile[0] for tile in tile_list), max(tile[2] for tile in tile_list)
    centre = {tile[0]: (tile[0] + tile[2]) / 2 for tile in tile_list}
    group_of = {x: int((c - left) * count // (right - left)) for x, c in centre.items()}
    groups: dict[int, list] = {}
    for tile in tile_list:
        groups.setdefault(group_of[tile[0]], []).append(tile)
    return [tuple(groups[k]) for k in sorted(groups)]


def _cast_strip(scene, camera, options, passes, group, settings) -> list[tuple[tuple, dict]]:
    """One strip's ``(tile, passes)``: the item buffer's frame of the group's region, then its
    tiles' passes from it (a worker's item of :func:`strip_tiles`)."""
    region = (min(t[0] for t in group), min(t[1] for t in group), max(t[2] for t in group),
              max(t[3] for t in group))
    frame = itembuffer.frame_hits(scene, camera, options, region, lean=lean_records(passes, scene))
    return frame_tiles(scene, camera, options, passes, group, frame, settings)


# -- the passes of an item-buffer frame -----------------------------------------------------

#: Whether :func:`frame_tiles` makes the per-ray passes (rtcore.pass_values.PER_RAY) for the
#: frame at once; False: tile by tile through :func:`cast_tiles` (the slow twin, the same images
#: bit for bit).
FRAME_IMAGES = True
#: Whether a frame of such passes that reads no normal keeps lean hit records (no ``uv`` or
#: normals computed: :func:`lean_records`); False: full records (the same images bit for bit).
LEAN_RECORDS = True


def lean_records(passes, scene: Scene | None = None) -> bool:
    """Whether an item-buffer frame for ``passes`` may keep lean records (``t``, ``prim``, ``obj``,
    ``instance``: :func:`rtcore.itembuffer.frame_hits`): :func:`frame_images` makes every pass, and
    none reads the normals, nor does ``scene``'s data passes' look past faces they see through
    (:func:`rtcore.see_through.data_hits` reads which side each hit is)."""
    return (FRAME_IMAGES and LEAN_RECORDS and set(passes) <= pass_values.PER_RAY and "normal" not in passes
            and not (scene is not None and see_through.hides_any(scene)))


def frame_tiles(scene, camera, options, passes, tile_list, frame, settings) -> list[tuple[tuple, dict]]:
    """``(tile, passes)`` of the tiles of ``frame``'s region, its camera rays' hits
    (:class:`rtcore.itembuffer.Frame`): cut from :func:`frame_images` when every pass is one of
    :data:`rtcore.pass_values.PER_RAY`, else cast batch by batch from the frame (:func:`cast_tiles`)."""
    if FRAME_IMAGES and frame.rays is not None and set(passes) <= pass_values.PER_RAY:
        images, (x0, y0, _, _) = frame_images(scene, camera, options, frame, passes), frame.region
        return [(tile, {name: image[tile[1] - y0:tile[3] - y0, tile[0] - x0:tile[2] - x0]
                        for name, image in images.items()}) for tile in tile_list]
    out = []
    for batch in tile_batches(list(tile_list), passes, 1, **settings):
        out.extend(zip(batch, cast_tiles(scene, camera, options, batch, passes, primary=frame, **settings)))
    return out


def frame_images(scene: Scene, camera: Camera, options: TraceOptions, frame: itembuffer.Frame,
                 passes) -> dict[str, NDArray]:
    """Passes of :data:`rtcore.pass_values.PER_RAY` over ``frame``'s whole region from its hits, computed
    once for the pixels that had anything to test (the others keep the background).

    Returns
    -------
    dict
        Pass name -> ``(region height, region width, ...)`` image.
    """
    x0, y0, x1, y1 = frame.region
    ys, xs = np.divmod(frame.rows, x1 - x0)
    hides = see_through.hides_any(scene)
    full = "normal" in passes or hides
    fields = ("t", "obj", "prim", "instance") + (("normal", "shading_normal", "uv") if full else ())
    hits = _gathered(frame, fields)
    if hides:  # what the data passes see: past the faces they see through, those rays traced on
        hits = see_through.data_hits(scene, frame.rays, hits, options)
    tile = pass_values.Tile(scene, camera, options, frame.region, frame.rays, hits, xs + x0, ys + y0)
    images = {}
    for name in passes:
        image = PASSES[name].empty(y1 - y0, x1 - x0)
        flat = image.reshape((y1 - y0) * (x1 - x0), *image.shape[2:])
        flat[frame.rows] = pass_values.COMPUTE[name](tile)
        images[name] = image
    return images


def _gathered(frame, fields) -> Hits:
    """The hit record of each of ``frame``'s rows (M): only ``fields`` gathered (the others None),
    a miss's as :meth:`Hits.miss` gives it."""
    n, record = len(frame.rows), frame.hit_of
    if not len(frame.hits):
        return Hits.miss(n)
    at, miss = np.maximum(record, 0), record < 0
    blank = {"t": np.inf, "obj": -1, "prim": -1, "instance": -1, "uv": 0.0, "normal": 0.0, "shading_normal": 0.0}
    values = {}
    for name in fields:
        values[name] = np.take(getattr(frame.hits, name), at, axis=0)
        values[name][miss] = blank[name]
    return Hits(values["t"], values["prim"], values.get("uv"), values.get("normal"), values.get("shading_normal"),
                values["obj"], values.get("instance"))


def _tile_workers(primary, passes, mode, samples, workers: int) -> int:
    """Processes for the tiles: one (this) when the item buffer found the frame's camera-ray hits
    (``primary``, on ``workers`` processes in strips when it is large) and no other ray is traced,
    the tiles' passes then cost less than workers' start; else ``workers``."""
    return 1 if primary is not None and not itembuffer.needs_structures(passes, mode, samples) else workers


def _camera_hits(scene, camera, options, passes, mode, samples, camera_rays, region, check, workers=1,
                 start_method=None):
    """The frame's camera-ray hits from the item buffer (None: the tiles trace them), after
    building the structures the frame's other rays need (all of them if it traverses); on
    ``workers`` processes in vertical strips (:mod:`rtcore.itembuffer.strips`)."""
    chosen = itembuffer.choose(scene, camera, passes, camera_rays, region)
    if chosen == "traverse" or itembuffer.needs_structures(passes, mode, samples):
        scene.prepare(options)
    if chosen != "item-buffer":
        return None
    # Lean records only for a frame whose passes frame_images makes (its tiles then trace nothing)
    lean = lean_records(passes, scene) and not itembuffer.needs_structures(passes, mode, samples)
    return strips.frame_hits_on(scene, camera, options, region, check, workers, start_method, lean)


def _background(scene: Scene, camera: Camera, passes) -> dict[str, NDArray]:
    """Every pass's image before any tile: its background value (``combined``: the world's colour)."""
    H, W = camera.shape
    images = {name: PASSES[name].empty(H, W) for name in passes}
    if "combined" in images:
        world = np.asarray(scene.world.color[:3], dtype=np.float32) * scene.world.strength
        images["combined"][..., :3] = world
    return images


def _check_settings(mode, samples, max_depth, photons, panoramic=False, bounces=(12, 4, 4, 12)) -> None:
    """One clear ValueError for a bad ``mode``, ``samples``, ``max_depth``, ``photons`` or ``bounces``."""
    if len(bounces) != 4 or any(int(b) != b or b < 0 for b in bounces):
        raise ValueError(f"bounces={bounces!r}: expected four non-negative integers (max, diffuse, glossy, "
                         "transmission)")
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
    if mode == "forward" and panoramic:
        raise ValueError("mode 'forward' joins photons to a pinhole's film: a panoramic camera takes cast or trace")
    if int(samples) != samples or samples < 1:
        raise ValueError(f"samples={samples!r}: expected a positive integer")
    if int(max_depth) != max_depth or max_depth < 0:
        raise ValueError(f"max_depth={max_depth!r}: expected a non-negative integer")
    if mode == "forward" and (int(photons) != photons or photons < 1):
        raise ValueError(f"photons={photons!r}: expected a positive integer")


def _add_photons(combined, scene, camera, options, photons, max_depth, seed, region, report, workers,
                 start_method, cancel) -> None:
    """Add the forward-traced light to ``combined`` (H, W, 4) within ``region`` (photons on
    ``workers`` processes, forked or spawned as the tiles were); fill ``report``."""
    def check():
        if cancel is not None and cancel.is_set():
            raise Cancelled("render cancelled while tracing photons")

    rgb, counts = forward.forward_image(scene, camera, options, photons, max_depth, seed, workers, check,
                                        start_method)
    x0, y0, x1, y1 = region if region is not None else (0, 0, camera.width, camera.height)
    combined[y0:y1, x0:x1, :3] += rgb[y0:y1, x0:x1].astype(np.float32)
    if report is not None:
        report.update(counts.as_dict())
