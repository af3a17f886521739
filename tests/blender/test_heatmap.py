"""Issue 3, must show 2: the heatmap passes of the demo scene, for each structure."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

REPO = Path(__file__).resolve().parents[2]


def test_heatmaps_of_the_demo_scene_for_every_structure(tmp_path, capsys):
    from rtcore.io.images import read_png
    from rtcore.accel import available

    ACCELERATORS = available()

    spec = importlib.util.spec_from_file_location("heatmaps", REPO / "bench" / "heatmaps.py")
    heatmaps = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(heatmaps)
    assert heatmaps.main([str(REPO / "blend" / "demo.blend"), "--out", str(tmp_path), "--width", "64"]) == 0
    table = capsys.readouterr().out
    means = {}
    for accel in ACCELERATORS:
        for name in ("visits", "tests"):
            pixels = read_png(tmp_path / f"{accel}_{name}.png")
            assert pixels.shape[2] == 3 and pixels.max() > 0, (accel, name)
        row = next(line for line in table.splitlines() if line.startswith(f"| {accel} |"))
        means[accel] = float(row.split("|")[4])
    # Every structure makes far fewer ray-primitive tests than brute force
    assert all(means[a] < means["none"] / 2 for a in ACCELERATORS if a != "none"), means
    assert means["bvh"] < means["none"] / 100, means
    assert (tmp_path / "README.md").read_text().count("![](") == 2 * len(ACCELERATORS)
    assert np.isfinite(list(means.values())).all()
