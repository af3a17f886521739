"""Motion to the neighbouring frames: per-object moves, deformation and the cameras, for the Vector pass.

Blender's Vector pass (measured on Cycles, bpy 4.5 and 5.3, a cube moving +4
then +8 pixels right and +8 then +16 pixels up per frame, motion blur off):
four channels, in pixels, y up (Blender's image axis)::

    XY = raster(previous frame) - raster(current frame)   # (-4, -8)
    ZW = raster(current frame)  - raster(next frame)      # (-8, -16)

so both halves point backwards in time; 0 where nothing is hit. A hit's
current world point is carried to each neighbouring frame by its object's
:class:`Motion` (a rigid move, or the hit triangle's corners at that frame at
the same barycentrics for a deforming mesh) and projected through that frame's
camera (:attr:`rtcore.scene.Scene.cameras`, camera motion too).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: The neighbouring frames, in the order of :attr:`Motion.moves` and the Vector pass's halves.
FRAMES = ("previous", "next")


@dataclass
class Motion:
    """How one scene object moves to the previous and next frame.

    Attributes
    ----------
    moves : (2, 4, 4) float
        ``world_at_frame_from_world_now`` for the previous and the next frame:
        the rigid (object and instance) motion of the object's points.
    corners : (2, F, 3, 3) float or None
        For a deforming mesh: each triangle's corners in world space at the
        previous and next frame (triangle order as the object's mesh); they
        replace ``moves`` for its hits.
    """

    moves: NDArray
    corners: NDArray | None = None

    def __post_init__(self):
        self.moves = np.asarray(self.moves, dtype=np.float64).reshape(2, 4, 4)
        if self.corners is not None:
            self.corners = np.asarray(self.corners, dtype=np.float64)
            if self.corners.ndim != 4 or self.corners.shape[0] != 2 or self.corners.shape[2:] != (3, 3):
                raise ValueError(f"motion corners: expected (2, F, 3, 3), got {self.corners.shape}")


def neighbour_points(motions: list, obj: NDArray, prim: NDArray, uv: NDArray, point: NDArray) -> NDArray:
    """(2, N, 3) the hit points at the previous and next frame.

    Parameters
    ----------
    motions : list of Motion or None, one per scene object (None: static)
    obj, prim : (N,) int
        Each hit's object (-1 for none) and triangle.
    uv : (N, 2) float
        Barycentrics ``(u, v)`` (``P = (1-u-v)·P0 + u·P1 + v·P2``).
    point : (N, 3) float
        The hit points now.
    """
    out = np.broadcast_to(point, (2,) + point.shape).copy()
    for k, motion in enumerate(motions):
        if motion is None:
            continue
        ids = np.flatnonzero(obj == k)
        if not len(ids):
            continue
        if motion.corners is not None:
            # The hit triangle's corners at each frame, at the same barycentrics
            c = motion.corners[:, prim[ids]]
            u, v = uv[ids, 0, None], uv[ids, 1, None]
            out[:, ids] = (1.0 - u - v) * c[:, :, 0] + u * c[:, :, 1] + v * c[:, :, 2]
            continue
        p = point[ids]
        out[:, ids] = np.einsum("fij,nj->fni", motion.moves[:, :3, :3], p) + motion.moves[:, None, :3, 3]
    return out


def vector(cameras, camera, points: NDArray, now: NDArray, hit: NDArray) -> NDArray:
    """(N, 4) Blender's Vector pass: ``raster(prev) - raster(now)``, ``raster(now) - raster(next)``.

    Parameters
    ----------
    cameras : (previous camera, next camera)
    camera : the current frame's camera
    points : (2, N, 3) hit points at the previous and next frame
    now : (N, 3) hit points now
    hit : (N,) bool
    """
    here = camera.raster(now)
    before = cameras[0].raster(points[0]) - here
    after = here - cameras[1].raster(points[1])
    out = np.concatenate((before, after), axis=1)
    out[:, 1::2] *= -1.0  # raster rows grow downwards, Blender's y upwards
    return np.where(hit[:, None] & np.isfinite(out), out, 0.0)


__all__ = ["FRAMES", "Motion", "neighbour_points", "vector"]
