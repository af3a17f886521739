"""Blender's primitive meshes (icosphere, UV sphere, grid, cube), built as Blender builds them: :meth:`Mesh.icosphere <rtcore.shapes.mesh.Mesh.icosphere>` and its siblings.

Each function takes the mesh class first (they are the class's constructors) and
returns ``cls(vertices, faces, ...)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..rays import cross, dot, normalize
from ..validate import number


def icosphere(cls, subdivisions: int = 2, radius: float = 1.0, center=(0.0, 0.0, 0.0), smooth=False) -> "Mesh":
    """Blender's icosphere: an icosahedron, each level splitting every triangle in four.

    As Blender's ``subdivisions``, 1 is the icosahedron itself (20 faces) and
    each further level multiplies the faces by 4: ``F = 20·4^(subdivisions-1)``,
    ``V = 10·4^(subdivisions-1) + 2``. New vertices are edge midpoints pushed
    onto the sphere. One pole at ``+z`` as Blender's.

    Parameters
    ----------
    subdivisions : int >= 1
    radius : float > 0
    center : (3,) float
    smooth : bool
    """
    if int(subdivisions) != subdivisions or subdivisions < 1:
        raise ValueError(f"icosphere subdivisions: expected an integer >= 1, got {subdivisions!r}")
    number(radius, "icosphere radius", positive=True)
    # The icosahedron: poles and two rings of five at z = ±1/√5
    ring = 2 / np.sqrt(5)
    k = np.arange(5)
    low = np.radians(-36.0 - 72.0 * k)
    high = np.radians(-72.0 - 72.0 * k)
    verts = np.concatenate(
        (
            [[0.0, 0.0, -1.0]],
            np.stack((ring * np.cos(low), ring * np.sin(low), np.full(5, -1 / np.sqrt(5))), axis=-1),
            np.stack((ring * np.cos(high), ring * np.sin(high), np.full(5, 1 / np.sqrt(5))), axis=-1),
            [[0.0, 0.0, 1.0]],
        )
    )
    b = 1 + k  # lower ring 1..5
    h = 6 + k  # upper ring 6..10; high[k] lies between low[k] and low[k+1]
    b1 = 1 + (k + 1) % 5
    h_prev = 6 + (k - 1) % 5
    faces = np.concatenate(
        (
            np.stack((np.zeros(5, int), b, b1), axis=-1),
            np.stack((b, h, b1), axis=-1),
            np.stack((b, h_prev, h), axis=-1),
            np.stack((np.full(5, 11), h, h_prev), axis=-1),
        )
    )
    faces = orient_outward(verts, faces, np.zeros(3))
    # Each level: one midpoint per unique edge, four triangles per triangle
    for _ in range(int(subdivisions) - 1):
        edges = np.sort(faces[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mid = normalize(verts[unique[:, 0]] + verts[unique[:, 1]])
        m = (len(verts) + inverse.reshape(-1)).reshape(-1, 3)  # midpoints of edges 01, 12, 20
        a, b_, c = faces[:, 0], faces[:, 1], faces[:, 2]
        ab, bc, ca = m[:, 0], m[:, 1], m[:, 2]
        faces = np.concatenate(
            (
                np.stack((a, ab, ca), axis=-1),
                np.stack((ab, b_, bc), axis=-1),
                np.stack((ca, bc, c), axis=-1),
                np.stack((ab, bc, ca), axis=-1),
            )
        )
        verts = np.concatenate((verts, mid))
    normals = verts.copy() if smooth else None
    return cls(verts * radius + np.asarray(center, dtype=np.float64), faces, normals=normals, smooth=smooth)


def uv_sphere(cls, segments: int = 32, rings: int = 16, radius: float = 1.0, center=(0.0, 0.0, 0.0),
              smooth=False) -> "Mesh":
    """Blender's UV sphere: ``segments`` around ``z``, ``rings`` from pole to pole.

    Triangles fan out of the two poles; the quads between rings are split
    in two. ``F = 2·segments·(rings - 1)``, ``V = segments·(rings - 1) + 2``.
    Corner UVs: ``u`` around (0 to 1 from +x), ``v`` from the bottom (0) to the top (1).

    Parameters
    ----------
    segments : int >= 3
    rings : int >= 3
    radius : float > 0
    center : (3,) float
    smooth : bool
    """
    for name, value in (("segments", segments), ("rings", rings)):
        if int(value) != value or value < 3:
            raise ValueError(f"uv_sphere {name}: expected an integer >= 3, got {value!r}")
    number(radius, "uv_sphere radius", positive=True)
    segments, rings = int(segments), int(rings)
    # Vertices: top pole, rings - 1 rings of `segments`, bottom pole
    theta = np.pi * np.arange(1, rings) / rings  # polar angle of each ring
    phi = 2 * np.pi * np.arange(segments) / segments
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    ring_verts = np.stack((np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)), axis=-1)
    verts = np.concatenate(([[0.0, 0.0, 1.0]], ring_verts.reshape(-1, 3), [[0.0, 0.0, -1.0]]))
    bottom = len(verts) - 1
    j = np.arange(segments)
    j1 = (j + 1) % segments

    def vid(i, jj):
        return 1 + i * segments + jj

    # Faces and corner UVs (u at the seam is 1, not 0)
    fan_top = np.stack((np.zeros(segments, int), vid(0, j), vid(0, j1)), axis=-1)
    fan_bottom = np.stack((np.full(segments, bottom), vid(rings - 2, j1), vid(rings - 2, j)), axis=-1)
    i = np.arange(rings - 2)[:, None]
    quad_a = np.stack(np.broadcast_arrays(vid(i, j), vid(i + 1, j), vid(i + 1, j1)), axis=-1).reshape(-1, 3)
    quad_b = np.stack(np.broadcast_arrays(vid(i, j), vid(i + 1, j1), vid(i, j1)), axis=-1).reshape(-1, 3)
    faces = np.concatenate((fan_top, quad_a, quad_b, fan_bottom))

    def uv_of(i_ring, jj):  # i_ring: -1 top pole ... rings - 1 bottom pole
        return np.stack(np.broadcast_arrays(jj / segments, 1.0 - (i_ring + 1) / rings), axis=-1)

    jm = j + 0.5
    uvs = np.concatenate(
        (
            np.stack((uv_of(-1, jm), uv_of(0, j), uv_of(0, j + 1)), axis=1),
            np.stack(
                (uv_of(i, j), uv_of(i + 1, j), uv_of(i + 1, j + 1)), axis=-2
            ).reshape(-1, 3, 2),
            np.stack((uv_of(i, j), uv_of(i + 1, j + 1), uv_of(i, j + 1)), axis=-2).reshape(-1, 3, 2),
            np.stack((uv_of(rings - 1, jm), uv_of(rings - 2, j + 1), uv_of(rings - 2, j)), axis=1),
        )
    )
    oriented = orient_outward(verts, faces, np.zeros(3))
    flipped = (oriented != faces).any(axis=1)
    uvs[flipped] = uvs[flipped][:, ::-1]
    normals = verts.copy() if smooth else None
    return cls(verts * radius + np.asarray(center, dtype=np.float64), oriented, normals=normals,
               uvs=uvs, smooth=smooth)


def grid_plane(cls, x_segments: int = 1, y_segments: int = 1, size: float = 2.0,
               center=(0.0, 0.0, 0.0)) -> "Mesh":
    """Blender's grid: a ``size × size`` square in the ``z = 0`` plane, facing +z.

    ``x_segments × y_segments`` quads, each split in two triangles; vertex
    normals ``+z`` and vertex UVs spanning ``[0, 1]²`` (``u`` along x, ``v`` along y).

    Parameters
    ----------
    x_segments, y_segments : int >= 1
    size : float > 0
    center : (3,) float
    """
    for name, value in (("x_segments", x_segments), ("y_segments", y_segments)):
        if int(value) != value or value < 1:
            raise ValueError(f"grid_plane {name}: expected an integer >= 1, got {value!r}")
    number(size, "grid_plane size", positive=True)
    nx, ny = int(x_segments), int(y_segments)
    # Vertex lattice, row-major in y then x
    gu, gv = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1), indexing="xy")
    uvs = np.stack((gu.ravel(), gv.ravel()), axis=-1)
    verts = np.concatenate(((uvs - 0.5) * size, np.zeros((len(uvs), 1))), axis=1)
    verts = verts + np.asarray(center, dtype=np.float64)
    # Two counter-clockwise triangles per quad
    i, j = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    v00 = (i * (nx + 1) + j).ravel()
    v10 = v00 + 1
    v01 = v00 + nx + 1
    v11 = v01 + 1
    faces = np.concatenate((np.stack((v00, v10, v11), axis=-1), np.stack((v00, v11, v01), axis=-1)))
    normals = np.broadcast_to([0.0, 0.0, 1.0], verts.shape)
    return cls(verts, faces, normals=normals, uvs=uvs)


def cube(cls, size: float = 2.0, center=(0.0, 0.0, 0.0)) -> "Mesh":
    """Blender's cube: an axis-aligned cube of edge ``size``, 8 shared vertices,
    12 outward-wound triangles.

    Parameters
    ----------
    size : float > 0
    center : (3,) float
    """
    number(size, "cube size", positive=True)
    # Corners: bit k of the index chooses the high side along axis k
    idx = np.arange(8)
    verts = (np.stack(((idx >> 0) & 1, (idx >> 1) & 1, (idx >> 2) & 1), axis=-1) - 0.5) * size
    verts = verts + np.asarray(center, dtype=np.float64)
    quads = np.array(
        [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    )
    faces = np.concatenate((quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]))
    faces = orient_outward(verts, faces, np.asarray(center, dtype=np.float64))
    return cls(verts, faces)


def orient_outward(verts: NDArray, faces: NDArray, center: NDArray) -> NDArray:
    """Faces of a star-shaped solid around ``center`` with their winding made outward."""
    P0, P1, P2 = (verts[faces[:, k]] for k in range(3))
    outward = dot(cross(P1 - P0, P2 - P0), (P0 + P1 + P2) / 3 - center) >= 0
    return np.where(outward[:, None], faces, faces[:, ::-1])
