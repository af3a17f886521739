"""Importance sampling of the world's light: directions drawn in proportion to its brightness.

An equirectangular Environment Texture under a rotation is sampled by its own texels; any other
graph that is not uniform (a sky, a gradient, a mix) is first baked into an equirectangular map
of :data:`BAKE_SIZE` of what lighting rays see (:func:`bake`), whose texels are then sampled the
same way. Either way the radiance of a drawn direction is the graph's own, so the bake's
resolution changes the noise, never the expected value.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .environment import equirectangular_uv

#: (height, width) of the equirectangular map a non-texture world graph is baked into for sampling
BAKE_SIZE = (128, 256)


class TextureSampler:
    """Directions drawn in proportion to an equirectangular map's brightness times ``sin θ``
    (a piecewise-constant density over its texels, each texel's 3 × 3 neighbourhood's largest
    value so that bilinear interpolation never shows light where the density is 0).

    Parameters
    ----------
    pixels : (H, W, C) float
        The map's texels (row 0 at the bottom, C ≥ 3: RGB first).
    rotation : (3, 3) float
        The rotation from world directions to the map's (a Mapping node's).
    """

    def __init__(self, pixels: NDArray, rotation: NDArray = np.eye(3)):
        pixels = np.asarray(pixels, dtype=np.float64)[..., :3].mean(axis=2)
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
        self.rotation = np.asarray(rotation, dtype=np.float64)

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


def texel_directions(H: int, W: int) -> NDArray:
    """(H·W, 3) the unit directions of an equirectangular map's texel centres, row by row from the bottom."""
    v, u = np.meshgrid((np.arange(H) + 0.5) / H, (np.arange(W) + 0.5) / W, indexing="ij")
    phi, theta = np.pi - 2.0 * np.pi * u.ravel(), np.pi * (1.0 - v.ravel())
    return np.stack((np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)), axis=1)


def bake(graph, size: tuple[int, int] = BAKE_SIZE, skip=None) -> NDArray:
    """(H, W, 3) the radiance lighting rays see of a world ``graph`` at an equirectangular map's
    texel centres; a texel a small bright spot of the graph falls in (a sky's sun disc: a node's
    ``peaks()``, unit directions (K, 3)) holds at least the radiance at the spot's centre, but
    the spots of node ``skip`` (a sun sampled by its own cone, :class:`SunSampler`)."""
    from .nodes import WorldRays, walk

    H, W = size
    pixels = graph.evaluate(WorldRays(texel_directions(H, W))).reshape(H, W, 3)
    peaks = [np.asarray(node.peaks(), dtype=np.float64).reshape(-1, 3) for node in walk(graph)
             if hasattr(node, "peaks") and node is not skip]
    if peaks:
        D = np.concatenate(peaks)
        uv = equirectangular_uv(D)
        i = np.clip((np.mod(uv[:, 0], 1.0) * W).astype(np.int64), 0, W - 1)
        j = np.clip((uv[:, 1] * H).astype(np.int64), 0, H - 1)
        pixels[j, i] = np.maximum(pixels[j, i], graph.evaluate(WorldRays(D)))
    return pixels


def sampler(world) -> TextureSampler | None:
    """The world's :class:`TextureSampler` (built once per graph), or None where the world is
    uniform (cosine sampling then)."""
    texture = getattr(world, "texture", None)
    if texture is None:
        return None
    cached = getattr(texture, "_sampler", None)
    if cached is None:
        cached = SunSampler.of(world) or TextureSampler(*_map_of(texture, world))
        texture._sampler = cached
    return cached


def _map_of(texture, world) -> tuple[NDArray, NDArray]:
    """``(pixels (H, W, ≥3), rotation (3, 3))`` the sampler draws from: an equirectangular texture's
    own texels under its rotation, else the bake of the graph."""
    from .environment import EnvironmentTexture

    if isinstance(texture, EnvironmentTexture) and texture.projection == "EQUIRECTANGULAR" \
            and texture.vector is None:
        R = texture.mapping[:3, :3]
        if np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.allclose(texture.mapping[:3, 3], 0.0):
            return texture.image.pixels, R
    from .nodes import as_shader

    return bake(as_shader(world)), np.eye(3)


#: The share of light samples a sun's cone gets at least and at most (the rest: the sky's map)
SUN_WEIGHT_RANGE = (0.05, 0.95)


class SunSampler:
    """A world with a sky's sun disc (Cycles' sun guiding, ``background_sun_sample``): with
    probability ``weight`` a direction uniform in the disc's cone, else one of ``texture`` (the
    bake of the graph without the disc); the density of either draw is the mixture's.

    Parameters
    ----------
    texture : :class:`TextureSampler`
    direction : (3,) float
        The sun's unit direction.
    half_angle : float
        The disc's angular radius (radians).
    weight : float
        The share of samples drawn in the cone.
    """

    def __init__(self, texture: TextureSampler, direction: NDArray, half_angle: float, weight: float):
        self.texture, self.weight = texture, float(weight)
        self.direction = np.asarray(direction, dtype=np.float64) / np.linalg.norm(direction)
        self.one_minus_cos = 2.0 * np.sin(0.5 * float(half_angle)) ** 2    # 1 − cos α, exact for small α
        self.cos_half = 1.0 - self.one_minus_cos

    @classmethod
    def of(cls, world) -> "SunSampler | None":
        """The sampler of ``world``'s graph when one of its nodes shows a sun (``sun_cone()``), the
        brightest; its weight the sun's share of the light (its centre's radiance over its cone
        against the baked sky's), within :data:`SUN_WEIGHT_RANGE`."""
        from .nodes import WorldRays, as_shader, walk

        graph = as_shader(world)
        cones = [(node, node.sun_cone()) for node in walk(graph) if hasattr(node, "sun_cone")]
        cones = [(node, cone) for node, cone in cones if cone is not None]
        if not cones:
            return None
        radiance = [float(graph.evaluate(WorldRays(cone[0][None])).mean()) for _, cone in cones]
        node, (direction, half) = cones[int(np.argmax(radiance))]
        pixels = bake(graph, skip=node)
        H, W = pixels.shape[:2]
        sin_theta = np.sin(np.pi * (1.0 - (np.arange(H) + 0.5) / H))
        sky = float((np.maximum(pixels, 0).mean(axis=2) * sin_theta[:, None]).sum()) * (2 * np.pi / W) * (np.pi / H)
        sun = max(radiance) * 2.0 * np.pi * 2.0 * np.sin(0.5 * half) ** 2
        weight = np.clip(sun / max(sun + sky, 1e-300), *SUN_WEIGHT_RANGE)
        return cls(TextureSampler(pixels), direction, half, weight)

    def sample(self, rand: NDArray) -> tuple[NDArray, NDArray]:
        """``(D (N, 3) unit world directions, pdf (N,) per unit solid angle)`` from uniform ``rand`` (N, 4)."""
        in_cone = rand[:, 0] < self.weight
        # The choice's own number, rescaled, drives the draw it chose
        u = np.where(in_cone, rand[:, 0] / self.weight, (rand[:, 0] - self.weight) / (1.0 - self.weight))
        D = self.texture.sample(np.column_stack((np.minimum(u, np.nextafter(1.0, 0.0)), rand[:, 1:])))[0]
        # A direction uniform in the cone about the sun: cos θ = 1 − u (1 − cos α), φ = 2π v
        one_minus = u * self.one_minus_cos
        sin_theta = np.sqrt(np.maximum(one_minus * (2.0 - one_minus), 0.0))
        phi = 2.0 * np.pi * rand[:, 1]
        T, B = _frame(self.direction)
        cone = (np.cos(phi) * sin_theta)[:, None] * T + (np.sin(phi) * sin_theta)[:, None] * B \
            + (1.0 - one_minus)[:, None] * self.direction
        D = np.where(in_cone[:, None], cone, D)
        return D, self.pdf(D)

    def pdf(self, D: NDArray) -> NDArray:
        """(N,) the density :meth:`sample` draws unit world directions ``D`` (N, 3) with."""
        inside = D @ self.direction >= self.cos_half
        cone = np.where(inside, 1.0 / (2.0 * np.pi * self.one_minus_cos), 0.0)
        return self.weight * cone + (1.0 - self.weight) * self.texture.pdf(D)


def _frame(n: NDArray) -> tuple[NDArray, NDArray]:
    """Two unit vectors (3,) completing unit ``n`` (3,) to an orthonormal frame."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    T = np.cross(n, helper)
    T /= np.linalg.norm(T)
    return T, np.cross(n, T)
