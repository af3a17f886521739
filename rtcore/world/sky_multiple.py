"""Blender 5's Multiple Scattering sky (the Sky Texture's default model) as Cycles precomputes it.

Cycles' ``third_party/sky/source/sky_multiple_scattering.cpp`` is Fernando García Liñán's
spectral sky (MIT; his ShaderToy and master's thesis, https://fgarlin.com/posts/2024-12-06-spectral_sky/).

The atmosphere (kilometres): an Earth of radius 6371 under 100 km of air, four wavelengths
(630, 560, 490, 430 nm) turned into CIE XYZ by a fitted 4 × 3 matrix. Air scatters (Rayleigh
phase) with a coefficient falling as ``exp(−0.0777·h^1.1636)``; ozone absorbs in a log-normal
layer about 25 km; aerosols (g = 0.8, Henyey–Greenstein) absorb and scatter in an exponential
layer of 0.73 km over a background density. Each is scaled by the node's Air, Aerosol and Ozone.

:func:`transmittance_lut` is the (64, 256) table of the transmittance towards the sun from a
normalised altitude (rows) at a sun's zenith cosine ``2u − 1`` (columns): 64 midpoint steps to
the top of the atmosphere. :func:`precompute_texture` then marches each view ray of the
512 × 256 sky table 64 steps to the atmosphere's top or the ground (``ground_dist`` when the ray
meets the Earth), in-scattering sunlight from the table by each phase function plus a
multiple-scattering term (a fitted isotropic ``L_ms`` and the 0.3-albedo ground's second order
``L_ground``), each step integrated analytically (Hillaire's energy-conserving
``(S − S·T)/σ_t``). Row ``y`` of the table is at elevation ``sign(l)·l²·π/2``, ``l = 2(y + ½)/H − 1``,
column ``x`` at azimuth ``2π(x + ½)/W`` with the sun at azimuth π (the right half mirrors the
left). The kernel then reads it as Blender 5's Single Scattering table (:mod:`rtcore.world.sky`).
:func:`precompute_sun` is the sun's XYZ at the bottom and the top of its disc: the irradiance
through the atmosphere (marched directly, not the table) over the disc's solid angle.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Earth radius and atmosphere thickness (km)
EARTH_RADIUS, ATMOSPHERE_THICKNESS = 6371.0, 100.0
ATMOSPHERE_RADIUS = EARTH_RADIUS + ATMOSPHERE_THICKNESS
#: Midpoint steps of the transmittance and of the in-scattering marches
TRANSMITTANCE_STEPS = IN_SCATTERING_STEPS = 64
#: (columns, rows) of the transmittance table
TRANSMITTANCE_RES = (256, 64)
#: The ground's reflectance seen by the multiple-scattering term, the aerosols' anisotropy
GROUND_ALBEDO, G = 0.3, 0.8

#: Per wavelength (630, 560, 490, 430 nm, urban): the sun's irradiance, air's scattering at sea
#: level (1/km), ozone's and aerosols' cross sections (cm²)
SUN_SPECTRAL_IRRADIANCE = np.array([1.679, 1.828, 1.986, 1.307])
MOLECULAR_SCATTERING_COEFFICIENT_BASE = np.array([6.605e-3, 1.067e-2, 1.842e-2, 3.156e-2])
OZONE_ABSORPTION_CROSS_SECTION = np.array([3.472e-25, 3.914e-25, 1.349e-25, 11.03e-27])
OZONE_MEAN_DOBSON = 334.5
AEROSOL_ABSORPTION_CROSS_SECTION = np.array([2.8722e-24, 4.6168e-24, 7.9706e-24, 1.3578e-23])
AEROSOL_SCATTERING_CROSS_SECTION = np.array([1.5908e-22, 1.7711e-22, 2.0942e-22, 2.4033e-22])
AEROSOL_BASE_DENSITY, AEROSOL_BACKGROUND_DENSITY, AEROSOL_HEIGHT_SCALE = 1.3681e20, 2e6, 0.73
#: The four wavelengths' radiance to CIE XYZ (rows: wavelengths)
SPECTRAL_XYZ = np.array([[53.386917738564668023, 22.981337506691024754, 0.0],
                         [43.904844466369358263, 71.347795700053393866, 0.102506867965741307],
                         [1.6137278251608962005, 18.422960591455485011, 31.742921188390805758],
                         [20.762668673810577145, 2.3614213523314368527, 110.48009643252140334]])
#: The multiple-scattering fit's colour
MULTISCATTERING_TINT = 0.02 * np.array([0.217, 0.347, 0.594, 1.0])


def clamped_altitude_km(altitude: float) -> float:
    """The camera's altitude in km as Cycles clamps it (1 m to 99 999 m)."""
    return float(np.clip(altitude, 1.0, 99999.0)) / 1000.0


def sun_direction(cos_theta: NDArray) -> NDArray:
    """(..., 3) ``(−sin θ, 0, cos θ)``: the sun at zenith cosine ``cos_theta``, azimuth π."""
    c = np.asarray(cos_theta, dtype=np.float64)
    return np.stack((-np.sqrt(np.maximum(1.0 - c * c, 0.0)), np.zeros_like(c), c), axis=-1)


def ray_sphere_intersection(P: NDArray, D: NDArray, radius: float) -> NDArray:
    """(...,) the distance along unit ``D`` from ``P`` to a sphere of ``radius`` about the Earth's
    centre, −1 where the ray misses it (or starts outside and leaves it), as Cycles' helper."""
    b = np.sum(P * D, axis=-1)
    c = np.sum(P * P, axis=-1) - radius * radius
    d = b * b - c
    root = np.sqrt(np.maximum(d, 0.0))
    t = np.where(d >= b * b, -b + root, -b - root)
    return np.where(((c > 0.0) & (b > 0.0)) | (d < 0.0), -1.0, t)


def collision_coefficients(h: NDArray, density: tuple) -> tuple[NDArray, NDArray]:
    """``(extinction, (air scattering, aerosol scattering))``, each (..., 4) per km, at heights
    ``h`` (...,) km; ``density`` the Air, Aerosol and Ozone scales."""
    air, aerosol, ozone = (float(v) for v in density)
    h = np.asarray(h, dtype=np.float64)[..., None]
    aerosols = AEROSOL_BASE_DENSITY * (np.exp(-h / AEROSOL_HEIGHT_SCALE)
                                       + AEROSOL_BACKGROUND_DENSITY / AEROSOL_BASE_DENSITY) * aerosol
    log_h = np.log(np.maximum(h, 1e-4))
    ozone_density = 3.78547397e20 * np.exp(-(log_h - 3.22261) ** 2 * 5.55555555 - log_h)
    molecular_absorption = OZONE_ABSORPTION_CROSS_SECTION * OZONE_MEAN_DOBSON * ozone_density * ozone
    molecular_scattering = MOLECULAR_SCATTERING_COEFFICIENT_BASE * np.exp(-0.07771971 * h ** 1.16364243) * air
    aerosol_scattering = AEROSOL_SCATTERING_CROSS_SECTION * aerosols
    extinction = AEROSOL_ABSORPTION_CROSS_SECTION * aerosols + aerosol_scattering + molecular_absorption \
        + molecular_scattering
    return extinction, (molecular_scattering, aerosol_scattering)


def transmittance(cos_theta: NDArray, normalized_altitude: NDArray, density: tuple) -> NDArray:
    """(..., 4) the transmittance from a normalised altitude towards a sun at zenith cosine
    ``cos_theta`` to the top of the atmosphere (the Earth not in the way): 64 midpoint steps."""
    cos_theta, normalized_altitude = np.broadcast_arrays(np.asarray(cos_theta, float), np.asarray(normalized_altitude, float))
    D = sun_direction(cos_theta)
    P = np.zeros(cos_theta.shape + (3,))
    P[..., 2] = EARTH_RADIUS + normalized_altitude * (ATMOSPHERE_RADIUS - EARTH_RADIUS)
    t_step = ray_sphere_intersection(P, D, ATMOSPHERE_RADIUS) / TRANSMITTANCE_STEPS
    depth = np.zeros(cos_theta.shape + (4,))
    for step in range(TRANSMITTANCE_STEPS):
        x = P + D * ((step + 0.5) * t_step)[..., None]
        extinction, _ = collision_coefficients(np.maximum(np.linalg.norm(x, axis=-1) - EARTH_RADIUS, 0.0), density)
        depth += extinction * t_step[..., None]
    return np.exp(-depth)


def transmittance_lut(density: tuple) -> NDArray:
    """(64, 256, 4) :func:`transmittance` at rows ``v = y/63`` (normalised altitude) and columns
    ``u = x/255`` (zenith cosine ``2u − 1``)."""
    X, Y = TRANSMITTANCE_RES
    v, u = np.meshgrid(np.arange(Y) / (Y - 1), np.arange(X) / (X - 1), indexing="ij")
    return transmittance(u * 2.0 - 1.0, v, density)


def _lerp(a, b, f):
    return a + f[..., None] * (b - a)


def lut_rows(lut: NDArray, normalized_altitude: NDArray) -> NDArray:
    """(..., 256, 4) the table's rows interpolated at normalised altitudes (...,) (clamped)."""
    Y = TRANSMITTANCE_RES[1]
    y = (Y - 1) * np.clip(np.asarray(normalized_altitude, dtype=np.float64), 0.0, 1.0)
    y1 = y.astype(np.int64)
    return _lerp(lut[y1], lut[np.minimum(y1 + 1, Y - 1)], (y - y1)[..., None])


def lookup_columns(rows: NDArray, cos_theta: NDArray) -> NDArray:
    """(H, W, C) rows of the table (H, 256, C) (:func:`lut_rows`, channels stacked) interpolated
    at zenith cosines ``cos_theta`` (H, W) (clamped): with the rows, Cycles' bilinear
    ``lookup_transmittance``."""
    H, X, C = rows.shape
    x = (X - 1) * np.clip(cos_theta * 0.5 + 0.5, 0.0, 1.0)
    x1 = x.astype(np.int64)
    flat, first = rows.reshape(-1, C), x1 + (np.arange(H) * X)[:, None]
    return _lerp(flat[first], flat[first + (x1 < X - 1)], x - x1)


def multiscattering(lut: NDArray, cos_theta: NDArray, to_ground: NDArray, normalized_altitude: NDArray,
                    distance: NDArray) -> NDArray:
    """(H, W, 4) the multiple-scattering radiance at points ``distance`` (H,) km from the Earth's
    centre at normalised altitudes (H,) under a sun at zenith cosines ``cos_theta`` (H, W), the
    table's transmittance from the ground at them ``to_ground`` (H, W, 4) (``lookup_multiscattering``):
    the fit ``L_ms`` plus the ground's second order (the ground's solid angle × its albedo/π ×
    the transmittances sun–ground–point × ``cos_theta``)."""
    omega = 2.0 * np.pi * (1.0 - np.sqrt(np.maximum(1.0 - (EARTH_RADIUS / distance) ** 2, 0.0)))
    ground_to_sample = lut[0, -1] / lut_rows(lut, normalized_altitude)[:, -1]          # (H, 4)
    L_ground = (omega[:, None] / (4.0 * np.pi) * (GROUND_ALBEDO / np.pi) * ground_to_sample)[:, None, :] \
        * to_ground * cos_theta[..., None]
    L_ms = MULTISCATTERING_TINT * (1.0 / (1.0 + 5.0 * np.exp(-17.92 * cos_theta)))[..., None]
    return L_ms + L_ground


def phases(cos_theta: NDArray) -> tuple[NDArray, NDArray]:
    """The air's (Rayleigh) and the aerosols' (Henyey–Greenstein, g = 0.8) phase functions of
    the cosine between the reversed view ray and the sun (``dot(−D, sun)``)."""
    den = 1.0 + G * G + 2.0 * G * cos_theta
    return 3.0 / (16.0 * np.pi) * (1.0 + cos_theta**2), (1.0 - G * G) / (4.0 * np.pi * den * np.sqrt(den))


def inscattering(lut: NDArray, sun: NDArray, r0: float, elevation: NDArray, azimuth: NDArray, t_d: NDArray,
                 density: tuple) -> NDArray:
    """(H, W, 4) the radiance scattered towards a camera ``r0`` km above the Earth's centre along
    the view rays of elevations (H,) and azimuths (W,), each row's over its first ``t_d`` (H,) km,
    from a sun along ``sun`` (3,) (``get_inscattering``). The camera on the vertical axis, a
    step's height (its density, extinction and transmittance) depends on the row alone."""
    ce, se = np.cos(elevation)[:, None], np.sin(elevation)[:, None]
    D = np.stack(np.broadcast_arrays(ce * np.cos(azimuth), ce * np.sin(azimuth), se), axis=-1)   # (H, W, 3)
    molecular_phase, aerosol_phase = (p[..., None] for p in phases(-D @ sun))
    dt = t_d / IN_SCATTERING_STEPS
    L = np.zeros(D.shape[:2] + (4,))
    T = np.ones((len(elevation), 1, 4))
    for i in range(IN_SCATTERING_STEPS):
        t = (i + 0.5) * dt                                                        # (H,)
        horizontal, vertical = t * ce[:, 0], r0 + t * se[:, 0]
        distance = np.sqrt(horizontal**2 + vertical**2)
        altitude = np.maximum(distance - EARTH_RADIUS, 0.0)
        h = altitude / ATMOSPHERE_THICKNESS
        cos_sun = ((D[..., :2] @ sun[:2]) * t[:, None] + (vertical * sun[2])[:, None]) / distance[:, None]
        extinction, (molecular, aerosol) = collision_coefficients(altitude, density)      # (H, 4)
        # The transmittance towards the sun from the step's height and from the ground, one lookup
        rows = np.concatenate((lut_rows(lut, h), np.broadcast_to(lut[0], (len(h),) + lut.shape[1:])), axis=-1)
        both = lookup_columns(rows, cos_sun)
        to_sun = both[..., :4]
        ms = multiscattering(lut, cos_sun, both[..., 4:], h, distance)
        S = SUN_SPECTRAL_IRRADIANCE * (molecular[:, None] * (molecular_phase * to_sun + ms)
                                       + aerosol[:, None] * (aerosol_phase * to_sun + ms))
        # One step integrated analytically (Hillaire's energy-conserving form)
        step = np.exp(-dt[:, None] * extinction)[:, None, :]
        L += T * (S - S * step) / np.maximum(extinction, 1e-7)[:, None, :]
        T = T * step
    return L


def precompute_texture(sun_elevation: float, altitude: float, density: tuple, size: tuple[int, int] = (512, 256)) -> NDArray:
    """(H, W, 3) CIE XYZ of the sky table (``SKY_multiple_scattering_precompute_texture``):
    ``altitude`` metres, ``density`` the Air, Aerosol and Ozone scales."""
    W, H = size
    lut = transmittance_lut(density)
    sun = sun_direction(np.cos(np.pi / 2 - sun_elevation))
    r0 = EARTH_RADIUS + clamped_altitude_km(altitude)
    # The left half's texel centres: azimuth 2π(x + ½)/W, elevation sign(l)·l²·π/2
    l = (np.arange(H) + 0.5) / H * 2.0 - 1.0
    elevation = np.copysign(l * l, l) * (np.pi / 2)
    azimuth = 2.0 * np.pi * (np.arange(W // 2) + 0.5) / W
    # Each row's ray to the atmosphere's top, or to the ground where it meets the Earth
    origin = np.array([0.0, 0.0, r0])
    D = np.stack((np.cos(elevation), np.zeros(H), np.sin(elevation)), axis=1)
    ground = ray_sphere_intersection(origin, D, EARTH_RADIUS)
    t_d = np.where(ground < 0.0, ray_sphere_intersection(origin, D, ATMOSPHERE_RADIUS), ground)
    xyz = inscattering(lut, sun, r0, elevation, azimuth, t_d, density) @ SPECTRAL_XYZ
    return np.concatenate((xyz, xyz[:, ::-1]), axis=1)


def precompute_sun(sun_elevation: float, sun_size: float, altitude: float, density: tuple) -> NDArray:
    """(2, 3) the sun's XYZ radiance at the bottom and the top of its disc (``sun_size`` wide):
    the irradiance through the atmosphere over the disc's solid angle
    (``SKY_multiple_scattering_precompute_sun``; not clamped at the horizon)."""
    half = sun_size / 2.0
    solid_angle = 2.0 * np.pi * (1.0 - np.cos(half))
    elevations = np.array([sun_elevation - half, sun_elevation + half])
    h = clamped_altitude_km(altitude) / ATMOSPHERE_THICKNESS
    spectrum = SUN_SPECTRAL_IRRADIANCE * transmittance(np.cos(np.pi / 2 - elevations), np.full(2, h), density)
    return spectrum / solid_angle @ SPECTRAL_XYZ


def earth_intersection_angle(altitude: float) -> float:
    """How far below the horizon (radians) the Earth's edge is seen from ``altitude`` metres
    (``SKY_earth_intersection_angle``, unclamped)."""
    return float(np.pi / 2 - np.arcsin(EARTH_RADIUS / (EARTH_RADIUS + altitude / 1000.0)))
