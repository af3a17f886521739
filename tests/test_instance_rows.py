"""Hits on an instance array name their row (``Hits.instance``), and shading reads the row's
matrix and Object Info values there: the twins are the same placements as one
:class:`~rtcore.shapes.instance.Instance` object per row, each with its row's values."""

import json

import numpy as np
import pytest

from rtcore import Camera, Instance, Mesh, Scene, TraceOptions, itembuffer, material_nodes, materials, procedural, render, scenefile
from rtcore.shapes import instances
from tests.test_instances_grouped import _affine, array_twins, random_rays


def row_twins(seed: int, per_leaf: int, **values):
    """:func:`array_twins` and ``row_of`` (objects of ``alone`` + 1,): each object's row in its
    array (-1 for the floor and a miss)."""
    arrays, alone, owner = array_twins(seed, per_leaf, **values)
    row_of = [-1]
    for obj in arrays.objects[1:]:
        row_of += list(range(len(obj.shape)))
    return arrays, alone, owner, np.array(row_of + [-1])


@pytest.mark.parametrize("seed, accel, per_object", [(61, "bvh", False), (62, "grid", False), (63, "none", False),
                                                      (64, "bvh", True)])
def test_hits_name_their_row(seed, accel, per_object):
    """``Hits.instance`` is the row of the array hit, the twin's object's row (ties to the lower
    row, as the twin's go to the lower object); -1 on the floor and for a miss."""
    per_leaf = 40 if accel != "none" else 12
    arrays, alone, _, row_of = row_twins(seed, per_leaf)
    rays = random_rays(seed + 100, 8000)
    options = TraceOptions(accel=accel)
    hits = arrays.intersect(rays, options, per_object=per_object)
    twin = alone.intersect(rays, options, per_object=True)
    np.testing.assert_array_equal(hits.instance, row_of[twin.obj])
    on_arrays = hits.obj > 0
    assert len(np.unique(hits.instance[on_arrays])) > per_leaf // 2 and (hits.instance[~on_arrays] == -1).all()
    np.testing.assert_array_equal(twin.instance, -1)  # no array: no row


def test_rows_through_instances_of_an_array():
    """Objects that each place one instance array (a group of chains over it, traced at once)
    name the array's row, as their one-by-one twin does."""
    rng = np.random.default_rng(7)
    array = instances.InstanceArray(Mesh.icosphere(1), np.array([_affine(rng, "uniform") for _ in range(30)]))
    scene = Scene()
    for k in range(12):
        M = _affine(rng, "nonuniform")
        scene.add(Instance(array, M), name=f"copy{k}", index=1 + k)
    rays = random_rays(3, 8000)
    grouped, alone = scene.intersect(rays), scene.intersect(rays, per_object=True)
    assert scene._groups().groups  # (the objects were traced as a group)
    for name in ("obj", "t", "prim", "instance"):
        np.testing.assert_array_equal(getattr(grouped, name), getattr(alone, name), err_msg=name)
    assert len(np.unique(grouped.instance[grouped.hit])) > 10


def test_the_item_buffer_names_the_rows():
    """The item buffer's records name the row as the traversal's do (every field compared)."""
    from tests.test_item_buffer import FIELDS, assert_same_hits

    assert "instance" in FIELDS
    arrays, _, _, _ = row_twins(65, 50)
    camera = Camera.look_at((0, -9, 6), (0, 0, 0), width=80, height=60)
    frame = assert_same_hits(arrays, camera, TraceOptions())
    assert len(np.unique(frame.hits.instance)) > 30
    lean = itembuffer.frame_hits(arrays, camera, TraceOptions(), lean=True)
    np.testing.assert_array_equal(lean.hits.instance, itembuffer.frame_hits(arrays, camera, TraceOptions()).hits.instance)


def test_strips_of_the_item_buffer_name_the_rows(monkeypatch):
    """The frame in vertical strips on two forked workers, joined: every pixel's row the one
    process's."""
    from rtcore import tolerances
    from rtcore.itembuffer import strips

    monkeypatch.setattr(tolerances, "ITEM_BUFFER_STRIPS_MIN_TRIANGLES", 0)
    arrays, _, _, _ = row_twins(66, 40)
    camera = Camera.look_at((0, -9, 6), (0, 0, 0), width=64, height=48)
    one = itembuffer.frame_hits(arrays, camera, TraceOptions())
    joined = strips.frame_hits_on(arrays, camera, TraceOptions(), workers=2)
    ys, xs = (a.ravel() for a in np.mgrid[0:48, 0:64])
    np.testing.assert_array_equal(joined.at(xs, ys).instance, one.at(xs, ys).instance)
    assert len(np.unique(one.at(xs, ys).instance)) > 20


def valued_twins(seed: int, per_leaf: int = 40):
    """:func:`row_twins` whose arrays carry a random number and a colour per row, the twin's objects
    each their row's, every object under one material ``m`` (set by the caller)."""
    arrays, alone, owner, row_of = row_twins(seed, per_leaf)
    rng = np.random.default_rng(seed)
    for k, obj in enumerate(arrays.objects[1:], start=1):
        g = len(obj.shape)
        obj.shape = instances.InstanceArray(obj.shape.shape, obj.shape.world_from_object, rng.uniform(0, 1, g),
                                            rng.uniform(0, 1, (g, 4)))
        for twin, row in zip(np.flatnonzero(owner[:-1] == k), range(g)):
            alone.objects[twin].random = float(obj.shape.random[row])
            alone.objects[twin].color = tuple(obj.shape.colors[row])
    for obj in arrays.objects + alone.objects:
        obj.material = "m"
    arrays._top.clear()
    return arrays, alone


def _read(name: str):
    """The node reading ``name``: an Object Info output, a Texture Coordinate one (Position: the
    Geometry node's), a vector moved into [0, 1] by a Vector Math Multiply Add (DiffCol shows it)."""
    c = materials.Constant
    if name in procedural.OBJECT_INFO and name != "Location":
        return procedural.ObjectInfo(name)
    node = procedural.ObjectInfo(name) if name == "Location" else procedural.TextureCoordinate(name)
    return material_nodes.VectorMath("MULTIPLY_ADD", node, c((0.1, 0.1, 0.1)), c((0.5, 0.5, 0.5)), c(1.0))


@pytest.mark.parametrize("read", ["Random", "Color", "Alpha", "Location", "Object", "Normal", "Position"])
@pytest.mark.parametrize("camera_rays", ["item-buffer", "traverse"])
def test_per_instance_values_shade_as_the_rows_objects(read, camera_rays):
    """DiffCol of arrays whose material's Base Color reads Object Info (Random, Color, Alpha,
    Location), Texture Coordinate (Object, Normal) or Geometry Position equals the twin's, whose
    objects each hold their row's values and matrix: one value per instance, not the first row's
    for all."""
    arrays, alone = valued_twins(71)
    for scene in (arrays, alone):
        scene.materials["m"] = materials.Principled(base_color=_read(read))
    camera = Camera.look_at((0, -9, 6), (0, 0, 0), width=72, height=54)
    a = render(arrays, camera, ("diffcol", "index"), workers=1, camera_rays=camera_rays)
    b = render(alone, camera, ("diffcol", "index"), workers=1, camera_rays=camera_rays)
    np.testing.assert_array_equal(a["index"], b["index"])
    np.testing.assert_allclose(a["diffcol"], b["diffcol"], rtol=0, atol=1e-9)
    # One value per instance: many distinct colours on an array, not one for all its rows
    on_array = a["index"] == 2
    distinct = np.unique(np.round(a["diffcol"][on_array], 6), axis=0)
    assert len(distinct) > (10 if read in ("Random", "Color", "Alpha", "Location") else 100), len(distinct)


def test_scene_file_keeps_the_rows_values(tmp_path):
    """An array's rows' random numbers and colours are two .npz arrays of its entry; the file is
    version 6 (an array without them stays version 3) and renders the same once loaded."""
    arrays, _ = valued_twins(81, 20)
    arrays.materials["m"] = materials.Principled(base_color=procedural.ObjectInfo("Random"))
    camera = Camera.look_at((0, -9, 6), (0, 0, 0), width=40, height=30)
    path = scenefile.save(arrays, tmp_path / "arrays.json", camera=camera)
    data = json.loads(path.read_text())
    assert data["version"] == scenefile.VERSION_INSTANCE_VALUES
    assert all({"random", "colors"} <= set(e) for e in data["shapes"] if e["kind"] == "instances")
    loaded, cam, _ = scenefile.load(path)
    for a, b in zip(arrays.objects[1:], loaded.objects[1:]):
        np.testing.assert_array_equal(a.shape.random, b.shape.random)
        np.testing.assert_array_equal(a.shape.colors, b.shape.colors)
    np.testing.assert_array_equal(render(loaded, cam, ("diffcol",), workers=1)["diffcol"],
                                  render(arrays, camera, ("diffcol",), workers=1)["diffcol"])
    plain = Scene()
    plain.add(instances.InstanceArray(Mesh.icosphere(1), np.array([np.eye(4)] * 2)), index=1)
    assert json.loads(scenefile.save(plain, tmp_path / "plain.json").read_text())["version"] == scenefile.VERSION_INSTANCES


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(version=5), "unknown field 'random'"),
    (lambda d: d["shapes"][-1].update(random=[0.5]), r"random: expected shape \(2,\)"),
    (lambda d: d["shapes"][-1].update(random=[0.5, 1.5]), "random: row 1 holds NaN or infinite values or outside"),
    (lambda d: d["shapes"][-1].update(colors=[[1, 1, 1]] * 2), "colors"),
    (lambda d: d.update(version=7), "version 7 is not supported"),
])
def test_scene_file_refuses_bad_row_values(tmp_path, edit, message):
    """One line naming the field: values in a file older than version 6, of the wrong length or
    outside [0, 1]; a newer version than this rtcore reads."""
    scene = Scene()
    scene.add(instances.InstanceArray(Mesh.icosphere(1), np.array([np.eye(4)] * 2), random=[0.25, 0.75]), index=1)
    path = scenefile.save(scene, tmp_path / "scene.json")
    data = json.loads(path.read_text())
    data["shapes"][-1]["random"] = [0.25, 0.75]  # (inline, so that an edit can replace it)
    edit(data)
    path.write_text(json.dumps(data))
    with pytest.raises(scenefile.SceneFileError, match=message) as error:
        scenefile.load(path)
    assert "\n" not in str(error.value)


def test_instance_array_refuses_bad_row_values():
    with pytest.raises(ValueError, match=r"random: expected shape \(2,\)"):
        instances.InstanceArray(Mesh.icosphere(1), np.array([np.eye(4)] * 2), random=[0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="colors: row 0 holds NaN"):
        instances.InstanceArray(Mesh.icosphere(1), np.array([np.eye(4)] * 2), colors=[[np.nan] * 4, [1] * 4])
    rows = instances.InstanceArray(Mesh.icosphere(1), np.array([np.eye(4)] * 3), random=[0.1, 0.2, 0.3]).rows([2, 0])
    np.testing.assert_array_equal(rows.random, [0.3, 0.1])
    assert rows.colors is None


def test_placement_multiplies_the_chain_outermost_first():
    """:func:`instances.placement` of an Instance over an array over an Instance: ``A · W[row] · B``
    and its inverse, one per hit; the identity for a bare mesh."""
    rng = np.random.default_rng(3)
    A, B = _affine(rng, "shear"), _affine(rng, "negative")
    W = np.array([_affine(rng, "nonuniform") for _ in range(4)])
    mesh = Mesh.icosphere(1)
    shape = Instance(instances.InstanceArray(Instance(mesh, B), W, random=[0.1, 0.2, 0.3, 0.4]), A)
    placed = instances.placement(shape, np.array([2, 0, 3]))
    np.testing.assert_allclose(placed.world_from_object, A @ W[[2, 0, 3]] @ B, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(placed.object_from_world @ placed.world_from_object, np.broadcast_to(np.eye(4), (3, 4, 4)),
                               atol=1e-9)
    np.testing.assert_array_equal(placed.random, [0.3, 0.1, 0.4])
    bare = instances.placement(mesh, np.array([-1]))
    np.testing.assert_array_equal(bare.world_from_object, np.eye(4))
    assert bare.random is None and bare.colors is None
