"""The GGX (Trowbridge-Reitz) microfacet lobe in the shading frame (z = normal), as in Cycles.

Walter et al. 2007 for the BRDF and BTDF, Heitz 2014 for the Smith masking-shadowing
(``lambda_``), Heitz 2018 for sampling the visible normals (:func:`sample_vndf`).
Directions point away from the surface; ``alpha`` is Cycles' roughness squared.
Arrays broadcast over their leading axes; vectors have a last axis of 3.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def D(alpha_x, alpha_y, H: NDArray) -> NDArray:
    """(...,) the anisotropic GGX distribution of microfacet normals ``H`` (..., 3)."""
    hx, hy, hz = H[..., 0] / alpha_x, H[..., 1] / alpha_y, H[..., 2]
    return 1.0 / (np.pi * alpha_x * alpha_y * (hx * hx + hy * hy + hz * hz) ** 2)


def lambda_(alpha_x, alpha_y, V: NDArray) -> NDArray:
    """(...,) Smith's Λ of direction ``V`` (..., 3): G1 = 1 / (1 + Λ)."""
    z2 = np.maximum(V[..., 2] ** 2, 1e-300)
    sqr_alpha_tan = ((alpha_x * V[..., 0]) ** 2 + (alpha_y * V[..., 1]) ** 2) / z2
    return 0.5 * (np.sqrt(1.0 + sqr_alpha_tan) - 1.0)


def sample_vndf(wi: NDArray, alpha_x, alpha_y, u1: NDArray, u2: NDArray) -> NDArray:
    """(..., 3) microfacet normals drawn from the visible normals seen from ``wi`` (..., 3)
    for uniform numbers ``u1``, ``u2`` (...,): Heitz 2018, as Cycles' ``microfacet_ggx_sample_vndf``."""
    # Stretch the view direction to the hemisphere configuration
    v = np.stack([alpha_x * wi[..., 0], alpha_y * wi[..., 1], wi[..., 2]], axis=-1)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    # An orthonormal basis (T1, T2, v)
    lensq = v[..., 0] ** 2 + v[..., 1] ** 2
    safe = np.sqrt(np.where(lensq > 1e-14, lensq, 1.0))
    T1 = np.where((lensq > 1e-14)[..., None],
                  np.stack([-v[..., 1] / safe, v[..., 0] / safe, np.zeros_like(safe)], axis=-1),
                  np.array([1.0, 0.0, 0.0]))
    T2 = np.cross(v, T1)
    # A point of the unit disk, squeezed onto the projected visible half
    r, phi = np.sqrt(u1), 2.0 * np.pi * u2
    t1, t2 = r * np.cos(phi), r * np.sin(phi)
    s = 0.5 * (1.0 + v[..., 2])
    t2 = (1.0 - s) * np.sqrt(np.maximum(1.0 - t1 * t1, 0.0)) + s * t2
    # Reprojected onto the hemisphere, then unstretched
    tz = np.sqrt(np.maximum(1.0 - t1 * t1 - t2 * t2, 0.0))
    Hs = t1[..., None] * T1 + t2[..., None] * T2 + tz[..., None] * v
    H = np.stack([alpha_x * Hs[..., 0], alpha_y * Hs[..., 1], np.maximum(Hs[..., 2], 0.0)], axis=-1)
    return H / np.linalg.norm(H, axis=-1, keepdims=True)


def reflect(wi: NDArray, H: NDArray) -> NDArray:
    """(..., 3) ``wi`` mirrored about the microfacet normal ``H``."""
    return 2.0 * np.sum(wi * H, axis=-1, keepdims=True) * H - wi


def refract(wi: NDArray, H: NDArray, cos_t: NDArray, eta) -> NDArray:
    """(..., 3) ``wi`` refracted through the facet ``H`` into a medium of relative IOR ``eta``,
    given the (negative) cosine ``cos_t`` of the refracted direction (:func:`fresnel.dielectric`)."""
    inv = 1.0 / np.asarray(eta, dtype=np.float64)
    cos_i = np.sum(wi * H, axis=-1)
    return (inv * cos_i + cos_t)[..., None] * H - np.asarray(inv)[..., None] * wi


def masking_ratio(alpha_x, alpha_y, wi: NDArray, wo: NDArray) -> NDArray:
    """(...,) ``G2 / G1(wi) = (1 + Λi) / (1 + Λi + Λo)``: a visible-normal sample's weight
    (the BSDF value over its density, Fresnel aside)."""
    li, lo = lambda_(alpha_x, alpha_y, wi), lambda_(alpha_x, alpha_y, wo)
    return (1.0 + li) / (1.0 + li + lo)


def eval_reflection(alpha_x, alpha_y, wi: NDArray, wo: NDArray) -> NDArray:
    """(...,) the single-scattering GGX BRDF times ``cos(wo)`` without Fresnel
    (``D G2 / (4 cos_i)``), 0 where either direction is below the surface."""
    H = wi + wo
    H = H / np.maximum(np.linalg.norm(H, axis=-1, keepdims=True), 1e-300)
    ok = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    G2 = 1.0 / (1.0 + lambda_(alpha_x, alpha_y, wi) + lambda_(alpha_x, alpha_y, wo))
    with np.errstate(divide="ignore", invalid="ignore"):
        value = D(alpha_x, alpha_y, H) * G2 / (4.0 * wi[..., 2])
    return np.where(ok, value, 0.0)
