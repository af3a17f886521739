"""The headless command line on .blend files (issue 5, must-show 4 and 5).

Every test runs ``python -m rtcore ...`` in a subprocess, as a user would.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
BLEND = ROOT / "blend"
MARKER_ENV = "RTCORE_TEST_MARKER"


def rtcore(*args, env=None, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "rtcore", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, env={**os.environ, **(env or {})})


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def assert_one_line_error(done, *words):
    assert done.returncode != 0, done.stdout
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("rtcore: error: "), lines[0]
    for word in words:
        assert word in lines[0], lines[0]
    assert "Traceback" not in done.stderr


# -- frames -------------------------------------------------------------------------------


def test_frame_range_writes_every_frame_with_hashes(tmp_path):
    from rtcore.io.images import read_exr

    scene = BLEND / "animated.blend"
    before = sha256(scene)
    done = rtcore("render", scene, "-o", tmp_path / "out_####.exr", "--frames", "1-3", "--width", "40")
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out_0001.exr", "out_0002.exr", "out_0003.exr"]
    frames = [read_exr(tmp_path / f"out_000{k}.exr", names="blender") for k in (1, 2, 3)]
    assert {"Combined", "Depth", "IndexOB", "Normal"} <= set(frames[0])
    assert frames[0]["Depth"].shape == (30, 40)
    # The cube moves: every frame shows it elsewhere
    masks = [f["IndexOB"] == 1 for f in frames]
    assert all(m.any() for m in masks)
    assert not (masks[0] == masks[1]).all() and not (masks[1] == masks[2]).all()
    assert "wrote 3 frame(s)" in done.stdout
    # One frame alone renders what the range rendered for it
    single = tmp_path / "single.exr"
    assert rtcore("render", scene, "-o", single, "--frame", "2", "--width", "40", "-q").returncode == 0
    assert (read_exr(single, names="blender")["IndexOB"] == frames[1]["IndexOB"]).all()
    assert sha256(scene) == before


def test_frame_range_without_hashes_numbers_before_the_extension(tmp_path):
    done = rtcore("render", BLEND / "animated.blend", "-o", tmp_path / "shot.png", "--frames", "1-2",
                  "--width", "32", "-q")
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot0001.png", "shot0002.png"]


def test_frame_path_convention():
    from rtcore.distributed.frames import frame_path

    assert frame_path("out_####.exr", 1).name == "out_0001.exr"
    assert frame_path("a#/b_##_c.png", 7).as_posix() == "a#/b_07_c.png"
    assert frame_path("x_#_#.exr", 12).name == "x_#_12.exr"
    assert frame_path("out.exr", 25).name == "out0025.exr"


# -- embedded scripts ---------------------------------------------------------------------


def test_the_marker_script_would_run_if_scripts_were_allowed(tmp_path):
    """The control: the marker scene's script does write the marker when Blender
    is told to run scripts, so the test below can fail."""
    marker = tmp_path / "marker"
    code = ("import bpy; bpy.context.preferences.filepaths.use_scripts_auto_execute = True; "
            f"bpy.ops.wm.open_mainfile(filepath={str(BLEND / 'script_marker.blend')!r}, use_scripts=True)")
    subprocess.run([sys.executable, "-c", code], capture_output=True, env={**os.environ, MARKER_ENV: str(marker)})
    assert marker.is_file()


SLOW = pytest.mark.slow


@pytest.mark.parametrize("command", ["render", pytest.param("export", marks=SLOW), pytest.param("compare", marks=SLOW)])
def test_embedded_script_never_runs(tmp_path, command):
    marker = tmp_path / "marker"
    scene = BLEND / "script_marker.blend"
    before = sha256(scene)
    extra = {"render": ["-o", tmp_path / "o.exr"], "export": ["-o", tmp_path / "s.json"], "compare": ["--json"]}
    done = rtcore(command, scene, *extra[command], env={MARKER_ENV: str(marker)})
    assert done.returncode == 0, done.stderr
    assert not marker.exists(), f"rtcore {command} ran the embedded script"
    assert sha256(scene) == before


# -- errors -------------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["render", "compare", pytest.param("export", marks=SLOW)])
def test_scene_without_camera_is_a_one_line_error(tmp_path, command):
    extra = {"render": ["-o", tmp_path / "o.exr"], "export": ["-o", tmp_path / "s.json"], "compare": []}
    done = rtcore(command, BLEND / "no_camera.blend", *extra[command])
    assert_one_line_error(done, "no_camera.blend", "camera")


def test_unknown_camera_is_a_one_line_error(tmp_path):
    done = rtcore("render", BLEND / "cam_persp_auto.blend", "-o", tmp_path / "o.exr", "--camera", "Nope")
    assert_one_line_error(done, "Nope")


def _corrupt(tmp_path: Path) -> dict[str, Path]:
    rng = np.random.default_rng(5)
    real = (BLEND / "cam_persp_auto.blend").read_bytes()
    files = {
        "garbage": rng.integers(0, 256, 4096, dtype=np.uint8).tobytes(),
        "header_then_garbage": b"BLENDER-v405" + rng.integers(0, 256, 4096, dtype=np.uint8).tobytes(),
        "truncated": real[: len(real) // 3],
        "empty": b"",
    }
    paths = {}
    for name, data in files.items():
        paths[name] = tmp_path / f"{name}.blend"
        paths[name].write_bytes(data)
    return paths


@pytest.mark.parametrize(
    "kind, command",
    [("garbage", "compare"), ("truncated", "compare"),
     pytest.param("header_then_garbage", "compare", marks=SLOW), pytest.param("empty", "compare", marks=SLOW),
     pytest.param("truncated", "render", marks=SLOW), pytest.param("header_then_garbage", "export", marks=SLOW)],
)
def test_corrupt_blend_is_a_one_line_error(tmp_path, kind, command):
    path = _corrupt(tmp_path)[kind]
    before = sha256(path)
    extra = {"render": ["-o", tmp_path / "o.exr"], "export": ["-o", tmp_path / "o.json"], "compare": []}[command]
    done = rtcore(command, path, *extra)
    assert_one_line_error(done, path.name)
    assert sha256(path) == before
    assert not (tmp_path / "o.exr").exists() and not (tmp_path / "o.json").exists()


def test_missing_file_is_a_one_line_error(tmp_path):
    assert_one_line_error(rtcore("compare", tmp_path / "nowhere.blend"), "nowhere.blend", "no such file")


# -- outputs ------------------------------------------------------------------------------


def test_export_writes_a_scene_file_rtcore_loads(tmp_path):
    from rtcore import scenefile

    out = tmp_path / "scene.json"
    done = rtcore("export", BLEND / "planes_cubes.blend", "-o", out)
    assert done.returncode == 0, done.stderr
    scene, camera, _ = scenefile.load(out)
    assert sorted(o.index for o in scene.objects) == [1, 2, 3, 4, 5, 6]
    assert (camera.width, camera.height) == (320, 240)


def test_compare_json_and_picture(tmp_path):
    import OpenImageIO as oiio

    scene = BLEND / "cam_persp_auto.blend"
    before = sha256(scene)
    done = rtcore("compare", scene, "--json", "--out", tmp_path)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)  # stdout is exactly one JSON object
    assert result["resolution"] == [320, 240]
    assert result["times"]["cycles_s"] > 0 and result["times"]["rtcore_s"] > 0
    assert set(result["objects"]) == {"1", "2", "3", "4", "5"}
    picture = tmp_path / "cam_persp_auto_compare.png"
    spec = oiio.ImageInput.open(str(picture)).spec()
    assert (spec.width, spec.height) == (3 * 320 + 8, 240)
    assert sha256(scene) == before


@pytest.mark.slow
def test_compare_table(tmp_path):
    done = rtcore("compare", BLEND / "cam_persp_auto.blend")
    assert done.returncode == 0, done.stderr
    assert "ratio rtcore/Cycles" in done.stdout and "Suzanne" in done.stdout
