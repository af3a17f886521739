"""Triangles clipped by the iso-line of their interpolated corner values (bpy-free)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "addon"))

from rtcore_blender.alpha_clip import clip_triangles, interpolate  # noqa: E402

THRESHOLD = 0.5


def random_case(seed: int, count: int = 400):
    """Random 2D triangles (either winding) and corner values, some exactly at the threshold."""
    rng = np.random.default_rng(seed)
    T = rng.uniform(-1, 1, (count, 3, 2))
    values = rng.uniform(0, 1, (count, 3))
    values[rng.random((count, 3)) < 0.05] = THRESHOLD
    return T, values


def signed_area(P) -> np.ndarray:
    """``(N,)`` signed areas of 2D triangles ``P`` (N, 3, 2)."""
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def analytic_fraction(values, threshold) -> np.ndarray:
    """``(F,)``: the fraction of each triangle's area where its linear interpolant is >= threshold
    (none where only the top corner, or edge, reaches it)."""
    a0, a1, a2 = np.sort(values, axis=1).T
    with np.errstate(divide="ignore", invalid="ignore"):
        upper = (a2 - threshold) ** 2 / ((a2 - a0) * (a2 - a1))  # a1 <= t < a2: a corner triangle at a2
        lower = 1 - (threshold - a0) ** 2 / ((a1 - a0) * (a2 - a0))  # a0 < t < a1: all but a corner at a0
    return np.select([threshold <= a0, threshold >= a2, threshold >= a1, True], [1.0, 0.0, upper, lower])


def test_pieces_reach_the_threshold_and_keep_winding():
    T, values = random_case(1)
    source, bary = clip_triangles(values, THRESHOLD)
    assert np.allclose(bary.sum(axis=2), 1) and (bary >= -1e-12).all()
    # Every piece's corners (and so, linearly, its inside) reach the threshold
    corner_values = interpolate(values, source, bary)
    assert (corner_values >= THRESHOLD - 1e-9).all()
    # Pieces wind as their source triangle does, and none is degenerate
    P = interpolate(T, source, bary)
    assert (np.sign(signed_area(P)) == np.sign(signed_area(T[source]))).all()
    assert (np.abs(signed_area(P)) > 0).all()


def test_kept_area_is_the_analytic_area():
    T, values = random_case(2)
    source, bary = clip_triangles(values, THRESHOLD)
    kept = np.zeros(len(T))
    np.add.at(kept, source, np.abs(signed_area(interpolate(T, source, bary))))
    expected = analytic_fraction(values, THRESHOLD) * np.abs(signed_area(T))
    assert np.allclose(kept, expected, rtol=1e-9, atol=1e-12)
    # The case mix is rich: whole, dropped, one corner and two corners kept all occur
    count = (values >= THRESHOLD).sum(axis=1)
    assert all((count == k).sum() > 20 for k in range(4))


def test_points_are_kept_iff_their_value_reaches_the_threshold():
    T, values = random_case(3, count=200)
    rng = np.random.default_rng(4)
    source, bary = clip_triangles(values, THRESHOLD)
    # Random barycentric points in each source triangle, and their interpolated values
    w = rng.dirichlet((1, 1, 1), size=(len(T), 300))  # (F, S, 3)
    points = np.einsum("fsj,fjk->fsk", w, T)
    point_values = np.einsum("fsj,fj->fs", w, values)
    inside = np.zeros(points.shape[:2], dtype=bool)
    P = interpolate(T, source, bary)
    for piece in range(len(source)):  # test code: the obvious point-in-triangle per piece
        f = source[piece]
        a, b, c = P[piece]
        d = signed_area(np.stack((np.broadcast_to(a, (300, 2)), np.broadcast_to(b, (300, 2)), points[f]), 1))
        e = signed_area(np.stack((np.broadcast_to(b, (300, 2)), np.broadcast_to(c, (300, 2)), points[f]), 1))
        g = signed_area(np.stack((np.broadcast_to(c, (300, 2)), np.broadcast_to(a, (300, 2)), points[f]), 1))
        tol = 1e-12
        inside[f] |= ((d >= -tol) & (e >= -tol) & (g >= -tol)) | ((d <= tol) & (e <= tol) & (g <= tol))
    # Points near the iso-line are left out of the comparison (rounding decides them)
    clear = np.abs(point_values - THRESHOLD) > 1e-9
    assert (inside == (point_values >= THRESHOLD))[clear].all()
    assert inside.any() and (~inside).any()


def test_interpolated_corner_data_follows_the_pieces():
    T, values = random_case(5, count=50)
    source, bary = clip_triangles(values, THRESHOLD)
    # Corner data that is a linear function of position is the same function at the pieces' corners
    corner_data = T @ np.array([[2.0, -1.0, 0.5], [0.25, 3.0, 1.0]]) + (1.0, 2.0, 3.0)  # (F, 3, 3)
    expected = interpolate(T, source, bary) @ np.array([[2.0, -1.0, 0.5], [0.25, 3.0, 1.0]]) + (1.0, 2.0, 3.0)
    assert np.allclose(interpolate(corner_data, source, bary), expected)


def test_all_or_nothing():
    values = np.array([[0.9, 0.6, 0.5], [0.1, 0.2, 0.49]])
    source, bary = clip_triangles(values, THRESHOLD)
    assert source.tolist() == [0] and np.allclose(bary[0], np.eye(3))
    source, bary = clip_triangles(np.zeros((0, 3)), THRESHOLD)
    assert source.shape == (0,) and bary.shape == (0, 3, 3)


def test_vertex_cutout_carries_the_mesh_data():
    """The mesh arrays clipped by a colour attribute's alpha: pieces lie in their triangles' planes,
    wind as they do, and carry corner normals, UVs and colours interpolated; all kept: the mesh as
    it is (no line); none kept: no faces, and the reason."""
    from rtcore_blender.cutout import vertex_cutout
    from rtcore_blender.material.opacity import VertexAlphaMask

    rng = np.random.default_rng(6)
    V = rng.uniform(-1, 1, (30, 3))
    F = np.array([rng.choice(30, 3, replace=False) for _ in range(40)])
    colors = {"Wave": rng.uniform(0, 1, (40, 3, 4)), "Other": np.ones((40, 3, 4))}
    arrays = {"vertices": V, "faces": F, "normals": rng.normal(size=(40, 3, 3)), "uvs": rng.uniform(size=(40, 3, 2)),
              "material_index": np.arange(40, dtype=np.int32), "smooth": np.ones(40, bool), "colors": colors,
              "default_color": "Other"}
    mask = VertexAlphaMask("Mat", "Wave", "alpha", False, THRESHOLD, THRESHOLD)
    out, note = vertex_cutout(arrays, mask)
    source, bary = clip_triangles(colors["Wave"][..., 3], THRESHOLD)
    assert note.startswith("vertex-alpha cut-out:") and len(out["faces"]) == len(source)
    P = out["vertices"][out["faces"]]
    # Each piece lies in its source triangle's plane, with the same facing (flat shading keeps its normal)
    A = V[F[source]]
    n_src = np.cross(A[:, 1] - A[:, 0], A[:, 2] - A[:, 0])
    n_out = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    assert np.allclose(np.cross(n_src, n_out), 0, atol=1e-9) and (np.einsum("ij,ij->i", n_src, n_out) > 0).all()
    assert np.allclose(np.einsum("mcj,mjk->mck", bary, A), P)
    for key in ("normals", "uvs"):
        assert np.allclose(out[key], interpolate(arrays[key], source, bary))
    assert (out["colors"]["Wave"][..., 3] >= THRESHOLD - 1e-9).all()
    assert (out["material_index"] == source).all()
    # The node's empty name reads the default attribute ("Other": alpha 1, all kept as it is)
    assert vertex_cutout(arrays, VertexAlphaMask("Mat", "", "alpha", False, THRESHOLD, THRESHOLD)) == (None, None)
    # Inverted (opacity 1 - alpha 1 = 0): nothing kept; a missing attribute: traced as it is, with a line
    out, note = vertex_cutout(arrays, VertexAlphaMask("Mat", "Other", "alpha", True, THRESHOLD, THRESHOLD))
    assert len(out["faces"]) == 0 and "fully transparent" in note
    out, note = vertex_cutout(arrays, VertexAlphaMask("Mat", "Missing", "alpha", False, THRESHOLD, THRESHOLD))
    assert out is None and "'Missing'" in note
