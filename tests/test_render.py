"""The passes of a render, against closed forms, and the tile machinery."""

import types

import numpy as np
import pytest

from rtcore import Camera, Cancelled, Material, Plane, Scene, Sphere, TraceOptions, render
from rtcore.render import tiles


@pytest.fixture
def ball_on_floor():
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 1), radius=1), name="ball", index=7, material="red")
    scene.add(Plane(normal=(0, 0, 1), d=0), name="floor", index=2)
    scene.materials["red"] = Material(base_color=(0.9, 0.1, 0.1))
    cam = Camera.look_at(eye=(0, -6, 2), target=(0, 0, 1), up=(0, 0, 1), fov_deg=40, width=64, height=48)
    return scene, cam


def test_api_example_shapes_and_dtypes(ball_on_floor):
    scene, cam = ball_on_floor
    out = render(scene, cam, passes=("depth", "index", "normal"))
    assert out["depth"].shape == (48, 64) and out["depth"].dtype == np.float64
    assert out["index"].shape == (48, 64) and np.issubdtype(out["index"].dtype, np.integer)
    assert set(np.unique(out["index"])) == {0, 2, 7}
    assert np.isinf(out["depth"][out["index"] == 0]).all()


def test_depth_is_planar_and_matches_the_floor_in_closed_form(ball_on_floor):
    scene, cam = ball_on_floor
    out = render(scene, cam, passes=("depth", "index", "position", "distance"))
    floor = out["index"] == 2
    assert floor.sum() > 100
    # Intersect each pixel's ray with z = 0 by hand: depth = (P - Loc)·Dir
    rays = cam.rays()
    D = rays.directions.reshape(48, 64, 3)
    O = rays.origins.reshape(48, 64, 3)
    t = -O[..., 2] / D[..., 2]
    P = O + D * t[..., None]
    np.testing.assert_allclose(out["position"][floor], P[floor], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out["depth"][floor], ((P - cam.Loc) @ cam.Dir)[floor], rtol=1e-12)
    np.testing.assert_allclose(out["distance"][floor], np.linalg.norm(P - cam.Loc, axis=-1)[floor], rtol=1e-12)


def test_normals_face_the_camera_and_are_unit(ball_on_floor):
    scene, cam = ball_on_floor
    out = render(scene, cam, passes=("normal", "index", "position"))
    hit = out["index"] > 0
    n = out["normal"][hit]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1, rtol=1e-12)
    view = out["position"][hit] - cam.Loc
    assert ((n * view).sum(axis=1) < 0).all()
    np.testing.assert_allclose(out["normal"][out["index"] == 2], np.tile((0, 0, 1), ((out["index"] == 2).sum(), 1)))


def test_combined_uses_the_material_and_the_world(ball_on_floor):
    scene, cam = ball_on_floor
    out = render(scene, cam, passes=("combined", "index"))
    rgba = out["combined"]
    assert rgba.dtype == np.float32 and rgba.shape == (48, 64, 4)
    ball = out["index"] == 7
    assert (rgba[ball][:, 0] > rgba[ball][:, 1]).all()  # red
    np.testing.assert_array_equal(rgba[out["index"] == 0][:, 3], 0)
    np.testing.assert_array_equal(rgba[out["index"] > 0][:, 3], 1)


def test_tiles_cover_every_pixel_once():
    cam = Camera.look_at((0, -5, 0), (0, 0, 0), width=130, height=70)
    cover = np.zeros((70, 130), int)
    for x0, y0, x1, y1 in tiles(cam, 32):
        cover[y0:y1, x0:x1] += 1
    assert (cover == 1).all()


def test_workers_and_tile_sizes_give_identical_images(ball_on_floor):
    scene, cam = ball_on_floor
    one = render(scene, cam, passes=("depth", "index", "normal"), tile_size=64)
    two = render(scene, cam, passes=("depth", "index", "normal"), workers=2, tile_size=16)
    for name in one:
        np.testing.assert_array_equal(one[name], two[name])


def test_tile_batches_group_consecutive_tiles_within_the_ray_budget(monkeypatch):
    from rtcore import tolerances
    from rtcore.render import tile_batches

    cam = Camera.look_at((0, -5, 0), (0, 0, 0), width=100, height=48)
    tile_list = tiles(cam, 16)  # 7 x 3 tiles, the last column 4 px wide
    monkeypatch.setattr(tolerances, "TILE_BATCH_RAYS", 16 * 16 * 3)
    batches = tile_batches(tile_list, ("depth",))
    assert [t for b in batches for t in b] == tile_list  # every tile once, in order (blocks of 1 x 3)
    assert all(sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in b) <= 16 * 16 * 3 for b in batches)
    assert max(len(b) for b in batches) == 3
    # four tiles a batch: blocks of 2 x 2 tiles, each a rectangle of the image
    monkeypatch.setattr(tolerances, "TILE_BATCH_RAYS", 16 * 16 * 4)
    blocks = tile_batches(tile_list, ("depth",))
    assert sorted(t for b in blocks for t in b) == sorted(tile_list) and max(len(b) for b in blocks) == 4
    for b in blocks:
        box = np.array(b)
        width, height = box[:, 2].max() - box[:, 0].min(), box[:, 3].max() - box[:, 1].min()
        assert width * height == sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in b) and height <= 32, b
    monkeypatch.setattr(tolerances, "TILE_BATCH_RAYS", 16 * 16 * 3)
    # ray tracing's combined goes one tile a batch; samples shrink a batch of combined
    assert all(len(b) == 1 for b in tile_batches(tile_list, ("combined",), mode="trace"))
    assert all(len(b) == 1 for b in tile_batches(tile_list, ("combined",), samples=3))
    assert max(len(b) for b in tile_batches(tile_list, ("depth",), samples=3)) == 3
    # two workers: at least TILE_BATCHES_PER_WORKER batches each (21 tiles -> 2 a batch)
    two = tile_batches(tile_list, ("depth",), workers=2)
    assert len(two) >= 2 * tolerances.TILE_BATCHES_PER_WORKER and max(len(b) for b in two) == 2
    monkeypatch.setattr(tolerances, "TILE_BATCH_RAYS", 1)  # a tile larger than the budget: alone
    assert all(len(b) == 1 for b in tile_batches(tile_list, ("depth",)))


@pytest.mark.parametrize("mode", ["cast", "trace"])
def test_batched_tiles_give_the_images_of_tiles_cast_one_by_one(ball_on_floor, monkeypatch, mode):
    """Every pass (counters, combined with jittered samples) is the same whether the tiles'
    rays are traced together or tile by tile."""
    import importlib

    from rtcore import tolerances
    from rtcore.passes import PASSES

    render_module = importlib.import_module("rtcore.render")  # the module (rtcore.render is also the function)

    scene, cam = ball_on_floor
    names = tuple(PASSES)
    calls = []
    cast_tiles = render_module.cast_tiles
    monkeypatch.setattr(render_module, "cast_tiles", lambda *a, **k: calls.append(len(a[3])) or cast_tiles(*a, **k))
    monkeypatch.setattr(tolerances, "TILE_BATCH_RAYS", 1)
    alone = render(scene, cam, passes=names, tile_size=16, samples=2, mode=mode)
    assert calls == [1] * 12
    calls.clear()
    monkeypatch.setattr(tolerances, "TILE_BATCH_RAYS", 10**9)
    batched = render(scene, cam, passes=[n for n in names if n != "combined"], tile_size=16, samples=2, mode=mode)
    assert calls == [12]
    for name in batched:
        np.testing.assert_array_equal(batched[name], alone[name], err_msg=name)
    if mode == "cast":  # the headlight's combined is batched too (two samples: half the rays a batch)
        calls.clear()
        both = render(scene, cam, passes=("combined",), tile_size=16, samples=2, mode=mode)
        assert calls == [12]
        np.testing.assert_array_equal(both["combined"], alone["combined"])


def test_region_renders_only_the_window(ball_on_floor):
    scene, cam = ball_on_floor
    full = render(scene, cam, passes=("depth", "index"))
    part = render(scene, cam, passes=("depth", "index"), region=(10, 5, 40, 30))
    np.testing.assert_array_equal(part["index"][5:30, 10:40], full["index"][5:30, 10:40])
    outside = np.ones((48, 64), bool)
    outside[5:30, 10:40] = False
    assert (part["index"][outside] == 0).all() and np.isinf(part["depth"][outside]).all()
    with pytest.raises(ValueError, match="region"):
        render(scene, cam, region=(0, 0, 65, 48))


def test_cancel_stops_between_tiles(ball_on_floor):
    scene, cam = ball_on_floor
    calls = []
    with pytest.raises(Cancelled, match="after 2 of"):
        render(scene, cam, tile_size=16, progress=lambda *a: calls.append(a), cancel=types.SimpleNamespace(is_set=lambda: len(calls) >= 2))
    assert len(calls) == 2


def test_unknown_pass_and_option_name_the_value(ball_on_floor):
    scene, cam = ball_on_floor
    with pytest.raises(ValueError, match="'albedo'"):
        render(scene, cam, passes=("albedo",))
    with pytest.raises(ValueError, match="accel='kdtree'"):
        render(scene, cam, options=TraceOptions(accel="kdtree"))


@pytest.mark.parametrize("sphere", ["algebraic", "geometric"])
def test_every_accelerator_renders_the_same_image(ball_on_floor, sphere):
    scene, cam = ball_on_floor
    ref = render(scene, cam, passes=("depth", "index", "normal"), options=TraceOptions(accel="none", sphere=sphere))
    for accel in ("bounds", "grid", "octree", "bvh"):
        out = render(scene, cam, passes=("depth", "index", "normal"), options=TraceOptions(accel=accel, sphere=sphere))
        for name in ref:
            np.testing.assert_array_equal(out[name], ref[name], err_msg=f"{accel} {name}")


# -- each list of choices is defined once -------------------------------------------------


def _string_literals(tree):
    """(line, set of strings) of every tuple, list or set literal of two or more strings."""
    import ast

    for node in ast.walk(tree):
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)) and len(node.elts) >= 2 and all(
            isinstance(e, ast.Constant) and isinstance(e.value, str) for e in node.elts
        ):
            yield node.lineno, {e.value for e in node.elts}


def test_no_module_of_rtcore_spells_out_a_list_of_choices_again():
    """Passes, structures, sphere and triangle tests, spawn rules and the quadric letters each
    have one home; a literal made of their names anywhere else in ``rtcore/`` is a second copy."""
    import ast
    from pathlib import Path

    import rtcore
    from rtcore.passes import PASSES
    from rtcore.accel import available
    from rtcore.rays import SPAWN_RULES, SPHERE_METHODS, TRIANGLE_TESTS
    from rtcore.shapes.quadric import COEFFICIENTS

    root = Path(rtcore.__file__).parent
    # The structure names have no literal home at all: the registry (accel/__init__.py) holds classes
    homes = {"rays.py": (SPHERE_METHODS, TRIANGLE_TESTS, SPAWN_RULES), "passes.py": (tuple(PASSES),),
             "accel/__init__.py": (available(),),
             "shapes/quadric.py": (COEFFICIENTS,)}
    copies = []
    for path in sorted(root.rglob("*.py")):
        where = path.relative_to(root).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for line, names in _string_literals(tree):
            for home, lists in homes.items():
                if where != home and any(names <= set(choices) for choices in lists):
                    copies.append(f"{where}:{line}: {sorted(names)} (defined in {home})")
        copies += [f"{where}:{node.lineno}: 'ABCDEFGHIJ' (defined in shapes/quadric.py)" for node in ast.walk(tree)
                   if isinstance(node, ast.Constant) and node.value == "".join(COEFFICIENTS)]
    assert not copies, "\n".join(copies)


def test_every_choice_has_an_implementation():
    from rtcore import accel, rays
    from rtcore.rays import TRIANGLE_TESTS
    from rtcore.shapes import triangles

    # The structure names are the registry's alone, in the lecture's order
    assert accel.available() == ("none", "bounds", "grid", "octree", "bvh")
    assert not hasattr(rays, "ACCELERATORS")
    lo, hi = np.zeros((2, 3)), np.ones((2, 3))
    for name in accel.available():
        assert accel.build(name, lo, hi).name == name
    assert set(TRIANGLE_TESTS) <= set(triangles.TESTS)


def test_an_unknown_structure_is_an_error_naming_the_known_ones():
    from rtcore import accel, options

    known = "available are none, bounds, grid, octree, bvh"
    with pytest.raises(ValueError, match=f"accel='kdtree': {known}"):
        accel.build_cached({}, "kdtree", lambda: (np.zeros((1, 3)), np.ones((1, 3))))
    with pytest.raises(ValueError, match=known):
        options.trace_options({"accel": "kdtree"})
    # A scene with no structure to build still says so (checked before any build)
    with pytest.raises(ValueError, match=known):
        Scene().prepare(TraceOptions(accel="kdtree"))
