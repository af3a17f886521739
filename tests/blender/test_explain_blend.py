"""``rtcore explain X.blend``: the .blend exported as ``rtcore render X.blend`` exports it (issue 15)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]


def rtcore(*args):
    return subprocess.run([sys.executable, "-m", "rtcore", *map(str, args)], cwd=ROOT, capture_output=True, text=True)


def test_explain_a_blend_pixel_agrees_with_its_render(tmp_path):
    from rtcore.io.images import read_exr

    blend = ROOT / "blend" / "spheres_persp.blend"
    out = tmp_path / "render.exr"
    done = rtcore("render", blend, "-o", out, "--width", 64, "--passes", "depth,index", "-q")
    assert done.returncode == 0, done.stderr
    images = read_exr(out)
    checked = 0
    for x, y in ((32, 24), (20, 20), (45, 30), (5, 5)):
        done = rtcore("explain", blend, "--pixel", x, y, "--width", 64, "--json")
        assert done.returncode == 0, done.stderr
        result = json.loads(done.stdout)
        index = result["hit"]["index"] if result["hit"] else 0
        assert index == images["index"][y, x]
        if result["hit"]:
            assert abs(result["hit"]["depth"] - images["depth"][y, x]) <= 1e-6 * result["hit"]["depth"]
            checked += 1
    assert checked >= 2


def test_forward_mode_on_a_blend(tmp_path):
    out = tmp_path / "demo.png"
    done = rtcore("render", ROOT / "blend" / "demo.blend", "-o", out, "--width", 48, "--mode", "forward",
                  "--photons", 50_000)
    assert done.returncode == 0, done.stderr
    report = json.loads((tmp_path / "demo.png.photons.json").read_text())
    assert report["photons"] == 50_000 and report["through_pinhole"] == 0 and report["connected"] > 0
    assert "through the pinhole" in done.stderr
