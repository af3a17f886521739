"""Issue 6, item 5: a render killed at any point leaves the previous output or the whole new one.

The render is killed (SIGKILL, SIGTERM, SIGINT) at moments spread over its whole
run, the writing of the file included. Afterwards the output path holds either
the previous file, byte for byte, or a complete new one, equal to an uninterrupted
render.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rtcore import Camera, Scene, Sphere, scenefile
from rtcore.io.images import read_exr

ROOT = Path(__file__).resolve().parents[1]
PY = [sys.executable, "-m", "rtcore"]


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    """A scene file, the EXR an uninterrupted render writes, and how long that takes."""
    rng = np.random.default_rng(7)
    scene = Scene()
    for k in range(40):
        scene.add(Sphere(rng.uniform(-3, 3, 3), 0.4), index=k + 1)
    camera = Camera.look_at(eye=(0, -12, 0), target=(0, 0, 0), width=640, height=480)
    folder = tmp_path_factory.mktemp("kill")
    path = folder / "scene.json"
    scenefile.save(scene, path, camera, options={"accel": "bvh"})
    reference = folder / "reference.exr"
    start = time.perf_counter()
    subprocess.run(PY + ["render", str(path), "-o", str(reference), "-q"], check=True, cwd=ROOT)
    return path, reference, time.perf_counter() - start


def _kill_at(path, out, signum, delay):
    proc = subprocess.Popen(PY + ["render", str(path), "-o", str(out), "-q"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    if delay is not None:
        time.sleep(delay)
        if proc.poll() is None:
            proc.send_signal(signum)
    proc.wait(timeout=60)
    return proc.returncode


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT], ids=lambda s: s.name)
def test_killed_render_leaves_the_old_file_or_the_whole_new_one(job, tmp_path, signum):
    path, reference, duration = job
    expected = read_exr(reference)
    previous = b"the previous render, which must survive whole"
    outcomes = {"previous": 0, "new": 0}
    # Kill moments over the whole run (the machine's load shifts them), then one run left alone
    for delay in [*np.linspace(0.05, duration * 1.1, 9), None]:
        out = tmp_path / "out.exr"
        out.write_bytes(previous)
        _kill_at(path, out, signum, delay)
        data = out.read_bytes()
        if data == previous:
            outcomes["previous"] += 1
        else:
            got = read_exr(out)  # complete and readable, and the same as the uninterrupted render
            assert got.keys() == expected.keys()
            for name in expected:
                np.testing.assert_array_equal(got[name], expected[name])
            outcomes["new"] += 1
        # Nothing else is left beside it but (after SIGKILL only) our own temporary file
        others = [p.name for p in tmp_path.iterdir() if p.name != "out.exr"]
        if signum == signal.SIGKILL:
            assert all(".tmp" in name for name in others), others
        else:
            assert others == []
        for p in tmp_path.iterdir():
            if p.name != "out.exr":
                p.unlink()
    # Killed early, the old file stays; left alone, the new one is written
    assert outcomes["previous"] >= 1 and outcomes["new"] >= 1, outcomes
