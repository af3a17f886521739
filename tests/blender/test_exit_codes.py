"""Issue 12: the .blend commands and the scene-file render share one set of exit
codes (rtcore.commandline): 0 done, 1 an error, 2 a usage error (130 SIGINT and 143
SIGTERM: test_child.py, test_kill_blend.py), each failure one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rtcore import commandline

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]


def rtcore(*args):
    return subprocess.run([sys.executable, "-m", "rtcore", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)


def outputs(tmp_path: Path) -> dict:
    return {"render": ["-o", tmp_path / "o.exr"], "export": ["-o", tmp_path / "o.json"], "compare": []}


@pytest.mark.parametrize("command, suffix", [("render", "blend"), ("export", "blend"), ("compare", "blend"),
                                             ("render", "json")])
def test_one_set_of_exit_codes(tmp_path, command, suffix):
    missing = tmp_path / f"missing.{suffix}"
    extra = outputs(tmp_path)[command]
    usage = rtcore(command, missing, *extra, "--bogus")
    error = rtcore(command, missing, *extra)
    for done, status in ((usage, commandline.EXIT_USAGE), (error, commandline.EXIT_ERROR)):
        lines = done.stderr.strip().splitlines()
        assert done.returncode == status, (command, suffix, done.returncode, done.stderr)
        assert len(lines) == 1 and lines[0].startswith("rtcore: error: "), done.stderr
    assert "unrecognized arguments: --bogus" in usage.stderr
    assert "missing." in error.stderr


def test_a_good_run_is_zero_for_both_inputs(made_blend, tmp_path):
    from rtcore import scenefile

    blend = made_blend("good")
    assert rtcore("export", blend, "-o", tmp_path / "s.json").returncode == commandline.EXIT_OK
    for scene in (blend, tmp_path / "s.json"):
        done = rtcore("render", scene, "-o", tmp_path / f"{scene.suffix[1:]}.exr", "-q")
        assert done.returncode == commandline.EXIT_OK and done.stdout == "", done.stderr
    assert len(scenefile.load(tmp_path / "s.json")[0].objects) == 2


@pytest.mark.parametrize("command", ["render", "export", pytest.param("compare", marks=pytest.mark.slow)])
def test_an_unsupported_camera_is_a_user_error(made_blend, tmp_path, command):
    """A custom (OSL) scene camera: one line naming the file and the camera (not an internal error)."""
    if "CUSTOM" not in {i.identifier for i in bpy.types.Camera.bl_rna.properties["type"].enum_items}:
        pytest.skip("this Blender has no custom camera (the one kind rtcore refuses)")
    scene = made_blend("custom_camera")
    done = rtcore(command, scene, *outputs(tmp_path)[command])
    lines = done.stderr.strip().splitlines()
    assert done.returncode == commandline.EXIT_ERROR and len(lines) == 1, done.stderr
    assert lines[0] == f"rtcore: error: {scene}: camera Camera: custom cameras are not supported"
