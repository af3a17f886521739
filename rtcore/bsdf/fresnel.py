"""Fresnel terms as Cycles evaluates them (``kernel/closure/bsdf_util.h``).

Every function takes arrays and broadcasts; cosines are of the angle between
the incoming direction and the (micro)facet normal.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def F0_from_ior(ior):
    """Reflectance at normal incidence of a dielectric of relative IOR ``ior``."""
    ior = np.asarray(ior, dtype=np.float64)
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def ior_from_F0(f0):
    """The IOR whose normal-incidence reflectance is ``f0`` (clamped to 0.99, as Cycles)."""
    root = np.sqrt(np.clip(f0, 0.0, 0.99))
    return (1.0 + root) / (1.0 - root)


def dielectric(cos_i, eta) -> tuple[NDArray, NDArray]:
    """Unpolarised Fresnel reflectance of a dielectric interface and the cosine of the
    refracted direction (negative: below the facet; 0 where totally reflected).

    Returns
    -------
    F : (...,) reflectance, 1 under total internal reflection
    cos_t : (...,) cosine between the refracted ray and the facet normal
    """
    cos_i = np.asarray(cos_i, dtype=np.float64)
    eta = np.asarray(eta, dtype=np.float64)
    eta_cos_t_sq = eta * eta - (1.0 - cos_i * cos_i)
    tir = eta_cos_t_sq <= 0.0
    c = np.abs(cos_i)
    cos_t = -np.sqrt(np.maximum(eta_cos_t_sq, 0.0)) / eta
    # Amplitudes of the reflected s- and p-waves
    with np.errstate(divide="ignore", invalid="ignore"):
        r_s = (c + eta * cos_t) / (c - eta * cos_t)
        r_p = (cos_t + eta * c) / (eta * c - cos_t)
    F = np.where(tir, 1.0, 0.5 * (np.nan_to_num(r_s) ** 2 + np.nan_to_num(r_p) ** 2))
    return F, np.where(tir, 0.0, cos_t)


def dielectric_Fss(eta):
    """Average single-scattering Fresnel ``∫ 2 cos F(cos, eta) dcos`` by Kulla and Conty's fit
    (the numbers Cycles uses, ``fresnel_dielectric_Fss``)."""
    eta = np.asarray(eta, dtype=np.float64)
    below = 0.997118 + eta * (0.1014 - eta * (0.965241 + eta * 0.130607))
    return np.where(eta < 1.0, below, (eta - 1.0) / (4.08567 + 1.00071 * eta))


def schlick_ior_factor(cos_i, eta) -> NDArray:
    """Cycles' generalized Schlick with a negative exponent: where the real dielectric Fresnel
    lies between ``F0`` and 1 (0 at normal incidence, 1 at grazing), the factor that mixes
    the material's ``f0`` towards ``f90``."""
    F, _ = dielectric(cos_i, eta)
    F0 = F0_from_ior(eta)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(F0 < 1.0, (F - F0) / (1.0 - F0), 1.0)
    return np.clip(s, 0.0, 1.0)


def schlick_factor(cos_i, exponent) -> NDArray:
    """The classic generalized Schlick factor ``(1 − cos)^exponent``."""
    return np.clip(1.0 - np.asarray(cos_i, dtype=np.float64), 0.0, 1.0) ** exponent


# -- F82-Tint (metals): Kutz et al., "Novel aspects of the Adobe Standard Material" -------------------


def f82_tint_B(f0: NDArray, tint: NDArray) -> NDArray:
    """(..., 3) the F82-Tint ``b`` factor: the Schlick value at ``acos(1/7)`` (about 82°)
    multiplied by ``tint``."""
    f = 6.0 / 7.0
    f5 = f ** 5
    schlick = f0 + (1.0 - f0) * f5
    return schlick * (7.0 / (f5 * f)) * (1.0 - tint)


def f82(cos_i, f0: NDArray, b: NDArray) -> NDArray:
    """(..., 3) F82-Tint reflectance: Schlick minus ``b · cos (1 − cos)^6``."""
    cos_i = np.asarray(cos_i, dtype=np.float64)[..., None]
    s = np.clip(1.0 - cos_i, 0.0, 1.0)
    s5 = s ** 5
    return np.clip(f0 + (1.0 - f0) * s5 - b * cos_i * s5 * s, 0.0, 1.0)


def f82_Fss(f0: NDArray, b: NDArray) -> NDArray:
    """(..., 3) average single-scattering F82-Tint reflectance (analytic)."""
    return f0 + (1.0 - f0) / 21.0 - b / 126.0
