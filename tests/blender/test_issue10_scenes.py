"""Issue 10's scenes of blend/ (built by blend/build_scenes.py, ``ISSUE10``) against Cycles.

Every case a real file showed: render levels and display percentage, a hidden
particle emitter, a hidden vertex instancer, alpha cut-outs (Closest and
Linear), point clouds (Mesh to Points, geometry-nodes points), particle hair and
a Curves object, low-poly flat and smooth spheres, several materials, ray
visibility and holdouts. The scenes run through compare (compare_blend, what
``rtcore compare`` runs in its Blender child) in one subprocess
(blend/compare_all.py --in-process), and one of them through the library call
:func:`rtcore_blender.testing.compare_with_cycles`.

Issue 10's figures, per scene:

- every object of 60 px or more (in either image) has IoU >= 0.98; an analytic
  sphere at least its tessellation bound ``rho**2`` when that is lower (the
  smooth low-poly icosphere: the mesh Cycles traces is inscribed in it);
- no object appears that Cycles does not show (every object rtcore shows,
  Cycles shows too), and every object Cycles shows was exported;
- at most 1% of the pixels see another object than in Cycles.

Each scene also names what must be seen and what must not (the hidden emitter's
index is in neither image, the grains of the 17 %-display system are all there,
...), so a test of the figures alone cannot pass on an empty picture. compare's
own verdict (exact objects: not one pixel blamed) passes every scene but the
Linear cut-out, where Cycles itself is not deterministic: between texels the
alpha is fractional and Cycles' one sample stops there at random (the card's
pixels change by 42-49 between Cycles seeds 0-3; rtcore differs from seed 0 by
35).

The real files of ../shared/realworld (never committed; skipped when absent)
meet the same figures through blend/compare_all.py --realworld (slow).
"""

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
BLEND = ROOT / "blend"

#: Issue 10's IoU for every object of MIN_PIXELS or more.
IOU = 0.98
MIN_PIXELS = 60
#: Largest share of the pixels that may see another object.
DIFFERING = 0.01

#: scene -> (names that must be seen with their shapes (a subset), pass indices seen in neither
#: image, report lines that must start so). Every scene of build_scenes.ISSUE10 is here.
SCENES = {
    "render_levels": ({"SubdividedSuzanne": {"mesh"}, "Emitter": {"rectangle"}, "Emitter/Grain": {"mesh"}}, (), ()),
    "hidden_emitter": ({"Emitter/Pebble": {"box"}}, (2,), ()),
    "hidden_vertex_instancer": ({"Dots/Bead": {"box"}}, (2,), ()),
    "cutout_closest": ({"Card": {"mesh"}}, (), ("Card: approximated: alpha cut-out",)),
    "cutout_linear": ({"Card": {"mesh"}}, (), ("Card: approximated: alpha cut-out",)),
    "points_mesh": ({"Dots/Dots": {"spheres"}}, (), ()),
    "points_geonodes": ({"Scatter/Scatter": {"spheres"}}, (), ()),
    "hair_particles": ({"Head/Fur": {"curves", "sphere"}}, (), ()),
    "curves_object": ({"Ring": {"curves"}}, (), ()),
    # Cycles draws the facets, smooth or not: at this size they show (recognize.facets_visible)
    "lowpoly_spheres": ({"RockFlat": {"mesh"}, "RockSmooth": {"mesh"}}, (), ()),
    "multi_material": ({"Crate": {"mesh"}, "Suzanne": {"mesh"}, "Tiles": {"mesh"}}, (),
                       ("Crate: approximated: faces of slot 2 left out", "Suzanne: approximated: faces of slot 2 left out",
                        "Tiles: approximated: faces of slot 3 left out")),
    "camera_invisible": ({"Wall": {"box"}, "Seen": {"box"}}, (3, 4, 6), ("Ghost: skipped: invisible to camera",)),
    "holdout_collection": ({"Wall": {"box"}, "Seen": {"box"}}, (3, 4, 5),
                           ("HoleCube: approximated: holdout", "HoleSuzanne: approximated: holdout",
                            "HoleObject: approximated: holdout")),
}

#: Scenes where compare's verdict (exact objects: no pixel blamed) cannot pass: see the docstring.
VERDICT_FAILS = {"cutout_linear"}


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Scene name -> compare's result, every scene of SCENES in one subprocess."""
    out = tmp_path_factory.mktemp("issue10") / "results.jsonl"
    cmd = [sys.executable, str(BLEND / "compare_all.py"), "--in-process", "--jsonl", str(out), *SCENES]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return {Path(r["file"]).stem: r for r in map(json.loads, out.read_text().splitlines())}


def needed_iou(m: dict) -> float:
    """Issue 10's IoU, or an analytic sphere's tessellation bound when lower."""
    if "sphere" in (m.get("shapes") or ()) and "iou_bound" in m:
        return min(IOU, m["iou_bound"])
    return IOU


def check_figures(name: str, result: dict) -> None:
    """Issue 10's three figures on one scene's compare result (messages name scene/object)."""
    overall = result["overall"]
    assert overall["differing"] <= DIFFERING * overall["pixels"], (
        f"{name}: {overall['differing']} of {overall['pixels']} pixels see another object")
    for k, m in result["objects"].items():
        label = f"{name}/{','.join(m.get('names') or []) or f'index {k}'}"
        assert m.get("shapes"), f"{label}: Cycles shows it on {m['pixels_cycles']} px, rtcore did not export it"
        if m["pixels_rtcore"]:
            assert m["pixels_cycles"], f"{label}: rtcore shows it on {m['pixels_rtcore']} px, Cycles does not"
        if max(m["pixels_rtcore"], m["pixels_cycles"]) >= MIN_PIXELS:
            assert m["iou"] >= needed_iou(m), f"{label}: IoU {m['iou']:.5f} below {needed_iou(m):.5f} ({m})"


def check_contents(name: str, result: dict) -> None:
    """What the scene must show (names and shapes), what neither image may show, the report."""
    seen, unseen, report = SCENES[name]
    shapes = {n: set(m["shapes"]) for m in result["objects"].values() for n in m["names"]
              if m["pixels_cycles"] >= MIN_PIXELS}
    for n, want in seen.items():
        assert n in shapes, f"{name}: {n} is not seen on {MIN_PIXELS} px or more: {sorted(shapes)}"
        assert want <= shapes[n], f"{name}/{n}: traced as {sorted(shapes[n])}, wanted {sorted(want)}"
    assert not set(map(str, unseen)) & set(result["objects"]), (
        f"{name}: pass indices {unseen} must be in neither image: {sorted(result['objects'])}")
    for start in report:
        assert any(line.startswith(start) for line in result["report"]), f"{name}: no {start!r} in {result['report']}"


def test_every_issue10_scene_is_listed():
    """SCENES holds exactly the scenes build_scenes.py makes for issue 10, and each .blend is built."""
    done = subprocess.run([sys.executable, "-c", "import sys; sys.argv = ['x']; sys.path.insert(0, 'blend'); "
                           "import build_scenes; print(' '.join(build_scenes.ISSUE10))"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1].split() == list(SCENES)  # (bpy may print before)
    assert all((BLEND / f"{n}.blend").is_file() for n in SCENES)


@pytest.mark.parametrize("name", list(SCENES))
def test_scene_against_cycles(name, results, record_property):
    result = results[name]
    record_property("differing", result["overall"]["differing"])
    record_property("iou_min", min((m["iou"] for m in result["objects"].values()), default=None))
    check_figures(name, result)
    check_contents(name, result)
    failed = [o["names"] for o in result["verdict"]["objects"] if not o["passed"]]
    if name in VERDICT_FAILS:
        # Only the card fails the exact rule, by the fringe of Cycles' random stop
        assert failed in ([], [["Card"]]), failed
    else:
        assert not failed, f"{name}: compare's verdict fails {failed}: {result['verdict']}"


def test_render_settings_through_the_library(tmp_path):
    """compare_with_cycles (the library: a Blender child) judges the render-levels scene as the
    command line does: every grain of the 17 %-display system, Suzanne at its render level."""
    from rtcore_blender.testing import compare_with_cycles

    verdict = compare_with_cycles(BLEND / "render_levels.blend", out_dir=tmp_path)
    assert verdict.passed, verdict.message()
    check_figures("render_levels", verdict.result)
    check_contents("render_levels", verdict.result)
    assert (tmp_path / "render_levels_compare.png").is_file()
    # Suzanne, the grain and all its 80 instances (as arrays, issue 18), not the 17 % the viewport shows
    assert verdict.result["report"][0] == "rtcore export: 80 instances placed as arrays, 3 mesh, 2 rectangle"


REALWORLD = Path(os.environ.get("RTCORE_REALWORLD", ROOT.parent / "shared" / "realworld"))


@pytest.mark.slow
@pytest.mark.skipif(not REALWORLD.is_dir(), reason="../shared/realworld is not here (real files are not committed)")
def test_real_files_meet_the_figures(tmp_path):
    """The real files of ../shared/realworld (issue 10, must-show 3), 160 px wide, through compare_all
    --realworld: the same three figures on each, and the line docs/cycles-checks.md ends with."""
    from .test_realworld import skip_unreadable

    for path in REALWORLD.glob("*.blend"):
        skip_unreadable(path)
    jsonl, md = tmp_path / "realworld.jsonl", tmp_path / "checks.md"
    cmd = [sys.executable, str(BLEND / "compare_all.py"), "--in-process", "--md", str(md), "--realworld",
           str(REALWORLD), "--realworld-jsonl", str(jsonl), "empty"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    results = [json.loads(line) for line in jsonl.read_text().splitlines()]
    assert sorted(Path(r["file"]).name for r in results) == sorted(p.name for p in REALWORLD.glob("*.blend"))
    for r in results:
        assert r["resolution"][0] == 160
        check_figures(Path(r["file"]).stem, r)
    line = md.read_text().strip().splitlines()[-1]
    assert line.startswith("Real files from other projects") and "every one meets issue 10's figures" in line
