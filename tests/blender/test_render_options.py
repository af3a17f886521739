"""`rtcore render X.blend --samples N --max-depth N` reach the trace (issue 11)."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
BLEND = ROOT / "blend" / "planes_cubes.blend"


def rtcore(*args):
    return subprocess.run([sys.executable, "-m", "rtcore", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, env=dict(os.environ))


def test_samples_and_max_depth_reach_the_trace(tmp_path):
    from rtcore import render, scenefile
    from rtcore.io.images import read_exr

    size = ("--width", 48)
    done = rtcore("export", BLEND, "-o", tmp_path / "scene.json", *size)
    assert done.returncode == 0, done.stderr
    scene, camera, _ = scenefile.load(tmp_path / "scene.json")
    for samples, depth in ((4, 0), (1, 2)):
        out = tmp_path / f"trace_{samples}_{depth}.exr"
        done = rtcore("render", BLEND, "-o", out, "--mode", "trace", "--samples", samples, "--max-depth", depth,
                      "--passes", "combined", "-q", *size)
        assert done.returncode == 0, done.stderr
        got = read_exr(out)["combined"]
        want = render(scene, camera, ("combined",), mode="trace", samples=samples, max_depth=depth)["combined"]
        np.testing.assert_array_equal(got, want)
        other = render(scene, camera, ("combined",), mode="trace", samples=1 if samples > 1 else 2,
                       max_depth=depth)["combined"]
        assert np.abs(other - got).max() > 1e-3  # the option changed the picture


def test_bad_samples_is_a_usage_error(tmp_path):
    done = rtcore("render", BLEND, "-o", tmp_path / "x.exr", "--samples", 0)
    assert done.returncode == 2 and "--samples" in done.stderr


def test_without_options_the_files_own_settings_apply(addon, tmp_path):
    import bpy

    from rtcore import render, scenefile
    from rtcore.io.images import read_exr

    bpy.ops.wm.open_mainfile(filepath=str(BLEND), load_ui=False)
    own = bpy.context.scene.rtcore
    own.samples, own.max_depth = 3, 1
    blend = tmp_path / "own.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    size = ("--width", 48)
    assert rtcore("export", blend, "-o", tmp_path / "scene.json", *size).returncode == 0
    scene, camera, _ = scenefile.load(tmp_path / "scene.json")
    done = rtcore("render", blend, "-o", tmp_path / "own.exr", "--mode", "trace", "--passes", "combined", "-q", *size)
    assert done.returncode == 0, done.stderr
    want = render(scene, camera, ("combined",), mode="trace", samples=3, max_depth=1)["combined"]
    np.testing.assert_array_equal(read_exr(tmp_path / "own.exr")["combined"], want)
