"""The Sky Texture's table models as Cycles computes them: Nishita, Single and Multiple Scattering.

Blender 4.x's ``NISHITA``, Blender 5's ``SINGLE_SCATTERING`` (the same atmosphere) and
``MULTIPLE_SCATTERING`` (:mod:`rtcore.world.sky_multiple`); the analytic Preetham and Hosek–Wilkie models are in
:mod:`rtcore.world.sky_analytic`.

Blender precomputes the sky into a table of CIE XYZ (``third_party/sky``): for each column a
longitude ``2π·x/W − π`` about the sun, for each row a latitude, more rows toward the horizon;
single scattering of sunlight by air (Rayleigh), dust (Mie, g = 0.76) and ozone (absorption) along
the view ray from a camera ``altitude`` metres above an Earth of radius 6360 km under an
atmosphere 60 km deep: 32 midpoint steps along the view ray, the optical depth towards the sun by
8-point Gauss–Laguerre quadrature, 21 wavelengths from 380 to 780 nm weighted by the CIE 1931
colour-matching functions. :func:`precompute_texture` is that computation in NumPy; the
constants are the published ones the model uses (the solar irradiance, the Rayleigh and ozone
cross-sections per wavelength, the CIE tables at 20 nm).

Cycles then looks the table up bilinearly (``kernel/svm/sky.h``, ``sky_radiance_nishita``) at
``x = fract((−φ − π/2 + rotation)/2π)``:

- Blender 4 (512 × 128, row 0 the horizon, latitude ``(π/2 + π/4H)(y/H)²``): above the horizon
  at ``y = √(elevation / (π/2))``; below it the horizon's row faded by ``(1 + 2.5 z)³`` to black at
  ``z = −0.4``; inside the sun's disc (when ``sun_disc``) the sun's own XYZ between its bottom and
  top edge times ``sun_intensity`` and the limb darkening ``1 − 0.6·(1 − √(1 − (angle/half)²))``
  in place of the sky.
- Blender 5 (512 × 256, both scatterings): the table holds the ground too (single scattering:
  the horizon's row faded in the table; multiple: the air between the camera and the ground),
  read at ``y = ½ + ½·sign(e)·√(|e|/(π/2))``; the disc is added to the sky wherever it is above
  the Earth's edge (``SKY_earth_intersection_angle``).

XYZ becomes Rec.709 linear by :data:`XYZ_TO_REC709`, negative components clamped to 0.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..textures import ImageTexture

#: (width, height) of the table Cycles precomputes the Nishita sky into (Blender 4.x; Blender 5's
#: Single Scattering: :data:`TEXTURE_SIZE_5`, the lower half for below the horizon)
TEXTURE_SIZE = (512, 128)
TEXTURE_SIZE_5 = (512, 256)
#: The two ways Cycles lays out and reads the table: Blender 4.x's Nishita, Blender 5's Single Scattering
LAYOUTS = ("BLENDER4", "BLENDER5")

#: The atmosphere: Rayleigh and Mie scale heights, Mie scattering coefficient and anisotropy (m, 1/m)
RAYLEIGH_SCALE, MIE_SCALE, MIE_COEFF, MIE_G = 8e3, 1.2e3, 2e-5, 0.76
EARTH_RADIUS, ATMOSPHERE_RADIUS = 6360e3, 6420e3
#: Midpoint steps along a view ray
STEPS = 32

#: Wavelengths 380, 400, ..., 780 nm: the sun's irradiance above the atmosphere (W m⁻² nm⁻¹)
IRRADIANCE = np.array([
    1.45756829855592995315, 1.56596305559738380175, 1.65148449067670455293, 1.71496242737209314555,
    1.75797983805020541226, 1.78256407885924539336, 1.79095108475838560302, 1.78541550133410664714,
    1.76815554864306845317, 1.74122069647250410362, 1.70647127164943679389, 1.66556087452739887134,
    1.61993437242451854274, 1.57083597368892080581, 1.51932335059305478886, 1.46628494965214395407,
    1.41245852740172450623, 1.35844961970384092709, 1.30474913844739281998, 1.25174963272610817455,
    1.19975998755420620867])
#: Rayleigh scattering coefficient at sea level (1/m)
RAYLEIGH_COEFF = np.array([
    5.424820087636473e-05, 4.418549866505454e-05, 3.635151910165377e-05, 3.017929012024763e-05,
    2.526320226989157e-05, 2.130859310621843e-05, 1.809838025320633e-05, 1.547057129129042e-05,
    1.330284977336850e-05, 1.150184784075764e-05, 9.99557429990163e-06, 8.72799973630707e-06,
    7.65513700977967e-06, 6.74217203751443e-06, 5.96134125832052e-06, 5.29034598065810e-06,
    4.71115687557433e-06, 4.20910481110487e-06, 3.77218381260133e-06, 3.39051255477280e-06,
    3.05591531679811e-06])
#: Ozone absorption coefficient at its densest (1/m)
OZONE_COEFF = np.array([
    3.25126849861e-09, 5.85395365047e-09, 1.977191155085e-08, 7.309568762914e-08, 2.0084561514287e-07,
    4.0383958096161e-07, 6.3551335912363e-07, 9.6707041180970e-07, 1.54797400424410e-06,
    2.09038647223331e-06, 2.46128056164565e-06, 2.73551299461512e-06, 2.15125863128643e-06,
    1.59051840791988e-06, 1.12356197979857e-06, 7.3527551487574e-07, 4.6450130357806e-07,
    3.3096079921048e-07, 2.2512612292678e-07, 1.4879129266490e-07, 1.6828623364192e-07])
#: CIE 1931 colour-matching functions x̄, ȳ, z̄ at the same wavelengths
CMF_XYZ = np.array([
    [0.00136800000, 0.00003900000, 0.00645000100], [0.01431000000, 0.00039600000, 0.06785001000],
    [0.13438000000, 0.00400000000, 0.64560000000], [0.34828000000, 0.02300000000, 1.74706000000],
    [0.29080000000, 0.06000000000, 1.66920000000], [0.09564000000, 0.13902000000, 0.81295010000],
    [0.00490000000, 0.32300000000, 0.27200000000], [0.06327000000, 0.71000000000, 0.07824999000],
    [0.29040000000, 0.95400000000, 0.02030000000], [0.59450000000, 0.99500000000, 0.00390000000],
    [0.91630000000, 0.87000000000, 0.00165000100], [1.06220000000, 0.63100000000, 0.00080000000],
    [0.85444990000, 0.38100000000, 0.00019000000], [0.44790000000, 0.17500000000, 0.00002000000],
    [0.16490000000, 0.06100000000, 0.00000000000], [0.04677000000, 0.01700000000, 0.00000000000],
    [0.01135916000, 0.00410200000, 0.00000000000], [0.00289932700, 0.00104700000, 0.00000000000],
    [0.00069007860, 0.00024920000, 0.00000000000], [0.00016615050, 0.00006000000, 0.00000000000],
    [0.00004150994, 0.00001499000, 0.00000000000]])
STEP_LAMBDA = 20.0

#: 8-point Gauss–Laguerre nodes and weights (exp(x) folded in) over a ray scaled to end at x = 25
QUADRATURE_NODES = np.array([0.006811185292, 0.03614807107, 0.09004346519, 0.1706680068, 0.2818362161,
                             0.4303406404, 0.6296271457, 0.9145252695])
QUADRATURE_WEIGHTS = np.array([0.01750893642, 0.04135477391, 0.06678839063, 0.09507698807, 0.1283416365,
                               0.1707430204, 0.2327233347, 0.3562490486])

#: CIE XYZ (D65) to Rec.709 linear, Blender's scene-linear space
XYZ_TO_REC709 = np.array([[3.2404542, -1.5371385, -0.4985314],
                          [-0.9692660, 1.8760108, 0.0415560],
                          [0.0556434, -0.2040259, 1.0572252]])


def geographical(lat: NDArray, lon: NDArray) -> NDArray:
    """(..., 3) the unit direction of latitude ``lat`` and longitude ``lon`` (the sky's own frame)."""
    return np.stack((np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)), axis=-1)


def _densities(height: NDArray) -> NDArray:
    """(..., 3) air, dust and ozone densities relative to their peaks at ``height`` metres."""
    return np.stack((np.exp(-height / RAYLEIGH_SCALE), np.exp(-height / MIE_SCALE),
                     np.maximum(0.0, 1.0 - np.abs(height - 25000.0) / 15000.0)), axis=-1)


def _atmosphere_distance(P: NDArray, D: NDArray) -> NDArray:
    """(...,) the distance from points ``P`` inside the atmosphere along unit ``D`` to its top."""
    b = 2.0 * np.sum(D * P, axis=-1)
    c = np.sum(P * P, axis=-1) - ATMOSPHERE_RADIUS**2
    return 0.5 * (-b + np.sqrt(b * b - 4.0 * c))


def _optical_depth(P: NDArray, D: NDArray) -> NDArray:
    """(..., 3) air, dust and ozone optical depth (density × metres) from ``P`` along ``D`` to space."""
    length = _atmosphere_distance(P, D)
    samples = P[..., None, :] + QUADRATURE_NODES[:, None] * (length[..., None] * D)[..., None, :]
    height = np.linalg.norm(samples, axis=-1) - EARTH_RADIUS
    return np.einsum("...qc,q->...c", _densities(height), QUADRATURE_WEIGHTS) * length[..., None]


def _phases(mu: NDArray) -> tuple[NDArray, NDArray]:
    """Rayleigh and Mie (Cornette–Shanks) phase functions of the cosine ``mu`` between view and sun."""
    g2 = MIE_G * MIE_G
    rayleigh = 3.0 / (16.0 * np.pi) * (1.0 + mu * mu)
    mie = 3.0 * (1.0 - g2) * (1.0 + mu * mu) / (8.0 * np.pi * (2.0 + g2) * (1.0 + g2 - 2.0 * MIE_G * mu) ** 1.5)
    return rayleigh, mie


def single_scattering(D: NDArray, sun: NDArray, altitude: float, density: tuple) -> NDArray:
    """(N, 21) the spectral radiance single-scattered towards a camera at ``altitude`` along unit
    view directions ``D`` (N, 3) from a sun along ``sun`` (3,); ``density`` the air, dust and
    ozone scales."""
    scale = np.asarray(density, dtype=np.float64)
    origin = np.array([0.0, 0.0, EARTH_RADIUS + altitude])
    segment_length = _atmosphere_distance(origin, D) / STEPS
    # The midpoints of the steps along each view ray, their densities and the optical depth so far
    t = (np.arange(STEPS) + 0.5)[None, :] * segment_length[:, None]
    P = origin + t[..., None] * D[:, None, :]
    density = scale * _densities(np.linalg.norm(P, axis=-1) - EARTH_RADIUS)      # (N, S, 3)
    depth_view = np.cumsum(density, axis=1) * segment_length[:, None, None]
    # Sunlight reaching each midpoint (none where the Earth is in the way)
    b = 2.0 * (P @ sun)
    blocked = (sun[2] < 0) & (b * b - 4.0 * (np.sum(P * P, axis=-1) - EARTH_RADIUS**2) >= 0)
    depth_sun = scale * _optical_depth(P, np.broadcast_to(sun, P.shape))
    total = depth_view + depth_sun
    extinction = np.stack((RAYLEIGH_COEFF, np.full(21, 1.11 * MIE_COEFF), OZONE_COEFF), axis=1)  # (21, 3)
    attenuation = np.exp(-(total @ extinction.T))                                   # (N, S, 21)
    rayleigh, mie = _phases(D @ sun)
    scattering = (density[..., 0:1] * rayleigh[:, None, None] * RAYLEIGH_COEFF
                  + density[..., 1:2] * mie[:, None, None] * MIE_COEFF)             # (N, S, 21)
    lit = np.where(blocked, 0.0, 1.0)[..., None]
    return np.sum(attenuation * scattering * lit, axis=1) * IRRADIANCE * segment_length[:, None]


def spectrum_to_xyz(spectrum: NDArray) -> NDArray:
    """(N, 3) CIE XYZ of spectra (N, 21)."""
    return spectrum @ CMF_XYZ * STEP_LAMBDA


def precompute_texture(sun_elevation: float, altitude: float, density: tuple,
                       size: tuple[int, int] = TEXTURE_SIZE, layout: str = "BLENDER4") -> NDArray:
    """(H, W, 3) the sky's XYZ table (the sun at column W/2), as Blender fills it (each half
    mirrors the other): Blender 4's ``SKY_nishita_skymodel_precompute_texture`` (row 0 the
    horizon, latitude ``(π/2 + π/4H)(y/H)²``) or Blender 5's
    ``SKY_single_scattering_precompute_texture`` (rows from the middle up at ``π/2 (y/(H/2) − 1)²``;
    below them the middle row, the horizon's, times ``(1 − 2.5 sin φ)³`` of the row's own
    latitude ``φ``, 0 from ``sin φ = 0.4``: Blender 5.0's fix #146630, the ground's fade in the table)."""
    W, H = size
    if layout == "BLENDER5":
        half = H // 2
        latitude = np.pi / 2 * (np.arange(H) / half - 1.0) ** 2
        table = np.zeros((H, W, 3))
        table[half:] = _rows(latitude[half:], W, sun_elevation, altitude, density)
        z = np.sin(latitude[:half])
        fade = np.where(z < 0.4, (1.0 - 2.5 * z) ** 3, 0.0)
        table[:half] = table[half] * fade[:, None, None]
        return table
    return _rows((np.pi / 2 + np.pi / (4 * H)) * (np.arange(H) / H) ** 2, W, sun_elevation, altitude, density)


def _rows(latitude: NDArray, W: int, sun_elevation: float, altitude: float, density: tuple) -> NDArray:
    """(len(latitude), W, 3) XYZ of the table's rows at ``latitude``: columns at longitudes
    ``2π·x/W − π`` about the sun, the right half the left one mirrored."""
    half = W // 2
    longitude = 2.0 * np.pi / W * np.arange(half) - np.pi
    D = geographical(*np.meshgrid(latitude, longitude, indexing="ij")).reshape(-1, 3)
    sun = geographical(np.array(sun_elevation), np.array(0.0))
    xyz = np.concatenate([spectrum_to_xyz(single_scattering(D[k:k + 4096], sun, altitude, density))
                          for k in range(0, len(D), 4096)]).reshape(len(latitude), half, 3)
    return np.concatenate((xyz, xyz[:, ::-1]), axis=1)


def precompute_sun(sun_elevation: float, sun_size: float, altitude: float, density: tuple) -> NDArray:
    """(2, 3) the sun's XYZ radiance at the bottom and the top of its disc (``sun_size`` wide):
    its irradiance through the air and dust (not ozone) over the disc's solid angle."""
    half = sun_size / 2.0
    solid_angle = 2.0 * np.pi * (1.0 - np.cos(half))
    elevations = np.maximum(np.array([sun_elevation - half, sun_elevation + half]), 0.0)
    origin = np.array([0.0, 0.0, EARTH_RADIUS + altitude])
    depth = _optical_depth(np.broadcast_to(origin, (2, 3)), geographical(elevations, np.zeros(2)))
    transmittance = np.exp(-(np.outer(depth[:, 0] * density[0], RAYLEIGH_COEFF)
                             + np.outer(depth[:, 1] * density[1], np.full(21, 1.11 * MIE_COEFF))))
    return spectrum_to_xyz(IRRADIANCE * transmittance / solid_angle)


def xyz_to_rgb(xyz: NDArray) -> NDArray:
    """(N, 3) Rec.709 linear of CIE XYZ (N, 3), negative components clamped to 0."""
    return np.maximum(xyz @ XYZ_TO_REC709.T, 0.0)


def simplified_sun(elevation: float, rotation: float) -> tuple[float, float]:
    """``(elevation in [−π/2, π/2], the kernel's rotation in [0, 2π))`` of a node's sun as Cycles
    patches it so that a daylight cycle can be animated (``SkyTextureNode::simplify_settings``):
    an elevation past the zenith or the nadir is folded back and the sun turned by π; the
    kernel turns the table by ``2π − rotation``."""
    e = math.fmod(float(elevation), 2.0 * math.pi)
    r = float(rotation)
    if abs(e) >= math.pi:
        e -= math.copysign(2.0, e) * math.pi
    if e >= math.pi / 2 or e <= -math.pi / 2:
        e, r = math.copysign(math.pi, e) - e, r + math.pi
    r = math.fmod(r, 2.0 * math.pi)
    return e, 2.0 * math.pi - (r + 2.0 * math.pi if r < 0.0 else r)


@functools.lru_cache(maxsize=8)
def precomputed_pixels(layout: str, scattering: str, sun_elevation: float, altitude: float, density: tuple) -> NDArray:
    """(H, W, 4) float32 RGBA texels (XYZ and 1) of a sky's table, read-only, kept for the last
    few settings as Cycles keeps its sky image while they are unchanged (``SkyLoader::equals``):
    a rendered viewport exports the world again on every update."""
    if scattering == "MULTIPLE":
        from . import sky_multiple

        xyz = sky_multiple.precompute_texture(sun_elevation, altitude, density, TEXTURE_SIZE_5)
    else:
        size = TEXTURE_SIZE_5 if layout == "BLENDER5" else TEXTURE_SIZE
        xyz = precompute_texture(sun_elevation, float(np.clip(altitude, 1.0, 59999.0)), density, size, layout)
    pixels = np.concatenate((xyz, np.ones(xyz.shape[:2] + (1,))), axis=2).astype(np.float32)
    pixels.flags.writeable = False
    return pixels


#: The scattering Blender 5 offers on its table (Blender 4's Nishita is single scattering)
SCATTERINGS = ("SINGLE", "MULTIPLE")
#: The smallest sun Cycles draws (``SkyTextureNode::get_sun_size``, radians)
MIN_SUN_SIZE = 0.0005


@dataclass
class SkyTexture:
    """Cycles' Sky Texture node on a precomputed table: Blender 4's Nishita, Blender 5's Single
    Scattering (the same atmosphere) and Multiple Scattering (:mod:`rtcore.world.sky_multiple`).

    Attributes
    ----------
    sun_elevation, sun_rotation, sun_size : float
        Radians (the elevation and rotation folded as Cycles does, :func:`simplified_sun`; the
        size at least :data:`MIN_SUN_SIZE`).
    sun_intensity : float
        The sun disc's multiplier.
    sun_disc : bool
        Whether the sun's disc is drawn.
    altitude : float
        Metres (clamped to [1, 59999] for single scattering, [1, 99999] for multiple, as Cycles).
    air_density, dust_density, ozone_density : float
        Blender 5's Aerosol is Blender 4's Dust.
    vector : :class:`rtcore.world.nodes.Socket`, optional
        Another node's vector in place of the direction.
    layout : str
        :data:`LAYOUTS`: Blender 4's Nishita (a 512 × 128 table of the sky above the horizon
        read at ``√(elevation/(π/2))``, the ground the horizon faded by ``(1 + 2.5 z)³``, the
        sun's disc replacing the sky) or Blender 5's (a 512 × 256 table of sky and ground read
        at ``½ + ½·sign(e)·√(|e|/(π/2))``, the disc added to the sky down to the Earth's edge).
    scattering : str
        :data:`SCATTERINGS`: MULTIPLE (Blender 5 only) is Blender 5's Multiple Scattering sky.
    """

    sun_elevation: float = np.radians(15.0)
    sun_rotation: float = 0.0
    sun_size: float = np.radians(0.545)
    sun_intensity: float = 1.0
    sun_disc: bool = True
    altitude: float = 0.0
    air_density: float = 1.0
    dust_density: float = 1.0
    ozone_density: float = 1.0
    vector: object = None
    layout: str = "BLENDER4"
    scattering: str = "SINGLE"
    OUTPUT_KINDS = {"Color": "color"}

    def __post_init__(self):
        if self.layout not in LAYOUTS:
            raise ValueError(f"sky texture: layout {self.layout!r}: expected one of {', '.join(LAYOUTS)}")
        if self.scattering not in SCATTERINGS:
            raise ValueError(f"sky texture: scattering {self.scattering!r}: expected one of {', '.join(SCATTERINGS)}")
        if self.scattering == "MULTIPLE" and self.layout != "BLENDER5":
            raise ValueError("sky texture: multiple scattering is Blender 5's: expected layout BLENDER5")
        for name in ("sun_size", "sun_intensity", "altitude", "air_density", "dust_density", "ozone_density"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"sky texture: {name} {value!r}: expected a non-negative number")
        for name in ("sun_elevation", "sun_rotation"):
            if not np.isfinite(float(getattr(self, name))):
                raise ValueError(f"sky texture: {name} {getattr(self, name)!r}: expected a number")
        self._table = None

    @property
    def density(self) -> tuple:
        return (float(self.air_density), float(self.dust_density), float(self.ozone_density))

    @property
    def size(self) -> float:
        """The sun's angular diameter Cycles uses (at least :data:`MIN_SUN_SIZE`)."""
        return max(float(self.sun_size), MIN_SUN_SIZE)

    @property
    def elevation(self) -> float:
        """The sun's elevation Cycles computes with (:func:`simplified_sun`)."""
        return simplified_sun(self.sun_elevation, self.sun_rotation)[0]

    @property
    def kernel_rotation(self) -> float:
        """The rotation Cycles' kernel turns the table by: ``2π − sun_rotation`` (:func:`simplified_sun`)."""
        return simplified_sun(self.sun_elevation, self.sun_rotation)[1]

    def table(self) -> ImageTexture:
        """The precomputed XYZ table as a bilinear, edge-extended texture (computed once for
        the node's settings: :func:`precomputed_pixels`)."""
        if self._table is None:
            e, size = self.elevation, self.size
            pixels = precomputed_pixels(self.layout, self.scattering, e, float(self.altitude), self.density)
            if self.scattering == "MULTIPLE":
                from . import sky_multiple

                self._sun = sky_multiple.precompute_sun(e, size, float(self.altitude), self.density)
            else:
                self._sun = precompute_sun(e, size, float(np.clip(self.altitude, 1.0, 59999.0)), self.density)
            self._table = ImageTexture(pixels, "Linear", "EXTEND", "Linear", "nishita sky")
        return self._table

    def sun_direction(self) -> NDArray:
        """(3,) the unit direction towards the sun's centre."""
        e, r = simplified_sun(self.sun_elevation, self.sun_rotation)
        return np.array([-np.cos(e) * np.sin(r), np.cos(e) * np.cos(r), np.sin(e)])

    def peaks(self) -> NDArray:
        """(K, 3) the directions of the node's small bright spots: its sun when it shows one."""
        return self.sun_direction()[None, :] if self.sun_disc else np.zeros((0, 3))

    def sun_cone(self):
        """``(direction (3,), angular radius)`` of the sun's disc lighting rays see along the
        direction (the node's vector not linked), else None: what the world's sampler draws
        as Cycles' sun guiding does (:class:`rtcore.world.sampling.SunSampler`)."""
        if not self.sun_disc or self.vector is not None:
            return None
        return self.sun_direction(), 0.5 * self.size

    def evaluate(self, rays, output: str = "Color") -> NDArray:
        """(N, 3) Rec.709 linear radiance along the node's vector (the rays' directions)."""
        from .nodes import vector

        D = vector(self.vector, rays)
        D = D / np.maximum(np.linalg.norm(D, axis=1, keepdims=True), 1e-300)
        table = self.table()
        elevation = np.pi / 2 - np.arccos(np.clip(D[:, 2], -1.0, 1.0))
        x = np.mod((-np.arctan2(D[:, 1], D[:, 0]) - np.pi / 2 + self.kernel_rotation) / (2 * np.pi), 1.0)
        if self.layout == "BLENDER5":
            # Blender 5: sky and ground from the table, the sun's disc added down to the Earth's edge
            y = 0.5 + 0.5 * np.copysign(np.sqrt(np.abs(elevation) / (np.pi / 2)), elevation)
            xyz = table.sample(np.stack((x, y), axis=1))[:, :3].astype(np.float64)
            if self.sun_disc:
                from .sky_multiple import earth_intersection_angle

                visible = elevation > -earth_intersection_angle(float(self.altitude))
                xyz = xyz + self._sun_disc(D, elevation, visible, across=True)
            return xyz_to_rgb(xyz)
        # Blender 4: the sky above the horizon by the table's rows, below it the horizon faded to
        # black at z = −0.4; the sun's disc in place of the sky
        above = D[:, 2] >= 0.0
        y = np.where(above, np.sqrt(np.maximum(elevation, 0.0) / (np.pi / 2)), -0.5)
        xyz = table.sample(np.stack((x, y), axis=1))[:, :3].astype(np.float64)
        fade = np.where(above, 1.0, np.where(D[:, 2] < -0.4, 0.0, (1.0 + 2.5 * D[:, 2]) ** 3))
        xyz = xyz * fade[:, None]
        if self.sun_disc:
            disc = self._sun_disc(D, elevation, above, across=self.elevation - 0.5 * self.size > 0.0)
            xyz = np.where(self._inside(D, above)[:, None], disc, xyz)
        return xyz_to_rgb(xyz)

    def _inside(self, D: NDArray, visible: NDArray) -> NDArray:
        """(N,) the directions within the sun's disc where it can be seen."""
        return visible & (_precise_angle(D, self.sun_direction()) < 0.5 * self.size)

    def _sun_disc(self, D: NDArray, elevation: NDArray, visible: NDArray, across: bool) -> NDArray:
        """(N, 3) XYZ of the sun's disc (0 outside it): its bottom's and top's XYZ interpolated
        across the disc (``across``; else, Blender 4's sun the horizon cuts, from the horizon to its
        top), times ``sun_intensity`` and the limb darkening ``1 − 0.6 (1 − √(1 − (angle/half)²))``."""
        half, e = 0.5 * self.size, self.elevation
        inside = self._inside(D, visible)
        out = np.zeros((len(D), 3))
        if not inside.any() or (self.layout == "BLENDER4" and e + half <= 0.0):
            return out
        y = (elevation - e) / self.size + 0.5 if across else elevation / (e + half)
        y = y[inside][:, None]
        angle = _precise_angle(D[inside], self.sun_direction())
        limb = 1.0 - 0.6 * (1.0 - np.sqrt(np.maximum(1.0 - (angle / half) ** 2, 0.0)))
        out[inside] = ((1.0 - y) * self._sun[0] + y * self._sun[1]) * float(self.sun_intensity) * limb[:, None]
        return out


def _precise_angle(a: NDArray, b: NDArray) -> NDArray:
    """(N,) the angle between unit vectors ``a`` (N, 3) and ``b`` (3,), exact near 0 (``2·atan2(|a−b|, |a+b|)``)."""
    return 2.0 * np.arctan2(np.linalg.norm(a - b, axis=1), np.linalg.norm(a + b, axis=1))
