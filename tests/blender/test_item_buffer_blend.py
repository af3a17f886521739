"""``rtcore render X.blend --passes index,depth``: camera rays through the item buffer build no
structure (the summary counts them) and give the EXR ``--camera-rays traverse`` gives (issue 18,
must-show 3)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.blender.test_headless import BLEND, rtcore

pytest.importorskip("bpy")

pytestmark = pytest.mark.blender


@pytest.mark.parametrize("name, size", [("demo.blend", ()), ("instances_geonodes.blend", ()),
                                        ("cam_ortho_vertical_shift.blend", ()),
                                        ("demo.blend", ("--width", "640", "--workers", "2"))])
def test_index_and_depth_build_nothing_and_match_the_traversal(tmp_path, name, size):
    """(The last case is large enough for the strips of tile columns on 2 forked workers,
    rtcore.render.strip_tiles.)"""
    from rtcore.io.images import read_exr

    images = {}
    for way in ("auto", "traverse"):
        out = tmp_path / f"{way}.exr"
        done = rtcore("render", BLEND / name, "-o", out, "--passes", "index,depth", *(size or ("--width", "160")),
                      "--camera-rays", way)
        assert done.returncode == 0, done.stderr
        summary = done.stdout.strip().splitlines()[-1]
        if way == "auto":
            assert "camera rays item-buffer, 0 structures built" in summary, summary
        else:
            assert "camera rays traverse, " in summary and "0 structures built" not in summary, summary
        images[way] = read_exr(out, names="blender")
    assert set(images["auto"]) == set(images["traverse"]) == {"Depth", "IndexOB"}
    for channel in images["auto"]:
        np.testing.assert_array_equal(images["auto"][channel], images["traverse"][channel], err_msg=channel)
    assert np.isfinite(images["auto"]["Depth"]).any()
