"""The passes: one table, one row per pass, read by everything that makes, writes or shows one.

A row says what the pass is called here and in Blender, how its image is laid
out in memory and in a multilayer EXR, what the background holds, and which
outputs (default render, EXR, PNG, Blender's Render Result) carry it.
:mod:`rtcore.render` makes the images, :mod:`rtcore.io.images` writes and reads
them, :mod:`rtcore.scenefile` checks the names, the add-on registers them in
the Render Result, and compare reads Cycles' files through it.

Adding a pass: add a row to :data:`PASSES` and its one function in
:mod:`rtcore.pass_values` (registered under the row's name; a test fails for a
row without one).

Blender facts (measured with bpy 4.5.17 and 5.3.1, Cycles, read back with
OpenImageIO 3.0): Cycles writes ``1e10`` to Depth where nothing is hit
(:data:`DEPTH_BACKGROUND`) and 0 to the object index; bpy 5 calls the object
index pass ``Object Index`` instead of ``IndexOB`` (:attr:`Pass.aliases`).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import numpy as np
from numpy.typing import NDArray

#: Depth (and distance) Cycles writes to a file where nothing is hit.
DEPTH_BACKGROUND = 1e10

#: Blender's view layer name, the first part of every EXR channel name.
DEFAULT_LAYER = "ViewLayer"

#: Every pass is stored as 32-bit float in an EXR (as Blender writes them).
FILE_DTYPE = np.float32


@dataclass(frozen=True)
class Pass:
    """One pass: its names, its layout in memory and in files, where it goes.

    Attributes
    ----------
    name : str
        rtcore's name (``"depth"``), the key of :func:`rtcore.render`'s result.
    blender : str
        Blender's pass name (``"Depth"``): the Render Result pass and the middle
        part of the EXR channel names. Passes Blender does not have
        (``blender_native`` False) get a name in the same style.
    channels : str
        EXR channel letters, one per component (``"RGBA"``, ``"Z"``, ``"XYZ"``);
        one letter means an ``(H, W)`` image, more an ``(H, W, C)`` one.
    dtype : numpy dtype
        Of the in-memory image.
    background : float or int
        The in-memory value where nothing is hit (depth ``inf``).
    file_background : float or None
        What files (and Blender) hold instead of an infinite background
        (depth :data:`DEPTH_BACKGROUND`); None: the background is written as is.
    blender_type : str
        ``RenderEngine.register_pass`` channel type: ``"COLOR"``, ``"VALUE"``
        or ``"VECTOR"``.
    aliases : tuple of str
        Other Blender names of the same pass (``"Object Index"`` in bpy 5).
    blender_native : bool
        Blender (Cycles) has this pass.
    render_result : bool
        The rtcore render engine fills it in Blender's Render Result.
    default : bool
        :func:`rtcore.render` makes it when no passes are asked for.
    exr_default : bool
        An EXR output gets it when no passes are asked for.
    png : str or None
        How a PNG shows it: ``"image"`` (Combined, sRGB), ``"heatmap"`` (a
        count), None (a PNG cannot hold it).
    counter : bool
        A per-pixel count of :mod:`rtcore.stats` (needs ``stats.collect``).
    description : str
        One line for docs and ``--help``.
    light : bool
        A light pass of path mode (:class:`rtcore.path.Parts`).
    divided_by : str or None
        The colour pass a light pass is divided by, as Cycles' film divides it.
    """

    name: str
    blender: str
    channels: str
    dtype: type
    background: float
    file_background: float | None
    blender_type: str
    aliases: tuple[str, ...] = ()
    blender_native: bool = False
    render_result: bool = False
    default: bool = False
    exr_default: bool = False
    png: str | None = None
    counter: bool = False
    description: str = ""
    light: bool = False
    divided_by: str | None = None

    def shape(self, height: int, width: int) -> tuple[int, ...]:
        """The in-memory image shape: ``(H, W)`` for one channel, else ``(H, W, C)``."""
        return (height, width) if len(self.channels) == 1 else (height, width, len(self.channels))

    def empty(self, height: int, width: int) -> NDArray:
        """An ``(H, W[, C])`` image of :attr:`dtype` filled with the background."""
        return np.full(self.shape(height, width), self.background, dtype=self.dtype)

    def channel_names(self, layer: str | None = DEFAULT_LAYER, count: int | None = None) -> tuple[str, ...]:
        """EXR channel names ``<layer>.<blender>.<letter>`` (``ViewLayer.Depth.Z``).

        Parameters
        ----------
        layer : str or None
            View layer prefix; None or ``""`` gives ``Depth.Z``.
        count : int, optional
            Only the first ``count`` letters (an RGB Combined); default all.
        """
        prefix = f"{layer}." if layer else ""
        return tuple(f"{prefix}{self.blender}.{c}" for c in self.channels[:count])

    def to_file(self, image: NDArray) -> NDArray:
        """The image as files (and Blender) hold it: float32, an infinite
        background as :attr:`file_background`.

        Parameters
        ----------
        image : (H, W) or (H, W, C) array

        Returns
        -------
        (H, W) or (H, W, C) float32
        """
        out = np.asarray(image).astype(FILE_DTYPE)
        if self.file_background is not None:
            out = np.where(np.isinf(out), FILE_DTYPE(self.file_background), out)
        return out

    def from_file(self, image: NDArray) -> NDArray:
        """A pass read from a file (or Blender) in rtcore's conventions:
        :attr:`dtype`, the file background (anything from half of it up) back
        to :attr:`background`, integer passes rounded.

        Parameters
        ----------
        image : (H, W) or (H, W, C) float array

        Returns
        -------
        (H, W) or (H, W, C) array of :attr:`dtype`
        """
        image = np.asarray(image, dtype=np.float64)
        if self.file_background is not None:
            image = np.where(image >= self.file_background * 0.5, self.background, image)
        if np.issubdtype(self.dtype, np.integer):
            return np.rint(image).astype(self.dtype)
        return image.astype(self.dtype)


def _rows(*rows: Pass) -> Mapping[str, Pass]:
    return MappingProxyType({row.name: row for row in rows})


#: rtcore pass name -> :class:`Pass`, in the order outputs list them.
PASSES: Mapping[str, Pass] = _rows(
    Pass("combined", "Combined", "RGBA", np.float32, 0.0, None, "COLOR",
         blender_native=True, render_result=True, default=True, exr_default=True, png="image",
         description="RGBA shading; the world colour with alpha 0 where nothing is hit"),
    Pass("depth", "Depth", "Z", np.float64, np.inf, DEPTH_BACKGROUND, "VALUE",
         blender_native=True, render_result=True, default=True, exr_default=True,
         description="planar depth along the camera's view axis (as Cycles' Depth)"),
    Pass("index", "IndexOB", "X", np.int64, 0, None, "VALUE", aliases=("Object Index",),
         blender_native=True, render_result=True, default=True, exr_default=True,
         description="the object's pass index, 0 for the background"),
    Pass("normal", "Normal", "XYZ", np.float64, 0.0, None, "VECTOR",
         blender_native=True, render_result=True, default=True, exr_default=True,
         description="world-space shading normal facing the camera (as Cycles' Normal)"),
    Pass("diffcol", "DiffCol", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Diffuse Color",),
         blender_native=True,
         description="diffuse albedo at the first hit: the diffuse closures' weights as Cycles' "
                     "Principled layers leave them (as Cycles' DiffCol)"),
    Pass("glosscol", "GlossCol", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Glossy Color",),
         blender_native=True,
         description="glossy albedo at the first hit: the reflection albedo of every glossy and glass "
                     "closure (as Cycles' GlossCol)"),
    Pass("emit", "Emit", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Emission",),
         blender_native=True, light=True,
         description="path mode: emission and lights seen before any scattering (as Cycles' Emit)"),
    Pass("env", "Env", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Environment",),
         blender_native=True, light=True,
         description="path mode: the world seen before any scattering, film transparency or not (as Cycles' Env)"),
    Pass("diffdir", "DiffDir", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Diffuse Direct",),
         blender_native=True, light=True, divided_by="diffcol",
         description="path mode: light reaching the first hit's diffuse closures straight from a light, the "
                     "world or an emitter, divided by their colour (as Cycles' DiffDir)"),
    Pass("diffind", "DiffInd", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Diffuse Indirect",),
         blender_native=True, light=True, divided_by="diffcol",
         description="path mode: light reaching the first hit's diffuse closures after more bounces, "
                     "divided by their colour (as Cycles' DiffInd)"),
    Pass("glossdir", "GlossDir", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Glossy Direct",),
         blender_native=True, light=True, divided_by="glosscol",
         description="path mode: direct light through the first hit's glossy closures, divided by their "
                     "colour (as Cycles' GlossDir)"),
    Pass("glossind", "GlossInd", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Glossy Indirect",),
         blender_native=True, light=True, divided_by="glosscol",
         description="path mode: indirect light through the first hit's glossy closures, divided by their "
                     "colour (as Cycles' GlossInd)"),
    Pass("transcol", "TransCol", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Transmission Color",),
         blender_native=True,
         description="transmission albedo at the first hit: the refraction part of every glass closure "
                     "(as Cycles' TransCol)"),
    Pass("transdir", "TransDir", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Transmission Direct",),
         blender_native=True, light=True, divided_by="transcol",
         description="path mode: light through the first hit's transmission arriving right after it, divided "
                     "by its colour (as Cycles' TransDir)"),
    Pass("transind", "TransInd", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Transmission Indirect",),
         blender_native=True, light=True, divided_by="transcol",
         description="path mode: light through the first hit's transmission after more bounces, divided by "
                     "its colour (as Cycles' TransInd)"),
    Pass("ao", "AO", "RGB", np.float64, 0.0, None, "COLOR", aliases=("Ambient Occlusion",),
         blender_native=True, light=True,
         description="path mode: the first hit's unoccluded fraction of cosine-weighted rays within the "
                     "world's AO distance (as Cycles' AO)"),
    Pass("position", "Position", "XYZ", np.float64, 0.0, None, "VECTOR",
         blender_native=True, exr_default=True,
         description="world-space hit point"),
    Pass("vector", "Vector", "XYZW", np.float64, 0.0, None, "VECTOR",
         blender_native=True,
         description="motion in pixels to the previous (XY) and from the next (ZW) frame, "
                     "as Cycles' Vector: raster(prev) - raster(now), raster(now) - raster(next), y up"),
    Pass("distance", "Distance", "Z", np.float64, np.inf, DEPTH_BACKGROUND, "VALUE",
         description="distance from the camera's location to the hit"),
    Pass("object", "ObjectID", "X", np.int64, -1, None, "VALUE",
         description="position of the object in scene.objects, -1 for the background"),
    Pass("visits", "Visits", "X", np.int64, 0, None, "VALUE", png="heatmap", counter=True,
         description="acceleration-structure nodes (and top-level objects) visited by the primary ray"),
    Pass("tests", "Tests", "X", np.int64, 0, None, "VALUE", png="heatmap", counter=True,
         description="ray-primitive intersection tests made for the primary ray"),
)

#: Passes :func:`rtcore.render` makes when none are asked for.
DEFAULT_PASSES = tuple(name for name, row in PASSES.items() if row.default)

#: Passes an EXR gets when none are asked for.
EXR_PASSES = tuple(name for name, row in PASSES.items() if row.exr_default)

#: Passes a PNG can show: the image itself, or one count pass as a heatmap.
PNG_PASSES = tuple(name for name, row in PASSES.items() if row.png)

#: Count passes a PNG shows as a heatmap.
HEATMAP_PASSES = tuple(name for name, row in PASSES.items() if row.png == "heatmap")

#: Passes counted by :mod:`rtcore.stats`.
COUNTER_PASSES = tuple(name for name, row in PASSES.items() if row.counter)

#: Passes the render engine fills in Blender's Render Result.
RENDER_RESULT_PASSES = tuple(name for name, row in PASSES.items() if row.render_result)


def by_blender_name(blender: str) -> Pass | None:
    """The row whose Blender name (or an alias of it) is ``blender``; None if rtcore has no such pass."""
    return _BY_BLENDER_NAME.get(blender)


_BY_BLENDER_NAME = {key: row for row in PASSES.values() for key in (row.blender,) + row.aliases}


def check_names(names) -> tuple[str, ...]:
    """``names`` without repeats, in order; ValueError naming the first unknown one.

    Parameters
    ----------
    names : iterable of str

    Returns
    -------
    tuple of str
    """
    names = tuple(dict.fromkeys(names))
    for name in names:
        if name not in PASSES:
            raise ValueError(f"pass {name!r}: expected one of {', '.join(PASSES)}")
    return names
