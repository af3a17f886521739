"""How each pass is computed for a tile: one function per row of the pass table, over one :class:`Tile` context.

:data:`rtcore.passes.PASSES` says what a pass is (names, layout, background);
this module says how its values are made from a tile's primary rays and hits.
Every row has exactly one function here, registered with :func:`computes`
under the row's name and looked up by :func:`compute` (``tests/test_passes.py``
fails for a row without one, or a function without a row). Adding a pass: a
row in :data:`~rtcore.passes.PASSES`, and here::

    @computes("mypass")
    def mypass(tile: Tile) -> NDArray:
        # (N,) or (N, C) values, one row per primary ray of the tile (row-major)
        return np.where(tile.hit, ..., background)

:func:`rtcore.render.cast_tiles` builds the :class:`Tile` (its rays traced,
hits found) and reshapes each pass's ``(N, ...)`` values to the tile.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from . import forward, lights, motion, path, see_through
from . import shade as shade_module
from .camera import Camera
from .passes import COUNTER_PASSES, PASSES
from .rays import Hits, Rays, TraceOptions, dot
from .scene import Scene


@dataclass
class Tile:
    """What every pass of one tile is computed from.

    Attributes
    ----------
    scene, camera, options
        What the render was given.
    tile : (x0, y0, x1, y1)
        The tile's pixels (row 0 at the top).
    rays : Rays
        Its ``N`` primary rays (first sample, at the camera's ``sample_offset``), row-major.
    hits : Hits
        What the data passes see: their nearest hits past the objects the data passes see
        through (:func:`rtcore.see_through.data_hits`).
    xs, ys : (N,) int
        Each ray's pixel.
    counted : dict
        Counter pass name -> ``(N,)`` int64, the rays' :mod:`rtcore.stats` counts
        (present when a counter pass was asked for).
    mode : {"cast", "trace", "eye", "path"}
        As :func:`rtcore.render.cast_tile`.
    samples, max_depth : int
    bounces : (max, diffuse, glossy, transmission) path mode's limits
    seed : int
        Path mode's seed (0: the default streams; another value gives an independent image).
    light_passes : bool
        Whether a light pass of path mode is asked for (without one, path mode does not split
        its light into :class:`rtcore.path.Parts`).
    record : list or None
        Receives trace mode's first-sample bounces (:mod:`rtcore.explain`).
    camera_hits : Hits or None
        Their nearest hits on any object (what Combined and the colour passes start from);
        None: ``hits`` (no object is hidden from the data passes).
    """

    scene: Scene
    camera: Camera
    options: TraceOptions
    tile: tuple
    rays: Rays
    hits: Hits
    xs: NDArray
    ys: NDArray
    counted: dict = field(default_factory=dict)
    mode: str = "cast"
    samples: int = 1
    max_depth: int = 4
    record: list | None = None
    bounces: tuple = (12, 4, 4, 12)
    seed: int = 0
    light_passes: bool = True
    camera_hits: Hits | None = None

    @property
    def seen(self) -> Hits:
        """The nearest hits on any object (Combined's and the colour passes' first surfaces)."""
        return self.hits if self.camera_hits is None else self.camera_hits

    @cached_property
    def hit(self) -> NDArray:
        """(N,) bool: the rays that hit something."""
        return self.hits.hit

    @cached_property
    def point(self) -> NDArray:
        """(N, 3) hit points (the ray origin, ``t = 0``, where nothing is hit)."""
        return self.rays.point(np.where(self.hit, self.hits.t, 0.0))

    @cached_property
    def closure_colors(self) -> dict:
        """The colour of each closure kind (``"diffuse"``, ``"glossy"``, ``"transmission"``: (N, 3)
        each) summed along the camera rays through transparent surfaces
        (:func:`rtcore.see_through.colour_passes`), evaluated once for the tile's colour passes."""
        return see_through.colour_passes(self.scene, self.rays, self.seen, self.options)

    @cached_property
    def path_run(self) -> tuple:
        """Path mode's ``(combined (N, 4) averaged over the samples, its light passes``
        :class:`rtcore.path.Parts` ``summed over them``, None without ``light_passes``), traced once
        for every pass that needs it (in every mode: the light passes are the path tracer's)."""
        parts = (path.Parts(len(self.xs), np.random.default_rng((self.tile[0], self.tile[1], self.samples, 3)))
                 if self.light_passes else None)
        return _sampled(self if self.mode == "path" else replace(self, mode="path"), parts), parts

    @property
    def shape(self) -> tuple[int, int]:
        """``(tile height, tile width)``."""
        x0, y0, x1, y1 = self.tile
        return y1 - y0, x1 - x0


#: Pass name -> the function computing its ``(N, ...)`` values from a :class:`Tile`.
COMPUTE: dict[str, Callable[[Tile], NDArray]] = {}
#: The passes whose value at a pixel is a function of its camera ray and first hit alone (not of
#: the tile, its samples or other rays): :func:`rtcore.render.frame_images` makes them for a
#: whole item-buffer frame at once.
PER_RAY: set[str] = set()


def computes(name: str, per_ray: bool = False):
    """Register the decorated function as the one computing pass ``name`` (a row of the table);
    ``per_ray``: it reads only ``rays``, ``hits``, ``scene`` and ``camera`` (see :data:`PER_RAY`)."""
    def register(function):
        if name not in PASSES:
            raise ValueError(f"pass {name!r}: no row in rtcore.passes.PASSES")
        if name in COMPUTE:
            raise ValueError(f"pass {name!r}: computed twice ({COMPUTE[name].__name__}, {function.__name__})")
        COMPUTE[name] = function
        if per_ray:
            PER_RAY.add(name)
        return function
    return register


def compute(name: str, tile: Tile) -> NDArray:
    """Pass ``name`` of ``tile``, shaped ``(tile height, tile width[, C])``."""
    try:
        function = COMPUTE[name]
    except KeyError:
        raise ValueError(f"pass {name!r}: expected one of {', '.join(COMPUTE)}") from None
    value = function(tile)
    return value.reshape(tile.shape + value.shape[1:])


# -- the data passes ------------------------------------------------------------------------


@computes("depth", per_ray=True)
def depth(tile: Tile) -> NDArray:
    """(N,) planar depth along the view axis, ``inf`` where nothing is hit."""
    t = np.where(tile.hit, tile.hits.t, 0.0)
    return np.where(tile.hit, tile.camera.planar_depth(tile.rays, t), np.inf)


@computes("index", per_ray=True)
def index(tile: Tile) -> NDArray:
    """(N,) the object's pass index, 0 for the background."""
    return tile.scene.pass_index(tile.hits.obj)


@computes("object", per_ray=True)
def object_position(tile: Tile) -> NDArray:
    """(N,) the object's position in ``scene.objects``, -1 for the background."""
    return tile.hits.obj


@computes("normal", per_ray=True)
def normal(tile: Tile) -> NDArray:
    """(N, 3) shading normals facing the incoming ray (as Cycles flips back faces), the material's where
    its BSDFs have a Normal input (:func:`rtcore.shade.material_normals`), 0 for the background."""
    D = tile.rays.directions
    facing = np.where((dot(tile.hits.shading_normal, D) > 0)[:, None], -1.0, 1.0)
    shading = shade_module.material_normals(tile.scene, tile.hits, D, valid=True)
    return np.where(tile.hit[:, None], shading * facing, 0.0)


@computes("diffcol")
def diffcol(tile: Tile) -> NDArray:
    """(N, 3) the diffuse closures' colour at the first hit (:func:`rtcore.shade.closure_colors`)."""
    return tile.closure_colors["diffuse"]


@computes("glosscol")
def glosscol(tile: Tile) -> NDArray:
    """(N, 3) the glossy closures' colour at the first hit (:func:`rtcore.shade.closure_colors`)."""
    return tile.closure_colors["glossy"]


@computes("transcol")
def transcol(tile: Tile) -> NDArray:
    """(N, 3) the transmission closures' colour at the first hit (:func:`rtcore.shade.closure_colors`)."""
    return tile.closure_colors["transmission"]


@computes("position", per_ray=True)
def position(tile: Tile) -> NDArray:
    """(N, 3) world-space hit points, 0 for the background."""
    return np.where(tile.hit[:, None], tile.point, 0.0)


@computes("distance", per_ray=True)
def distance(tile: Tile) -> NDArray:
    """(N,) distance from the camera's location to the hit, ``inf`` for the background."""
    offset = tile.point - tile.camera.Loc
    return np.where(tile.hit, np.sqrt(dot(offset, offset)), np.inf)


@computes("vector")
def vector(tile: Tile) -> NDArray:
    """(N, 4) Blender's Vector pass (:mod:`rtcore.motion`): each hit carried to the previous and
    next frame by its object's motion and projected through that frame's camera; 0 for the background."""
    camera = tile.camera
    if camera.panoramic:
        raise ValueError("pass 'vector': needs a perspective or orthographic camera (a panoramic one has no raster)")
    cameras = tile.scene.cameras or (camera, camera)
    motions = [o.motion for o in tile.scene.objects]
    points = motion.neighbour_points(motions, tile.hits.obj, tile.hits.prim, tile.hits.uv, tile.point)
    return motion.vector(cameras, camera, points, tile.point, tile.hit)


def _counter(name: str):
    @computes(name)
    def counter(tile: Tile) -> NDArray:
        return tile.counted[name]

    counter.__name__ = counter.__qualname__ = name
    counter.__doc__ = f"(N,) int64: the primary ray's {name} (:mod:`rtcore.stats`)."
    return counter


for _name in COUNTER_PASSES:
    _counter(_name)
del _name


# -- combined -------------------------------------------------------------------------------


@computes("combined")
def combined(tile: Tile) -> NDArray:
    """(N, 4) float32 RGBA of the tile's pixels, averaged over ``samples``; ``record``
    receives the first sample's bounces in trace mode (:func:`rtcore.shade.trace`)."""
    total = tile.path_run[0] if tile.mode == "path" else _sampled(tile)
    total = total.astype(np.float32)
    if tile.camera.panoramic:  # no ray outside a fisheye's circle: Cycles writes opaque black there
        total = np.where(tile.rays.valid[:, None], total, np.float32((0.0, 0.0, 0.0, 1.0)))
    return total


def _sampled(tile: Tile, parts=None) -> NDArray:
    """(N, 4) RGBA averaged over the tile's samples (``parts``: path mode's light passes, summed)."""
    if tile.mode == "path":  # all samples at once (rtcore.path), one stream per (tile, samples): workers do not change it
        stream = (tile.tile[0], tile.tile[1], tile.samples) + ((tile.seed,) if tile.seed else ())
        return path.render_samples(tile.scene, tile.camera, tile.options, (tile.xs, tile.ys, tile.rays, tile.seen),
                                   tile.samples, stream, tile.bounces, parts, blur_glossy=tile.scene.world.blur_glossy)
    strata = _strata(tile)
    total = _shade(tile, tile.rays, tile.seen, 0, strata)
    if tile.samples > 1:
        # Stratified jitter over a sqrt(samples) grid, seeded by the tile
        x0, y0 = tile.tile[:2]
        rng = np.random.default_rng((x0, y0, tile.samples))
        side = int(np.ceil(np.sqrt(tile.samples)))
        for s in range(1, tile.samples):
            cell = np.array(divmod(s, side)[::-1], dtype=np.float64)
            offset = (cell + rng.random((len(tile.xs), 2))) / side
            camera = tile.camera
            jittered = camera.rays(tile.xs + offset[:, 0] - camera.sample_offset[0],
                                   tile.ys + offset[:, 1] - camera.sample_offset[1])
            total += _shade(tile, jittered, tile.scene.intersect(jittered, tile.options), s, strata)
        total /= tile.samples
    return total


# -- path mode's light passes (Cycles' Emit, Env, DiffDir, DiffInd, GlossDir, GlossInd, AO) ----------


def _light_pass(name: str, divided_by: str | None = None):
    """Register pass ``name``: path mode's :class:`rtcore.path.Parts` ``name`` averaged over the
    samples, divided by the colour ``divided_by`` as Cycles' film divides it (0 where it is 0)."""
    @computes(name)
    def light_pass(tile: Tile) -> NDArray:
        parts = tile.path_run[1]
        value = getattr(parts, name)
        if divided_by is None:
            return value / tile.samples
        color = getattr(parts, divided_by)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(color > 0, value / color, 0.0)

    light_pass.__name__ = light_pass.__qualname__ = name
    light_pass.__doc__ = (f"(N, 3) path mode's {name} light (:class:`rtcore.path.Parts`)"
                          + (f", over the first hit's {divided_by}." if divided_by else "."))
    return light_pass


for _row in PASSES.values():
    if _row.light:
        _light_pass(_row.name, _row.divided_by)
del _row


def _strata(tile: Tile):
    """Trace mode's light samples: each pixel's in distinct strata, one stream per (tile, samples)."""
    if tile.mode != "trace":
        return None
    x0, y0 = tile.tile[:2]
    return lights.strata(tile.samples, len(tile.xs), np.random.default_rng((x0, y0, tile.samples, 1)))


def _shade(tile: Tile, rays: Rays, hits: Hits, s: int, strata) -> NDArray:
    """(N, 4) RGBA of sample ``s`` (its rays and hits) in the tile's mode."""
    scene = tile.scene
    if tile.mode == "trace":
        corners, stratum = strata
        rng = np.random.default_rng((tile.tile[0], tile.tile[1], tile.samples, s, 1))
        return shade_module.trace(scene, rays, tile.options, tile.max_depth, hits, rng=rng,
                                  strata=(corners[:, s], stratum), record=tile.record if s == 0 else None)
    if tile.mode == "eye":  # forward mode's tiles: what the camera sees directly; the photons add the rest
        alpha = hits.hit[:, None].astype(np.float64)
        return np.concatenate((forward.eye_terms(scene, hits, rays.directions), alpha), axis=1)
    return shade_module.headlight(scene, hits, rays.directions)


__all__ = ["Tile", "COMPUTE", "computes", "compute"]
