"""Benchmark meshes and camera rays (no downloads: everything is generated).

* icospheres of about 1k, 80k and 1.3M triangles (``Mesh.icosphere``);
* ``"terrain-339k"``: a height field of 339k triangles with a blob on it, seen at a
  grazing angle (issue 13's case: the terrain's grazing rays cost most);
* ``"rock"``: an uneven, real-looking mesh - an icosphere displaced by a sum of
  random spherical waves (ridges and pits), with a dense cluster of small
  bumps on one side, so triangle sizes and density vary by orders of magnitude.
"""

from __future__ import annotations

import numpy as np

from rtcore.rays import Rays
from rtcore.shapes.mesh import Mesh

#: name -> (icosphere subdivisions, displaced?)
MESHES = {
    "ico-1k": (4, False),
    "ico-80k": (7, False),
    "ico-1.3M": (9, False),
    "rock-330k": (8, True),
    "terrain-339k": (412, None),  # grid cells per side (2 triangles each)
}


def make_mesh(name: str) -> Mesh:
    """The benchmark mesh ``name`` (see :data:`MESHES`)."""
    subdivisions, displaced = MESHES[name]
    if displaced is None:
        return terrain(subdivisions)
    mesh = Mesh.icosphere(subdivisions)
    if not displaced:
        return mesh
    v = mesh.vertices.copy()
    rng = np.random.default_rng(20261214)
    n = v / np.linalg.norm(v, axis=1, keepdims=True)
    # Ridges: random spherical waves of decreasing wavelength
    r = np.ones(len(v))
    for k in range(12):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        freq = 2.0 + 3.0 * k
        r += 0.25 / freq**0.8 * np.sin(freq * (n @ axis) + rng.uniform(0, 2 * np.pi))
    # A cluster of sharp bumps on one side (dense, small features)
    centers = rng.normal(size=(60, 3)) * 0.25 + np.array([0.0, 0.0, 1.0])
    centers /= np.linalg.norm(centers, axis=1, keepdims=True)
    for c in centers:
        d2 = ((n - c) ** 2).sum(axis=1)
        r += 0.08 * np.exp(-d2 / 0.002)
    v = n * r[:, None] * np.array([1.3, 1.0, 0.8])  # squashed: an uneven rock
    return Mesh(v, mesh.faces)


def camera_rays(width: int = 640, height: int = 480, distance: float = 3.0, focal: float = 625.0) -> Rays:
    """Primary rays of a pinhole camera at ``(0, 0.3, distance)`` looking at the origin.

    With the unit sphere about half the rays hit.
    """
    loc = np.array([0.0, 0.3, distance])
    forward = -loc / np.linalg.norm(loc)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    xs = (np.arange(width) + 0.5 - width / 2) / focal
    ys = -(np.arange(height) + 0.5 - height / 2) / focal
    X = forward + right * xs[None, :, None] + up * ys[:, None, None]
    X = X.reshape(-1, 3)
    d = X / np.linalg.norm(X, axis=1, keepdims=True)
    return Rays(np.broadcast_to(loc, d.shape), d)


def terrain(cells: int) -> Mesh:
    """A bumpy ``cells x cells`` height field over ``[-5, 5]^2`` (two triangles a cell), with a
    smooth blob 1.5 high near its middle."""
    rng = np.random.default_rng(20261216)
    x, y = np.meshgrid(np.linspace(-5, 5, cells + 1), np.linspace(-5, 5, cells + 1))
    z = 0.15 * np.sin(1.7 * x + 0.3) * np.cos(1.3 * y) + 0.05 * np.sin(7.1 * x) * np.sin(5.3 * y)
    z += 0.01 * rng.normal(size=x.shape)
    z += 1.5 * np.exp(-((x - 0.5) ** 2 + y**2) / 0.6)
    v = np.stack((x, y, z), axis=-1).reshape(-1, 3)
    i = (np.arange(cells)[:, None] * (cells + 1) + np.arange(cells)[None, :]).ravel()
    faces = np.stack((i, i + 1, i + cells + 2, i, i + cells + 2, i + cells + 1), axis=-1).reshape(-1, 3)
    return Mesh(v, faces)


def mesh_rays(name: str, width: int = 640, height: int = 480) -> Rays:
    """The benchmark camera of mesh ``name``: :func:`camera_rays`, or for the terrain a
    camera 0.4 above its edge looking across it at a grazing angle."""
    if MESHES[name][1] is not None:
        return camera_rays(width, height)
    return terrain_camera(width, height).rays()


def terrain_camera(width: int = 640, height: int = 480):
    """The terrain's grazing camera: 0.4 above its edge, looking across it."""
    from rtcore.camera import Camera

    return Camera.look_at((-5.5, -1.0, 0.4), (4.0, 0.5, 0.2), fov_deg=60, width=width, height=height)
