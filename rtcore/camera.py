"""The camera and the ray through a pixel (lecture §3), and Blender's cameras.

The lecture's camera has a location ``Loc``, an orthonormal frame ``Dir``
(forward), ``Right`` and ``Up``, and a projection plane at distance
``ProjDist`` of size ``Wp × Hp`` covering a screen of ``Wscr × Hscr`` pixels.
For pixel column ``xs`` and row ``ys`` (row 0 at the top)::

    A = Dir · ProjDist
    B = Right · (xs + 0.5 − Wscr/2) · Wp / Wscr
    C = Up · (−(ys + 0.5) + Hscr/2) · Hp / Hscr
    X = A + B + C,   O = Loc + X,   D = Normalize(X)

Blender's perspective camera is the same camera with ``ProjDist = 1`` and the
plane shifted by ``(shift_x, shift_y)``; its rays start at ``Loc`` and hits
nearer than ``clip_start`` (measured along ``Dir``) are clipped, as in Cycles.
Its orthographic camera sends parallel rays along ``Dir`` from the points of the
plane. :meth:`Camera.blender` derives every parameter as docs/cycles-facts.md
measured.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .rays import Rays, cross, dot, normalize
from .validate import finite_array, number, vector

#: Where Cycles' first sample sits within a pixel, from the pixel's top-left
#: corner (x right, y down): the centre plus 0.0005 px right and 0.0005 px up.
CYCLES_SAMPLE_OFFSET = (0.5005, 0.4995)

SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")
CAMERA_TYPES = ("PERSP", "ORTHO")


@dataclass
class Camera:
    """A pinhole or orthographic camera in the lecture's terms (§3).

    Parameters
    ----------
    Loc, Dir, Right, Up : (3,) array_like
        Location and orthonormal frame (forward, right, up).
    ProjDist : float
        Distance from ``Loc`` to the projection plane.
    Wp, Hp : float
        Size of the projection plane.
    width, height : int
        Screen size ``Wscr × Hscr`` in pixels.
    orthographic : bool
        Parallel rays along ``Dir`` from the points of the plane (through ``Loc``).
    shift : (2,) float
        Offset of the plane's centre along ``Right`` and ``Up``, in plane units.
    sample_offset : (2,) float
        Where in the pixel the ray goes, from its top-left corner (x right,
        y down); the lecture's ``+ 0.5`` is ``(0.5, 0.5)``.
    clip_start : float or None
        None: rays start on the projection plane (the lecture's near clip).
        A number: rays start at ``Loc`` and hits nearer than ``clip_start``
        along ``Dir`` are ignored (Blender and Cycles).
    clip_end : float
        Hits farther than this along ``Dir`` are ignored.
    """

    Loc: NDArray
    Dir: NDArray
    Right: NDArray
    Up: NDArray
    ProjDist: float
    Wp: float
    Hp: float
    width: int
    height: int
    orthographic: bool = False
    shift: tuple = (0.0, 0.0)
    sample_offset: tuple = (0.5, 0.5)
    clip_start: float | None = None
    clip_end: float = np.inf

    def __post_init__(self):
        for name in ("Loc", "Dir", "Right", "Up"):
            setattr(self, name, vector(getattr(self, name), f"camera {name}"))
        for name in ("ProjDist", "Wp", "Hp"):
            setattr(self, name, number(getattr(self, name), f"camera {name}", positive=True))
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"camera {name}: expected a positive integer, got {value}")
            setattr(self, name, int(value))
        self.shift = tuple(float(s) for s in self.shift)
        self.sample_offset = tuple(float(s) for s in self.sample_offset)

    # -- construction -----------------------------------------------------------------

    @classmethod
    def look_at(
        cls,
        eye,
        target,
        up=(0.0, 0.0, 1.0),
        fov_deg: float = 40.0,
        width: int = 320,
        height: int = 240,
        near: float = 0.1,
        **kwargs,
    ) -> "Camera":
        """The lecture's camera looking from ``eye`` at ``target``.

        ``Dir = normalize(target − eye)``, ``Right = normalize(Dir × up)``,
        ``Up = Right × Dir``, ``ProjDist = near``, ``Wp = 2·near·tan(fov/2)``
        (``fov_deg`` is the horizontal field of view), ``Hp = Wp·height/width``.
        """
        eye = np.asarray(eye, dtype=np.float64)
        Dir = normalize(np.asarray(target, dtype=np.float64) - eye)
        Right = normalize(cross(Dir, np.asarray(up, dtype=np.float64)))
        if not (np.any(Dir) and np.any(Right)):
            raise ValueError("Camera.look_at: eye equals target, or up is parallel to the view")
        Up = cross(Right, Dir)
        if not (isinstance(width, (int, np.integer)) and width >= 1):
            raise ValueError(f"camera width: expected a positive integer, got {width!r}")
        Wp = 2.0 * near * np.tan(np.radians(fov_deg) / 2.0)
        Hp = Wp * height / width
        return cls(eye, Dir, Right, Up, near, Wp, Hp, width, height, **kwargs)

    @classmethod
    def blender(
        cls,
        matrix_world,
        *,
        res_x: int,
        res_y: int,
        type: str = "PERSP",
        lens: float = 50.0,
        sensor_width: float = 36.0,
        sensor_height: float = 24.0,
        sensor_fit: str = "AUTO",
        ortho_scale: float = 6.0,
        shift_x: float = 0.0,
        shift_y: float = 0.0,
        pixel_aspect_x: float = 1.0,
        pixel_aspect_y: float = 1.0,
        clip_start: float = 0.1,
        clip_end: float = 1000.0,
        sample_offset=(0.5, 0.5),
    ) -> "Camera":
        """Blender's camera exactly as Cycles maps pixels to rays.

        Parameters follow Blender's ``Camera`` data-block and render settings;
        ``matrix_world`` is the camera object's ``(4, 4)`` world matrix (its
        scale is ignored, as Cycles does). See docs/cycles-facts.md.
        """
        if type not in CAMERA_TYPES:
            raise ValueError(f"camera type {type!r}: expected one of {', '.join(CAMERA_TYPES)}")
        if sensor_fit not in SENSOR_FITS:
            raise ValueError(f"camera sensor_fit {sensor_fit!r}: expected one of {', '.join(SENSOR_FITS)}")
        M = finite_array(matrix_world, "camera matrix_world", (4, 4), "a 4x4 matrix")

        # Sensor fit: which side the sensor size spans
        W = res_x * pixel_aspect_x
        H = res_y * pixel_aspect_y
        if sensor_fit == "AUTO":
            horizontal, size = W >= H, sensor_width
        elif sensor_fit == "HORIZONTAL":
            horizontal, size = True, sensor_width
        else:
            horizontal, size = False, sensor_height
        F = size / lens if type == "PERSP" else ortho_scale
        if horizontal:
            hw = F / 2.0
            hh = hw * H / W
        else:
            hh = F / 2.0
            hw = hh * W / H

        # Frame of the camera object, scale cleared
        Right = normalize(M[:3, 0])
        Up = normalize(M[:3, 1])
        Dir = -normalize(M[:3, 2])
        return cls(
            Loc=M[:3, 3],
            Dir=Dir,
            Right=Right,
            Up=Up,
            ProjDist=1.0,
            Wp=2.0 * hw,
            Hp=2.0 * hh,
            width=res_x,
            height=res_y,
            orthographic=(type == "ORTHO"),
            shift=(shift_x * F, shift_y * F),
            sample_offset=sample_offset,
            clip_start=clip_start,
            clip_end=clip_end,
        )

    # -- rays ---------------------------------------------------------------------------

    def pixel_grid(self) -> tuple[NDArray, NDArray]:
        """(H·W,) int columns and rows of every pixel, row-major from the top."""
        ys, xs = np.divmod(np.arange(self.width * self.height), self.width)
        return xs, ys

    def plane_points(self, xs: NDArray, ys: NDArray) -> NDArray:
        """(N, 3) vectors ``X = A + B + C`` from ``Loc`` to the projection plane."""
        xs = np.asarray(xs, dtype=np.float64)
        ys = np.asarray(ys, dtype=np.float64)
        sx, sy = self.sample_offset
        # A, B, C of the lecture, with the plane shifted by `shift`
        A = self.Dir * self.ProjDist
        b = (xs + sx - self.width / 2.0) * self.Wp / self.width + self.shift[0]
        c = (-(ys + sy) + self.height / 2.0) * self.Hp / self.height + self.shift[1]
        return A + self.Right * b[:, None] + self.Up * c[:, None]

    def rays(self, xs: NDArray | None = None, ys: NDArray | None = None) -> Rays:
        """Primary rays through pixels ``(xs, ys)`` (default: all, row-major).

        Returns
        -------
        Rays
            ``N`` rays with unit directions; ``tmin``/``tmax`` carry the clipping.
        """
        if xs is None:
            xs, ys = self.pixel_grid()
        X = self.plane_points(xs, ys)
        n = len(X)
        if self.orthographic:
            # Parallel rays along Dir from the plane through Loc
            O = self.Loc + X - self.Dir * self.ProjDist
            D = np.broadcast_to(self.Dir, (n, 3)).copy()
            if self.clip_start is None:
                return Rays(O + self.Dir * self.ProjDist, D)
            return Rays(O, D, tmin=self.clip_start, tmax=self.clip_end)
        D = normalize(X)
        if self.clip_start is None:
            return Rays(self.Loc + X, D)
        # Clipping planes at clip_start and clip_end along Dir, as Cycles
        cos_view = dot(D, self.Dir)
        return Rays(
            np.broadcast_to(self.Loc, (n, 3)).copy(),
            D,
            tmin=self.clip_start / cos_view,
            tmax=self.clip_end / cos_view,
        )

    def raster(self, points: NDArray) -> NDArray:
        """(N, 2) where world ``points`` (N, 3) project on the screen, in pixels
        (x right, y down from the top-left corner; a pixel's centre at ``+ 0.5``):
        the inverse of :meth:`plane_points`. NaN behind a pinhole camera."""
        X = np.asarray(points, dtype=np.float64) - self.Loc
        b, c, depth = dot(X, self.Right), dot(X, self.Up), dot(X, self.Dir)
        if not self.orthographic:
            with np.errstate(divide="ignore", invalid="ignore"):
                scale = np.where(depth > 0, self.ProjDist / depth, np.nan)
            b, c = b * scale, c * scale
        x = (b - self.shift[0]) * self.width / self.Wp + self.width / 2.0
        y = self.height / 2.0 - (c - self.shift[1]) * self.height / self.Hp
        return np.stack((x, y), axis=1)

    def planar_depth(self, rays: Rays, t: NDArray) -> NDArray:
        """(N,) distance of the hits along the view axis ``Dir``, from ``Loc``
        (from the camera plane for orthographic cameras); ``inf`` for misses."""
        with np.errstate(invalid="ignore"):
            depth = dot(rays.origins - self.Loc, self.Dir) + t * dot(rays.directions, self.Dir)
        return np.where(np.isfinite(t), depth, np.inf)

    #: A camera with a view plane (pinhole or orthographic); :class:`PanoramicCamera` has none.
    panoramic = False

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the image."""
        return self.height, self.width


# -- panoramic cameras (Cycles) ---------------------------------------------------------

#: Cycles' panoramic projections, by Blender's ``Camera.panorama_type`` names.
PANORAMA_TYPES = ("EQUIRECTANGULAR", "EQUIANGULAR_CUBEMAP_FACE", "MIRRORBALL", "FISHEYE_EQUIDISTANT",
                  "FISHEYE_EQUISOLID", "FISHEYE_LENS_POLYNOMIAL", "CENTRAL_CYLINDRICAL")
#: The projections that read the sensor's size (Cycles sets it from the sensor fit only for them).
SENSOR_PANORAMAS = ("FISHEYE_EQUISOLID", "FISHEYE_LENS_POLYNOMIAL")


def _fisheye_direction(theta: NDArray, u: NDArray, v: NDArray, r: NDArray) -> NDArray:
    """(N, 3) direction at angle ``theta`` from the axis, towards ``(u, v)`` on the image
    (Cycles' ``fisheye_to_direction``: x forward, y left, z up)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.arccos(np.clip(np.where(r != 0.0, u / r, 0.0), -1.0, 1.0))
    phi = np.where(v < 0.0, -phi, phi)
    sin_theta = np.sin(theta)
    return np.stack((np.cos(theta), -np.cos(phi) * sin_theta, np.sin(phi) * sin_theta), axis=-1)


def panorama_directions(camera: "PanoramicCamera", u: NDArray, v: NDArray) -> tuple[NDArray, NDArray]:
    """Cycles' ``panorama_to_direction`` for image coordinates ``(u, v)`` (0..1 across the
    image, ``v`` up), in Cycles' panoramic frame (x forward, y left, z up; the mirror ball's
    frame is its own, see :meth:`PanoramicCamera.to_world`).

    Returns
    -------
    directions : (N, 3) float64
        Not normalised (Cycles normalises after the camera's matrix); zero where Cycles
        returns the zero direction (outside a fisheye's circle, a mirror ball's disc, a
        polynomial lens's field of view): it traces no ray there.
    inside : (N,) bool
        Where the direction is not zero.
    """
    d, inside = _lens_directions(camera, u, v)
    return np.where(inside[:, None], d, 0.0), inside


def _lens_directions(camera: "PanoramicCamera", u: NDArray, v: NDArray) -> tuple[NDArray, NDArray]:
    """:func:`panorama_directions` per projection, before the outside is zeroed (NaN there)."""
    kind = camera.panorama_type
    if kind == "EQUIRECTANGULAR":
        # phi = range.x·u + range.y, theta = range.z·v + range.w (spherical_to_direction)
        phi = (camera.longitude_min - camera.longitude_max) * u - camera.longitude_min
        theta = (camera.latitude_min - camera.latitude_max) * v - camera.latitude_min + np.pi / 2
        s = np.sin(theta)
        return np.stack((s * np.cos(phi), s * np.sin(phi), np.cos(theta)), axis=-1), np.ones(len(u), bool)
    if kind == "CENTRAL_CYLINDRICAL":
        # theta = mix(-u_min, -u_max, u), height z = mix(v_min, v_max, v) on the unit cylinder
        u_min, u_max, v_min, v_max = camera.cylinder_range
        theta = -u_min + (u_min - u_max) * u
        z = v_min + (v_max - v_min) * v
        return np.stack((np.cos(theta), np.sin(theta), z), axis=-1), np.ones(len(u), bool)
    if kind == "EQUIANGULAR_CUBEMAP_FACE":
        a = np.tan((0.5 - u) * np.pi / 2)
        b = np.tan((v - 0.5) * np.pi / 2)
        return np.stack((np.ones_like(a), a, b), axis=-1), np.ones(len(u), bool)
    if kind == "MIRRORBALL":
        # The point on the ball seen along -y, and the view ray it reflects
        x, z = 2.0 * u - 1.0, 2.0 * v - 1.0
        inside = x * x + z * z <= 1.0
        y = -np.sqrt(np.maximum(1.0 - x * x - z * z, 0.0))
        d = -2.0 * y  # 2·dot(P, I) with I = (0, -1, 0)
        return np.stack((d * x, d * y + 1.0, d * z), axis=-1), inside
    if kind == "FISHEYE_EQUIDISTANT":
        a, b = (u - 0.5) * 2.0, (v - 0.5) * 2.0
        r = np.sqrt(a * a + b * b)
        return _fisheye_direction(r * camera.fisheye_fov * 0.5, a, b, r), r <= 1.0
    a, b = (u - 0.5) * camera.sensor_size[0], (v - 0.5) * camera.sensor_size[1]
    r = np.sqrt(a * a + b * b)
    if kind == "FISHEYE_EQUISOLID":
        rmax = 2.0 * camera.fisheye_lens * np.sin(camera.fisheye_fov * 0.25)
        with np.errstate(invalid="ignore"):
            theta = 2.0 * np.arcsin(r / (2.0 * camera.fisheye_lens))
        return _fisheye_direction(theta, a, b, r), r <= rmax
    # FISHEYE_LENS_POLYNOMIAL: theta = -(k0 + k1 r + k2 r² + k3 r³ + k4 r⁴)
    k0, k1, k2, k3, k4 = camera.polynomial
    theta = -(k0 + (k1 * r + k2 * r**2 + k3 * r**3 + k4 * r**4))
    return _fisheye_direction(theta, a, b, r), np.abs(theta) <= 0.5 * camera.fisheye_fov


@dataclass
class PanoramicCamera:
    """One of Cycles' panoramic cameras: a direction per pixel from the image coordinates.

    The pixel's sample point ``(xs + sx, ys + sy)`` becomes image coordinates
    ``u = (xs + sx)/Wscr + shift_x`` (left to right) and ``v = (Hscr − ys − sy)/Hscr +
    shift_y`` (bottom to top), which :func:`panorama_directions` maps to a direction as
    Cycles does. Rays start at ``Loc``; hits nearer than ``clip_start`` or farther than
    ``clip_end`` along the ray are ignored, and Cycles' Depth pass is the distance to the
    hit (not a planar depth: there is no view plane). Where Cycles has no ray (outside a
    fisheye's circle) the ray has a zero direction and hits nothing (:attr:`Rays.valid`).

    Parameters
    ----------
    Loc, Dir, Right, Up : (3,) array_like
        Location and frame of the Blender camera (it looks along ``Dir = −Z``).
    width, height : int
        Image size in pixels.
    panorama_type : str
        One of :data:`PANORAMA_TYPES`.
    fisheye_fov, fisheye_lens : float
        Fisheye field of view (radians) and equisolid focal length (mm).
    latitude_min, latitude_max, longitude_min, longitude_max : float
        Equirectangular ranges (radians).
    polynomial : (5,) float
        ``k0 … k4`` of the fisheye lens polynomial (``r`` in mm on the sensor).
    cylinder_range : (4,) float
        Central cylindrical ``(u_min, u_max, v_min, v_max)``: longitudes (radians) and
        heights on the unit cylinder (Blender's heights divided by its radius).
    sensor_size : (2,) float
        Sensor width and height (mm) after the sensor fit (equisolid and polynomial only).
    shift : (2,) float
        Blender's ``shift_x, shift_y``: the image coordinates' offset.
    sample_offset : (2,) float
        As :class:`Camera`.
    clip_start, clip_end : float
        Along the ray, from ``Loc``.
    """

    Loc: NDArray
    Dir: NDArray
    Right: NDArray
    Up: NDArray
    width: int
    height: int
    panorama_type: str = "EQUIRECTANGULAR"
    fisheye_fov: float = np.pi
    fisheye_lens: float = 10.5
    latitude_min: float = -np.pi / 2
    latitude_max: float = np.pi / 2
    longitude_min: float = -np.pi
    longitude_max: float = np.pi
    polynomial: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)
    cylinder_range: tuple = (-np.pi, np.pi, -1.0, 1.0)
    sensor_size: tuple = (36.0, 24.0)
    shift: tuple = (0.0, 0.0)
    sample_offset: tuple = (0.5, 0.5)
    clip_start: float = 0.1
    clip_end: float = 1000.0

    #: Told apart from :class:`Camera` by this flag: no view plane, so no item buffer.
    panoramic = True
    orthographic = False

    def __post_init__(self):
        for name in ("Loc", "Dir", "Right", "Up"):
            setattr(self, name, vector(getattr(self, name), f"camera {name}"))
        for name in ("width", "height"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"camera {name}: expected a positive integer, got {value}")
            setattr(self, name, int(value))
        if self.panorama_type not in PANORAMA_TYPES:
            raise ValueError(f"camera panorama_type {self.panorama_type!r}: expected one of "
                             f"{', '.join(PANORAMA_TYPES)}")
        for name in ("fisheye_fov", "fisheye_lens", "latitude_min", "latitude_max", "longitude_min",
                     "longitude_max", "clip_start", "clip_end"):
            setattr(self, name, number(getattr(self, name), f"camera {name}"))
        for name, size in (("polynomial", 5), ("cylinder_range", 4), ("sensor_size", 2), ("shift", 2),
                           ("sample_offset", 2)):
            value = finite_array(getattr(self, name), f"camera {name}", (size,), f"{size} numbers")
            setattr(self, name, tuple(float(c) for c in value))

    @classmethod
    def blender(cls, matrix_world, *, res_x: int, res_y: int, panorama_type: str = "EQUIRECTANGULAR",
                sensor_width: float = 36.0, sensor_height: float = 24.0, sensor_fit: str = "AUTO",
                pixel_aspect_x: float = 1.0, pixel_aspect_y: float = 1.0, central_cylindrical_radius=1.0,
                central_cylindrical_range=(-np.pi, np.pi, -1.0, 1.0), **settings) -> "PanoramicCamera":
        """Blender's panoramic camera as Cycles maps it (intern/cycles/blender/camera.cpp).

        ``settings`` are the other fields by Blender's names (``fisheye_fov``,
        ``latitude_min``, ``polynomial``, ``shift``, ``clip_start``, ...); the central
        cylinder's heights are divided by its radius, and the sensor is fitted to the
        image (wider side ``sensor_width`` for AUTO) as Cycles does for the fisheyes.
        """
        if sensor_fit not in SENSOR_FITS:
            raise ValueError(f"camera sensor_fit {sensor_fit!r}: expected one of {', '.join(SENSOR_FITS)}")
        M = finite_array(matrix_world, "camera matrix_world", (4, 4), "a 4x4 matrix")
        # Sensor fit: Cycles' strict W > H for AUTO (a square image fits either way)
        W, H = res_x * pixel_aspect_x, res_y * pixel_aspect_y
        if sensor_fit == "VERTICAL" or (sensor_fit == "AUTO" and not W > H):
            size = sensor_height if sensor_fit == "VERTICAL" else sensor_width
            sensor = (size * W / H, size)
        else:
            sensor = (sensor_width, sensor_width * H / W)
        radius = number(central_cylindrical_radius, "camera central_cylindrical_radius", positive=True)
        u_min, u_max, v_min, v_max = (float(c) for c in central_cylindrical_range)
        return cls(Loc=M[:3, 3], Dir=-normalize(M[:3, 2]), Right=normalize(M[:3, 0]), Up=normalize(M[:3, 1]),
                   width=res_x, height=res_y, panorama_type=panorama_type, sensor_size=sensor,
                   cylinder_range=(u_min, u_max, v_min / radius, v_max / radius), **settings)

    # -- rays ---------------------------------------------------------------------------

    def pixel_grid(self) -> tuple[NDArray, NDArray]:
        """(H·W,) int columns and rows of every pixel, row-major from the top."""
        ys, xs = np.divmod(np.arange(self.width * self.height), self.width)
        return xs, ys

    def image_coordinates(self, xs: NDArray, ys: NDArray) -> tuple[NDArray, NDArray]:
        """(N,) ``u`` (left to right) and ``v`` (bottom to top) of the pixels' sample points."""
        sx, sy = self.sample_offset
        u = (np.asarray(xs, dtype=np.float64) + sx) / self.width + self.shift[0]
        v = (self.height - np.asarray(ys, dtype=np.float64) - sy) / self.height + self.shift[1]
        return u, v

    def to_world(self, d: NDArray) -> NDArray:
        """(N, 3) world directions of Cycles' panoramic-frame directions ``d`` (Cycles'
        ``blender_camera_matrix``: forward is +x, or −y for the mirror ball)."""
        if self.panorama_type == "MIRRORBALL":
            return d[:, :1] * self.Right + d[:, 2:] * self.Up - d[:, 1:2] * self.Dir
        return d[:, :1] * self.Dir - d[:, 1:2] * self.Right + d[:, 2:] * self.Up

    def rays(self, xs: NDArray | None = None, ys: NDArray | None = None) -> Rays:
        """Primary rays through pixels ``(xs, ys)`` (default: all, row-major); a zero
        direction where Cycles traces none."""
        if xs is None:
            xs, ys = self.pixel_grid()
        d, inside = panorama_directions(self, *self.image_coordinates(xs, ys))
        D = normalize(self.to_world(d))  # zero stays zero: no ray
        n = len(D)
        return Rays(np.broadcast_to(self.Loc, (n, 3)).copy(), D, tmin=self.clip_start, tmax=self.clip_end)

    def planar_depth(self, rays: Rays, t: NDArray) -> NDArray:
        """(N,) Cycles' Depth for a panoramic camera: the distance from ``Loc`` to the hit
        (``inf`` for misses)."""
        with np.errstate(invalid="ignore"):
            offset = rays.point(t) - self.Loc
        return np.where(np.isfinite(t), np.sqrt(dot(offset, offset)), np.inf)

    def numbers(self, x: int, y: int) -> dict:
        """The pixel's image coordinates and direction, for :func:`rtcore.explain.explain`."""
        u, v = self.image_coordinates(np.array([x]), np.array([y]))
        d, inside = panorama_directions(self, u, v)
        return {"model": "panoramic", "panorama_type": self.panorama_type, "Loc": self.Loc.tolist(),
                "Dir": self.Dir.tolist(), "Right": self.Right.tolist(), "Up": self.Up.tolist(),
                "Wscr": self.width, "Hscr": self.height, "sample_offset": list(self.sample_offset),
                "shift": list(self.shift), "u": float(u[0]), "v": float(v[0]), "inside": bool(inside[0]),
                "d_panorama": d[0].tolist(), "direction": self.rays(np.array([x]), np.array([y])).directions[0].tolist(),
                "clip_start": self.clip_start, "clip_end": self.clip_end, **self.settings()}

    def settings(self) -> dict:
        """The projection's own numbers (those its type reads)."""
        kind = self.panorama_type
        if kind == "EQUIRECTANGULAR":
            names = ("latitude_min", "latitude_max", "longitude_min", "longitude_max")
        elif kind == "CENTRAL_CYLINDRICAL":
            names = ("cylinder_range",)
        elif kind == "FISHEYE_EQUIDISTANT":
            names = ("fisheye_fov",)
        elif kind == "FISHEYE_EQUISOLID":
            names = ("fisheye_fov", "fisheye_lens", "sensor_size")
        elif kind == "FISHEYE_LENS_POLYNOMIAL":
            names = ("fisheye_fov", "polynomial", "sensor_size")
        else:
            names = ()
        return {name: getattr(self, name) for name in names}

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the image."""
        return self.height, self.width
