"""The world as Cycles' background: a colour, or an Environment Texture, times a strength, seen by
rays that leave the scene (:func:`radiance`).

An :class:`EnvironmentTexture` is Cycles' node of that name (``kernel/svm/image.h``,
``svm_node_tex_environment``) fed by the world's default texture coordinate, the ray's
direction ``D``, optionally through a Mapping node (``mapping``, a 4 × 4 point transform):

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
    """

    image: object
    projection: str = "EQUIRECTANGULAR"
    mapping: NDArray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        if self.projection not in PROJECTIONS:
            raise ValueError(f"environment texture {getattr(self.image, 'name', '')!r}: projection "
                             f"{self.projection!r}: expected one of {', '.join(PROJECTIONS)}")
        self.mapping = np.asarray(self.mapping, dtype=np.float64)

    def color(self, D: NDArray) -> NDArray:
        """(N, 3) linear colour seen along directions ``D`` (N, 3)."""
        co = D @ self.mapping[:3, :3].T + self.mapping[:3, 3]
        if self.projection == "EQUIRECTANGULAR":
            uv = equirectangular_uv(co)
        else:
            length = np.maximum(np.linalg.norm(co, axis=1, keepdims=True), 1e-300)
            uv = mirror_ball_uv(co / length)
        return self.image.sample(uv)[:, :3]


def radiance(world, D: NDArray) -> NDArray:
    """(N, 3) the background radiance ``world`` shows along unit directions ``D`` (N, 3):
    its texture's (or its uniform colour) times its strength."""
    texture = getattr(world, "texture", None)
    if texture is None:
        color = np.asarray(world.color[:3], dtype=np.float64) * world.strength
        return np.broadcast_to(color, (len(D), 3))
    return texture.color(D) * world.strength


def is_uniform(world) -> bool:
    """Whether ``world`` shows one colour in every direction."""
    return getattr(world, "texture", None) is None


# -- importance sampling of an equirectangular texture ---------------------------------------


class TextureSampler:
    """Directions drawn in proportion to an equirectangular texture's brightness times ``sin θ``
    (a piecewise-constant density over its texels, each texel's 3 × 3 neighbourhood's largest
    value so that bilinear interpolation never shows light where the density is 0).

    Parameters
    ----------
    texture : EnvironmentTexture
        Equirectangular, its mapping a rotation (:func:`sampler` checks).
    """

    def __init__(self, texture: EnvironmentTexture):
        pixels = np.asarray(texture.image.pixels, dtype=np.float64)[..., :3].mean(axis=2)
        H, W = pixels.shape
        # Each texel's largest neighbour (u wraps, v is clamped), a floor, times sin θ of its row
        padded = np.pad(np.pad(pixels, ((0, 0), (1, 1)), mode="wrap"), ((1, 1), (0, 0)), mode="edge")
        spread = np.max([padded[1 + dy:1 + dy + H, 1 + dx:1 + dx + W] for dy in (-1, 0, 1) for dx in (-1, 0, 1)],
                        axis=0)
        spread = np.maximum(spread, 0.0) + 1e-3 * max(float(np.maximum(pixels, 0).mean()), 1e-12)
        sin_theta = np.sin(np.pi * (1.0 - (np.arange(H) + 0.5) / H))
        weight = spread * sin_theta[:, None]
        self.rows = weight.sum(axis=1) / weight.sum()               # P(row)
        self.columns = weight / weight.sum(axis=1, keepdims=True)   # P(column | row)
        self.row_cdf = np.cumsum(self.rows)
        self.column_cdf = np.cumsum(self.columns, axis=1)
        self.shape = (H, W)
        self.rotation = texture.mapping[:3, :3]

    def sample(self, rand: NDArray) -> tuple[NDArray, NDArray]:
        """``(D (N, 3) unit world directions, pdf (N,) per unit solid angle)`` from uniform ``rand`` (N, 4)."""
        H, W = self.shape
        j = np.minimum(np.searchsorted(self.row_cdf, rand[:, 0] * self.row_cdf[-1], side="right"), H - 1)
        cdf = self.column_cdf[j]
        i = np.minimum((cdf < (rand[:, 1] * cdf[:, -1])[:, None]).sum(axis=1), W - 1)
        u, v = (i + rand[:, 2]) / W, (j + rand[:, 3]) / H
        phi, theta = np.pi - 2.0 * np.pi * u, np.pi * (1.0 - v)
        co = np.stack((np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)), axis=1)
        return co @ self.rotation, self._pdf(j, i, theta)

    def pdf(self, D: NDArray) -> NDArray:
        """(N,) the density :meth:`sample` draws unit world directions ``D`` (N, 3) with."""
        H, W = self.shape
        uv = equirectangular_uv(D @ self.rotation.T)
        i = np.clip(np.floor(np.mod(uv[:, 0], 1.0) * W).astype(np.int64), 0, W - 1)
        j = np.clip(np.floor(uv[:, 1] * H).astype(np.int64), 0, H - 1)
        return self._pdf(j, i, np.pi * (1.0 - uv[:, 1]))

    def _pdf(self, j, i, theta):
        sin_theta = np.sin(theta)
        with np.errstate(divide="ignore", invalid="ignore"):
            p = self.rows[j] * self.columns[j, i] * (self.shape[0] * self.shape[1]) / (2 * np.pi**2 * sin_theta)
        return np.where(sin_theta > 0, p, 0.0)


def sampler(world) -> TextureSampler | None:
    """The world's :class:`TextureSampler` (built once per texture), or None where the world is
    uniform or its texture is not an equirectangular one under a rotation (cosine sampling then)."""
    texture = getattr(world, "texture", None)
    if texture is None or texture.projection != "EQUIRECTANGULAR":
        return None
    R = texture.mapping[:3, :3]
    if not (np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.allclose(texture.mapping[:3, 3], 0.0)):
        return None
    cached = getattr(texture, "_sampler", None)
    if cached is None:
        cached = TextureSampler(texture)
        texture._sampler = cached
    return cached
