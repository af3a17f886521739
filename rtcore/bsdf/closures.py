"""Closures per hit: what a shader graph leaves at each hit, as Cycles' ``ShaderData`` does.

A :class:`Closures` holds one row per hit of every lobe's weight (:class:`Lobe`) and of the
colours Cycles' passes read from them: DiffCol (:attr:`Closures.diffuse_color`, the diffuse
and subsurface closures' weights), GlossCol (:attr:`Closures.glossy_color`, the reflection
albedo estimate of every glossy and glass lobe, ``bsdf_albedo(reflection only)``), TransCol
(:attr:`Closures.transmission_color`), the emission and the transparency. Mix Shader scales
two sets by ``1 − f`` and ``f``; Add Shader joins them (:func:`mix`, :func:`add`).

The plain BSDF nodes are here (:func:`diffuse`, :func:`glossy`, :func:`glass`,
:func:`translucent`, :func:`emission`, :func:`transparent`); the Principled BSDF is
:func:`rtcore.bsdf.principled.principled`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import energy, fresnel

#: Cycles' microfacet distributions: energy is preserved for the multiscatter ones
MULTISCATTER = ("MULTI_GGX", "MULTI_GGX_GLASS")


@dataclass
class Lobe:
    """One closure at every hit: its kind, its weight (N, 3) and its parameters.

    ``kind`` is ``diffuse``, ``translucent``, ``sheen``, ``reflection`` (a GGX BRDF) or
    ``glass`` (GGX reflection and refraction); ``params`` holds arrays per hit: ``alpha_x``,
    ``alpha_y``, ``ior`` and the Fresnel model (``fresnel`` is ``none``, ``dielectric``,
    ``schlick_ior`` with ``f0``, ``f90``, ``reflection_tint``, ``transmission_tint``, or
    ``f82`` with ``f0``, ``b``); ``energy_scale`` (N,) is ``1 / E`` for preserved reflection
    lobes (:func:`rtcore.bsdf.energy.energy_scale`; 1 when absent).
    ``sample_weight`` (N,) is how often the path mode draws the lobe, Cycles' sample weight
    (:func:`rtcore.bsdf.energy.sample_weight`); None: its weight's mean, as Cycles' ``bsdf_alloc``.
    """

    kind: str
    weight: NDArray
    params: dict = field(default_factory=dict)
    sample_weight: NDArray | None = None


@dataclass
class Closures:
    """Every closure at ``n`` hits and the colours Cycles' passes read (all (N, 3))."""

    n: int
    lobes: list = field(default_factory=list)
    diffuse_color: NDArray = None
    glossy_color: NDArray = None
    transmission_color: NDArray = None
    emission: NDArray = None
    transparent: NDArray = None

    def __post_init__(self):
        for name in ("diffuse_color", "glossy_color", "transmission_color", "emission", "transparent"):
            if getattr(self, name) is None:
                setattr(self, name, np.zeros((self.n, 3)))

    def scaled(self, f: NDArray) -> "Closures":
        """Every weight times ``f`` (N,) (a Mix Shader's share)."""
        f3 = np.asarray(f, dtype=np.float64).reshape(-1, 1)
        lobes = [Lobe(lobe.kind, lobe.weight * f3, lobe.params,
                      None if lobe.sample_weight is None else lobe.sample_weight * f3[:, 0]) for lobe in self.lobes]
        return Closures(self.n, lobes, self.diffuse_color * f3, self.glossy_color * f3,
                        self.transmission_color * f3, self.emission * f3, self.transparent * f3)


def add(a: Closures, b: Closures) -> Closures:
    """Both sets of closures at the same hits (Add Shader)."""
    return Closures(a.n, a.lobes + b.lobes, a.diffuse_color + b.diffuse_color, a.glossy_color + b.glossy_color,
                    a.transmission_color + b.transmission_color, a.emission + b.emission,
                    a.transparent + b.transparent)


def mix(factor: NDArray, a: Closures, b: Closures) -> Closures:
    """Mix Shader: ``(1 − factor) · a + factor · b``, the factor clamped to [0, 1]."""
    f = np.clip(np.asarray(factor, dtype=np.float64).reshape(-1), 0.0, 1.0)
    return add(a.scaled(1.0 - f), b.scaled(f))


def diffuse(color: NDArray) -> Closures:
    """Diffuse BSDF of colour ``color`` (N, 3) (its roughness changes the shape, not the albedo)."""
    color = np.maximum(color, 0.0)
    return Closures(len(color), [Lobe("diffuse", color)], diffuse_color=color.copy())


def translucent(color: NDArray) -> Closures:
    """Translucent BSDF: diffuse transmission, in Cycles' DiffCol as a diffuse closure."""
    color = np.maximum(color, 0.0)
    return Closures(len(color), [Lobe("translucent", color)], diffuse_color=color.copy())


def sheen(color: NDArray, roughness: NDArray, mu: NDArray, distribution: str = "MICROFIBER") -> Closures:
    """Sheen BSDF node: ``MICROFIBER`` a diffuse closure of ``color`` times its albedo at ``(mu,
    roughness)`` (Cycles' ``bsdf_sheen_setup``, as the Principled's sheen: DiffCol; sampled with a
    Lambert shape); ``ASHIKHMIN`` (Velvet) a glossy closure of ``color`` whose albedo Cycles takes
    as 1 (GlossCol), Cycles' velvet lobe of width ``sigma`` = the roughness (:mod:`.sampling`)."""
    color = np.maximum(color, 0.0)
    if distribution == "ASHIKHMIN":
        sigma = np.clip(roughness, 0.0, 1.0)
        return Closures(len(color), [Lobe("velvet", color, {"alpha_x": sigma, "alpha_y": sigma})],
                        glossy_color=color.copy())
    rough = np.clip(roughness, energy.SHEEN_ROUGHNESS_MIN, 1.0)
    weight = color * energy.sheen_albedo(rough, mu)[:, None]
    return Closures(len(color), [Lobe("sheen", weight, {"roughness": rough})], diffuse_color=weight.copy())


def emission(color: NDArray) -> Closures:
    """Emission of radiance ``color`` (N, 3) (colour times strength)."""
    return Closures(len(color), emission=np.asarray(color, dtype=np.float64).copy())


def transparent(color: NDArray) -> Closures:
    """Transparent BSDF: ``color`` (N, 3) passes straight through."""
    return Closures(len(color), transparent=np.maximum(color, 0.0))


def _alpha(roughness: NDArray) -> NDArray:
    return np.clip(roughness, 0.0, 1.0) ** 2


def glossy(color: NDArray, roughness: NDArray, mu: NDArray, distribution: str = "MULTI_GGX") -> Closures:
    """Glossy BSDF: a GGX mirror lobe of colour ``color`` (no Fresnel); Multiscatter GGX
    preserves its energy with ``Fss = color``, so its GlossCol is ``color (E + Fms (1 − E))``."""
    color = np.maximum(color, 0.0)
    rough = np.clip(roughness, 0.0, 1.0)
    dark = energy.darkening(rough, mu, color) if distribution in MULTISCATTER else np.ones_like(color)
    weight = color * dark
    alpha = _alpha(rough)
    scale = energy.energy_scale(rough, mu) if distribution in MULTISCATTER else 1.0
    lobe = Lobe("reflection", weight,
                {"alpha_x": alpha, "alpha_y": alpha, "fresnel": "none", "energy_scale": scale},
                energy.sample_weight(color, dark=dark))
    return Closures(len(color), [lobe], glossy_color=weight.copy())


def glass(color: NDArray, roughness: NDArray, ior: NDArray, mu: NDArray, backfacing: NDArray,
          distribution: str = "MULTI_GGX_GLASS") -> Closures:
    """Glass BSDF: GGX reflection and refraction on the real Fresnel curve of ``ior``, both
    tinted by ``color``; GlossCol holds its reflection albedo, TransCol its transmission."""
    color = np.maximum(color, 0.0)
    rough = np.clip(roughness, 0.0, 1.0)
    ior = np.maximum(ior, 1e-5)
    eta = np.where(backfacing, 1.0 / ior, ior)
    f0 = np.repeat(fresnel.F0_from_ior(ior)[:, None], 3, axis=1)
    scale = (energy.darkening(rough, mu, color, glass_ior=eta) if distribution in MULTISCATTER
             else np.ones_like(color))
    weight = np.ones_like(color) * scale
    reflection = energy.schlick_ior_albedo(rough, mu, eta, f0) * color
    F, _ = fresnel.dielectric(mu, eta)
    alpha = _alpha(rough)
    estimate = energy.schlick_ior_estimate(rough, mu, eta, f0, color, color)
    preserved = energy.energy_scale(rough, mu, eta) if distribution in MULTISCATTER else 1.0
    lobe = Lobe("glass", weight, {"alpha_x": alpha, "alpha_y": alpha, "ior": eta, "fresnel": "schlick_ior",
                                  "f0": f0, "f90": 1.0, "reflection_tint": color, "transmission_tint": color,
                                  "energy_scale": preserved},
                energy.sample_weight(np.ones_like(color), estimate, scale))
    return Closures(len(color), [lobe], glossy_color=weight * reflection,
                    transmission_color=weight * (1.0 - F)[:, None] * color)
