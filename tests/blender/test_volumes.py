"""Volumes against Cycles' IndexOB through ``rtcore compare`` (issue 21): what Cycles shows of a
volume, rtcore shows, and compare judges the pixels behind it as stochastic.

Measured (bpy 4.5, a 2 m cube over a floor, one sample, seeds 0-1; docs/addon.md): Cycles' data
passes never show a volume-only material's object; behind it they show the floor where the path
crosses without scattering (Principled Volume: 91 % of the cube's footprint at density 0.05, 61 %
at 0.3, 19 % at 1, 2 % at 3; Volume Scatter 0.3: 67 %; on bpy 5.3 38-60 % whatever the density)
and the background elsewhere; behind a
Volume Absorption always the floor (no scattering); a material with a Surface and a Volume is its
surface on every pixel; a world volume stipples everything (Volume Scatter 0.02: the cube 9 m away
on 87 % of its pixels). rtcore leaves the volume out and draws what is behind it everywhere.

The scenes are built by make_volume_blend.py in their own process; compare runs through
``python -m rtcore compare`` as a user runs it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
HOOK = "RTCORE_TEST_COMPARE_WRONG"
FLOOR, VOLUME, JELLY = "1", "2", "3"


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """``scene(kind, density)``: the path of a .blend built by make_volume_blend.py."""
    folder = tmp_path_factory.mktemp("volume_scenes")

    def make(kind: str, density: float) -> Path:
        path = folder / f"{kind}_{density}.blend"
        if not path.is_file():
            done = subprocess.run([sys.executable, str(Path(__file__).with_name("make_volume_blend.py")), kind,
                                   str(density), str(path)], capture_output=True, text=True, timeout=180)
            assert done.returncode == 0 and path.is_file(), done.stderr[-2000:]
        return path

    return make


def compare(path, wrong: str | None = None):
    """``rtcore compare PATH --json``: (completed process, result dict or None)."""
    env = {k: v for k, v in os.environ.items() if k != HOOK}
    if wrong:
        env[HOOK] = wrong
    done = subprocess.run([sys.executable, "-m", "rtcore", "compare", str(path), "--json"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, env=env)
    lines = done.stdout.strip().splitlines()
    return done, (json.loads(lines[-1]) if lines else None)


def verdict_of(result, index: str) -> dict:
    return next(o for o in result["verdict"]["objects"] if str(o["index"]) == index)


@pytest.mark.parametrize("density", [0.3, 3.0])
def test_behind_a_scattering_volume_cycles_stipples_and_compare_says_stochastic(scene, density):
    done, result = compare(scene("scatter", density))
    assert done.returncode == 0, done.stderr[-2000:] + done.stdout[-2000:]
    assert result["volumes"] == ["Smoke"]
    # Neither engine writes the volume into IndexOB
    assert VOLUME not in result["objects"]
    assert "Smoke: skipped: a volume: not drawn" in "\n".join(result["report"])
    floor = result["objects"][FLOOR]
    # Cycles shows the background behind the volume where its sample scattered: never blamed
    assert floor["behind_volume"] > (40 if density < 1 else 150) and floor["blamed"] == 0
    assert floor["pixels_cycles"] + floor["behind_volume"] == floor["pixels_rtcore"]
    assert floor["judged_iou"] == 1.0 and floor["iou"] < 0.99
    judged = verdict_of(result, FLOOR)
    assert judged["passed"] and judged["stochastic"].startswith("behind a volume (Smoke)")
    assert f"background on {floor['behind_volume']} px" in judged["stochastic"]
    # A surface with a volume behind it is its surface, on every pixel
    jelly = result["objects"][JELLY]
    assert jelly["iou"] == 1.0 and not verdict_of(result, JELLY)["stochastic"]
    assert any(line.startswith("material Jelly: approximated: its volume shader is not drawn (the surface is")
               for line in result["report"])


def test_behind_an_absorbing_volume_cycles_shows_what_is_behind_on_every_pixel(scene):
    done, result = compare(scene("absorb", 1.0))
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["volumes"] == ["Smoke"] and VOLUME not in result["objects"]
    assert result["objects"][FLOOR]["iou"] == 1.0 and result["overall"]["behind_volume"] == 0


def test_an_object_rtcore_loses_behind_a_volume_still_fails(scene):
    """Where Cycles shows the floor through the volume and rtcore shows nothing, the floor fails:
    only Cycles' background behind a volume is its sample's doing."""
    done, result = compare(scene("scatter", 0.3), wrong="hide:Floor")
    assert done.returncode == 1
    assert [o for o in result["verdict"]["failures"]] == ["Floor (index 1)"]


def test_faces_of_a_volume_material_on_a_mesh_of_two_materials(scene):
    """A crate whose top and bottom are a volume: rtcore draws its sides, through its top."""
    done, result = compare(scene("slots", 0.5))
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["volumes"] == ["Crate"]
    assert any(line.startswith("Crate: approximated: faces of slot 2 left out: a volume: not drawn")
               for line in result["report"])
    crate = result["objects"][VOLUME]
    assert crate["behind_volume"] > 20 and crate["blamed"] == 0 and crate["judged_iou"] == 1.0


def test_a_world_volume_stipples_every_object_and_compare_says_so(scene):
    done, result = compare(scene("world", 0.02))
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["volumes"] == ["the world's volume"]
    assert any(line.startswith("world: approximated: its volume is not drawn") for line in result["report"])
    for index in (FLOOR, VOLUME, JELLY):
        m = result["objects"][index]
        assert m["behind_volume"] > 10 and m["blamed"] == 0, (index, m)
        assert verdict_of(result, index)["stochastic"].startswith("behind a volume (the world's volume)")


def test_a_volume_grid_made_by_geometry_nodes_is_a_volume_object(scene):
    """Mesh to Volume: the depsgraph holds a Volume (as an OpenVDB object is), not drawn; its
    bounding box is the footprint compare judges."""
    done, result = compare(scene("grid", 1.0))
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["volumes"] == ["Smoke/Smoke"]
    assert any(line.startswith("Smoke/Smoke: skipped: a volume: not drawn") for line in result["report"])
    floor = result["objects"][FLOOR]
    assert floor["behind_volume"] > 100 and floor["blamed"] == 0 and verdict_of(result, FLOOR)["passed"]
