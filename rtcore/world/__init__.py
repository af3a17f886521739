"""The world as Cycles' background, seen by rays that leave the scene (:func:`radiance`).

A :class:`rtcore.scene.World` is a colour times a strength, or a node graph in its ``texture``:

- a colour node (an :class:`EnvironmentTexture`, a :class:`SkyTexture`, any node of
  :mod:`rtcore.world.nodes` with a ``Color`` output) replaces the colour, times ``strength``;
- a world shader (:class:`nodes.Background`, :class:`nodes.AddShader`, :class:`nodes.MixShader`)
  is the whole background, its strengths its own.

Modules: :mod:`.environment` (the Environment Texture's projections), :mod:`.sky`,
:mod:`.sky_multiple`, :mod:`.sky_analytic` (the Sky Texture's models; :mod:`.hosek_dataset` its
Hosek–Wilkie coefficients), :mod:`.nodes` (the other nodes and the graph's evaluation),
:mod:`.sampling` (importance sampling of the world's light).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import nodes
from .environment import PROJECTIONS, EnvironmentTexture, equirectangular_uv, mirror_ball_uv
from .nodes import WorldRays, as_shader
from .sampling import TextureSampler, sampler
from .sky import SkyTexture
from .sky_analytic import HosekWilkieSky, PreethamSky

__all__ = ["PROJECTIONS", "EnvironmentTexture", "HosekWilkieSky", "PreethamSky", "SkyTexture", "TextureSampler",
           "WorldRays", "as_shader", "equirectangular_uv", "is_uniform", "mirror_ball_uv", "nodes", "radiance", "sampler"]


def radiance(world, D: NDArray, camera=False) -> NDArray:
    """(N, 3) the background radiance ``world`` shows along unit directions ``D`` (N, 3);
    ``camera`` (bool or (N,) bool): which rays are camera rays (the Light Path node's Is Camera Ray)."""
    if is_uniform(world):
        color = np.asarray(world.color[:3], dtype=np.float64) * world.strength
        return np.broadcast_to(color, (len(D), 3))
    return as_shader(world).evaluate(WorldRays(D, camera))


def is_uniform(world) -> bool:
    """Whether ``world`` shows one colour in every direction, to every ray."""
    return getattr(world, "texture", None) is None
