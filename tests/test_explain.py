"""``rtcore explain``: its numbers are the renderer's (issue 15, must show 1).

On 200 random pixels of 10 random seeded scenes (every primitive, instances,
CSG, meshes; tests/scenes_random.py) the explained winner, ``t``, point and
planar depth equal :func:`rtcore.render.render`'s passes to the last bit, with
``accel="none"`` every object is listed and tested, each object's own ``t``
picks the same winner, and in trace mode the colour equals the rendered
pixel's and the tree's contributions add up to it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtcore.explain import explain
from rtcore.explain.text import to_json, to_text
from rtcore.explain.tree import contributions
from rtcore.rays import TraceOptions
from rtcore.render import render
from tests.scenes_random import random_scene

SEEDS = range(10)
PIXELS_PER_SCENE = 20
PASSES = ("combined", "depth", "object", "index", "position", "visits", "tests")


def _pixels(seed, camera, objects=None):
    """Random pixels; given the object pass, three in four of them on objects other than the floor."""
    rng = np.random.default_rng(1000 + seed)
    xs = rng.integers(0, camera.width, PIXELS_PER_SCENE)
    ys = rng.integers(0, camera.height, PIXELS_PER_SCENE)
    if objects is not None:
        on_objects = np.argwhere(objects > 0)
        pick = on_objects[rng.choice(len(on_objects), PIXELS_PER_SCENE * 3 // 4, replace=False)]
        ys[: len(pick)], xs[: len(pick)] = pick[:, 0], pick[:, 1]
    return list(zip(xs.tolist(), ys.tolist()))


def _winner_of_entries(entries):
    """(object, t) of the nearest tested object, ties to the first (as Scene.intersect)."""
    best, best_t = -1, np.inf
    for entry in entries:
        if entry["t"] < best_t:
            best, best_t = entry["object"], entry["t"]
    return best, best_t


def _check_against_render(result, images, x, y):
    hit = result["hit"]
    assert (hit["object"] if hit else -1) == images["object"][y, x]
    assert (hit["index"] if hit else 0) == images["index"][y, x]
    if hit:
        assert hit["depth"] == images["depth"][y, x]
        assert hit["point"] == images["position"][y, x].tolist()
    else:
        assert images["depth"][y, x] == np.inf
    assert result["top_level"]["visits"] == images["visits"][y, x]
    assert result["top_level"]["tests"] == images["tests"][y, x]
    assert np.array_equal(np.float32(result["pixel_passes"]["combined"]), images["combined"][y, x])
    # Each object's own test picks the same winner at the same t
    obj, t = _winner_of_entries(result["objects"])
    assert obj == (hit["object"] if hit else -1)
    if hit:
        assert t == hit["t"]


#: The tile size of the comparison: explain renders its pixel's whole tile, so small tiles make it
#: cheap (the 40x30 image in one tile of the default 128 cost 1.4 s a pixel; a seed's test took
#: x2.4 less time with tiles of 8, x1.3 less again with 4), and 80 tiles put the pixels at every
#: offset of a tile (with one tile the tile lookup was never exercised)
TILE = 4


@pytest.mark.parametrize("seed", SEEDS)
def test_explain_agrees_with_render(seed):
    scene, camera = random_scene(seed)
    for accel, mode in (("none", "cast"), ("bvh", "trace")):
        images = render(scene, camera, PASSES, options=TraceOptions(accel=accel), mode=mode, tile_size=TILE)
        for x, y in _pixels(seed, camera, images["object"]):
            result = explain(scene, camera, x, y, options=TraceOptions(accel=accel), mode=mode, tile_size=TILE)
            _check_against_render(result, images, x, y)
            if accel == "none":
                assert [e["object"] for e in result["objects"]] == list(range(len(scene.objects)))
                assert all(e["tested"] for e in result["objects"])
            if mode == "trace":
                colour = np.asarray(result["tree"]["colour"], dtype=np.float32)
                assert np.array_equal(colour, images["combined"][y, x])
                # The tree's float64 contributions add up to the float32 pixel, to its rounding
                total = contributions(result["tree"]["root"])
                assert np.all(np.abs(total - colour[:3]) <= np.spacing(np.float32(np.maximum(total, 1e-30)))), \
                    (total, colour)
            json.loads(to_json(result))
            assert f"pixel ({x}, {y})" in to_text(result)


def _tests_of(test):
    """Every shape test in a test's tree (instances' children, CSG operands)."""
    yield test
    for key in ("child", "operand_a", "operand_b"):
        if key in test:
            yield from _tests_of(test[key])


def test_each_test_s_numbers_give_its_t():
    """The printed numbers are the test's: a sphere's t is one of its roots, a mesh's
    t is the nearest of its triangles' t, a plane's t its t_plane."""
    seen = set()
    for seed in SEEDS:
        scene, camera = random_scene(seed)
        objects = render(scene, camera, ("object",))["object"]
        for x, y in _pixels(seed, camera, objects):
            for method in ("algebraic", "geometric"):
                # (tile_size=1: the tests' numbers do not depend on the tile; its passes are not read here)
                result = explain(scene, camera, x, y, options=TraceOptions(accel="none", sphere=method), tile_size=1)
                for entry in result["objects"]:
                    for test in _tests_of(entry["test"]):
                        if test["outcome"] != "hit":
                            continue
                        seen.add(test["kind"])
                        if test["kind"] == "sphere":
                            assert test["t"] in test["roots"]
                        elif test["kind"] == "plane":
                            assert test["t"] == test["t_plane"]
                        elif test["kind"] == "mesh":
                            assert test["t"] == min(tri["t"] for tri in test["tested"])
                            assert test["triangle"] in [tri["triangle"] for tri in test["tested"]
                                                        if tri["outcome"] == "hit"]
                        elif test["kind"] == "box":
                            assert test["t"] in (test["tnear"], test["tfar"])
    assert {"sphere", "plane", "mesh", "box", "quadric", "instance", "csg", "rectangle"} <= seen


def test_outcomes_name_the_lecture_s_cases():
    """A ray looking up at the sky meets the floor behind it; a ray past a sphere:
    passes by; a mesh's triangles missed: outside the triangle, with the deciding comparison."""
    codes, want_codes = set(), {"hit", "passes_by", "behind", "outside_triangle"}
    decided, want_decided = set(), {"u = P·U1 - u0 < 0", "v = P·V1 - v0 < 0", "u + v > 1"}

    def every_third_pixel():
        for seed in (0, 1, 2):
            scene, camera = random_scene(seed)
            for x, y in np.ndindex(camera.width // 3, camera.height // 3):
                yield scene, camera, 3 * x, 3 * y

    for scene, camera, x, y in every_third_pixel():
        # The scan ends once every case is seen (the verdict is the full scan's); tile_size=1: the
        # outcomes do not depend on the tile, whose passes are not read here
        if want_codes <= codes and want_decided <= decided:
            break
        for entry in explain(scene, camera, x, y, options=TraceOptions(accel="none"), tile_size=1)["objects"]:
            for test in _tests_of(entry["test"]):
                codes.add(test["outcome"])
                for tri in test.get("tested", []):
                    decided.add(tri.get("decided_by"))
    assert want_codes <= codes
    assert want_decided <= decided


# -- the command line ---------------------------------------------------------------------------


def _run(*argv):
    import contextlib
    import io

    from rtcore.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def test_command_line_prints_text_and_json(tmp_path):
    from rtcore import scenefile

    scene, camera = random_scene(3)
    path = scenefile.save(scene, tmp_path / "scene.json", camera=camera)
    images = render(scene, camera, ("object", "depth"), options=TraceOptions(accel="grid", sphere="geometric"))
    y, x = np.argwhere(images["object"] > 0)[0]
    status, out, err = _run("explain", path, "--pixel", x, y, "--json", "--accel", "grid", "--sphere", "geometric")
    assert status == 0, err
    result = json.loads(out)
    assert result["hit"]["object"] == images["object"][y, x]
    assert result["hit"]["depth"] == images["depth"][y, x]
    assert result["options"]["accel"] == "grid" and result["options"]["sphere"] == "geometric"
    status, out, err = _run("explain", path, "--pixel", x, y, "--mode", "trace", "--max-depth", 2)
    assert status == 0, err
    assert "ProjDist" in out and "rays (§1, traced backwards)" in out and "hit: " in out
    # A render in tiles of 16 draws its soft lights' samples per tile of 16: so does explain
    small = render(scene, camera, ("combined",), mode="trace", tile_size=16)["combined"]
    status, out, err = _run("explain", path, "--pixel", x, y, "--mode", "trace", "--tile-size", 16, "--json")
    assert status == 0, err
    assert np.array_equal(np.float32(json.loads(out)["pixel_passes"]["combined"]), small[y, x])


@pytest.mark.parametrize("argv, words", [
    (["--pixel", 40, 0], "outside the 40x30 image"),
    (["--pixel", 0, 0, "--plot", "out.exr"], "unsupported output format"),
])
def test_command_line_errors_are_one_line(tmp_path, argv, words):
    from rtcore import scenefile

    scene, camera = random_scene(3)
    path = scenefile.save(scene, tmp_path / "scene.json", camera=camera)
    status, out, err = _run("explain", path, *argv)
    assert status == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith("rtcore: error: ") and words in err, err


def test_plot_draws_the_pixel_s_rays(tmp_path):
    from rtcore import scenefile
    from rtcore.explain.plot import plot_explanation
    from rtcore.io.images import read_png

    scene, camera = random_scene(5)
    images = render(scene, camera, ("object",))
    y, x = np.argwhere(images["object"] > 0)[0]
    result = explain(scene, camera, x, y, mode="trace", options=TraceOptions(accel="none"))
    path = plot_explanation(scene, result, tmp_path / "plot.png")
    pixels = read_png(path)
    assert pixels.shape[0] > 300 and pixels.shape[1] > 600 and pixels.std() > 0
    # The command line writes the same kind of picture
    saved = scenefile.save(scene, tmp_path / "scene.json", camera=camera)
    status, out, err = _run("explain", saved, "--pixel", x, y, "--plot", tmp_path / "cli.png", "--json")
    assert status == 0, err
    assert json.loads(out)["pixel"] == [int(x), int(y)]
    assert (tmp_path / "cli.png").stat().st_size > 10_000
