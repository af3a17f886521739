"""Ray casting (lecture §1): one primary ray per pixel, and the passes a user looks at.

Passes (names as in :data:`PASSES`):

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

The image is rendered tile by tile (:data:`rtcore.tolerances.TILE_SIZE`), so
memory is bounded by the tile, not the image; tiles go to several processes
when ``workers > 1``.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterator

import numpy as np
from numpy.typing import NDArray

from . import tolerances
from .camera import Camera
from .rays import TraceOptions, dot
from .scene import Material, Scene

PASSES = ("combined", "depth", "index", "normal", "position", "distance", "object")
DEFAULT_PASSES = ("combined", "depth", "index", "normal")
DEFAULT_MATERIAL = Material()


class Cancelled(Exception):
    """Raised by :func:`render` when its ``cancel`` callback returns True."""


def _pass_layout(name: str, height: int, width: int):
    """(shape, dtype, background value) of a pass's image."""
    return {
        "combined": ((height, width, 4), np.float32, 0.0),
        "depth": ((height, width), np.float64, np.inf),
        "index": ((height, width), np.int64, 0),
        "normal": ((height, width, 3), np.float64, 0.0),
        "position": ((height, width, 3), np.float64, 0.0),
        "distance": ((height, width), np.float64, np.inf),
        "object": ((height, width), np.int64, -1),
    }[name]


def tiles(camera: Camera, size: int = tolerances.TILE_SIZE, region=None) -> list[tuple[int, int, int, int]]:
    """Tiles ``(x0, y0, x1, y1)`` (pixels, row 0 at the top) covering ``region``
    (default: the whole image), row by row from the top."""
    x0, y0, x1, y1 = region if region is not None else (0, 0, camera.width, camera.height)
    if not (0 <= x0 < x1 <= camera.width and 0 <= y0 < y1 <= camera.height):
        raise ValueError(f"render region {region}: must lie inside the {camera.width}x{camera.height} image")
    return [
        (x, y, min(x + size, x1), min(y + size, y1))
        for y in range(y0, y1, size)
        for x in range(x0, x1, size)
    ]


def cast_tile(scene: Scene, camera: Camera, options: TraceOptions, tile, passes) -> dict[str, NDArray]:
    """Cast the primary rays of one tile and compute its passes.

    Returns
    -------
    dict
        Pass name -> array shaped ``(tile height, tile width, ...)``.
    """
    x0, y0, x1, y1 = tile
    ys, xs = np.mgrid[y0:y1, x0:x1]
    rays = camera.rays(xs.ravel(), ys.ravel())
    hits = scene.intersect(rays, options)
    hit = hits.hit
    out = {}
    t = np.where(hit, hits.t, 0.0)
    P = rays.point(t)
    # Normals facing the incoming ray, as Cycles flips back faces
    facing = np.where((dot(hits.shading_normal, rays.directions) > 0)[:, None], -1.0, 1.0)
    for name in passes:
        if name == "depth":
            value = np.where(hit, camera.planar_depth(rays, t), np.inf)
        elif name == "index":
            value = scene.pass_index(hits.obj)
        elif name == "object":
            value = hits.obj
        elif name == "normal":
            value = np.where(hit[:, None], hits.shading_normal * facing, 0.0)
        elif name == "position":
            value = np.where(hit[:, None], P, 0.0)
        elif name == "distance":
            eye = camera.Loc
            value = np.where(hit, np.sqrt(dot(P - eye, P - eye)), np.inf)
        elif name == "combined":
            value = _headlight(scene, hits, rays.directions, hit)
        else:
            raise ValueError(f"pass {name!r}: expected one of {', '.join(PASSES)}")
        out[name] = value.reshape(ys.shape + value.shape[1:])
    return out


def _headlight(scene: Scene, hits, directions: NDArray, hit: NDArray) -> NDArray:
    """(N, 4) RGBA: ``base_color · |N·D|`` where hit, the world colour elsewhere."""
    colors = np.array(
        [scene.materials.get(o.material, DEFAULT_MATERIAL).base_color[:3] for o in scene.objects] + [(0, 0, 0)],
        dtype=np.float64,
    ).reshape(-1, 3)
    cosine = np.abs(dot(hits.shading_normal, directions))
    rgb = colors[hits.obj] * cosine[:, None]
    world = np.asarray(scene.world.color[:3], dtype=np.float64) * scene.world.strength
    rgb = np.where(hit[:, None], rgb, world)
    return np.concatenate((rgb, hit[:, None].astype(np.float64)), axis=1).astype(np.float32)


# -- tiles over processes -----------------------------------------------------------------

_WORKER_STATE = {}


def _worker_cast(tile):
    s = _WORKER_STATE
    return tile, cast_tile(s["scene"], s["camera"], s["options"], tile, s["passes"])


def iter_tiles(
    scene: Scene,
    camera: Camera,
    options: TraceOptions,
    passes,
    tile_list,
    workers: int = 1,
) -> Iterator[tuple[tuple, dict]]:
    """Yield ``(tile, passes)`` as tiles finish, on ``workers`` processes."""
    if workers <= 1 or len(tile_list) < 2 or "fork" not in multiprocessing.get_all_start_methods():
        for tile in tile_list:
            yield tile, cast_tile(scene, camera, options, tile, passes)
        return
    # Forked workers inherit the scene (and any structure already built) without pickling
    _WORKER_STATE.update(scene=scene, camera=camera, options=options, passes=passes)
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        try:
            yield from pool.map(_worker_cast, tile_list)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            _WORKER_STATE.clear()


def render(
    scene: Scene,
    camera: Camera,
    passes=DEFAULT_PASSES,
    *,
    sphere: str | None = None,
    triangle: str | None = None,
    accel: str | None = None,
    options: TraceOptions | None = None,
    workers: int | None = 1,
    tile_size: int = tolerances.TILE_SIZE,
    region=None,
    progress: Callable[[int, int, tuple, dict], None] | None = None,
    cancel: Callable[[], bool] | None = None,
) -> dict[str, NDArray]:
    """Render ``scene`` through ``camera``.

    Parameters
    ----------
    scene : Scene
    camera : Camera
    passes : sequence of str
        Any of :data:`PASSES`.
    sphere, triangle, accel : str, optional
        Override the corresponding :class:`~rtcore.rays.TraceOptions` field.
    options : TraceOptions, optional
        All the algorithm choices at once (defaults: algebraic sphere, the
        lecture's triangle test, BVH).
    workers : int or None
        Processes to render tiles on; None uses every core.
    region : (x0, y0, x1, y1), optional
        Render only this pixel window (row 0 at the top); the rest is background.
    progress : callable, optional
        ``progress(done, total, tile, tile_passes)`` after each tile.
    cancel : callable, optional
        Checked between tiles; when it returns True, :class:`Cancelled` is raised.

    Returns
    -------
    dict
        Pass name -> image array (shapes in the module docstring).
    """
    options = options or TraceOptions()
    changes = {k: v for k, v in (("sphere", sphere), ("triangle", triangle), ("accel", accel)) if v is not None}
    options = options.with_(**changes)
    passes = tuple(dict.fromkeys(passes))
    for name in passes:
        if name not in PASSES:
            raise ValueError(f"pass {name!r}: expected one of {', '.join(PASSES)}")
    if workers is None:
        workers = os.cpu_count() or 1
    scene.prepare(options)
    H, W = camera.shape
    images = {}
    for name in passes:
        shape, dtype, background = _pass_layout(name, H, W)
        images[name] = np.full(shape, background, dtype=dtype)
    if "combined" in images:
        world = np.asarray(scene.world.color[:3], dtype=np.float32) * scene.world.strength
        images["combined"][..., :3] = world
    tile_list = tiles(camera, tile_size, region)
    for done, (tile, result) in enumerate(iter_tiles(scene, camera, options, passes, tile_list, workers), 1):
        x0, y0, x1, y1 = tile
        for name, value in result.items():
            images[name][y0:y1, x0:x1] = value
        if progress is not None:
            progress(done, len(tile_list), tile, result)
        if cancel is not None and cancel():
            raise Cancelled(f"render cancelled after {done} of {len(tile_list)} tiles")
    return images
