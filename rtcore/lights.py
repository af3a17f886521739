"""Lights as Cycles samples them: point (a disk or a sphere of its radius), spot, area, sun, world.

Every light is in Blender's units and follows Cycles' conversions
(``intern/cycles/scene/light.cpp``, ``kernel/light/*.h``, Blender 4.x/5.x):

- point and spot lights of power ``P`` W and radius ``r`` emit the radiance
  ``P / (4π r²) · 1/π`` (``eval_fac = invarea · 1/π`` with the sphere's area
  ``4π r²``, or ``4`` when ``r = 0``, which gives the intensity ``P / (4π)``).
  With Blender's default *Soft Falloff* the emitter is a disk of radius ``r``
  facing the shaded point; without it, a sphere;
- a spot multiplies that by Cycles' ``smoothstep((cos θ − cos(spot_size/2)) ·
  1/((1 − cos(spot_size/2)) · spot_blend))``, ``θ`` measured in the light's own
  (scaled) frame;
- an area light of power ``P`` and area ``A`` (``size · size_y`` times the
  object's scale, ``· π/4`` for disks and ellipses) emits ``P / (A π)`` from its
  front (−Z) side;
- a sun of strength ``S`` W/m² and angle ``α`` emits ``S / (π sin²(α/2))`` over
  its cone of half-angle ``α/2`` (an irradiance ``S`` facing it);
- the world, a uniform colour × strength ``Lw``, lights a diffuse surface with
  ``Lw`` times the visible fraction of its cosine-weighted hemisphere.

:func:`sample` draws one point (direction) on a light per shaded point from two
uniform numbers; the shading's estimate of the diffuse light, per unit albedo,
is ``colour · energy · factor · (N·L)`` where the shadow ray reaches the light
(the lecture's ``irradiance / π``). Delta lights (radius 0, sun angle 0) are
exact: their samples do not depend on the random numbers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .rays import dot, normalize


def frame(axis: NDArray) -> tuple[NDArray, NDArray]:
    """Two unit vectors ``(T, B)`` (N, 3) completing unit ``axis`` (N, 3) to an orthonormal frame."""
    helper = np.where((np.abs(axis[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    T = normalize(np.cross(helper, axis))
    return T, np.cross(axis, T)


def uniform_disk(rand: NDArray) -> tuple[NDArray, NDArray]:
    """Points ``(x, y)`` uniform on the unit disk from uniform ``rand`` (N, 2)."""
    radius = np.sqrt(rand[:, 0])
    phi = 2 * np.pi * rand[:, 1]
    return radius * np.cos(phi), radius * np.sin(phi)


def uniform_cone(axis: NDArray, one_minus_cos: float, rand: NDArray) -> NDArray:
    """(N, 3) unit directions uniform in the cone around ``axis`` (N, 3) whose
    half-angle has ``1 − cos = one_minus_cos`` (pdf ``1 / (2π · one_minus_cos)``)."""
    cos_t = 1.0 - rand[:, 0] * one_minus_cos
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t**2))
    phi = 2 * np.pi * rand[:, 1]
    T, B = frame(axis)
    return (T * (sin_t * np.cos(phi))[:, None] + B * (sin_t * np.sin(phi))[:, None] + axis * cos_t[:, None])


def cosine_hemisphere(N: NDArray, rand: NDArray) -> NDArray:
    """(N, 3) unit directions about normals ``N`` (N, 3) with pdf ``cos θ / π``."""
    x, y = uniform_disk(rand)
    z = np.sqrt(np.maximum(0.0, 1.0 - x**2 - y**2))
    T, B = frame(N)
    return T * x[:, None] + B * y[:, None] + N * z[:, None]


def smoothstep(x: NDArray) -> NDArray:
    """Cycles' ``smoothstepf``: ``x² (3 − 2x)`` of ``x`` clamped to [0, 1]."""
    with np.errstate(invalid="ignore"):
        x = np.clip(np.nan_to_num(x, nan=0.0), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def spot_attenuation(light, from_light: NDArray) -> NDArray:
    """(N,) Cycles' spot falloff of unit directions ``from_light`` (N, 3), light to point."""
    local = normalize(from_light @ np.linalg.inv(light.matrix[:3, :3]).T)
    cos_half = np.cos(light.spot_size / 2.0)
    with np.errstate(divide="ignore"):
        spot_smooth = 1.0 / ((1.0 - cos_half) * light.spot_blend) if light.spot_blend > 0 else np.inf
    with np.errstate(invalid="ignore", over="ignore"):
        return smoothstep((-local[:, 2] - cos_half) * spot_smooth)


def sample(light, P: NDArray, rand: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """One sample on ``light`` for each point ``P`` (N, 3) from uniform ``rand`` (N, 2).

    Returns
    -------
    L : (N, 3) float64
        Unit directions from the points to the sample.
    distance : (N,) float64
        Distance to the sample (``inf`` for a sun).
    factor : (N,) float64
        Emitted radiance over the sample's pdf (solid angle), over π and over
        the light's ``colour · energy``; 0 where the sample sends nothing here.
    """
    if light.kind == "sun":
        return _sun(light, P, rand)
    if light.kind == "area":
        return _area(light, P, rand)
    return _point(light, P, rand)


def _sun(light, P, rand):
    towards = normalize(light.matrix[:3, 2])
    half = getattr(light, "angle", 0.0) / 2.0
    n = len(P)
    if half <= 0:
        return np.broadcast_to(towards, P.shape), np.full(n, np.inf), np.full(n, 1.0 / np.pi)
    one_minus_cos = 1.0 - np.cos(half)
    L = uniform_cone(np.broadcast_to(towards, P.shape), one_minus_cos, rand)
    # S / (π sin²) over the cone's pdf 1 / (2π (1 − cos)), over π
    factor = 2.0 * one_minus_cos / (np.pi * np.sin(half) ** 2)
    return L, np.full(n, np.inf), np.full(n, factor)


def _point(light, P, rand):
    """Point and spot lights: Cycles' oriented disk (soft falloff) or sphere of radius ``size``."""
    centre = light.matrix[:3, 3]
    r = float(light.size)
    away = P - centre
    d = np.sqrt(dot(away, away))
    lightN = normalize(away)
    if r <= 0:
        with np.errstate(divide="ignore"):
            factor = 1.0 / (4.0 * np.pi**2 * d**2)
        L, t = -lightN, d
    elif getattr(light, "soft_falloff", True):
        # A disk of radius r facing the point: radiance P/(4π² r²), pdf t² / (π r² cos_l)
        x, y = uniform_disk(rand)
        T, B = frame(lightN)
        X = centre + r * (T * x[:, None] + B * y[:, None])
        to = X - P
        t = np.sqrt(dot(to, to))
        L = normalize(to)
        cos_l = np.maximum(-dot(L, lightN), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            factor = cos_l / (4.0 * np.pi**2 * t**2)
    else:
        L, t, factor = _sphere(centre, r, P, d, lightN, rand)
    if light.kind == "spot":
        factor = factor * spot_attenuation(light, -L)
    factor = np.where(np.isfinite(factor), factor, 0.0)
    return L, t, factor


def _sphere(centre, r, P, d, lightN, rand):
    """A sphere light seen from outside: its visible cap sampled uniformly in solid angle."""
    inside = d <= r
    sin_sq = np.minimum((r / np.where(inside, 1.0, d)) ** 2, 1.0)
    one_minus_cos = np.where(sin_sq < 1e-4, sin_sq / 2 + sin_sq**2 / 8, 1.0 - np.sqrt(1.0 - sin_sq))
    cos_t = 1.0 - rand[:, 0] * one_minus_cos
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t**2))
    phi = 2 * np.pi * rand[:, 1]
    T, B = frame(-lightN)
    L = T * (sin_t * np.cos(phi))[:, None] + B * (sin_t * np.sin(phi))[:, None] - lightN * cos_t[:, None]
    # Law of cosines: the nearer intersection with the sphere
    t = d * cos_t - np.sqrt(np.maximum(r * r - d * d + (d * cos_t) ** 2, 0.0))
    factor = np.where(inside, 0.0, one_minus_cos / (2.0 * np.pi**2 * r * r))
    return L, t, factor


def area_extent(light) -> tuple[NDArray, NDArray, float, bool]:
    """``(edge_u, edge_v, area, ellipse)``: the area light's full edge vectors (3,) in
    world space (size times the object's scale), its area and whether it is round."""
    shape = str(light.shape).upper()
    size_v = light.size if shape in ("SQUARE", "DISK") else light.size_y
    edge_u = light.matrix[:3, 0] * light.size
    edge_v = light.matrix[:3, 1] * size_v
    ellipse = shape in ("DISK", "ELLIPSE")
    area = float(np.linalg.norm(edge_u) * np.linalg.norm(edge_v)) * (np.pi / 4 if ellipse else 1.0)
    return edge_u, edge_v, area, ellipse


def _area(light, P, rand):
    """Area light: a point uniform on its rectangle or ellipse; radiance P / (A π) on its −Z side."""
    edge_u, edge_v, area, ellipse = area_extent(light)
    front = -normalize(light.matrix[:3, 2])
    if ellipse:
        x, y = uniform_disk(rand)
        x, y = x / 2, y / 2
    else:
        x, y = rand[:, 0] - 0.5, rand[:, 1] - 0.5
    X = light.matrix[:3, 3] + x[:, None] * edge_u + y[:, None] * edge_v
    to = X - P
    t = np.sqrt(dot(to, to))
    L = normalize(to)
    cos_l = np.maximum(-dot(L, front), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        # P/(A π) over the pdf t² / (A cos_l), over π
        factor = np.where(area > 0, cos_l / (np.pi**2 * t**2), 0.0)
    return L, t, np.where(np.isfinite(factor), factor, 0.0)


class LightSampler:
    """The two uniform numbers each shaded point's light samples use.

    Parameters
    ----------
    rng : numpy Generator
        Seeded source of the numbers.
    corners : (N, 2) float64, optional
        Per primary ray, the corner of its stratum of [0, 1)², strata being
        ``cell`` wide (a pixel's samples take different strata, so its soft
        shadows converge faster); None: plain uniform numbers.
    cell : float
        The strata's width.
    """

    def __init__(self, rng: np.random.Generator, corners: NDArray | None = None, cell: float = 1.0):
        self.rng, self.corners, self.cell = rng, corners, float(cell)

    def uniform(self, pixel: NDArray) -> NDArray:
        """(len(pixel), 2) numbers in [0, 1) for points of the primary rays ``pixel``."""
        u = self.rng.random((len(pixel), 2))
        if self.corners is None:
            return u
        return self.corners[pixel] + u * self.cell


def strata(samples: int, count: int, rng: np.random.Generator) -> tuple[NDArray, float]:
    """``(corners, cell)``: for each of ``count`` pixels (rows) and each of its
    ``samples`` samples (columns) the corner of a stratum of a ``side × side``
    grid (``side = ceil(√samples)``), each pixel's samples in a random order of
    distinct strata. ``corners`` is ``(count, samples, 2)``."""
    side = int(np.ceil(np.sqrt(samples)))
    order = rng.permuted(np.tile(np.arange(side * side), (count, 1)), axis=1)[:, :samples]
    corners = np.stack((order % side, order // side), axis=-1) / side
    return corners, 1.0 / side


# -- lights hit by rays (camera and BSDF samples) -------------------------------------------


#: Blender's ray visibility of a light (Object > Visibility > Ray Visibility) by the ray types of :mod:`rtcore.path`
RAY_TYPES = ("camera", "diffuse", "glossy", "transmission")


def visible_to(light, ray_type: str) -> bool:
    """Whether ``light`` is seen by (and lights through) rays of ``ray_type`` (:data:`RAY_TYPES`)."""
    return bool(getattr(light, f"visible_{ray_type}", True))


def hittable(light) -> bool:
    """Whether rays can hit ``light``: an area light, a point or spot of some radius, a sun of some angle."""
    if light.kind == "area":
        return area_extent(light)[2] > 0
    if light.kind == "sun":
        return getattr(light, "angle", 0.0) > 0
    return float(light.size) > 0


def intersect(light, O: NDArray, D: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Where rays ``O + t·D`` (N, 3 each, ``D`` unit) meet a :func:`hittable` ``light``, as Cycles draws it.

    Returns
    -------
    t : (N,) float64
        Distance to the light (``inf`` for a sun, and where the ray misses).
    radiance : (N,) float64
        The radiance the ray sees, over the light's ``colour · energy`` (0 where it misses,
        from an area light's back, or outside a spot's cone); the same radiance
        :func:`sample` estimates.
    pdf : (N,) float64
        The density, per unit solid angle, with which :func:`sample` draws ``D`` from ``O``
        (0 where it never does), for multiple importance sampling.
    """
    n = len(O)
    t, radiance, pdf = np.full(n, np.inf), np.zeros(n), np.zeros(n)
    if light.kind == "sun":
        half = getattr(light, "angle", 0.0) / 2.0
        inside = dot(D, np.broadcast_to(normalize(light.matrix[:3, 2]), D.shape)) >= np.cos(half)
        radiance[inside] = 1.0 / (np.pi * np.sin(half) ** 2)
        pdf[inside] = 1.0 / (2.0 * np.pi * (1.0 - np.cos(half)))
        return t, radiance, pdf
    if light.kind == "area":
        found = _area_hit(light, O, D)
    elif getattr(light, "soft_falloff", True):
        found = _disk_hit(light, O, D)
    else:
        found = _sphere_hit(light, O, D)
    rows, t_hit, rad, p = found
    if light.kind == "spot":
        rad = rad * spot_attenuation(light, -D[rows])
    t[rows], radiance[rows], pdf[rows] = t_hit, rad, p
    return t, radiance, pdf


def _area_hit(light, O, D):
    """Rays meeting the front (−Z) of an area light's rectangle or ellipse: radiance 1 / (A π), pdf t² / (A cos)."""
    edge_u, edge_v, area, ellipse = area_extent(light)
    front = -normalize(light.matrix[:3, 2])
    cos_l = -(D @ front)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((light.matrix[:3, 3] - O) @ front) / -cos_l
    X = O + D * np.where(np.isfinite(t), t, 0.0)[:, None] - light.matrix[:3, 3]
    u, v = X @ edge_u / (edge_u @ edge_u), X @ edge_v / (edge_v @ edge_v)
    inside = u * u + v * v <= 0.25 if ellipse else (np.abs(u) <= 0.5) & (np.abs(v) <= 0.5)
    rows = np.flatnonzero((cos_l > 0) & (t > 0) & inside)
    return rows, t[rows], np.full(len(rows), 1.0 / (area * np.pi)), t[rows] ** 2 / (area * cos_l[rows])


def _disk_hit(light, O, D):
    """Rays meeting a point light's disk of radius r facing the ray's origin (Soft Falloff):
    radiance 1 / (4π² r²), pdf t² / (π r² cos)."""
    r = float(light.size)
    toward = normalize(O - light.matrix[:3, 3])
    cos_l = -dot(D, toward)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = dot(light.matrix[:3, 3] - O, toward) / -cos_l
    X = O + D * np.where(np.isfinite(t), t, 0.0)[:, None] - light.matrix[:3, 3]
    rows = np.flatnonzero((cos_l > 0) & (t > 0) & (dot(X, X) <= r * r))
    return rows, t[rows], np.full(len(rows), 1.0 / (4.0 * np.pi**2 * r * r)), t[rows] ** 2 / (np.pi * r * r * cos_l[rows])


def _sphere_hit(light, O, D):
    """Rays meeting a point light's sphere (no Soft Falloff): radiance 1 / (4π² r²), pdf 1 / (2π (1 − cos))
    of its visible cap (0 from inside, where :func:`sample` sends nothing)."""
    r = float(light.size)
    away = O - light.matrix[:3, 3]
    b, c = dot(away, D), dot(away, away) - r * r
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    t = np.where(c > 0, -b - root, -b + root)
    rows = np.flatnonzero((disc >= 0) & (t > 0))
    d_sq = dot(away, away)[rows]
    sin_sq = np.minimum(r * r / np.maximum(d_sq, 1e-300), 1.0)
    one_minus_cos = np.where(sin_sq < 1e-4, sin_sq / 2 + sin_sq**2 / 8, 1.0 - np.sqrt(1.0 - sin_sq))
    with np.errstate(divide="ignore"):
        pdf = np.where(c[rows] > 0, 1.0 / (2.0 * np.pi * one_minus_cos), 0.0)
    return rows, t[rows], np.full(len(rows), 1.0 / (4.0 * np.pi**2 * r * r)), pdf
