"""Issue 12, must-show 1: a .blend with a Python-expression driver renders and the
process exits within 10 s of writing, through render, export and compare.

The driver (``bpy.context.scene.frame_current * 0.0 - 1.2``) needs Python, unlike a
simple expression; with bpy 4.5 a plain bpy process that opened such a file never
exits (its GlobalState destructor waits on the ``delayed_close`` thread): the control
below shows the scene does hang bpy, so that the tests after it can fail.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]

#: Seconds the process may live after its output is written (the issue's bound).
EXIT_AFTER_WRITE = 10.0
#: Hard limit of a whole run (far above a normal one of a few seconds; it is the hang's bound).
RUN_LIMIT = 120.0


def run_until_written(args, output: Path, cwd=ROOT):
    """Run ``rtcore ARGS``; returns (status, stdout, stderr, seconds from the output's writing to the exit)."""
    proc = subprocess.Popen([sys.executable, "-m", "rtcore", *map(str, args)], cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    start, written = time.perf_counter(), None
    try:
        # Poll for the output, then for the exit (the pipes are small: nothing fills them)
        while proc.poll() is None and time.perf_counter() - start < RUN_LIMIT:
            if written is None and output.exists():
                written = time.perf_counter()
            time.sleep(0.02)
        if proc.poll() is None:
            proc.kill()
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    ended = time.perf_counter()
    if written is None and output.exists():
        written = ended
    return proc.returncode, stdout, stderr, (ended - written) if written is not None else None


@pytest.mark.slow
@pytest.mark.skipif(not (4, 5, 0) <= bpy.app.version < (5, 0, 0),
                    reason="bpy 4.2.23 and 5.3 exit after such a file (measured): 4.5 hangs")
def test_the_driver_scene_hangs_a_plain_bpy_process(made_blend):
    """The control: bpy itself, opening the file and evaluating it, does not exit in 10 s."""
    code = ("import bpy; bpy.ops.wm.open_mainfile(filepath=%r, use_scripts=False); "
            "bpy.context.evaluated_depsgraph_get()" % str(made_blend("driver")))
    with pytest.raises(subprocess.TimeoutExpired):
        subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=EXIT_AFTER_WRITE)


@pytest.mark.parametrize("command", ["render", "export", "compare"])
def test_driver_scene_exits_soon_after_writing(made_blend, tmp_path, command):
    scene = made_blend("driver")
    output = {"render": tmp_path / "out.exr", "export": tmp_path / "out.json",
              "compare": tmp_path / "driver_compare.png"}[command]
    extra = {"render": ["-o", output], "export": ["-o", output], "compare": ["--out", tmp_path, "--json"]}[command]
    status, stdout, stderr, after = run_until_written([command, scene, *extra], output)
    assert status == 0, stderr
    assert after is not None and after < EXIT_AFTER_WRITE, f"exited {after} s after writing"
    assert "Traceback" not in stderr
    if command == "render":
        from rtcore.io.images import read_exr

        index = read_exr(output)["index"]
        assert {1, 2} <= set(index.ravel().astype(int).tolist())     # the driven cube is there
    print(f"{command}: exited {after:.2f} s after writing")
