"""The albedo tables of Cycles' energy-preserving GGX, integrated here with NumPy.

Cycles ships these tables precomputed (``intern/cycles/kernel/tables.h``, written by
``intern/cycles/app/cycles_precompute.cpp`` with 2^20 to 2^26 Sobol samples a cell). rtcore
computes them by the same definitions, with a deterministic quadrature instead of random
samples: for each cell, the incoming direction ``wi = (sqrt(1 − mu²), 0, mu)`` and an
``n × n`` grid of cell-centred numbers ``(u1, u2)`` mapped to visible normals
(:func:`rtcore.bsdf.ggx.sample_vndf`). The mean over the grid of a visible-normal sample's
weight is the integral over outgoing directions (the estimator Cycles averages, without
its noise). Tables (axes last to first: roughness, mu, then z):

- ``ggx_E`` (32 × 32): albedo of the GGX BRDF without Fresnel, ``E(roughness, mu)``.
- ``ggx_Eavg`` (32): ``∫ 2 mu E dmu`` (Gauss-Legendre over mu, 16 nodes).
- ``ggx_glass_E`` / ``ggx_glass_inv_E`` (16³) and their ``Eavg`` (16 × 16): albedo of the
  GGX BSDF with dielectric Fresnel (reflection and refraction) for IOR > 1 and 1 / IOR.
- ``ggx_gen_schlick_ior_s`` (16³): the visible-normal mean of the factor that mixes ``f0``
  towards ``f90`` (Cycles' generalized Schlick on the real Fresnel curve), 0 for samples
  reflected below the surface.
- ``ggx_gen_schlick_s`` (16³): the same for the Schlick exponent ``5 (1 − z) / z``.
- ``sheen_albedo`` (32 × 32, read at ``(mu, roughness)``): measured, not integrated (:data:`SHEEN_PATH`).

The IOR axis is ``z``: ``ior = ior_from_F0(z⁴)`` (read back with ``z = sqrt((ior − 1) / (ior + 1))``).
Grid points are ``k / (size − 1)``, roughness and mu clamped to ``[1e-4, 1]`` and z to
``[1e-4, 0.99]``, as Cycles'. :func:`lookup` interpolates linearly per axis like Cycles'
``lookup_table_read_*``. ``python -m rtcore.bsdf`` rewrites ``albedo_tables.npz`` (:func:`write`).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from . import fresnel, ggx

PATH = Path(__file__).with_name("albedo_tables.npz")
#: Cycles' sheen albedo (32 roughness × 32 view cosines), a fitted table rtcore measures from Cycles'
#: DiffCol rather than integrates (the repository's sheen-albedo benchmark script)
SHEEN_PATH = Path(__file__).with_name("sheen_albedo.npz")
#: quadrature points per axis of (u1, u2) in the stored tables (the 2D ones are cheap: finer)
SAMPLES = {"ggx_E": 256, "ggx_Eavg": 256}
SAMPLES_3D = 64

SIZES = {"ggx_E": (32, 32), "ggx_Eavg": (32,), "ggx_glass_E": (16, 16, 16), "ggx_glass_Eavg": (16, 16),
         "ggx_glass_inv_E": (16, 16, 16), "ggx_glass_inv_Eavg": (16, 16),
         "ggx_gen_schlick_ior_s": (16, 16, 16), "ggx_gen_schlick_s": (16, 16, 16)}


def axis(size: int, low: float = 1e-4, high: float = 1.0) -> NDArray:
    """(size,) Cycles' grid points ``k / (size − 1)``, clamped."""
    return np.clip(np.arange(size) / (size - 1), low, high)


def ior_of_z(z):
    """The IOR of table coordinate ``z`` (``ior_from_F0(z⁴)``)."""
    return fresnel.ior_from_F0(np.asarray(z, dtype=np.float64) ** 4)


def z_of_ior(ior):
    """The table coordinate of ``ior`` (> 0; 1 / ior is used below 1 by the callers)."""
    ior = np.asarray(ior, dtype=np.float64)
    return np.sqrt(np.abs((ior - 1.0) / (ior + 1.0)))


# -- integration -------------------------------------------------------------------------


def _vndf_mean(rough: NDArray, mu: NDArray, n: int, weight) -> NDArray:
    """(C,) the mean of ``weight(wi, H, alpha, cell)`` over an n × n grid of visible normals,
    for cells of roughness ``rough`` and ``mu`` (C,); ``weight`` returns (C', S) values."""
    # Cell-centred numbers; u1 = 1 − (1 − v)⁴ crowds them at the rim of the visible normals
    # (u1 near 1: the most inclined facets, where reflections cross the horizon)
    v = (np.arange(n) + 0.5) / n
    u1, u2 = (a.ravel() for a in np.meshgrid(1.0 - (1.0 - v) ** 4, v, indexing="ij"))
    edges = 1.0 - (1.0 - np.arange(n + 1) / n) ** 4
    jacobian = np.repeat(n * np.diff(edges), n)  # each cell's share of u1, times n (mean 1)
    out = np.empty(len(rough))
    chunk = max(1, 2_000_000 // len(u1))
    for start in range(0, len(rough), chunk):
        cells = np.arange(start, min(start + chunk, len(rough)))
        alpha = np.maximum(rough[cells] ** 2, 1e-7)[:, None]
        m = mu[cells]
        wi = np.stack([np.sqrt(1.0 - m * m), np.zeros_like(m), m], axis=-1)[:, None, :]
        wi = np.broadcast_to(wi, (len(cells), len(u1), 3))
        H = ggx.sample_vndf(wi, alpha, alpha, np.broadcast_to(u1, wi.shape[:2]), np.broadcast_to(u2, wi.shape[:2]))
        out[cells] = (weight(wi, H, alpha, cells) * jacobian).mean(axis=1)
    return out


def ggx_albedo(rough, mu, n: int = SAMPLES_3D) -> NDArray:
    """(C,) albedo of the single-scattering GGX BRDF without Fresnel."""
    def weight(wi, H, alpha, cells):
        wo = ggx.reflect(wi, H)
        return np.where(wo[..., 2] > 0, ggx.masking_ratio(alpha, alpha, wi, wo), 0.0)
    return _vndf_mean(np.asarray(rough, float), np.asarray(mu, float), n, weight)


def glass_albedo(rough, mu, eta, n: int = SAMPLES_3D) -> NDArray:
    """(C,) albedo of the GGX BSDF with dielectric Fresnel (reflection plus refraction), as the
    tables Cycles ships hold it (``scene/shader.tables``, the glass ``E`` and ``Eavg``): a refraction
    counts wherever it goes, also when it leaves above the surface (Cycles' renderer drops those,
    ``bsdf_microfacet_sample``, but its tables were made without that check: with it, ``inv_E`` is up
    to 0.36 lower at grazing incidence inside, and the energy scale over-corrects), and refraction
    is a perfect window (weight 1) where the IOR is within 1e-4 of 1, as Cycles samples it.
    Measured against Cycles' 4.5 tables: every cell within 0.007."""
    eta = np.broadcast_to(np.asarray(eta, float), np.shape(rough))

    def weight(wi, H, alpha, cells):
        e = eta[cells][:, None]
        F, cos_t = fresnel.dielectric(np.sum(wi * H, axis=-1), e)
        wr, wt = ggx.reflect(wi, H), ggx.refract(wi, H, cos_t, e)
        reflected = np.where(wr[..., 2] > 0, ggx.masking_ratio(alpha, alpha, wi, wr), 0.0)
        window = np.abs(e - 1.0) < 1e-4
        refracted = np.where(F < 1, np.where(window, 1.0, ggx.masking_ratio(alpha, alpha, wi, wt)), 0.0)
        return F * reflected + (1.0 - F) * refracted
    return _vndf_mean(np.asarray(rough, float), np.asarray(mu, float), n, weight)


def schlick_mix(rough, mu, factor, n: int = SAMPLES_3D) -> NDArray:
    """(C,) the visible-normal mean of ``factor(cos_HI, cells)`` over reflections above the surface."""
    def weight(wi, H, alpha, cells):
        wo = ggx.reflect(wi, H)
        return np.where(wo[..., 2] > 0, factor(np.sum(wi * H, axis=-1), cells), 0.0)
    return _vndf_mean(np.asarray(rough, float), np.asarray(mu, float), n, weight)


def _average_over_mu(albedo, rough: NDArray, *extra) -> NDArray:
    """(C,) ``∫ 2 mu albedo(rough, mu, *extra) dmu`` by 16-point Gauss-Legendre."""
    x, w = np.polynomial.legendre.leggauss(16)
    mu, w = 0.5 * (x + 1.0), 0.5 * w
    r = np.repeat(rough, len(mu))
    cols = [np.repeat(e, len(mu)) for e in extra]
    values = albedo(r, np.tile(mu, len(rough)), *cols).reshape(len(rough), len(mu))
    return values @ (2.0 * mu * w)


def compute(name: str, n: int | None = None) -> NDArray:
    """One table, integrated (shape :data:`SIZES`\\[name], axes z, mu, roughness) with
    ``n × n`` points a cell (default :data:`SAMPLES`)."""
    n = n or SAMPLES.get(name, SAMPLES_3D)
    shape = SIZES[name]
    grids = np.meshgrid(*[axis(s, 1e-4, 0.99 if k == 0 and len(shape) == 3 else 1.0)
                          for k, s in enumerate(shape)], indexing="ij")
    if name == "ggx_E":
        mu, rough = grids
        return ggx_albedo(rough.ravel(), mu.ravel(), n).reshape(shape)
    if name == "ggx_Eavg":
        return _average_over_mu(lambda r, m: ggx_albedo(r, m, n), axis(32))
    if name in ("ggx_glass_E", "ggx_glass_inv_E"):
        z, mu, rough = grids
        eta = ior_of_z(z.ravel())
        eta = eta if name == "ggx_glass_E" else 1.0 / eta
        return glass_albedo(rough.ravel(), mu.ravel(), eta, n).reshape(shape)
    if name in ("ggx_glass_Eavg", "ggx_glass_inv_Eavg"):
        z, rough = np.meshgrid(axis(16, 1e-4, 0.99), axis(16), indexing="ij")
        eta = ior_of_z(z.ravel())
        eta = eta if name == "ggx_glass_Eavg" else 1.0 / eta
        return _average_over_mu(lambda r, m, e: glass_albedo(r, m, e, n), rough.ravel(), eta).reshape(shape)
    z, mu, rough = grids
    if name == "ggx_gen_schlick_ior_s":
        eta = ior_of_z(z.ravel())
        factor = lambda cos, cells: fresnel.schlick_ior_factor(cos, eta[cells][:, None])  # noqa: E731
    else:
        exponent = 5.0 * (1.0 - z.ravel()) / z.ravel()
        factor = lambda cos, cells: fresnel.schlick_factor(cos, exponent[cells][:, None])  # noqa: E731
    return schlick_mix(rough.ravel(), mu.ravel(), factor, n).reshape(shape)


# -- reading -----------------------------------------------------------------------------


@lru_cache(maxsize=1)
def tables() -> dict[str, NDArray]:
    """Every table, from ``albedo_tables.npz`` (and ``sheen_albedo``, axes (roughness, mu), from
    ``sheen_albedo.npz``)."""
    with np.load(PATH) as data:
        found = {name: np.clip(data[name].astype(np.float64), 0.0, 1.0) for name in SIZES}
    with np.load(SHEEN_PATH) as data:
        found["sheen_albedo"] = np.clip(data["sheen_albedo"].astype(np.float64), 0.0, 1.0)
    return found


def lookup(name: str, *coords) -> NDArray:
    """Table ``name`` interpolated linearly at ``coords`` (roughness, mu[, z]), each in [0, 1],
    broadcast together, as Cycles' ``lookup_table_read_2D/3D``."""
    table = tables()[name]
    coords = np.broadcast_arrays(*[np.asarray(c, dtype=np.float64) for c in coords])
    # Table axes run (z, mu, roughness): coordinates come roughness first
    corners = []
    for c, size in zip(coords, table.shape[::-1]):
        x = np.clip(c, 0.0, 1.0) * (size - 1)
        i = np.minimum(x.astype(int), size - 1)
        corners.append((i, np.minimum(i + 1, size - 1), x - i))
    out = np.zeros(coords[0].shape)
    for bits in np.ndindex(*(2,) * len(corners)):
        weight = np.ones_like(out)
        index = []
        for bit, (i, j, t) in zip(bits, corners):
            weight = weight * (t if bit else 1.0 - t)
            index.append(j if bit else i)
        out += weight * table[tuple(index[::-1])]
    return out


def write(names=tuple(SIZES)) -> str:
    """Integrate the tables ``names`` (default all) and write ``albedo_tables.npz`` (the others kept)."""
    data = dict(tables()) if PATH.exists() else {}
    data.update({name: compute(name) for name in names})
    data = {name: data[name].astype(np.float32) for name in SIZES}
    np.savez_compressed(PATH, **data)
    tables.cache_clear()
    return f"wrote {PATH} ({', '.join(f'{k} {v.shape}' for k, v in data.items())})"
