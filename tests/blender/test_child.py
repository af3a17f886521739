"""The Blender child of a headless run never outlives the run: SIGKILL, SIGTERM or
Ctrl-C (SIGINT to the whole process group) of ``rtcore`` while Blender exports
leaves no process behind, and the last two still end with their one line and status."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

pytest.importorskip("bpy")
pytestmark = [pytest.mark.blender, pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")]

ROOT = Path(__file__).resolve().parents[2]
MARK = "RTCORE_TEST_CHILD_MARK"


def marked(mark: str) -> list[int]:
    """Pids of the processes whose environment carries ``mark``."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if f"{MARK}={mark}".encode() in (entry / "environ").read_bytes().split(b"\0"):
                    pids.append(int(entry.name))
            except OSError:  # gone, or not ours
                pass
    return pids


@pytest.mark.parametrize("signum, group, status", [(signal.SIGKILL, False, -signal.SIGKILL),
                                                   (signal.SIGTERM, False, 143), (signal.SIGINT, True, 130)],
                         ids=["SIGKILL", "SIGTERM", "Ctrl-C"])
def test_no_blender_child_outlives_the_run(tmp_path, signum, group, status):
    mark = uuid.uuid4().hex
    proc = subprocess.Popen([sys.executable, "-m", "rtcore", "render", str(ROOT / "blend" / "million.blend"),
                             "-o", str(tmp_path / "o.exr"), "-q"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, MARK: mark},
                            start_new_session=group)
    deadline = time.perf_counter() + 60
    # Wait until the child runs (two marked processes), then signal while it reads the file
    while len(marked(mark)) < 2 and time.perf_counter() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    assert proc.poll() is None, "the render ended before the signal"
    if group:
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == status, stderr
    if signum != signal.SIGKILL:
        assert stderr.strip().splitlines() == [f"rtcore: {'terminated' if signum == signal.SIGTERM else 'interrupted'}"]
    gone = time.perf_counter() + 10
    while marked(mark) and time.perf_counter() < gone:
        time.sleep(0.05)
    assert marked(mark) == [], "the Blender child is still running"
    assert list(tmp_path.iterdir()) == []
