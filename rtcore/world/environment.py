"""Cycles' Environment Texture node (``kernel/svm/image.h``, ``svm_node_tex_environment``) fed by
the world's default texture coordinate, the ray's direction ``D``, or by another node's vector
(``vector``), optionally through a Mapping node (``mapping``, a 4 × 4 point transform):

- equirectangular (``kernel/geom/projection.h``, ``direction_to_equirectangular``):
  ``u = (atan2(y, x) − π) / (−2π)``, ``v = (acos(z / |D|) − π) / (−π)``, so ``u`` runs from
  −X at 0 through −Y, +X (0.5) and +Y, and ``v = 1`` is straight up;
- mirror ball (``direction_to_mirrorball``): the direction's point on a mirror ball seen
  along +Y, ``u = (x' + 1) / 2``, ``v = (z' + 1) / 2`` of ``D − (0, 1, 0)`` normalised
  by ``2 √(−y'/2)``.

The image is then sampled by :meth:`rtcore.textures.ImageTexture.sample` (its
interpolation, REPEAT). The world's colour is replaced by the texture's, times ``strength``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

#: Cycles' Environment Texture projections
PROJECTIONS = ("EQUIRECTANGULAR", "MIRROR_BALL")


def equirectangular_uv(D: NDArray) -> NDArray:
    """(N, 2) Cycles' equirectangular texture coordinates of directions ``D`` (N, 3)."""
    length = np.maximum(np.linalg.norm(D, axis=1), 1e-300)
    u = (np.arctan2(D[:, 1], D[:, 0]) - np.pi) / (-2.0 * np.pi)
    v = (np.arccos(np.clip(D[:, 2] / length, -1.0, 1.0)) - np.pi) / -np.pi
    return np.stack((u, v), axis=1)


def mirror_ball_uv(D: NDArray) -> NDArray:
    """(N, 2) Cycles' mirror-ball texture coordinates of unit directions ``D`` (N, 3)."""
    d = D - np.array([0.0, 1.0, 0.0])
    div = 2.0 * np.sqrt(np.maximum(-0.5 * d[:, 1], 0.0))
    d = np.where((div > 0)[:, None], d / np.where(div > 0, div, 1.0)[:, None], d)
    return np.stack((0.5 * (d[:, 0] + 1.0), 0.5 * (d[:, 2] + 1.0)), axis=1)


@dataclass
class EnvironmentTexture:
    """Cycles' Environment Texture node.

    Attributes
    ----------
    image : :class:`rtcore.textures.ImageTexture`
    projection : str
        One of :data:`PROJECTIONS`.
    mapping : (4, 4) float64
        A Mapping node's point transform of the direction (identity: none).
    vector : :class:`rtcore.world.nodes.Socket`, optional
        Another node's vector in place of the direction (before ``mapping``).
    """

    image: object
    projection: str = "EQUIRECTANGULAR"
    mapping: NDArray = field(default_factory=lambda: np.eye(4))
    vector: object = None
    OUTPUT_KINDS = {"Color": "color", "Alpha": "number"}

    def __post_init__(self):
        if self.projection not in PROJECTIONS:
            raise ValueError(f"environment texture {getattr(self.image, 'name', '')!r}: projection "
                             f"{self.projection!r}: expected one of {', '.join(PROJECTIONS)}")
        self.mapping = np.asarray(self.mapping, dtype=np.float64)

    def color(self, D: NDArray) -> NDArray:
        """(N, 3) linear colour seen along directions ``D`` (N, 3)."""
        return self.rgba(D)[:, :3]

    def rgba(self, co: NDArray) -> NDArray:
        """(N, 4) linear RGBA at texture vectors ``co`` (N, 3), before the mapping."""
        co = co @ self.mapping[:3, :3].T + self.mapping[:3, 3]
        if self.projection == "EQUIRECTANGULAR":
            uv = equirectangular_uv(co)
        else:
            length = np.maximum(np.linalg.norm(co, axis=1, keepdims=True), 1e-300)
            uv = mirror_ball_uv(co / length)
        return self.image.sample(uv)

    def evaluate(self, rays, output: str = "Color") -> NDArray:
        """The node in a world graph (:mod:`rtcore.world.nodes`): ``Color`` (N, 3) or ``Alpha`` (N,)."""
        from .nodes import vector

        rgba = self.rgba(vector(self.vector, rays))
        return rgba[:, 3] if output == "Alpha" else rgba[:, :3]
