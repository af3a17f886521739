"""Issue 22, unbounded work from a small input: shape trees, sizes, frames,
memory and array references are bounded before any work (rtcore/limits.py)."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from rtcore import CSG, Camera, Instance, Scene, Sphere, cli, limits, render, scenefile, tolerances
from rtcore.distributed.frames import parse_frames
from rtcore.scenefile import SceneFileError

ROOT = Path(__file__).resolve().parents[1]
I4 = np.eye(4).tolist()


def scene_json(shapes, root=None):
    return {"format": "rtcore-scene", "version": 1,
            "camera": {"model": "look_at", "eye": [0, -5, 0], "target": [0, 0, 0], "width": 16, "height": 12},
            "shapes": shapes, "objects": [{"name": "o", "shape": len(shapes) - 1 if root is None else root}]}


def self_union(levels):
    """A CSG union of a shape with itself, nested: 2 KB of JSON, 2^levels evaluations per ray."""
    return [{"kind": "sphere", "center": [0, 0, 0], "radius": 1}] + [
        {"kind": "csg", "op": "union", "a": k, "b": k} for k in range(levels)]


def instance_of_itself(levels):
    """Each level: the union of the previous level and an instance of it."""
    shapes = [{"kind": "sphere", "center": [0, 0, 0], "radius": 1}]
    for _ in range(levels):
        shapes.append({"kind": "instance", "shape": len(shapes) - 1, "matrix": I4})
        shapes.append({"kind": "csg", "op": "union", "a": len(shapes) - 1, "b": len(shapes) - 2})
    return shapes


def chain(depth, kind):
    shapes = [{"kind": "sphere", "center": [0, 0, 0], "radius": 1}, {"kind": "sphere", "center": [0.5, 0, 0],
                                                                         "radius": 1}]
    for _ in range(depth):
        k = len(shapes) - 1
        shapes.append({"kind": "csg", "op": "union", "a": k, "b": 0} if kind == "csg"
                      else {"kind": "instance", "shape": k, "matrix": I4})
    return shapes


def write(tmp_path, data, name="s.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error" not in err, err
    return err


# -- shape trees --------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["validate", "render", "explain"])
@pytest.mark.parametrize("build, where", [(lambda: self_union(40), "shapes[13]"),
                                          (lambda: instance_of_itself(40), "shapes[24]")])
def test_shared_subtrees_that_double_the_work_are_refused_in_one_line(tmp_path, capsys, command, build, where):
    path = write(tmp_path, scene_json(build()))
    assert path.stat().st_size < 8192  # a few KB
    argv = {"validate": ["validate", str(path)], "render": ["render", str(path), "-o", str(tmp_path / "o.png")],
            "explain": ["explain", str(path), "--pixel", "1", "1"]}[command]
    start = time.perf_counter()
    assert cli.main(argv) == 1
    assert time.perf_counter() - start < 60  # it never finished before
    err = one_line(capsys)
    assert f"{where}: the shape tree expands to" in err and "the limit is 10,000" in err, err


def test_a_shared_subtree_within_the_budget_still_renders(tmp_path, capsys):
    path = write(tmp_path, scene_json(self_union(6)))
    assert cli.main(["validate", str(path)]) == 0


@pytest.mark.parametrize("kind", ["csg", "instance"])
def test_deep_chains_are_refused_with_the_depth_named(tmp_path, capsys, kind):
    path = write(tmp_path, scene_json(chain(1000, kind)))
    assert cli.main(["validate", str(path)]) == 1
    assert "shapes[101]: instances and CSG nodes nested 101 deep; the limit is 100" in one_line(capsys)
    path = write(tmp_path, scene_json(chain(limits.MAX_SHAPE_DEPTH - 2, kind)))
    assert cli.main(["render", str(path), "-o", str(tmp_path / "o.png"), "--width", "8", "-q"]) == 0


def test_shape_tree_measures_any_depth_without_recursion():
    shape = Sphere((0, 0, 0), 1)
    for _ in range(20_000):
        shape = Instance(shape, np.eye(4))
    assert limits.shape_tree(shape, {}) == (20_001, 20_001)
    twice = Sphere((0, 0, 0), 1)
    for _ in range(60):
        twice = CSG("union", twice, twice)
    assert limits.shape_tree(twice, {}) == (61, 2**61 - 1)


# -- sizes and frames ---------------------------------------------------------------------


@pytest.mark.parametrize("field, value", [("width", 2**70), ("width", 1e308), ("height", 65537)])
def test_camera_sizes_beyond_blenders_limit_are_field_errors(tmp_path, field, value):
    data = scene_json(self_union(0))
    data["camera"][field] = value
    with pytest.raises(SceneFileError, match=f"camera.{field}: expected an (integer <= 65536|integer)"):
        scenefile.load(write(tmp_path, data))


@pytest.mark.parametrize("option", [["--width", "100000"], ["--height", "65537"], ["--width", "1e308"]])
def test_width_options_beyond_the_limit_are_usage_errors(tmp_path, capsys, option):
    path = write(tmp_path, scene_json(self_union(0)))
    with pytest.raises(SystemExit) as stop:
        cli.main(["render", str(path), "-o", str(tmp_path / "o.png")] + option)
    assert stop.value.code == 2
    assert "expected 1 to 65536 pixels (Blender's limit)" in one_line(capsys)


def test_a_resize_that_pushes_the_other_side_past_the_limit_is_refused(tmp_path):
    data = scene_json(self_union(0))
    data["camera"].update(width=10, height=60000)
    with pytest.raises(Exception, match="resized image height 6000000: expected 1 to 65536"):
        scenefile.load(write(tmp_path, data), width=1000)


def test_a_billion_frames_are_refused_before_the_list_is_built():
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="frames go from -1048574 to 1048574"):
            parse_frames("1-1000000000")
        assert tracemalloc.get_traced_memory()[1] < 1 << 20
    finally:
        tracemalloc.stop()
    assert parse_frames("1048570-1048574") == [1048570, 1048571, 1048572, 1048573, 1048574]


@pytest.mark.parametrize("option", [["--width", "100000"], ["--frame", "99999999999"], ["--frames", "1-1000000000"],
                                    ["--max-depth", "-1"]])
def test_blend_options_beyond_the_limits_are_refused_before_blender_starts(tmp_path, option):
    pytest.importorskip("bpy")
    blend = sorted((ROOT / "blend").glob("*.blend"))[0]
    done = subprocess.run([sys.executable, "-m", "rtcore", "render", str(blend), "-o", str(tmp_path / "o.exr")]
                          + option, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "internal error" not in done.stderr, done.stderr
    assert not (tmp_path / "o.exr").exists()


# -- memory -------------------------------------------------------------------------------


def test_a_render_beyond_the_machines_memory_is_refused_before_it_starts(tmp_path, capsys, monkeypatch):
    data = scene_json(self_union(0))
    data["camera"].update(width=65536, height=65536)
    path = write(tmp_path, data)
    monkeypatch.setattr(limits, "available_memory", lambda: 16 * 2**30)
    tracemalloc.start()
    try:
        assert cli.main(["render", str(path), "-o", str(tmp_path / "o.exr"), "--workers", "1"]) == 1
        assert tracemalloc.get_traced_memory()[1] < 64 << 20  # nothing was allocated for it
    finally:
        tracemalloc.stop()
    err = one_line(capsys)
    need = limits.gib(limits.render_memory(65536, 65536, ("combined", "depth", "index", "normal", "position"),
                                           workers=1))
    assert f"a 65536x65536 render of combined, depth, index, normal, position needs about {need}" in err, err
    assert "16.0 GiB is available" in err


@pytest.mark.parametrize("passes, suffix", [(("combined",), ".png"), (("combined", "depth", "index", "normal",
                                                                        "position"), ".exr")])
def test_the_memory_estimate_covers_what_a_render_uses(tmp_path, passes, suffix):
    from rtcore.io.images import write_passes

    scene = Scene()
    scene.add(Sphere((0, 0, 0), 1), name="ball", index=1)
    camera = Camera.look_at(eye=(0, -5, 0), target=(0, 0, 0), width=320, height=240)
    estimate = limits.render_memory(320, 240, passes, tile_size=64, suffix=suffix)
    tracemalloc.start()
    try:
        images = render(scene, camera, passes, tile_size=64)
        write_passes(tmp_path / f"o{suffix}", images)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= estimate, (peak, estimate)
    assert estimate < 8 * peak  # and is not a wild over-estimate


# -- array references ---------------------------------------------------------------------


def npz_scene(tmp_path, references):
    vertices = np.zeros((300, 3))
    np.savez(tmp_path / "s.npz", v=vertices, f=np.zeros((1, 3), np.int32))
    shapes = [{"kind": "mesh", "vertices": {"npz": "v"}, "faces": {"npz": "f"}} for _ in range(references)]
    data = scene_json(shapes)
    data["arrays"] = {"file": "s.npz"}
    data["objects"] = [{"shape": k} for k in range(references)]
    return write(tmp_path, data)


def test_array_references_share_one_budget(tmp_path, monkeypatch):
    monkeypatch.setattr(tolerances, "MAX_ARRAY_ELEMENTS", 2000)
    scene, _, _ = scenefile.load(npz_scene(tmp_path, 2))  # 2 x (900 + 3) elements
    with pytest.raises(SceneFileError, match=r"shapes\[2\]\.vertices: array 'v': the arrays referenced so far hold "
                                             r"2,706 elements, over the budget of 2,000"):
        scenefile.load(npz_scene(tmp_path, 6))


def test_each_member_is_loaded_once(tmp_path, monkeypatch):
    from rtcore.scenefile import arrays

    loads = []
    real = arrays.NpzArrays.load
    monkeypatch.setattr(arrays.NpzArrays, "load", lambda self, key, node: loads.append(key) or real(self, key, node))
    scene, _, _ = scenefile.load(npz_scene(tmp_path, 6))
    assert sorted(loads) == ["f", "v"]
    assert len({id(o.shape.vertices) for o in scene.objects}) <= 6
