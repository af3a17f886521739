"""The add-on's strand geometry (bpy-free): Catmull-Rom subdivision of keys and Cycles' hair radii."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "addon"))

from rtcore_blender import strands  # noqa: E402


def test_subdivide_keeps_the_keys_and_follows_catmull_rom():
    rng = np.random.default_rng(50)
    keys = rng.normal(size=(9, 3))
    radii = rng.uniform(0.1, 0.2, 9)
    offsets = np.array([0, 5, 6, 9])  # strands of 5, 1 and 3 keys
    for pieces in (4, 16):
        points, r, new = strands.subdivide(keys, radii, offsets, pieces)
        assert new.tolist() == [0, 4 * pieces + 1, 4 * pieces + 2, 4 * pieces + 2 + 2 * pieces + 1]
        # Every key is kept, at its place in its strand
        assert np.array_equal(points[new[:-1]], keys[offsets[:-1]])
        assert np.array_equal(points[new[1:] - 1], keys[offsets[1:] - 1])
        assert np.array_equal(points[pieces * np.arange(5)], keys[:5])
        # Between: the uniform Catmull-Rom curve through P0..P3 of span 1 of strand 0, at u = 1 / pieces
        P0, P1, P2, P3 = keys[0:4]
        u = 1 / pieces
        want = 0.5 * (2 * P1 + (P2 - P0) * u + (2 * P0 - 5 * P1 + 4 * P2 - P3) * u**2 + (3 * P1 - P0 - 3 * P2 + P3) * u**3)
        np.testing.assert_allclose(points[pieces + 1], want, rtol=1e-12)
        # The first span repeats its first key (Cycles' end condition)
        Q = keys[[0, 0, 1, 2]]
        want = 0.5 * (2 * Q[1] + (Q[2] - Q[0]) * u + (2 * Q[0] - 5 * Q[1] + 4 * Q[2] - Q[3]) * u**2
                      + (3 * Q[1] - Q[0] - 3 * Q[2] + Q[3]) * u**3)
        np.testing.assert_allclose(points[1], want, rtol=1e-12)
        assert (r >= 0).all() and len(r) == len(points)


def test_hair_radii_as_cycles_shaperadius():
    # Two straight strands of 5 keys, unequal spacing: time is length along over length
    points = np.array([[0, 0, z] for z in (0, 1, 3, 6, 10)] + [[1, 0, z] for z in (0, 1, 2, 3, 4)], float)
    offsets = np.array([0, 5, 10])
    time = np.array([0, 0.1, 0.3, 0.6, 1.0] + [0, 0.25, 0.5, 0.75, 1.0])
    root, tip = 0.03, 0.01
    for shape, p in ((0.0, 1.0), (-0.5, 0.5), (0.5, 2.0)):
        got = strands.hair_radii(points, offsets, root, tip, shape, close_tip=False)
        np.testing.assert_allclose(got, (1 - time) ** p * (root - tip) + tip, rtol=1e-12)
    closed = strands.hair_radii(points, offsets, root, tip, 0.0, close_tip=True)
    assert closed[4] == closed[9] == 0.0 and closed[3] > 0


def test_subdivide_tangents_are_the_curve_derivative():
    rng = np.random.default_rng(51)
    keys = rng.normal(size=(6, 3))
    offsets = np.array([0, 6])
    points, _, _, tangents = strands.subdivide(keys, np.ones(6), offsets, 8, with_tangents=True)
    fine, _, _ = strands.subdivide(keys, np.ones(6), offsets, 8 * 1000)
    # Central differences on a 1000x finer sampling, in units of one span (u)
    for q in (1, 13, 20, 39):  # inside spans
        numeric = (fine[q * 1000 + 1] - fine[q * 1000 - 1]) / 2 * 8000
        np.testing.assert_allclose(tangents[q], numeric, rtol=1e-5, atol=1e-6)
    # At a key the curve is C1 only: a one-sided difference
    one_sided = (-3 * fine[8000] + 4 * fine[8001] - fine[8002]) / 2 * 8000
    np.testing.assert_allclose(tangents[8], one_sided, rtol=1e-5, atol=1e-6)
    # The last key: its last span's tangent at u = 1
    numeric = (3 * fine[-1] - 4 * fine[-2] + fine[-3]) / 2 * 8000
    np.testing.assert_allclose(tangents[-1], numeric, rtol=1e-5, atol=1e-6)
