"""Cycles' energy preservation of GGX lobes and the albedo estimates its passes use.

A single-scattering GGX lobe loses the light that bounces between microfacets more than
once; Cycles' Multiscatter GGX scales the lobe by ``1 / E`` (``E`` the albedo without
Fresnel, :mod:`rtcore.bsdf.tables`) and darkens it by the multi-bounce Fresnel of Kulla and
Conty ("Revisiting Physically Based Shading at Imageworks", 2017):
``Fms = Fss Eavg / (1 − Fss (1 − Eavg))`` and the closure weight times
``E + Fms (1 − E)`` (``microfacet_ggx_preserve_energy``). The DiffCol/GlossCol passes and the
layering of the Principled BSDF read each lobe's albedo estimate
(``bsdf_microfacet_estimate_albedo``): ``mix(f0, f90, s)`` with ``s`` from the generalized
Schlick tables.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import fresnel
from .tables import lookup, z_of_ior


def _mix(a, b, t):
    return a + (b - a) * t


def _albedo(rough, mu, glass_ior=None) -> tuple[NDArray, NDArray]:
    """(N,) ``E`` and ``Eavg`` of a white GGX lobe (``microfacet_ggx_preserve_energy``'s tables): the
    BRDF's, or with ``glass_ior`` (N,) the glass BSDF's of that relative IOR (the inverse tables below 1)."""
    if glass_ior is None:
        return lookup("ggx_E", rough, mu), lookup("ggx_Eavg", rough)
    inside = glass_ior < 1.0
    ior = np.where(inside, 1.0 / glass_ior, glass_ior)
    z = z_of_ior(ior)
    E = np.where(inside, lookup("ggx_glass_inv_E", rough, mu, z), lookup("ggx_glass_E", rough, mu, z))
    Eavg = np.where(inside, lookup("ggx_glass_inv_Eavg", rough, z), lookup("ggx_glass_Eavg", rough, z))
    return E, Eavg


def darkening(rough: NDArray, mu: NDArray, Fss: NDArray, glass_ior: NDArray | None = None) -> NDArray:
    """(N, 3) the factor ``E + Fms (1 − E)`` a preserved lobe's weight is multiplied by.

    Parameters
    ----------
    rough, mu : (N,) Cycles' roughness (sqrt of alpha) and the cosine of the view direction
    Fss : (N, 3) the lobe's average single-scattering Fresnel (its colour)
    glass_ior : (N,) relative IOR of a glass lobe (reflection and refraction), None for a BRDF
    """
    E, Eavg = _albedo(rough, mu, glass_ior)
    E, Eavg = E[:, None], Eavg[:, None]
    Fms = Fss * Eavg / (1.0 - Fss * (1.0 - Eavg))
    return E + Fms * (1.0 - E)


def energy_scale(rough: NDArray, mu: NDArray, glass_ior: NDArray | None = None) -> NDArray:
    """(N,) ``1 / E``: the scale a preserved GGX lobe's value is multiplied by (its
    ``energy_scale``; with ``glass_ior`` a glass lobe's, of the glass tables), fixed when the
    closure is made at its own roughness and view cosine: Filter Glossy's blur later widens the
    lobe without changing it (``bsdf_microfacet_blur``); 1 for lobes whose energy is not
    preserved (plain GGX)."""
    rough = np.asarray(rough, dtype=np.float64)
    E, _ = _albedo(rough, np.clip(np.broadcast_to(mu, rough.shape), 0.0, 1.0), glass_ior)
    return 1.0 / np.maximum(E, 1e-6)


def schlick_ior_albedo(rough, mu, eta, f0: NDArray, f90=1.0) -> NDArray:
    """(N, 3) reflection albedo estimate of a generalized Schlick lobe on the real Fresnel curve
    of relative IOR ``eta`` (N,) (the Principled specular and transmission, the Glass BSDF)."""
    s = lookup("ggx_gen_schlick_ior_s", rough, mu, z_of_ior(eta))[:, None]
    return _mix(f0, f90, s)


def schlick_ior_estimate(rough, mu, eta, f0: NDArray, tint_r, tint_t, f90=1.0) -> NDArray:
    """(N, 3) ``bsdf_microfacet_estimate_albedo`` of a generalized Schlick lobe on the real Fresnel
    curve that reflects and refracts (the Glass BSDF, the Principled transmission): the table's
    reflection albedo times ``tint_r`` plus the smooth surface's transmittance ``(1 − F(mu))``
    times ``tint_t`` (Cycles uses the table for the reflection only)."""
    F = _mix(f0, f90, fresnel.schlick_ior_factor(mu, eta)[:, None])
    return schlick_ior_albedo(rough, mu, eta, f0, f90) * tint_r + (1.0 - F) * tint_t


def sample_weight(weight: NDArray, estimate: NDArray | None = None, dark: NDArray | None = None) -> NDArray:
    """(N,) Cycles' sample weight of a closure, which decides how often it is drawn (and so which
    bounce counter a path spends, :mod:`rtcore.path`): ``|average(weight)|`` of the weight it is
    made with (``bsdf_alloc``), for a microfacet closure times ``average`` of its albedo
    ``estimate`` (N, 3) at the view cosine (``bsdf_microfacet_setup_fresnel_*``:
    ``sample_weight *= average(bsdf_microfacet_estimate_albedo(...))``) and of its energy
    preservation's darkening ``dark`` (N, 3) (``microfacet_ggx_preserve_energy``:
    ``sample_weight *= average(darkening)``), Cycles 4.2 to 5.x."""
    out = np.abs(np.asarray(weight, dtype=np.float64).mean(axis=-1))
    for factor in (estimate, dark):
        if factor is not None:
            out = out * np.asarray(factor, dtype=np.float64).mean(axis=-1)
    return out


def schlick_ior_Fss(eta, f0: NDArray, f90=1.0) -> NDArray:
    """(N, 3) average single-scattering Fresnel of that lobe (its ``Fss`` for :func:`darkening`)."""
    F0 = fresnel.F0_from_ior(eta)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(F0 < 1.0, (fresnel.dielectric_Fss(eta) - F0) / (1.0 - F0), 1.0)
    return _mix(f0, f90, np.clip(s, 0.0, 1.0)[:, None])


def f82_albedo(rough, mu, f0: NDArray) -> NDArray:
    """(N, 3) Cycles' albedo estimate of an F82-Tint conductor: Schlick's (exponent 5) mix of
    ``f0`` towards 1 (the tint's ``b`` term is not in Cycles' estimate)."""
    s = lookup("ggx_gen_schlick_s", rough, mu, np.full(np.shape(rough), 0.5))[:, None]
    return _mix(f0, 1.0, s)


def dielectric_albedo(rough, mu, ior) -> NDArray:
    """(N,) reflection albedo estimate of a lobe with the plain dielectric Fresnel (the coat):
    ``mix(F0, 1, s)`` where the IOR is above 1, the normal-incidence Fresnel otherwise."""
    F0 = fresnel.F0_from_ior(ior)
    s = lookup("ggx_gen_schlick_ior_s", rough, mu, z_of_ior(ior))
    return np.where(ior > 1.0, _mix(F0, 1.0, s), fresnel.dielectric(mu, ior)[0])


#: Cycles' clamp of the sheen roughness, and the albedo under which it makes no closure (bsdf_sheen_setup)
SHEEN_ROUGHNESS_MIN, SHEEN_ALBEDO_MIN = 1e-3, 1e-5


def sheen_albedo(rough: NDArray, mu: NDArray) -> NDArray:
    """(N,) the sheen's albedo at view cosines ``mu``: Cycles' fitted table at ``(mu, roughness)``
    (``bsdf_sheen_setup``; 0 where Cycles skips the closure)."""
    albedo = lookup("sheen_albedo", mu, np.clip(rough, SHEEN_ROUGHNESS_MIN, 1.0))
    return np.where(albedo < SHEEN_ALBEDO_MIN, 0.0, albedo)


def layering_weight(albedo_ratio: NDArray, weight: NDArray) -> NDArray:
    """(N, 3) ``closure_layering_weight``: what a layer of albedo ``albedo_ratio · weight``
    leaves to the closures under it, ``weight · (1 − max over channels of the ratio)``."""
    ratio = np.where(weight != 0.0, albedo_ratio, 0.0)
    return weight * np.clip(1.0 - ratio.max(axis=-1), 0.0, 1.0)[:, None]
