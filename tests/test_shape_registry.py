"""A shape owns what it means: the scene file and explain loop over the registry of shape kinds.

A toy shape defined here (not in rtcore/shapes/) registers itself, saves and loads through the scene
file and explains itself, without a line of rtcore.scenefile or rtcore.explain knowing it; the
built-in kinds are all registered, and neither module names one. Also a mesh's named UV maps.
"""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import numpy as np
import pytest

from rtcore import Camera, Mesh, Scene, Sphere, render, scenefile
from rtcore.explain import explain
from rtcore.explain.text import to_text
from rtcore.scenefile import SceneFileError
from rtcore.shapes import base
from rtcore.shapes.kinds import kinds

ROOT = Path(__file__).resolve().parents[1]
BUILT_IN = ("box", "csg", "curves", "instance", "instances", "mesh", "plane", "quadric", "rectangle", "sphere", "spheres")


@pytest.fixture
def toy():
    """A ball with a tag array: a new kind, registered by being defined, removed afterwards."""

    class TaggedBall(Sphere):
        kind = "test-tagged-ball"
        FIELDS = (("centre", "r", "tags"), ("label",))

        def __init__(self, centre, r, tags, label=""):
            super().__init__(centre, r)
            self.tags = np.asarray(tags, dtype=np.int64)
            self.label = label

        def to_entry(self, out):
            return {"centre": out.vector(self.center), "r": float(self.radius), "tags": out.array("tags", self.tags),
                    "label": self.label}

        @classmethod
        def from_entry(cls, f, read):
            return cls(f["centre"].vector(3), f["r"].number(positive=True), read.array(f["tags"], "int", ((None,),)),
                       f["label"].string() if "label" in f else "")

        def explain(self, rays, options, ex):
            t = ex.number(self.intersect(rays, options).t)
            tmin, tmax = ex.ray_range(rays)
            return {"kind": self.kind, "r": float(self.radius), "tag_count": len(self.tags), "t": t,
                    "outcome": ex.classify([t], t, tmin, tmax)}

    yield TaggedBall
    base.KINDS.pop(TaggedBall.kind, None)


def _scene(cls):
    scene = Scene()
    scene.add(cls((0, 0, 1), 1.0, [3, 1, 4, 1, 5], label="pi"), name="toy", index=1)
    scene.add(Sphere((2.5, 0, 1), 0.7), name="plain", index=2)
    camera = Camera.look_at(eye=(0.5, -7, 2), target=(0.5, 0, 1), width=24, height=18, fov_deg=45)
    return scene, camera


def test_a_new_shape_round_trips_through_the_scene_file(toy, tmp_path):
    scene, camera = _scene(toy)
    path = scenefile.save(scene, tmp_path / "toy.json", camera)
    entry = json.loads(path.read_text())["shapes"][0]
    assert entry["kind"] == "test-tagged-ball" and entry["tags"] == {"npz": "shape0.tags"} and entry["label"] == "pi"
    loaded, cam, _ = scenefile.load(path)
    shape = loaded.objects[0].shape
    assert type(shape) is toy and shape.label == "pi"
    np.testing.assert_array_equal(shape.tags, [3, 1, 4, 1, 5])
    before = render(scene, camera, passes=("depth", "index"))
    after = render(loaded, cam, passes=("depth", "index"))
    for name in ("depth", "index"):
        np.testing.assert_array_equal(before[name], after[name])
    assert np.isfinite(before["depth"]).sum() > 20  # the toy is in the picture
    # Saved again: the same bytes
    again = scenefile.save(loaded, tmp_path / "again.json", cam)
    assert again.read_text() == path.read_text().replace("toy.npz", "again.npz").replace(
        json.loads(path.read_text())["arrays"]["sha256"], json.loads(again.read_text())["arrays"]["sha256"])


def test_a_new_shape_checks_its_own_fields(toy, tmp_path):
    scene, camera = _scene(toy)
    path = scenefile.save(scene, tmp_path / "toy.json", camera)
    data = json.loads(path.read_text())
    data["shapes"][0]["r"] = -1
    path.write_text(json.dumps(data))
    with pytest.raises(SceneFileError, match=r"toy.json: shapes\[0\].r: expected a positive number"):
        scenefile.load(path)
    data["shapes"][0]["r"] = 1
    data["shapes"][0]["colour"] = "red"
    path.write_text(json.dumps(data))
    with pytest.raises(SceneFileError, match=r"shapes\[0\]: unknown field 'colour' \(expected kind, centre, r, tags, label\)"):
        scenefile.load(path)


def test_a_new_shape_explains_itself(toy):
    scene, camera = _scene(toy)
    result = explain(scene, camera, 8, 9)
    found = re.findall(r"'kind': 'test-tagged-ball'[^}]*'tag_count': 5", repr(result))
    assert found, result
    assert "test-tagged-ball: r = 1, tag_count = 5" in to_text(result)


def test_a_kind_is_registered_once(toy):
    with pytest.raises(TypeError, match="shape kind 'test-tagged-ball' of .*Other is already .*TaggedBall's"):
        class Other(Sphere):
            kind = "test-tagged-ball"
            FIELDS = (("center", "radius"), ())


def test_the_built_in_kinds_are_registered_and_switched_on_nowhere_else():
    """Every built-in kind is in the registry; the scene file and explain import no shape class and
    compare no kind (the kind switches of SHAPE_FIELDS, _load_shape, _shape_entry and EXPLAINERS are gone)."""
    registry = kinds()
    assert set(BUILT_IN) <= set(registry)
    assert "convex-set" not in registry  # a base class without a scene-file form
    classes = {cls.__name__ for cls in registry.values()}
    for path in [*sorted((ROOT / "rtcore" / "scenefile").glob("*.py")), ROOT / "rtcore" / "explain" / "shapes.py"]:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        imported = {a.asname or a.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                    and "shapes" in (node.module or "") for a in node.names}
        assert not imported & classes, f"{path.name} imports the shape classes {sorted(imported & classes)}"
        # No kind by name ("sphere" is also a render option there: the sphere method)
        for kind in set(BUILT_IN) - {"sphere"}:
            assert not re.search(rf"""["']{kind}["']""", path.read_text(encoding="utf-8")), f"{path.name} names {kind!r}"


# -- a mesh's named UV maps ---------------------------------------------------------------------


def _uv_mesh(**kw):
    vertices = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)]
    faces = [(0, 1, 2), (1, 3, 2)]
    first = np.array([[[0, 0], [1, 0], [0, 1]], [[1, 0], [1, 1], [0, 1]]], float)
    second = np.array([(0.5, 0.5), (0.25, 0.5), (0.5, 0.25), (0.75, 0.75)])  # per vertex
    return Mesh(vertices, faces, uv_layers={"UVMap": first, "Lightmap": second}, **kw), first, second


def test_named_uv_layers_are_declared_fields():
    mesh, first, second = _uv_mesh(default_uv="Lightmap")
    assert list(mesh.uv_layers) == ["UVMap", "Lightmap"] and mesh.default_uv == "Lightmap"
    np.testing.assert_array_equal(mesh.uvs, second)  # the default map is the one a texture reads
    prim, uv = np.array([0, 1, -1]), np.array([[0.25, 0.25], [0.5, 0.25], [0.1, 0.1]])
    np.testing.assert_allclose(mesh.interpolate_uv(prim, uv, "UVMap"), [[0.25, 0.25], [0.75, 0.75], [0, 0]])
    np.testing.assert_allclose(mesh.interpolate_uv(prim, uv), mesh.interpolate_uv(prim, uv, "Lightmap"))
    np.testing.assert_array_equal(mesh.interpolate_uv(prim, uv, "Missing"), np.zeros((3, 2)))
    plain = _uv_mesh()[0]
    assert plain.default_uv == ""
    np.testing.assert_array_equal(plain.uvs, first)  # no default named: the first map
    with pytest.raises(ValueError, match="mesh default_uv: expected '' or one of the UV maps"):
        _uv_mesh(default_uv="Nope")
    with pytest.raises(ValueError, match="not both"):
        Mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)], uvs=np.zeros((3, 2)), uv_layers={"a": np.zeros((3, 2))})
    with pytest.raises(ValueError, match=r"mesh uv_layers\['b'\]: expected shape"):
        Mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)], uv_layers={"b": np.zeros((2, 2))})


def test_named_uv_layers_round_trip_through_the_scene_file(tmp_path):
    mesh, first, second = _uv_mesh(default_uv="Lightmap")
    scene = Scene()
    scene.add(mesh, name="quad")
    path = scenefile.save(scene, tmp_path / "uv.json")
    entry = json.loads(path.read_text())["shapes"][0]
    assert "uvs" not in entry and entry["default_uv"] == "Lightmap"
    assert entry["uv_layers"] == {"UVMap": {"npz": "shape0.uv0"}, "Lightmap": {"npz": "shape0.uv1"}}
    loaded = scenefile.load(path)[0].objects[0].shape
    assert list(loaded.uv_layers) == ["UVMap", "Lightmap"] and loaded.default_uv == "Lightmap"
    for name, values in (("UVMap", first), ("Lightmap", second)):
        np.testing.assert_array_equal(loaded.uv_layers[name], values)
    # A hand-written file: inline maps; an unknown default and both forms at once are one-line errors
    data = json.loads(path.read_text())
    data.pop("arrays")
    data["shapes"][0].update(vertices=mesh.vertices.tolist(), faces=mesh.faces.tolist(),
                             uv_layers={"A": second.tolist()}, default_uv="A")
    path.write_text(json.dumps(data))
    np.testing.assert_array_equal(scenefile.load(path)[0].objects[0].shape.uvs, second)
    for change, message in (({"default_uv": "B"}, r"shapes\[0\].default_uv: 'B' is not one of its uv_layers \(A\)"),
                            ({"uvs": second.tolist()}, r"shapes\[0\].uv_layers: a mesh has 'uvs' .* not both"),
                            ({"uv_layers": {"A": [[0, 0]]}}, r"shapes\[0\].uv_layers.A: inline array: expected shape")):
        path.write_text(json.dumps({**data, "shapes": [{**data["shapes"][0], **change}]}))
        with pytest.raises(SceneFileError, match=message):
            scenefile.load(path)
    # Version 1 files have no named maps
    path.write_text(json.dumps({**data, "version": 1}))
    with pytest.raises(SceneFileError, match="unknown field 'uv_layers'"):
        scenefile.load(path)


def test_an_unnamed_uv_map_saves_as_before(tmp_path):
    """A mesh with ``uvs`` (no names) is written as it always was: ``uvs``, no ``uv_layers``."""
    scene = Scene()
    scene.add(Mesh.uv_sphere(8, 4), name="ball")
    entry = json.loads(scenefile.save(scene, tmp_path / "s.json").read_text())["shapes"][0]
    assert list(entry) == ["kind", "vertices", "faces", "uvs", "smooth"]
