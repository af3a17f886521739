"""Issue 12: ``rtcore render X.blend --frames A-B`` shows ONE progress bar over every
frame's tiles (on a terminal: the test gives the process a pseudo-terminal as stderr)."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pytest

pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]


def test_frame_range_has_one_bar_over_frames_and_tiles(tmp_path):
    from rtcore.camera import Camera
    from rtcore.render import tiles

    width, height = 300, 225                       # animated.blend is 4:3
    per_frame = len(tiles(Camera.look_at(eye=(0, -1, 0), target=(0, 0, 0), width=width, height=height)))
    assert per_frame > 1
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))  # a size, or tqdm draws nothing
    proc = subprocess.Popen([sys.executable, "-m", "rtcore", "render", str(ROOT / "blend" / "animated.blend"),
                             "-o", str(tmp_path / "f_####.exr"), "--frames", "1-3", "--width", str(width)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=slave, text=True)
    os.close(slave)
    seen = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the terminal closed with the process
            break
        if not chunk:
            break
        seen += chunk
    os.close(master)
    stdout = proc.communicate(timeout=120)[0]
    assert proc.returncode == 0, seen
    assert "wrote 3 frame(s)" in stdout
    totals = {int(t) for t in re.findall(rb"\| *\d+/(\d+) \[", seen)}
    assert totals == {3 * per_frame}, seen[-2000:]
