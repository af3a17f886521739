"""Alpha cut-outs: the geometry of the parts of a surface Cycles' data passes see.

rtcore has no texture lookup in its ray queries, so the exporter traces what
Cycles sees instead (where, the material package says: :mod:`.material.opacity`):
:func:`cutout_mesh` turns each triangle into the texels of its UV triangle whose
opacity reaches the threshold, one quad per run of opaque texels along a texel
row, mapped to 3D by the triangle's own UV → position map. With Closest
interpolation the mask is exact (texel squares); with Linear or Cubic its edges
differ from Cycles' interpolated ones by less than a texel.

When the opacity is a Color Attribute node's Alpha (or its Color, times constants), it
is interpolated across each triangle: :func:`vertex_cutout` clips each triangle along the
line where it reaches the threshold (:mod:`.alpha_clip`), exactly what Cycles always sees
(below the threshold its one sample still stops at random: measured, tests/blender/test_vertex_alpha.py).
A node with no layer name reads the mesh's default colour attribute (Cycles' ``geom:vertex_color``).

NumPy only, tested without Blender.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .alpha_clip import clip_triangles, interpolate

#: The words of a cut-out's report line when its texture is Linear or Cubic (edges within a texel
#: of Cycles' interpolated ones): what ``rtcore compare`` reads to allow those edges (``cutout_fringe``).
INTERPOLATED_EDGES = "interpolation: edges within a texel"
#: The words of the report line of a surface (or the part of one) whose opacity stays below the alpha
#: threshold: exported for Combined and the colour passes, which draw it, while the data passes see
#: through it (``rtcore.SceneObject.data_faces`` "none"); what ``rtcore compare`` reads as left out.
SEEN_THROUGH = "drawn in Combined and the colour passes only"
#: Texel centres tested per block of triangles (bounds the memory of one block to ~100 MB).
CUTOUT_BLOCK_TEXELS = 4_000_000
#: Texel centres a cut-out may test in all (above it the surface is traced solid, with a note).
CUTOUT_MAX_TEXELS = 64_000_000


# -- the cut-out geometry (NumPy) ----------------------------------------------------------


def cutout_mesh(vertices, faces, uvs, opaque, extension: str = "REPEAT", sources: bool = False) -> tuple:
    """The parts of the triangles whose texels are opaque, as a triangle mesh.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    uvs : (F, 3, 2) float
        Corner UVs of each triangle.
    opaque : (H, W) bool
        Texels (row 0 at v = 0) where the surface is opaque.
    extension : {"REPEAT", "EXTEND", "CLIP", "MIRROR"}
        How texels outside the image are found (the Image Texture's setting).
    sources : bool
        Also return where each new triangle lies in its source triangle.

    Returns
    -------
    (vertices (4R, 3) float64, faces (2R, 3) int64) or None
        One quad per run of opaque texels along a row inside a triangle
        (a texel belongs to the triangle its centre lies in); None when the
        triangles' UV boxes hold more than :data:`CUTOUT_MAX_TEXELS` texels.
        With ``sources``, also ``source`` (2R,) each new triangle's source triangle and
        ``bary`` (2R, 3, 3) its corners' barycentrics there (for :func:`.alpha_clip.interpolate`:
        the corner normals, UVs and colours of the pieces).
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    opaque = np.asarray(opaque, dtype=bool)
    H, W = opaque.shape
    # Corner UVs in texel units (u along columns, v along rows)
    T = np.asarray(uvs, dtype=np.float64).reshape(-1, 3, 2) * (W, H)
    lo = np.ceil(T.min(axis=1) - 0.5).astype(np.int64)
    hi = np.floor(T.max(axis=1) - 0.5).astype(np.int64)
    counts = np.maximum(hi - lo + 1, 0).prod(axis=1)
    # Triangles with no UV area show no texel (and have no UV -> position map)
    e1, e2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    counts[np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) < 1e-12] = 0
    if counts.sum() > CUTOUT_MAX_TEXELS:
        return None
    quads = []
    # Blocks of triangles, each testing at most about CUTOUT_BLOCK_TEXELS texel centres
    edges = np.concatenate(([0], np.cumsum(counts)))
    start = 0
    while start < len(F):
        stop = int(np.searchsorted(edges, edges[start] + CUTOUT_BLOCK_TEXELS, side="right")) - 1
        stop = max(stop, start + 1)
        quads.append(_block_quads(V, F, T, lo, hi, counts, opaque, extension, start, min(stop, len(F))))
        start = stop
    corners = np.concatenate([q[0] for q in quads]) if quads else np.zeros((0, 4, 3))
    n = len(corners)
    base = 4 * np.arange(n)[:, None]
    tris = np.concatenate((base + (0, 1, 2), base + (0, 2, 3)), axis=1).reshape(-1, 3)
    if not sources:
        return corners.reshape(-1, 3), tris
    # Each quad's two triangles in its source triangle: corners (0, 1, 2) and (0, 2, 3)
    source = np.repeat(np.concatenate([q[1] for q in quads]) if quads else np.zeros(0, np.int64), 2)
    bary = (np.concatenate([q[2] for q in quads]) if quads else np.zeros((0, 4, 3)))[:, [0, 1, 2, 0, 2, 3]]
    return corners.reshape(-1, 3), tris, source, bary.reshape(-1, 3, 3)


def _block_quads(V, F, T, lo, hi, counts, opaque, extension, start, stop) -> tuple:
    """``(R, 4, 3)`` corners of the opaque runs of triangles ``start:stop``, each run's
    triangle (R,) and its corners' barycentrics there (R, 4, 3)."""
    tri, row, col = _texels_inside(T, lo, hi, np.arange(start, stop))
    keep = _lookup(opaque, row, col, extension)
    tri, row, col = tri[keep], row[keep], col[keep]
    if not len(tri):
        return np.zeros((0, 4, 3)), np.zeros(0, np.int64), np.zeros((0, 4, 3))
    # Runs along a row: a new run wherever the triangle, the row or the column sequence breaks
    first = np.ones(len(tri), dtype=bool)
    first[1:] = (tri[1:] != tri[:-1]) | (row[1:] != row[:-1]) | (col[1:] != col[:-1] + 1)
    starts = np.flatnonzero(first)
    ends = np.concatenate((starts[1:], [len(tri)])) - 1
    t, r, c0, c1 = tri[starts], row[starts], col[starts], col[ends] + 1
    # Each run's quad in texel units, mapped by its triangle's UV -> position map
    u = np.stack((c0, c1, c1, c0), axis=1).astype(np.float64)
    v = np.stack((r, r, r + 1, r + 1), axis=1).astype(np.float64)
    positions, a, b = _to_positions(V, F, T, t, u, v)
    return positions, t, np.stack((1.0 - a - b, a, b), axis=-1)


def _texels_inside(T, lo, hi, tris) -> tuple[NDArray, NDArray, NDArray]:
    """``(tri, row, col)`` of the texels whose centres lie in triangles ``tris``, in
    triangle, row, column order. Each texel row's span across the triangle comes from
    its edges; only the two texels at either end of a span are tested exactly."""
    # One entry per (triangle, texel row) of the triangle's UV box
    heights = np.maximum(hi[tris, 1] - lo[tris, 1] + 1, 0)
    tri = np.repeat(tris, heights)
    row = lo[tri, 1] + np.arange(len(tri)) - np.repeat(np.cumsum(heights) - heights, heights)
    y = row + 0.5
    # Where the row's centre line crosses the triangle's edges: the span [xl, xr]
    xl, xr = np.full(len(tri), np.inf), np.full(len(tri), -np.inf)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        pa, pb = T[tri, a], T[tri, b]
        dy = pb[:, 1] - pa[:, 1]
        crosses = ((pa[:, 1] - y) * (pb[:, 1] - y) <= 0) & (dy != 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = pa[:, 0] + (y - pa[:, 1]) * (pb[:, 0] - pa[:, 0]) / dy
        xl, xr = np.where(crosses, np.minimum(xl, x), xl), np.where(crosses, np.maximum(xr, x), xr)
    # Columns a texel wider on either side, within the box; the exact test decides the ends
    c_lo = np.maximum(np.ceil(np.where(np.isfinite(xl), xl, 0) - 0.5).astype(np.int64) - 1, lo[tri, 0])
    c_hi = np.minimum(np.floor(np.where(np.isfinite(xr), xr, -1) - 0.5).astype(np.int64) + 1, hi[tri, 0])
    widths = np.where(np.isfinite(xl), np.maximum(c_hi - c_lo + 1, 0), 0)
    span = np.repeat(np.arange(len(tri)), widths)
    col = c_lo[span] + np.arange(len(span)) - np.repeat(np.cumsum(widths) - widths, widths)
    tri, row = tri[span], row[span]
    edge = (col <= c_lo[span] + 1) | (col >= c_hi[span] - 1)
    keep = np.ones(len(col), dtype=bool)
    keep[edge] = _inside(T[tri[edge]], col[edge] + 0.5, row[edge] + 0.5)
    return tri[keep], row[keep], col[keep]


def _inside(T: NDArray, x: NDArray, y: NDArray) -> NDArray:
    """Whether points ``(x, y)`` lie in the triangles ``T`` (N, 3, 2), a point on an edge
    two triangles share in exactly one of them (the top-left rule, either winding)."""
    e1, e2 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    winding = np.sign(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    inside = np.ones(len(T), dtype=bool)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        # Edge a -> b as it runs counter-clockwise; the point left of it, or on it for a top-left edge
        dx, dy = winding * (T[:, b, 0] - T[:, a, 0]), winding * (T[:, b, 1] - T[:, a, 1])
        base_x, base_y = T[:, a, 0], T[:, a, 1]
        side = dx * (y - base_y) - dy * (x - base_x)
        inside &= (side > 0) | ((side == 0) & ((dy < 0) | ((dy == 0) & (dx > 0))))
    return inside


def _lookup(image: NDArray, row: NDArray, col: NDArray, extension: str) -> NDArray:
    """``image[row, col]`` with texels outside the image found as ``extension`` says
    (CLIP: False, or 0, outside)."""
    H, W = image.shape
    if extension == "CLIP":
        inside = (row >= 0) & (row < H) & (col >= 0) & (col < W)
        return np.where(inside, image[np.clip(row, 0, H - 1), np.clip(col, 0, W - 1)], 0).astype(image.dtype)
    if extension == "EXTEND":
        return image[np.clip(row, 0, H - 1), np.clip(col, 0, W - 1)]
    if extension == "MIRROR":
        row, col = row % (2 * H), col % (2 * W)
        row, col = np.where(row < H, row, 2 * H - 1 - row), np.where(col < W, col, 2 * W - 1 - col)
        return image[row, col]
    return image[row % H, col % W]


def bilinear_upsample(values: NDArray, scale: int, extension: str = "REPEAT") -> NDArray:
    """``(H·scale, W·scale)``: ``values`` (H, W) interpolated bilinearly between texel
    centres (as a Linear Image Texture is) at the centres of a grid ``scale`` times finer."""
    H, W = values.shape
    if scale == 1:
        return values
    # Fine centres in texel coordinates, their lower-left texel and the weights
    fine_y = (np.arange(H * scale) + 0.5) / scale - 0.5
    fine_x = (np.arange(W * scale) + 0.5) / scale - 0.5
    y0, x0 = np.floor(fine_y).astype(np.int64), np.floor(fine_x).astype(np.int64)
    fy, fx = (fine_y - y0)[:, None], (fine_x - x0)[None, :]
    r0, c0 = y0[:, None], x0[None, :]

    def at(dr, dc):
        rows, cols = np.broadcast_arrays(r0 + dr, c0 + dc)
        return _lookup(values, rows, cols, extension)

    return ((1 - fy) * ((1 - fx) * at(0, 0) + fx * at(0, 1)) + fy * ((1 - fx) * at(1, 0) + fx * at(1, 1))).astype(values.dtype)


def _to_positions(V, F, T, t, u, v) -> tuple[NDArray, NDArray, NDArray]:
    """``(R, 4, 3)`` positions of the texel-space points ``(u, v)`` (R, 4) on triangles ``t``, and
    their barycentrics ``a``, ``b`` (R, 4) along the triangles' second and third corners."""
    P0, P1, P2 = V[F[t, 0]], V[F[t, 1]], V[F[t, 2]]
    T0, T1, T2 = T[t, 0], T[t, 1], T[t, 2]
    # Solve (u, v) = T0 + a (T1 − T0) + b (T2 − T0) for (a, b)
    e1, e2 = T1 - T0, T2 - T0
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    du, dv = u - T0[:, :1], v - T0[:, 1:]
    a = (du * e2[:, 1:] - dv * e2[:, :1]) / det[:, None]
    b = (dv * e1[:, :1] - du * e1[:, 1:]) / det[:, None]
    return P0[:, None] + a[..., None] * (P1 - P0)[:, None] + b[..., None] * (P2 - P0)[:, None], a, b


# -- the vertex-alpha cut-out (NumPy) -----------------------------------------------------------


def corner_opacity(arrays: dict, mask) -> tuple[NDArray | None, str]:
    """``(opacity (F, 3) at each triangle corner, or None when the mesh has not the attribute, its
    name)``: ``mask``'s channel of the colour attribute it reads (``mask.layer``, or the mesh's default
    colour attribute ``arrays["default_color"]``), ``1 −`` it when ``mask.invert``."""
    from .material.images import colour_value  # (the material package imports this module)

    name = mask.layer or arrays.get("default_color") or ""
    rgba = (arrays.get("colors") or {}).get(name)
    if rgba is None:
        return None, name
    value = rgba[..., 3] if mask.channel == "alpha" else colour_value(rgba, "luminance", True)
    return (1.0 - value if mask.invert else value), name


def vertex_cutout(arrays: dict, mask, below: bool = False) -> tuple[dict | None, str]:
    """The mesh ``arrays`` (:func:`.meshes.mesh_arrays`, plus ``default_color``, the mesh's default
    colour attribute) clipped to where ``mask``'s interpolated opacity reaches its limit (``below``:
    to where it stays under it, the rest, which Combined draws and the data passes see through).

    Each triangle is kept whole, left out, or cut along the opacity's iso-line
    (:func:`.alpha_clip.clip_triangles`); the pieces' positions, corner normals, UVs and colours
    are interpolated from their triangle's, so they shade as the part of it they are.

    Returns
    -------
    (dict or None, str or None)
        The clipped arrays (no faces: transparent everywhere) and a line for the report; None
        (traced as it is) when the attribute is not there, the line saying so, or (no line) when
        every corner's opacity reaches the limit.
    """
    from .meshes import map_face_dicts  # (the material package, which meshes imports, imports this module)

    opacity, name = corner_opacity(arrays, mask)
    if opacity is None:
        return None, f"opacity of {mask.material} from colour attribute {name!r}, which the mesh has not: traced opaque"
    # The pieces where the opacity at the triangles' corners reaches the limit (or stays below it)
    if (opacity >= mask.limit).all():
        return (_no_faces(arrays) if below else None), None  # opaque enough everywhere: the mesh as it is
    source, bary = clip_triangles(-opacity, -mask.limit) if below else clip_triangles(opacity, mask.limit)
    corners = arrays["vertices"][arrays["faces"]]  # (F, 3, 3)
    pieces = len(source)
    out = {"vertices": interpolate(corners, source, bary).reshape(-1, 3),
           "faces": np.arange(3 * pieces, dtype=np.int64).reshape(pieces, 3)}
    for key in ("normals", "uvs"):
        out[key] = None if arrays.get(key) is None else interpolate(arrays[key], source, bary)
    for key in ("material_index", "smooth"):
        out[key] = None if arrays.get(key) is None else arrays[key][source]
    out.update(map_face_dicts(arrays, lambda values: interpolate(values, source, bary)))
    out["default_uv"] = arrays.get("default_uv", "")
    whole = int(np.count_nonzero((opacity >= mask.limit).all(axis=1)))
    if below:
        return out, None
    if not pieces:
        return out, (f"its opacity (the {mask.channel} of colour attribute {name}) is below the alpha threshold "
                     f"{mask.threshold:g} everywhere: fully transparent")
    return out, (f"vertex-alpha cut-out: {whole} of {len(opacity)} triangles kept whole, {pieces - whole} pieces "
                 f"cut where the interpolated {mask.channel} of colour attribute {name} reaches the alpha "
                 f"threshold {mask.threshold:g}")


def _no_faces(arrays: dict) -> dict:
    """``arrays`` with no triangle (nothing below the limit)."""
    return {"vertices": np.zeros((0, 3)), "faces": np.zeros((0, 3), np.int64), "normals": None, "uvs": None,
            "material_index": None, "smooth": None, "colors": {}}
