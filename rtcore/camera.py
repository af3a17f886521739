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
plane. :meth:`Camera.blender` derives every parameter as ../shared/CYCLES.md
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
        scale is ignored, as Cycles does). See ../shared/CYCLES.md.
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

    def planar_depth(self, rays: Rays, t: NDArray) -> NDArray:
        """(N,) distance of the hits along the view axis ``Dir``, from ``Loc``
        (from the camera plane for orthographic cameras); ``inf`` for misses."""
        with np.errstate(invalid="ignore"):
            depth = dot(rays.origins - self.Loc, self.Dir) + t * dot(rays.directions, self.Dir)
        return np.where(np.isfinite(t), depth, np.inf)

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the image."""
        return self.height, self.width

