"""Issue 12, must-show 6: ``rtcore render`` over 10 mixed files, as an unattended
pipeline runs it (one process per file): every good file is rendered, every bad one
gives ONE error line naming it, and the whole batch ends in bounded time.

The mix: four good scenes, a Python-expression driver (which hung bpy's exit), a
Mantaflow fluid domain (which aborted it), one whose Blender side aborts (the test
hook), a truncated .blend, random bytes named .blend, and a scene with no camera.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
BLEND = ROOT / "blend"
HOOK = "RTCORE_TEST_BLENDER_ABORT"

#: Seconds one file may take (a hang is a failure, not a wait); measured: 1-2 s each.
FILE_LIMIT = 90.0
#: Seconds the whole batch may take; measured: about 15 s here (3x slower and busy: well inside).
BATCH_LIMIT = 240.0


@pytest.fixture
def batch(made_blend, tmp_path):
    """name -> (path, expected: "good" or the words of its error line, extra environment)."""
    folder = tmp_path / "in"
    folder.mkdir()
    files = {}
    for name in ("cam_persp_auto", "spheres_uv", "animated"):
        files[name] = (shutil.copy(BLEND / f"{name}.blend", folder / f"{name}.blend"), "good", {})
    for kind in ("good", "driver", "fluid"):
        files[kind] = (shutil.copy(made_blend(kind), folder / f"{kind}.blend"), "good", {})
    files["aborts"] = (shutil.copy(made_blend("good"), folder / "aborts.blend"),
                       "Blender aborted (SIGABRT) while opening the file", {HOOK: "open"})
    data = made_blend("good").read_bytes()
    (folder / "truncated.blend").write_bytes(data[: len(data) // 3])
    files["truncated"] = (folder / "truncated.blend", "cannot read the .blend", {})
    (folder / "garbage.blend").write_bytes(np.random.default_rng(12).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    files["garbage"] = (folder / "garbage.blend", "not a .blend file", {})
    files["nocamera"] = (shutil.copy(made_blend("nocamera"), folder / "nocamera.blend"), "has no camera", {})
    assert len(files) == 10
    return {name: (Path(path), expected, env) for name, (path, expected, env) in files.items()}


def test_batch_of_mixed_files(batch, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    env = {k: v for k, v in os.environ.items() if k != HOOK}
    start = time.perf_counter()
    outcomes = {}
    for name, (path, expected, extra) in batch.items():
        target = out / f"{name}.png"
        done = subprocess.run([sys.executable, "-m", "rtcore", "render", str(path), "-o", str(target),
                               "--width", "48", "-q"], cwd=ROOT, capture_output=True, text=True,
                              env={**env, **extra}, timeout=FILE_LIMIT)
        outcomes[name] = (done.returncode, done.stderr, target.exists())
    elapsed = time.perf_counter() - start
    for name, (path, expected, _) in batch.items():
        status, stderr, written = outcomes[name]
        assert "Traceback" not in stderr, (name, stderr)
        if expected == "good":
            assert status == 0 and written, (name, status, stderr)
        else:
            lines = stderr.strip().splitlines()
            assert status == 1 and not written, (name, status, stderr)
            assert len(lines) == 1 and lines[0].startswith("rtcore: error: "), (name, stderr)
            assert path.name in lines[0] and expected in lines[0], (name, lines[0])
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{n}.png" for n, (_, e, _) in batch.items() if e == "good")
    assert elapsed < BATCH_LIMIT, f"the batch took {elapsed:.1f} s"
    print(f"batch of 10 files: {elapsed:.1f} s")
