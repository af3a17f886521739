"""Issue 22: the internal errors of hostile fields are now one-line field errors."""

from __future__ import annotations

import json

import pytest

from rtcore import cli

from .field_sweep import base_scenes, mutated


def render(tmp_path, capsys, data, *extra, mode="trace"):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    try:
        status = cli.main(["render", str(path), "-o", str(tmp_path / "o.png"), "-q", "--mode", mode, *extra])
    except SystemExit as exc:
        status = exc.code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error" not in err, err
    return status, err


@pytest.mark.parametrize("scene, path, value, message", [
    ("lecture", ("objects", 0, "index"), 2**70, "objects[0].index: expected an integer of at most 63 bits"),
    ("lecture", ("objects", 0, "index"), 2**24 + 1, "objects[0].index: expected an integer <= 16777216"),
    ("lecture", ("lights", 2, "matrix"), [[0, 0, 0, 1], [0, 0, 0, 2], [0, 0, 0, 3], [0, 0, 0, 1]],
     "lights[2].matrix: a spot light's matrix is singular"),
    ("blender", ("camera", "lens"), 0, "camera.lens: expected a positive number"),
    ("lecture", ("camera", "Dir"), [0, 0, 0], "camera.Dir: expected a direction, got the zero vector"),
    ("look_at", ("camera", "fov_deg"), 180, "camera.fov_deg: expected a number below 180"),
    ("lecture", ("shapes", 2, "radius"), 1e308, "shapes[2].radius: expected a number from -1e+15 to 1e+15"),
    ("lecture", ("shapes", 2, "radius"), 5e-324, "shapes[2].radius: expected a positive number (at least 1e-12)"),
    ("lecture", ("shapes", 5, "vertices", 0, 0), 1e300, "shapes[5].vertices: holds values beyond +-1e+15"),
])
def test_hostile_fields_are_field_errors(tmp_path, capsys, scene, path, value, message):
    status, err = render(tmp_path, capsys, mutated((scene, path, value)))
    assert status == 1 and message in err, err


def test_max_depth_below_zero_is_a_usage_error(tmp_path, capsys):
    status, err = render(tmp_path, capsys, base_scenes()["lecture"], "--max-depth", "-1")
    assert status == 2 and "expected 0 to 1024 bounces" in err


@pytest.mark.parametrize("special", ["/dev/zero", "fifo", "directory"])
def test_a_scene_that_is_not_a_regular_file_is_one_line(tmp_path, capsys, special):
    import os

    path = {"/dev/zero": "/dev/zero", "fifo": str(tmp_path / "f.json"), "directory": str(tmp_path)}[special]
    if special == "fifo":
        os.mkfifo(path)
    assert cli.main(["validate", path]) == 1  # /dev/zero read for ever before
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ("not a regular file" in err or "is a directory" in err), err


def test_a_scene_file_over_the_size_limit_is_refused_without_reading_it(tmp_path, capsys, monkeypatch):
    import tracemalloc

    from rtcore import scenefile

    path = tmp_path / "big.json"
    path.write_text(" " * 5000 + "{}")
    monkeypatch.setattr(scenefile, "MAX_SCENE_BYTES", 4096)
    tracemalloc.start()
    try:
        assert cli.main(["validate", str(path)]) == 1
        assert tracemalloc.get_traced_memory()[1] < 1 << 20  # read(MAX + 1) once allocated 256 MiB
    finally:
        tracemalloc.stop()
    assert "larger than 0 MiB of JSON" in capsys.readouterr().err
