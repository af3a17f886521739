"""Issue 6, item 5, for .blend input: a killed headless render never touches the .blend."""

import hashlib
import shutil
import signal

import numpy as np
import pytest

from ..test_kill import ROOT, _kill_at
from ..timing import STOP_SECONDS

pytest.importorskip("bpy")
pytestmark = pytest.mark.blender


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGINT], ids=lambda s: s.name)
def test_killed_blend_render_keeps_the_blend_and_the_old_output(tmp_path, signum):
    from rtcore.io.images import read_exr

    blend = tmp_path / "demo.blend"
    shutil.copy(ROOT / "blend" / "demo.blend", blend)
    before = hashlib.sha256(blend.read_bytes()).hexdigest()
    out = tmp_path / "out.exr"
    previous = b"previous"
    seen = set()
    for delay in (0.2, 0.8, 1.5, 2.5, None):
        out.write_bytes(previous)
        _kill_at(blend, out, signum, delay)
        data = out.read_bytes()
        if data == previous:
            seen.add("previous")
        else:
            passes = read_exr(out)
            assert {"combined", "depth", "index", "normal"} <= passes.keys()
            assert np.isfinite(passes["depth"]).all()
            seen.add("new")
        assert hashlib.sha256(blend.read_bytes()).hexdigest() == before
        for p in tmp_path.iterdir():
            if p.name not in ("out.exr", "demo.blend"):
                assert signum == signal.SIGKILL and ".tmp" in p.name, p.name
                p.unlink()
    assert seen == {"previous", "new"}


def test_sigint_stops_a_blend_render_at_once(tmp_path):
    """Issue 6, item 6, headless: SIGINT while tracing a million triangles."""
    import subprocess
    import sys
    import time

    out = tmp_path / "out.exr"
    proc = subprocess.Popen([sys.executable, "-m", "rtcore", "render", str(ROOT / "blend" / "million.blend"),
                             "-o", str(out), "-q", "--width", "1280"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.perf_counter() + 60
    # Wait until the export is done and tracing runs (Blender's own evaluation is not interruptible)
    time.sleep(5.0)
    assert proc.poll() is None and time.perf_counter() < deadline, "the render finished before the signal"
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=30)
    elapsed = time.perf_counter() - sent
    assert proc.returncode == 130, stderr
    assert elapsed < STOP_SECONDS, f"took {elapsed:.2f} s"
    assert "interrupted" in stderr.strip().splitlines()[-1]
    assert not out.exists() and list(tmp_path.iterdir()) == []
