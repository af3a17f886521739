"""The camera as the item buffer sees it: camera-frame coordinates, pixel lines, screen windows.

A pixel's camera ray is a line of the camera frame (``Right``, ``Up``, ``Dir`` from ``Loc``).
In homogeneous camera coordinates both cameras read alike:

* perspective (the lecture's camera and Blender's): a point ``(r, u, d)`` and the pixel's
  vector ``q = (b, c, ProjDist)``, where ``b, c`` are the pixel's offsets on the projection
  plane (:meth:`rtcore.camera.Camera.plane_points`); the ray through the pixel is the line
  ``λ·q`` through the eye;
* orthographic: a point is ``(r, u, 1)`` and the pixel ``q = (b, c, 1)``; the ray is the line
  through ``(b, c)`` along ``Dir``.

The edge function of an edge ``A -> B`` at a pixel is then ``(H_A × H_B)·q``, three of them
decide whether the pixel's line crosses the triangle (Weghorst, Hooper and Greenberg's item
buffer, with Pineda's edge functions per eye).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..camera import Camera
from ..rays import Rays


def min3(a: NDArray) -> NDArray:
    """Element-wise minimum of ``a[0], a[1], a[2]`` (faster than ``a.min(axis=0)`` on (3, T))."""
    return np.minimum(np.minimum(a[0], a[1]), a[2])


def max3(a: NDArray) -> NDArray:
    """Element-wise maximum of ``a[0], a[1], a[2]``."""
    return np.maximum(np.maximum(a[0], a[1]), a[2])


@dataclass
class Screen:
    """A camera's frame and pixel grid, restricted to a region.

    Attributes
    ----------
    camera : Camera
    region : (x0, y0, x1, y1)
        Pixels rendered (row 0 at the top).
    frame : (3, 4) float64
        ``camera_from_world``: coordinates ``(r, u, d)`` of ``P - Loc`` in the basis
        ``Right``, ``Up``, ``Dir``; ``d`` is the depth the item buffer orders hits by.
    near : float
        Depth along ``Dir`` in front of which no camera ray can hit: items are clipped
        there before their screen bounds are taken (half the clip start or ``ProjDist``).
    far : float
        Depth beyond which no camera ray can hit (``clip_end``, or ``inf``).
    """

    camera: Camera
    region: tuple
    frame: NDArray
    near: float
    far: float

    @classmethod
    def of(cls, camera: Camera, region=None) -> "Screen":
        """The screen of ``camera`` over ``region`` (default: the whole image)."""
        region = tuple(region) if region is not None else (0, 0, camera.width, camera.height)
        # Coordinates in the basis Right, Up, Dir itself (not dot products with it): a camera
        # frame read from float32 data is orthogonal only to ~1e-8, and in these coordinates a
        # pixel's ray is exactly the line of (b, c, ProjDist) (or (b, c, t)) all the same
        frame = np.zeros((3, 4))
        frame[:, :3] = np.linalg.inv(np.stack((camera.Right, camera.Up, camera.Dir), axis=1))
        frame[:, 3] = -frame[:, :3] @ camera.Loc
        # Nearest depth a hit can have: the clip start, or the projection plane where rays start
        start = camera.ProjDist if camera.clip_start is None else camera.clip_start
        if camera.orthographic and camera.clip_start is not None:
            start = camera.clip_start
        near = 0.5 * start if start > 0 else 1e-12
        far = camera.clip_end if camera.clip_start is not None else np.inf
        return cls(camera, region, frame, near, far)

    @property
    def orthographic(self) -> bool:
        return self.camera.orthographic

    @property
    def w(self) -> float:
        """The third homogeneous coordinate of every pixel vector ``q``."""
        return 1.0 if self.orthographic else self.camera.ProjDist

    def steps(self) -> tuple[float, float, float, float]:
        """``(b0, db, c0, dc)``: the plane offsets of pixel column 0 / row 0 and per pixel."""
        cam = self.camera
        sx, sy = cam.sample_offset
        db = cam.Wp / cam.width
        dc = -cam.Hp / cam.height
        b0 = (sx - cam.width / 2.0) * db + cam.shift[0]
        c0 = (-sy + cam.height / 2.0) * cam.Hp / cam.height + cam.shift[1]
        return b0, db, c0, dc

    def q_max(self) -> float:
        """The largest ``|q|`` of a pixel of the image (for rounding bounds)."""
        b0, db, c0, dc = self.steps()
        cam = self.camera
        b = max(abs(b0), abs(b0 + db * (cam.width - 1)))
        c = max(abs(c0), abs(c0 + dc * (cam.height - 1)))
        return float(np.sqrt(b * b + c * c + self.w**2))

    def rays(self, xs: NDArray, ys: NDArray) -> Rays:
        """The camera rays (N) through pixels ``(xs, ys)`` (N,) int, bit for bit
        :meth:`Camera.rays <rtcore.camera.Camera.rays>`' (``tests/test_item_buffer.py`` compares
        them), its per-pixel arithmetic done once per column and once per row.

        The plane vector ``X = (A + Right·b) + Up·c`` of :meth:`Camera.plane_points` is, per
        coordinate, a column's term plus a row's term: two gathers from tables of ``W`` and
        ``H`` values and one sum, in the same order of operations.
        """
        cam = self.camera
        xs, ys = np.asarray(xs, dtype=np.int64), np.asarray(ys, dtype=np.int64)
        n = len(xs)
        sx, sy = cam.sample_offset
        quiet = dict(divide="ignore", invalid="ignore", over="ignore")  # an errstate enters once (numpy 2.x)
        with np.errstate(**quiet):
            b = (np.arange(cam.width, dtype=np.float64) + sx - cam.width / 2.0) * cam.Wp / cam.width + cam.shift[0]
            c = (-(np.arange(cam.height, dtype=np.float64) + sy) + cam.height / 2.0) * cam.Hp / cam.height + cam.shift[1]
            A = cam.Dir * cam.ProjDist
            # X's coordinates (3, N): the column's A + Right·b, then the row's Up·c
            X = np.empty((3, n))
            for k in range(3):  # (loop over coordinates)
                np.add(np.take(A[k] + cam.Right[k] * b, xs), np.take(cam.Up[k] * c, ys), out=X[k])
        O, D = np.empty((n, 3)), np.empty((n, 3))
        if cam.orthographic:
            # Parallel rays along Dir from the plane through Loc (and from the plane, unclipped)
            for k in range(3):
                O[:, k] = (cam.Loc[k] + X[k]) - A[k]
                if cam.clip_start is None:
                    O[:, k] += A[k]
            D[:] = cam.Dir
            if cam.clip_start is None:
                return Rays(O, D)
            return Rays(O, D, tmin=cam.clip_start, tmax=cam.clip_end)
        # D = normalize(X); zero or non-finite rows as rtcore.rays.normalize makes them
        with np.errstate(**quiet):
            length = np.sqrt(X[0] * X[0] + X[1] * X[1] + X[2] * X[2])
            for k in range(3):
                np.divide(X[k], length, out=D[:, k])
        if not ((length > 0) & (length < np.inf)).all():
            D = np.where((length > 0)[:, None] & np.isfinite(D), D, 0.0)
        if cam.clip_start is None:
            for k in range(3):
                np.add(cam.Loc[k], X[k], out=O[:, k])
            return Rays(O, D)
        # Clipping planes at clip_start and clip_end along Dir, as Cycles
        O[:] = cam.Loc
        cos_view = D[:, 0] * cam.Dir[0] + D[:, 1] * cam.Dir[1] + D[:, 2] * cam.Dir[2]
        return Rays(O, D, tmin=cam.clip_start / cos_view, tmax=cam.clip_end / cos_view)

    def to_camera(self, points: NDArray) -> NDArray:
        """(..., 3) world points to camera coordinates ``(r, u, d)``."""
        f = self.frame
        return points @ f[:, :3].T + f[:, 3]

    def pixel_window(self, b_lo, b_hi, c_lo, c_hi, slack=0.0) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Pixel ranges ``x0, x1, y0, y1`` (ends exclusive, clipped to the region; empty where
        ``x0 >= x1``) whose samples lie in the plane window ``[b_lo, b_hi] × [c_lo, c_hi]``
        widened by ``slack`` (plane units) and a thousandth of a pixel."""
        b0, db, c0, dc = self.steps()
        rx0, ry0, rx1, ry1 = self.region
        with np.errstate(invalid="ignore", over="ignore"):
            sx = 1e-3 + np.asarray(slack) / abs(db)
            sy = 1e-3 + np.asarray(slack) / abs(dc)
            xa = (np.asarray(b_lo) - b0) / db - sx
            xb = (np.asarray(b_hi) - b0) / db + sx
            ya = (np.asarray(c_hi) - c0) / dc - sy  # c decreases down the image
            yb = (np.asarray(c_lo) - c0) / dc + sy

        def clip(v, lo, hi, nan):
            return np.clip(np.nan_to_num(v, nan=nan, posinf=hi, neginf=lo), lo, hi).astype(np.int64)

        x0, x1 = clip(np.ceil(xa), rx0, rx1, rx0), clip(np.floor(xb) + 1, rx0, rx1, rx1)
        y0, y1 = clip(np.ceil(ya), ry0, ry1, ry0), clip(np.floor(yb) + 1, ry0, ry1, ry1)
        return x0, x1, y0, y1

    def triangle_windows(self, P: NDArray, slack: NDArray):
        """Screen windows of triangles, clipped at :attr:`near` first.

        Parameters
        ----------
        P : (3, 3, T) float64
            Corners in camera coordinates: corner, coordinate ``(r, u, d)``, triangle.
        slack : (T,) float64
            How far (world units) rounding may move a corner, or a hit of the triangle tests.

        Returns
        -------
        x0, x1, y0, y1 : (T,) int64
            Pixel ranges (empty for a triangle wholly nearer than :attr:`near` or beyond
            :attr:`far`, or between pixel samples).
        """
        d = P[:, 2]  # (3, T)
        d_lo, d_hi = min3(d), max3(d)
        if self.orthographic:
            b_lo, b_hi = min3(P[:, 0]), max3(P[:, 0])
            c_lo, c_hi = min3(P[:, 1]), max3(P[:, 1])
        else:
            b_lo, b_hi, c_lo, c_hi = self._projected_bounds(P)
            # A move of the world point by `slack` at depth d moves its projection by up to this
            with np.errstate(invalid="ignore", divide="ignore"):
                slack = slack * (self.w + self.q_max()) / np.maximum(d_lo, self.near)
        x0, x1, y0, y1 = self.pixel_window(b_lo, b_hi, c_lo, c_hi, slack)
        # Wholly in front of the near plane or beyond the far one: nothing to see
        gone = (d_hi < self.near) | (d_lo > self.far * (1 + 1e-6))
        x1 = np.where(gone, x0, x1)
        return x0, x1, y0, y1

    def _projected_bounds(self, P: NDArray):
        """Plane bounds of the perspective projections of triangles (3, 3, T): of their corners
        where all lie beyond the near plane, else of the triangle clipped there."""
        w = self.w
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            b = w * P[:, 0] / P[:, 2]
            c = w * P[:, 1] / P[:, 2]
        bounds = [min3(b), max3(b), min3(c), max3(c)]
        crossing = np.flatnonzero(~(min3(P[:, 2]) >= self.near))  # NaN: clipped too
        if len(crossing):
            for bound, clipped in zip(bounds, self._clipped_bounds(P[..., crossing])):
                bound[crossing] = clipped
        return bounds

    def _clipped_bounds(self, P: NDArray):
        """Plane bounds of the perspective projections of triangles (3, 3, T) clipped by the
        near plane (Sutherland-Hodgman against one plane: the corners in front, and where
        each edge crosses the plane)."""
        near, w = self.near, self.w
        points = [P[k] for k in range(3)]
        inside = [P[k, 2] >= near for k in range(3)]
        # Where an edge crosses the near plane (only where its ends lie on both sides)
        for i, j in ((0, 1), (1, 2), (2, 0)):
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                s = (near - P[i, 2]) / (P[j, 2] - P[i, 2])
                point = P[i] + (P[j] - P[i]) * s
            crossing = (P[i, 2] >= near) != (P[j, 2] >= near)
            point[2] = near
            points.append(point)
            inside.append(crossing)
        stack = np.stack(points)  # (6, 3, T)
        keep = np.stack(inside)  # (6, T)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            b = w * stack[:, 0] / stack[:, 2]
            c = w * stack[:, 1] / stack[:, 2]
        inf = np.inf
        b_lo = np.where(keep, b, inf).min(axis=0)
        b_hi = np.where(keep, b, -inf).max(axis=0)
        c_lo = np.where(keep, c, inf).min(axis=0)
        c_hi = np.where(keep, c, -inf).max(axis=0)
        # A crossing or projection whose arithmetic failed (NaN, overflow): the whole region
        finite = np.isfinite(b_lo) & np.isfinite(b_hi) & np.isfinite(c_lo) & np.isfinite(c_hi)
        bad = keep.any(axis=0) & ~finite
        b_lo, c_lo = np.where(bad, -inf, b_lo), np.where(bad, -inf, c_lo)
        b_hi, c_hi = np.where(bad, inf, b_hi), np.where(bad, inf, c_hi)
        return b_lo, b_hi, c_lo, c_hi

    def box_window(self, box: NDArray) -> tuple[tuple[int, int, int, int], float]:
        """The pixel range ``(x0, x1, y0, y1)`` a world box (2, 3) may cover, and the least
        depth of a point of the box (``-inf`` for an unbounded box)."""
        rx0, ry0, rx1, ry1 = self.region
        if not np.isfinite(box).all():
            return (rx0, rx1, ry0, ry1), -np.inf
        corners = np.stack(np.meshgrid(*zip(box[0], box[1]), indexing="ij"), axis=-1).reshape(-1, 3)
        cam = self.to_camera(corners)
        depth_lo = float(cam[:, 2].min())
        if cam[:, 2].max() < self.near or depth_lo > self.far * (1 + 1e-6):
            return (rx0, rx0, ry0, ry0), depth_lo
        if self.orthographic:
            b, c = cam[:, 0], cam[:, 1]
        elif depth_lo < self.near:  # the box reaches behind the near plane: anywhere
            return (rx0, rx1, ry0, ry1), depth_lo
        else:
            b, c = self.w * cam[:, 0] / cam[:, 2], self.w * cam[:, 1] / cam[:, 2]
        size = float(np.abs(cam).max())
        x0, x1, y0, y1 = self.pixel_window(b.min(), b.max(), c.min(), c.max(), 1e-9 * (size + abs(self.w)))
        return (int(x0), int(x1), int(y0), int(y1)), depth_lo
