"""Issue 6, item 5, for .blend input: a killed headless render never touches the .blend."""

import hashlib
import shutil
import signal

import numpy as np
import pytest

from ..test_kill import ROOT, _kill_at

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
