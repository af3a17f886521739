"""The Sky Texture's analytic models as Cycles computes them: Preetham and Hosek–Wilkie.

Preetham (``PREETHAM``, :class:`PreethamSky`) and Hosek–Wilkie (``HOSEK_WILKIE``,
:class:`HosekWilkieSky`), as Cycles computes them
(``scene/shader_nodes.cpp``: ``sky_texture_precompute_preetham``/``_hosek`` on the host,
``kernel/svm/sky.h``: ``sky_radiance_preetham``/``_hosek`` per direction). Blender 4.2 to 5.x
offer both (Blender 5.0 removed them in its alpha and put them back before release).

Both read a direction ``D`` by its zenith angle ``θ`` (clamped to ``π/2 − 0.001``: below the
horizon the sky is the horizon's) and its angle ``γ`` to the sun, and give CIE XYZ, turned into
Rec.709 linear by :func:`rtcore.world.sky.xyz_to_rgb` (negative components clamped).

Hosek–Wilkie ("An Analytic Model for Full Spectral Sky-Dome Radiance", SIGGRAPH 2012, XYZ
dataset of their sample implementation 1.4a: :mod:`rtcore.world.hosek_dataset`): per channel
nine parameters ``A..I`` and a radiance, each a quintic Bézier in ``(elevation/(π/2))^⅓`` of the
sun's elevation (clamped at the horizon), interpolated linearly in the turbidity (clamped to
[1, 10]) and the ground albedo; the radiance of a direction is

    ``(1 + A·e^(B/(cos θ + 0.01))) · (C + D·e^(E·γ) + F·cos²γ + G·(1 + cos²γ)/(1 + I² − 2I·cos γ)^1.5 + H·√cos θ)``

times the channel's radiance, and the XYZ is scaled by ``2π/683`` (Cycles' strength). Cycles
draws no sun disc with either model.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np
from numpy.typing import NDArray

from .sky import xyz_to_rgb

#: Cycles' scale of the Hosek–Wilkie XYZ (``sky_radiance_hosek``)
HOSEK_SCALE = 2.0 * np.pi / 683.0


def _unit_direction(sun_direction, what: str) -> NDArray:
    d = np.asarray(sun_direction, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
        raise ValueError(f"{what}: sun direction {tuple(d)}: expected a non-zero vector")
    return d / np.linalg.norm(d)


def _view(rays, vector_input, sun: NDArray) -> tuple[NDArray, NDArray]:
    """``(θ clamped to π/2 − 0.001, γ)`` (N,) of the node's vector (the rays' directions) and a sun."""
    from .nodes import vector

    D = vector(vector_input, rays)
    D = D / np.maximum(np.linalg.norm(D, axis=1, keepdims=True), 1e-300)
    gamma = np.arccos(np.clip(D @ sun, -1.0, 1.0))
    theta = np.minimum(np.arccos(np.clip(D[:, 2], -1.0, 1.0)), np.pi / 2 - 0.001)
    return theta, gamma


# -- Preetham ---------------------------------------------------------------------------------


def perez(lam: NDArray, theta: NDArray, gamma: NDArray) -> NDArray:
    """Perez et al.'s sky luminance distribution ``(1 + A e^(B/cos θ))(1 + C e^(D γ) + E cos² γ)``
    of a view's zenith angle ``theta`` and angle ``gamma`` to the sun; ``lam`` the five (A..E)."""
    A, B, C, D, E = lam
    return (1.0 + A * np.exp(B / np.cos(theta))) * (1.0 + C * np.exp(D * gamma) + E * np.cos(gamma) ** 2)


def preetham_coefficients(theta_sun: float, turbidity: float) -> tuple[NDArray, NDArray]:
    """``(zenith (3,) of Y, x, y; perez (3, 5) of Y, x, y)``: Preetham, Shirley and Smits' "A
    Practical Analytic Model for Daylight" (1999) zenith values and distribution coefficients
    for a sun ``theta_sun`` from the zenith and a ``turbidity``, with Cycles' 0.06 scale of the
    luminance and each normalised by its distribution at the zenith (``sky_texture_precompute_preetham``)."""
    T, t = float(turbidity), float(theta_sun)
    chi = (4.0 / 9.0 - T / 120.0) * (np.pi - 2.0 * t)
    Y = ((4.0453 * T - 4.9710) * np.tan(chi) - 0.2155 * T + 2.4192) * 0.06
    powers = np.array([t**3, t**2, t, 1.0])
    x = powers @ (np.array([0.00166, -0.00375, 0.00209, 0.0]) * T * T
                  + np.array([-0.02903, 0.06377, -0.03202, 0.00394]) * T + np.array([0.11693, -0.21196, 0.06052, 0.25886]))
    y = powers @ (np.array([0.00275, -0.00610, 0.00317, 0.0]) * T * T
                  + np.array([-0.04214, 0.08970, -0.04153, 0.00516]) * T + np.array([0.15346, -0.26756, 0.06670, 0.26688]))
    lam = np.array([[0.1787, -1.4630, -0.3554, 0.4275, -0.0227, 5.3251, 0.1206, -2.5771, -0.0670, 0.3703],
                    [-0.0193, -0.2592, -0.0665, 0.0008, -0.0004, 0.2125, -0.0641, -0.8989, -0.0033, 0.0452],
                    [-0.0167, -0.2608, -0.0950, 0.0092, -0.0079, 0.2102, -0.0441, -1.6537, -0.0109, 0.0529]])
    lam = lam[:, 0::2] * T + lam[:, 1::2]
    zenith = np.array([Y, x, y]) / np.array([perez(row, 0.0, t) for row in lam])
    return zenith, lam


@dataclass
class PreethamSky:
    """Cycles' Sky Texture node, Preetham model: the sky of a sun along ``sun_direction`` through
    air of ``turbidity``, per view direction the xyY of :func:`perez` times the zenith values (the
    view clamped to 0.001 rad above the horizon), to Rec.709 linear (``sky_radiance_preetham``)."""

    sun_direction: object = (0.0, 0.0, 1.0)
    turbidity: float = 2.2
    vector: object = None
    OUTPUT_KINDS = {"Color": "color"}

    def __post_init__(self):
        d = _unit_direction(self.sun_direction, "preetham sky")
        if not np.isfinite(float(self.turbidity)):
            raise ValueError(f"preetham sky: turbidity {self.turbidity!r}: expected a number")
        self.sun_direction = tuple(d.tolist())

    def evaluate(self, rays, output: str = "Color") -> NDArray:
        """(N, 3) Rec.709 linear radiance along the node's vector (the rays' directions)."""
        sun = np.asarray(self.sun_direction)
        zenith, lam = preetham_coefficients(np.arccos(np.clip(sun[2], -1, 1)), self.turbidity)
        theta, gamma = _view(rays, self.vector, sun)
        Y, x, y = (zenith[k] * perez(lam[k], theta, gamma) for k in range(3))
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(y != 0, Y / np.where(y != 0, y, 1.0), 0.0)
        xyz = np.stack((x * scale, Y, (1.0 - x - y) * scale), axis=1)
        return xyz_to_rgb(xyz)


# -- Hosek–Wilkie -----------------------------------------------------------------------------

_DATASET = None


def hosek_dataset() -> dict:
    """The XYZ dataset (:func:`rtcore.world.hosek_dataset.load`), read once."""
    global _DATASET
    if _DATASET is None:
        from .hosek_dataset import load

        _DATASET = load()
    return _DATASET


def hosek_sun(sun_direction) -> NDArray:
    """(3,) the unit sun direction Cycles computes the Hosek–Wilkie sky with: ``sun_direction``
    normalised, its zenith angle clamped to [0, π/2] (a sun below the horizon sits on it)."""
    d = _unit_direction(sun_direction, "hosek-wilkie sky")
    theta, phi = np.clip(np.arccos(np.clip(d[2], -1.0, 1.0)), 0.0, np.pi / 2), np.arctan2(d[0], d[1])
    return np.array([np.sin(theta) * np.sin(phi), np.sin(theta) * np.cos(phi), np.cos(theta)])


def hosek_configuration(turbidity: float, albedo: float, elevation: float) -> tuple[NDArray, NDArray]:
    """``(configuration (3, 9), radiance (3,))`` of the X, Y, Z channels for a sun ``elevation``
    radians above the horizon (≥ 0), a ``turbidity`` (clamped to [1, 10]) and a ground ``albedo``
    (``ArHosekSkyModel_CookConfiguration`` and ``_CookRadianceConfiguration``): each the quintic
    Bézier of its six control points at ``(elevation/(π/2))^⅓``, blended linearly between the
    albedos 0 and 1 and between the two turbidities about ``turbidity``."""
    data = hosek_dataset()
    T = float(np.clip(turbidity, 1.0, 10.0))
    t = int(T)
    rem = T - t
    s = (max(float(elevation), 0.0) / (np.pi / 2)) ** (1.0 / 3.0)
    k = np.arange(6)
    bezier = np.array([comb(5, int(i)) for i in k]) * s**k * (1.0 - s) ** (5 - k)   # (6,)
    a = float(albedo)
    weights = {(0, t - 1): (1 - a) * (1 - rem), (1, t - 1): a * (1 - rem)}
    if t < 10:
        weights.update({(0, t): (1 - a) * rem, (1, t): a * rem})
    config = sum(w * np.einsum("k,ckp->cp", bezier, data["config"][:, i, j]) for (i, j), w in weights.items())
    radiance = sum(w * (data["radiance"][:, i, j] @ bezier) for (i, j), w in weights.items())
    return config, radiance


def hosek_radiance(config: NDArray, theta: NDArray, gamma: NDArray) -> NDArray:
    """(N,) one channel's distribution (``sky_radiance_internal``) of the nine parameters
    ``config`` at zenith angles ``theta`` and angles to the sun ``gamma`` (N,)."""
    A, B, C, D, E, F, G, H, I = config
    cos_gamma, cos_theta = np.cos(gamma), np.cos(theta)
    mie = (1.0 + cos_gamma**2) / (1.0 + I * I - 2.0 * I * cos_gamma) ** 1.5
    return (1.0 + A * np.exp(B / (cos_theta + 0.01))) * (
        C + D * np.exp(E * gamma) + F * cos_gamma**2 + G * mie + H * np.sqrt(cos_theta))


@dataclass
class HosekWilkieSky:
    """Cycles' Sky Texture node, Hosek–Wilkie model: the sky of a sun along ``sun_direction``
    (clamped to the horizon) through air of ``turbidity`` over ground of ``ground_albedo``
    (``sky_radiance_hosek``)."""

    sun_direction: object = (0.0, 0.0, 1.0)
    turbidity: float = 2.2
    ground_albedo: float = 0.3
    vector: object = None
    OUTPUT_KINDS = {"Color": "color"}

    def __post_init__(self):
        self.sun_direction = tuple(_unit_direction(self.sun_direction, "hosek-wilkie sky").tolist())
        for name in ("turbidity", "ground_albedo"):
            if not np.isfinite(float(getattr(self, name))):
                raise ValueError(f"hosek-wilkie sky: {name} {getattr(self, name)!r}: expected a number")
        self._config = None

    def configuration(self) -> tuple[NDArray, NDArray]:
        """:func:`hosek_configuration` of the node (computed once)."""
        if self._config is None:
            sun = hosek_sun(self.sun_direction)
            self._config = hosek_configuration(self.turbidity, self.ground_albedo, np.pi / 2 - np.arccos(sun[2]))
        return self._config

    def evaluate(self, rays, output: str = "Color") -> NDArray:
        """(N, 3) Rec.709 linear radiance along the node's vector (the rays' directions)."""
        config, radiance = self.configuration()
        theta, gamma = _view(rays, self.vector, hosek_sun(self.sun_direction))
        xyz = np.stack([hosek_radiance(config[c], theta, gamma) * radiance[c] for c in range(3)], axis=1)
        return xyz_to_rgb(xyz) * HOSEK_SCALE
