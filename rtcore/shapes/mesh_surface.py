"""What a mesh's hits are made of (§12): shading normals, UV maps and colour attributes, interpolated from the triangles' corners.

:class:`MeshSurface` is the part of :class:`~rtcore.shapes.mesh.Mesh` that reads its declared
attributes (``normals``, ``smooth``, ``uvs``/``uv_layers``, ``colors``) at hit points
(phase 2 of a query, and the materials' inputs); the helpers validate them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..rays import cross, dot, normalize


def mesh_array(value, name: str, dtype, shapes: tuple[tuple, ...]) -> NDArray:
    """``value`` as a read-only array of ``dtype`` whose shape matches one of ``shapes``."""
    try:
        arr = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError):
        raise ValueError(f"mesh {name}: expected numbers") from None
    if not any(arr.ndim == len(s) and all(a == b or b is None for a, b in zip(arr.shape, s)) for s in shapes):
        want = " or ".join("(" + ", ".join("?" if b is None else str(b) for b in s) + ")" for s in shapes)
        raise ValueError(f"mesh {name}: expected shape {want}, got {arr.shape}")
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        raise ValueError(f"mesh {name}: holds NaN or infinite values")
    arr.setflags(write=False)
    return arr


def default_name(name, named: dict, field: str, what: str) -> str:
    """``name`` if it is '' or one of ``named``'s keys (a mesh's default attribute), else a ValueError."""
    if not isinstance(name, str) or (name and name not in named):
        raise ValueError(f"mesh {field}: expected '' or one of the {what} {sorted(named)}, got {name!r}")
    return name


def interpolate_corners(values: NDArray, prim: NDArray, uv: NDArray) -> NDArray:
    """Barycentric interpolation of per-corner values (§12).

    Parameters
    ----------
    values : (F, 3, K) float64
        Values at the three corners of each triangle.
    prim : (H,) int
        Triangle per point (``-1``: no triangle, gives zeros).
    uv : (H, 2) float64
        Barycentric ``(u, v)``; ``w = 1 - u - v``.

    Returns
    -------
    (H, K) float64
        ``w·values[prim, 0] + u·values[prim, 1] + v·values[prim, 2]``.
    """
    prim = np.asarray(prim, dtype=np.int64)
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    found = prim >= 0
    corners = np.take(values, np.where(found, prim, 0), axis=0)
    u = uv[:, 0:1]
    v = uv[:, 1:2]
    w = 1.0 - u - v
    out = w * corners[:, 0] + u * corners[:, 1] + v * corners[:, 2]
    return np.where(found[:, None], out, 0.0)


class MeshSurface:
    """The surface data of a mesh's hits, from its attributes (a base of :class:`~rtcore.shapes.mesh.Mesh`,
    whose ``vertices``, ``faces``, ``face_normals``, corners ``_P0.._P2`` and attributes it reads)."""

    def corner_normals(self) -> NDArray | None:
        """(F, 3, 3) normals at the triangles' corners, or None for flat shading."""
        if self._corner_normals is None:
            if self.normals is not None:
                if self.normals.ndim == 3:
                    self._corner_normals = self.normals
                else:
                    self._corner_normals = np.take(self.normals, self.faces, axis=0)
            elif self.smooth:
                # Area-weighted vertex normals: sum of the faces' raw cross products
                raw = cross(self._P1 - self._P0, self._P2 - self._P0)
                flat = self.faces.reshape(-1)
                vn = np.stack(
                    [np.bincount(flat, np.repeat(raw[:, k], 3), len(self.vertices)) for k in range(3)],
                    axis=-1,
                )
                self._corner_normals = np.take(normalize(vn), self.faces, axis=0)
        return self._corner_normals

    def shading_normals(self, prim: NDArray, uv: NDArray) -> NDArray:
        """(H, 3) unit shading normals at barycentric ``uv`` (H, 2) of triangles ``prim`` (H,).

        Interpolated corner normals, normalised; the geometric normal where there
        are none (flat mesh) or where they cancel out.
        """
        geometric = np.take(self.face_normals, prim, axis=0)
        corners = self.corner_normals()
        if corners is None or len(prim) == 0:
            return geometric
        n = normalize(interpolate_corners(corners, prim, uv))
        return np.where((dot(n, n) > 0)[:, None], n, geometric)

    def tangent_frame(self, name: str, prim: NDArray, uv: NDArray):
        """``(T, sign, n)`` at barycentric ``uv`` (H, 2) of triangles ``prim`` (H,) for a tangent-space
        Normal Map of UV map ``name``: the interpolated corner tangents (H, 3) and bitangent signs (H,)
        and the interpolated smooth normal (H, 3; the face normal on a flat mesh), none of them
        normalised, as Cycles reads them (object space); None if the mesh has no tangents of ``name``."""
        values = self.tangents.get(name)
        if values is None or len(prim) == 0:
            return None
        found = interpolate_corners(values, prim, uv)
        geometric = np.take(self.face_normals, prim, axis=0)
        corners = self.corner_normals()
        n = geometric if corners is None else interpolate_corners(corners, prim, uv)
        n = np.where((dot(n, n) > 0)[:, None], n, geometric)
        return found[:, :3], found[:, 3], n

    def edges(self, prim: NDArray) -> tuple[NDArray, NDArray]:
        """``(P1 - P0, P2 - P0)``, each (H, 3): the edges of triangles ``prim`` (H,) along which the
        barycentrics ``u`` and ``v`` grow."""
        return np.take(self._P1 - self._P0, prim, axis=0), np.take(self._P2 - self._P0, prim, axis=0)

    def color(self, name: str) -> NDArray | None:
        """(F, 3, 4) the corner colours a Color Attribute node named ``name`` reads
        (an empty name: :attr:`default_color`, else the first), or None if the mesh has none such."""
        if not name:
            name = self.default_color or next(iter(self.colors), "")
        return self.colors.get(name)

    def interpolate_uv(self, prim: NDArray, uv: NDArray, name: str = "") -> NDArray:
        """(H, 2) texture coordinates of the UV map ``name`` (empty: the default, :attr:`uvs`) at
        barycentric ``uv`` (H, 2) of triangles ``prim`` (H,).

        Without any UV map every triangle's corners get ``(0, 0), (1, 0), (0, 1)``,
        so the result is ``uv`` itself; a name the mesh has no map of gives zeros (as
        Cycles reads a missing attribute). ``prim = -1`` gives zeros.
        """
        prim = np.asarray(prim, dtype=np.int64)
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        values = self.uv_layers.get(name) if name else self.uvs
        if values is None:
            return np.where((prim >= 0)[:, None] & (not name), uv, 0.0)
        corners = values if values.ndim == 3 else np.take(values, self.faces, axis=0)
        return interpolate_corners(corners, prim, uv)
