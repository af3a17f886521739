"""Issue 12, must-show 2: when the Blender side dies, the run ends with ONE line naming
the file and what died, a non-zero status, no traceback, and the outputs already
written stay whole.

Two ways Blender dies here: the test hook ``RTCORE_TEST_BLENDER_ABORT=STAGE`` (the
child calls ``os.abort()`` at that stage), and a real one: a Mantaflow fluid domain
of our own (make_blend.py ``fluid``) makes bpy abort (``SIGABRT``) when it frees the
file at exit, which the headless child never does (it ends with ``os._exit``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
HOOK = "RTCORE_TEST_BLENDER_ABORT"


def rtcore(*args, abort_at=None, cwd=ROOT):
    env = {k: v for k, v in os.environ.items() if k != HOOK}
    if abort_at is not None:
        env[HOOK] = abort_at
    return subprocess.run([sys.executable, "-m", "rtcore", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, env=env, timeout=300)


def assert_died_line(done, path: Path, *words):
    """Non-zero, no traceback, and the last stderr line the only error: the file and what died."""
    assert done.returncode == 1, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    errors = [line for line in lines if line.startswith("rtcore: error: ")]
    assert errors == [lines[-1]], done.stderr
    for word in (str(path), "Blender aborted (SIGABRT)", *words):
        assert word in lines[-1], lines[-1]


def test_the_fluid_scene_aborts_a_plain_bpy_process(made_blend):
    """The control: bpy opening our fluid domain dies when it frees the file (Mantaflow's abort;
    measured: SIGABRT with bpy 4.2.23, 4.5, 5.0.1, 5.1.2 and 5.3, SIGSEGV with 5.2.4)."""
    code = ("import bpy; bpy.ops.wm.open_mainfile(filepath=%r, use_scripts=False); "
            "bpy.context.evaluated_depsgraph_get()" % str(made_blend("fluid")))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode in (-signal.SIGABRT, -signal.SIGSEGV), (done.returncode, done.stderr[-2000:])


@pytest.mark.parametrize("command, mode", [("render", "cast"), ("render", "trace"),
                                           pytest.param("export", None, marks=pytest.mark.slow),
                                           pytest.param("compare", None, marks=pytest.mark.slow)])
def test_the_fluid_scene_runs_through_rtcore(made_blend, tmp_path, command, mode):
    scene = made_blend("fluid")
    extra = {"render": ["-o", tmp_path / "out.png", "--mode", mode or "cast"], "export": ["-o", tmp_path / "s.json"],
             "compare": ["--json"]}[command]
    done = rtcore(command, scene, *extra)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "excepthook" not in done.stderr, done.stderr


def test_abort_mid_range_keeps_the_frames_before(made_blend, tmp_path):
    from rtcore.io.images import read_exr

    scene = made_blend("good")
    done = rtcore("render", scene, "-o", tmp_path / "out_####.exr", "--frames", "1-3", abort_at="frame:2")
    assert_died_line(done, scene, "evaluating frame 2")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out_0001.exr"]   # whole; nothing of frame 2
    # Frame 1 is the whole image, as a run of frame 1 alone writes it
    assert rtcore("render", scene, "-o", tmp_path / "alone.exr", "--frame", "1", "-q").returncode == 0
    first, alone = read_exr(tmp_path / "out_0001.exr"), read_exr(tmp_path / "alone.exr")
    assert first.keys() == alone.keys()
    for name in alone:
        np.testing.assert_array_equal(first[name], alone[name])


@pytest.mark.parametrize("command, stage, words", [
    ("render", "open", ["opening the file"]),
    ("render", "exit", ["closing Blender"]),
    pytest.param("export", "export", ["exporting frame 1"], marks=pytest.mark.slow),
    ("export", "exit", ["closing Blender"]),
    ("compare", "cycles", ["rendering with Cycles"]),
    pytest.param("compare", "open", ["opening the file"], marks=pytest.mark.slow),
])
def test_abort_at_each_stage_is_one_line(made_blend, tmp_path, command, stage, words):
    scene = made_blend("good")
    output = {"render": tmp_path / "out.exr", "export": tmp_path / "s.json", "compare": None}[command]
    extra = ["-o", output] if output else []
    done = rtcore(command, scene, *extra, abort_at=stage)
    assert_died_line(done, scene, *words)
    if output is not None:
        # Died at exit: the output was finished before and is kept whole; earlier, there is none
        assert output.exists() == (stage == "exit")
        if stage == "exit" and command == "render":
            from rtcore.io.images import read_exr

            assert {"depth", "index"} <= read_exr(output).keys()
        if stage == "exit" and command == "export":
            from rtcore import scenefile

            assert len(scenefile.load(output)[0].objects) == 2
    assert [p.name for p in tmp_path.iterdir() if ".tmp" in p.name] == []
