"""Why is this pixel this colour? One pixel's ray, in the lecture's numbers.

:func:`explain` answers for pixel ``(x, y)`` with a plain dict (JSON-ready
after :func:`rtcore.explain.text.to_json`):

``camera``   the lecture's ``Loc, Dir, Right, Up, ProjDist, Wp, Hp`` and the
             pixel's ``A, B, C``, ``X = A + B + C`` and point on the projection plane (§3);
``ray``      ``origin``, ``direction``, ``tmin``, ``tmax`` (§2, §5);
``top_level`` the scene's structure and the counts of the ``visits`` and ``tests`` passes;
``objects``  one entry per object: its box's slab numbers, whether the top level
             handed it the ray, and its test (:mod:`rtcore.explain.shapes`);
``hit``      the winner: object, name, pass ``index``, ``t``, point, normal, planar ``depth``;
``pixel``    the renderer's own passes for this pixel (``combined``, ``depth``, ...);
``tree``     in trace mode, the tree of rays (:mod:`rtcore.explain.tree`).

Nothing is recomputed on the side: the pixel's passes come from
:func:`rtcore.render.cast_tile` on the pixel's own tile (its trace recorded), the ray from
:meth:`Camera.rays`, the winner from :meth:`Scene.intersect`, each object's
``t`` from its own query, so ``explain`` and ``render`` cannot disagree
(``tests/test_explain.py`` checks it on random pixels of random scenes).
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..passes import PASSES
from ..rays import Rays, TraceOptions
from .. import shade, tolerances
from ..render import cast_tile, tiles
from ..scene import Scene
from .shapes import explain_shape, slab_numbers
from .tree import ray_tree

#: The passes explain reads back from the renderer for its pixel: all of them.
PIXEL_PASSES = tuple(PASSES)


def _v(x) -> list[float]:
    return [float(c) for c in np.asarray(x, dtype=np.float64).reshape(-1)]


def camera_numbers(camera: Camera, x: float, y: float) -> dict:
    """§3 for pixel ``(x, y)``: the camera's fields and ``A, B, C, X`` of the pixel (a
    panoramic camera: its image coordinates ``u, v`` and direction, :meth:`PanoramicCamera.numbers`)."""
    if camera.panoramic:
        return camera.numbers(x, y)
    sx, sy = camera.sample_offset
    # A = Dir·ProjDist, B = Right·(xs + 0.5 - Wscr/2)·Wp/Wscr, C = Up·(-(ys + 0.5) + Hscr/2)·Hp/Hscr
    b = (x + sx - camera.width / 2.0) * camera.Wp / camera.width + camera.shift[0]
    c = (-(y + sy) + camera.height / 2.0) * camera.Hp / camera.height + camera.shift[1]
    X = camera.plane_points(np.array([x]), np.array([y]))[0]
    return {
        "Loc": _v(camera.Loc), "Dir": _v(camera.Dir), "Right": _v(camera.Right), "Up": _v(camera.Up),
        "ProjDist": float(camera.ProjDist), "Wp": float(camera.Wp), "Hp": float(camera.Hp),
        "Wscr": camera.width, "Hscr": camera.height, "sample_offset": list(camera.sample_offset),
        "shift": list(camera.shift), "orthographic": bool(camera.orthographic),
        "clip_start": camera.clip_start, "A": _v(camera.Dir * camera.ProjDist), "B": _v(camera.Right * b),
        "C": _v(camera.Up * c), "X": _v(X), "plane_point": _v(camera.Loc + X),
    }


def _check_pixel(camera: Camera, x, y) -> tuple[int, int]:
    if int(x) != x or int(y) != y or not (0 <= x < camera.width and 0 <= y < camera.height):
        raise ValueError(f"pixel ({x}, {y}): must be integers inside the {camera.width}x{camera.height} image")
    return int(x), int(y)


def _top_level(scene: Scene, rays: Rays, options: TraceOptions) -> tuple[dict, set[int]]:
    """The top level's structure and the objects it handed the ray to."""
    handed = {k for k, ids in scene.object_rays(rays, options) if len(ids)}
    if options.accel == "none" or not len(scene.objects):
        kind = "none: every object is tested"
    else:
        structure = scene.top_level(options.accel)[0]
        if isinstance(structure, tuple) or structure is None:
            kind = "each object's box, tested one by one"
        else:
            counts: dict = {}
            structure.candidates(rays, stats=counts)
            kind = f"{structure.name} over the objects' boxes, {int(counts['nodes'][0])} nodes visited"
    return {"structure": kind, "objects_tested": len(handed)}, handed


def _objects(scene: Scene, rays: Rays, options: TraceOptions, handed: set[int]) -> list[dict]:
    entries = []
    for k, obj in enumerate(scene.objects):
        entry = {"object": k, "name": obj.name, "index": obj.index, "kind": obj.shape.kind,
                 "box": slab_numbers(rays, *obj.shape.bounds())}
        if k in handed:
            entry["tested"] = True
            entry["test"] = explain_shape(obj.shape, rays, options)
            entry["t"], entry["outcome"] = entry["test"]["t"], entry["test"]["outcome"]
        else:
            entry.update(tested=False, t=float("inf"), outcome="missed_box" if options.accel != "none"
                         else "not_tested")
        entries.append(entry)
    return entries


def _winner(scene: Scene, camera: Camera, rays: Rays, options: TraceOptions) -> dict | None:
    hits = scene.intersect(rays, options)
    if not hits.hit[0]:
        return None
    k = int(hits.obj[0])
    t = hits.t[:1]
    return {"object": k, "name": scene.objects[k].name, "index": scene.objects[k].index, "t": float(t[0]),
            "point": _v(rays.point(t)), "normal": _v(hits.normal[0]), "shading_normal": _v(hits.shading_normal[0]),
            "prim": int(hits.prim[0]), "uv": _v(hits.uv[0]), "depth": float(camera.planar_depth(rays, t)[0]),
            "surface": surface_numbers(scene, hits.subset(np.array([0])))}


#: The surface's fields explain shows (:class:`rtcore.materials.Surface`), in the order a student reads them.
SURFACE_FIELDS = ("base_color", "diffuse", "mirror", "transmission", "ior", "emission", "transparent", "roughness",
                  "metallic", "alpha")


def surface_numbers(scene: Scene, hits) -> dict:
    """What the surface is at one hit (:func:`rtcore.shade.surfaces`, as every mode reads it):
    its material's name and the fields of :data:`SURFACE_FIELDS`."""
    surface = shade.surfaces(scene, hits)
    material = scene.objects[int(hits.obj[0])].material
    out = {"material": material if material in scene.materials else None}
    out.update({name: _v(getattr(surface, name)[0]) for name in SURFACE_FIELDS})
    return out


def _pixel_passes(scene, camera, options, x, y, mode, max_depth, tile_size):
    """The renderer's passes at ``(x, y)``, from :func:`rtcore.render.cast_tile` on the very
    tile :func:`rtcore.render.render` renders it in (the lights' random numbers are the
    tile's), and in trace mode its record and the pixel's position in it."""
    tile = next(t for t in tiles(camera, tile_size) if t[0] <= x < t[2] and t[1] <= y < t[3])
    record = [] if mode == "trace" else None
    names = tuple(p for p in PIXEL_PASSES if not (p == "vector" and camera.panoramic))  # no raster to move on
    passes = cast_tile(scene, camera, options, tile, names, mode=mode, samples=1, max_depth=max_depth,
                       record=record)
    row, column = y - tile[1], x - tile[0]
    pixel = {name: np.asarray(value[row, column]).tolist() for name, value in passes.items()}
    return pixel, record, row * (tile[2] - tile[0]) + column


def explain(scene: Scene, camera: Camera, x: int, y: int, *, options: TraceOptions | None = None,
            mode: str = "cast", max_depth: int = 4, tile_size: int | None = None) -> dict:
    """Everything the renderer does for pixel ``(x, y)`` (column, row from the top).

    Parameters
    ----------
    scene, camera
    x, y : int
        The pixel.
    options : TraceOptions, optional
        As :func:`rtcore.render.render`.
    mode : {"cast", "trace"}
        As :func:`rtcore.render.render` (forward tracing has no per-pixel story).
    max_depth : int
        Bounces in trace mode.
    tile_size : int, optional
        The render's tile size (default :data:`rtcore.tolerances.TILE_SIZE`): soft lights
        draw their samples per tile, and explain reproduces the render's.

    Returns
    -------
    dict
        See the module docstring.
    """
    options = options or TraceOptions()
    if mode not in ("cast", "trace"):
        raise ValueError(f"mode {mode!r}: explain follows one pixel's rays, so it takes cast or trace")
    x, y = _check_pixel(camera, x, y)
    scene.prepare(options)
    rays = camera.rays(np.array([x]), np.array([y]))
    pixel, record, index = _pixel_passes(scene, camera, options, x, y, mode, max_depth,
                                         tile_size or tolerances.TILE_SIZE)
    top, handed = _top_level(scene, rays, options)
    top.update(visits=int(pixel["visits"]), tests=int(pixel["tests"]))
    result = {
        "pixel": [x, y], "mode": mode, "max_depth": int(max_depth),
        "options": {"sphere": options.sphere, "triangle": options.triangle, "accel": options.accel,
                    "threshold": options.threshold, "spawn": options.spawn},
        "camera": camera_numbers(camera, x, y),
        "ray": {"origin": _v(rays.origins[0]), "direction": _v(rays.directions[0]),
                "tmin": float(rays.tmin[0]), "tmax": float(rays.tmax[0])},
        "top_level": top,
        "objects": _objects(scene, rays, options, handed),
        "hit": _winner(scene, camera, rays, options),
        "pixel_passes": pixel,
    }
    if mode == "trace":
        result["tree"] = ray_tree(scene, record, index, options, pixel["combined"])
    return result


__all__ = ["explain", "camera_numbers", "PIXEL_PASSES"]
