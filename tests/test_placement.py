"""The add-on's shape cache and placement (bpy-free): one rule for meshes, point clouds and strands,
a zero scale included (addon/rtcore_blender/placement.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "addon"))

from rtcore_blender.core import rtcore  # noqa: E402
from rtcore_blender.placement import Placement, ShapeCache, flattening  # noqa: E402
from rtcore_blender.report import ExportReport  # noqa: E402


def quad():
    """A unit square in z = 0, two triangles."""
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    return rtcore.Mesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]))


def placement():
    return Placement(rtcore.Scene(), ExportReport(), ShapeCache())


def test_identity_places_the_shape_itself_a_matrix_an_instance():
    p = placement()
    mesh = quad()
    moved = np.eye(4)
    moved[:3, 3] = (2.0, 0.0, 0.0)
    p.place("a", np.eye(4), "geometry", [(mesh, "m", 3)], "key", lambda: [mesh])
    p.place("b", moved, "geometry", [(mesh, None, 4)], "key", lambda: [mesh])
    p.add_flattened()
    a, b = p.scene.objects
    assert a.shape is mesh and (a.name, a.index, a.material) == ("a", 3, "m")
    assert isinstance(b.shape, rtcore.Instance) and (b.name, b.index) == ("b", 4)
    assert not p.report.entries


def test_zero_scale_of_a_single_user_traces_it_flat_in_world_space():
    p = placement()
    mesh = quad()
    flat = np.diag([1.0, 0.0, 1.0, 1.0])  # the square flattened to a line: nothing to see
    squash = np.diag([2.0, 3.0, 0.0, 1.0])  # the square already in z = 0: it keeps its area
    assert flattening(flat) and flattening(squash) and not flattening(np.eye(4))
    calls = []
    p.place("line", flat, "g1", [(mesh, None, 1)], "k1", lambda: calls.append(1) or [mesh])
    p.place("sheet", squash, "g2", [(mesh, None, 2)], "k2", lambda: calls.append(2) or [mesh])
    p.add_flattened()
    assert calls == [1, 2]  # the triangles read at place, once per key
    (sheet,) = p.scene.objects
    assert sheet.name == "sheet" and sheet.shape.kind == "mesh"
    np.testing.assert_allclose(sheet.shape.vertices.max(axis=0), [2.0, 3.0, 0.0])
    actions = {e.name: e.action for e in p.report.entries}
    assert actions == {"line": "skipped", "sheet": "mesh"}


def test_zero_scale_of_a_shared_geometry_shows_nothing_and_nothing_without_triangles():
    p = placement()
    mesh = quad()
    spheres = rtcore.Spheres(np.zeros((2, 3)), np.full(2, 0.1))
    flat = np.diag([1.0, 1.0, 0.0, 1.0])
    p.place("one", flat, "shared", [(mesh, None, 1)], "k", lambda: [mesh])
    p.place("two", np.eye(4), "shared", [(mesh, None, 2)], "k", lambda: [mesh])
    p.place("points", flat, "cloud", [(spheres, None, 3)], "c", lambda: [None])  # no triangles to flatten
    p.add_flattened()
    assert [o.name for o in p.scene.objects] == ["two"]
    reasons = {e.name: e.reason for e in p.report.entries}
    assert "used by 2 objects" in reasons["one"] and "line or a point" in reasons["points"]


def test_cached_makes_a_shape_once_and_reports_its_notes_for_every_user():
    p = placement()
    made = []

    def make(notes):
        made.append(1)
        notes.append("a note")
        return "mesh", quad()

    first = p.cached(("k",), ["obj", "instancer"], make)
    second = p.cached(("k",), ["other"], make)
    assert made == [1] and first is second
    assert p.cache.owners[("k",)] == {"obj", "instancer", "other"}
    assert [(e.name, e.reason) for e in p.report.entries] == [("obj", "a note"), ("other", "a note")]
    assert p.cache.invalidate(["instancer"]) == 1 and ("k",) not in p.cache.shapes
