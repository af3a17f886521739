"""rtcore checked against Cycles on every scene of blend/ (issue 5, must-show 1-3 and 6).

Each scene is opened with scripts off, exported through the add-on's exporter,
rendered by rtcore and by Cycles (the exact recipe of docs/cycles-facts.md), and
compared pixel by pixel (addon/rtcore_blender/headless/). A few scenes run in the quick suite;
the rest, and the million-triangle scene, are marked slow. The scenes run in one
subprocess (blend/compare_all.py --in-process, the code ``rtcore compare`` calls)
so that ``import bpy`` is paid once; the million-triangle scene goes through the
``rtcore compare`` command line itself.

What is asserted, per object (pass index):

1. Objects traced exactly as Cycles traces them (triangle meshes, and boxes and
   planes, which are the same surfaces as Blender's cube and plane meshes): no
   pixel blamed on them (``nearer = farther = 0``); ties on edges shared by two
   objects at most 0.01 % of the image (reported); relative depth error median
   <= 1e-5 and 99th percentile <= 1e-4.
2. Objects traced analytically against Cycles' tessellated mesh (spheres, CSG):
   IoU at least what the tessellation allows, and no
   pixel where rtcore sees a farther surface than Cycles (``farther = 0``):
   every differing pixel is one where the analytic surface covers more than the
   inscribed mesh. The Boolean difference is the exception that proves it: its
   analytic cutter removes more than the mesh cutter, so it may only lose pixels.
   What the tessellation allows: the mesh contains the sphere shrunk by its
   inscribed ratio ``rho`` (nearest face plane over farthest vertex, from the
   evaluated Blender mesh, not from rtcore's export), so the mesh's silhouette
   covers at least ``rho**2`` of the analytic one: ``IoU >= rho**2`` (for an
   ellipsoid too, affine maps keep the ratio). docs/cycles-facts.md's measured
   IoUs (0.998 for a 64x32 UV sphere) are recorded beside each result.
3. Flat-shaded exact objects: normals within 0.1 degree of Cycles' on every pixel
   inside a face (its four neighbours show the same face in Cycles' Normal pass);
   a ray through the edge between two faces may take either face's normal, and
   such pixels are counted (``normal_over_limit``), not failed.
4. compare's own per-object verdict (headless/verdict.py, what ``rtcore compare``'s
   exit status reports) passes every object, and no pixel is *coplanar* (the same
   depth off a shared edge: a surface one engine sees through).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
BLEND = ROOT / "blend"

from rtcore_blender.headless.verdict import EXACT_SHAPES  # noqa: E402  (traced as Cycles traces them)

#: (scene, object) -> the IoU docs/cycles-facts.md's table measured for that
#: tessellation (one sphere about 99 px in radius, in one placement). It is a
#: measurement, not a bound: the count of boundary pixels changes with the
#: placement by a few pixels, so it is recorded beside the result, and the
#: assertion uses the bound the mesh itself guarantees (``iou_bound``, below).
IOU_TABLE = {
    ("spheres_uv", "UV32"): 0.99205,
    ("spheres_uv", "UV64"): 0.99814,
    ("spheres_uv", "UV128"): 0.99951,
    ("spheres_ico", "Ico4"): 0.99542,
    ("spheres_ico", "Ico6"): 0.99980,
}

#: Objects whose analytic version may cover LESS than Cycles' mesh: a difference
#: whose analytic cutter removes more than the inscribed mesh cutter.
COVERS_LESS = {("booleans", "BoolDifference"), ("demo", "Carved")}

#: Largest share of the image that edge ties may take (issue 5, must-show 1).
TIE_FRACTION = 1e-4

QUICK = ["cam_persp_auto", "cam_ortho_vertical_shift", "spheres_uv", "booleans", "instances_collection", "empty"]
SLOW = [
    "cam_persp_auto_portrait", "cam_persp_horizontal", "cam_persp_vertical", "cam_persp_shift",
    "cam_persp_pixel_aspect", "cam_persp_pixel_aspect_y", "cam_ortho_auto", "cam_ortho_top",
    "spheres_ico", "spheres_transformed", "spheres_persp", "planes_cubes", "suzanne_subsurf", "modifiers_array_mirror",
    "parenting", "negative_scale", "instances_geonodes", "script_marker", "animated", "demo",
]


def _run_scenes(names, tmp: Path) -> dict[str, dict]:
    """compare_blend on ``names`` in one subprocess; scene name -> result."""
    out = tmp / "results.jsonl"
    cmd = [sys.executable, str(BLEND / "compare_all.py"), "--in-process", "--jsonl", str(out), *names]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    results = [json.loads(line) for line in out.read_text().splitlines()]
    return {Path(r["file"]).stem: r for r in results}


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    return _run_scenes(QUICK, tmp_path_factory.mktemp("quick"))


@pytest.fixture(scope="module")
def slow_results(tmp_path_factory):
    return _run_scenes(SLOW, tmp_path_factory.mktemp("slow"))


def check_scene(name: str, result: dict, record) -> None:
    """Must-show 1-3 on one scene's compare result (messages name scene/object)."""
    overall = result["overall"]
    record("ties", overall["ties"])
    record("ratio", result["times"]["ratio"])
    assert overall["ties"] <= TIE_FRACTION * overall["pixels"], (
        f"{name}: {overall['ties']} edge ties, more than {TIE_FRACTION:.2%} of {overall['pixels']} pixels")
    # compare's own per-object verdict (what its exit status says) passes every object
    failed = [o["names"] for o in result["verdict"]["objects"] if not o["passed"]]
    assert not failed, f"{name}: compare's verdict fails {failed}: {result['verdict']}"
    assert overall["coplanar"] == 0, f"{name}: {overall['coplanar']} coplanar pixels"
    for k, m in result["objects"].items():
        names = m.get("names") or []
        label = f"{name}/{','.join(names) or f'index {k}'}"
        shapes = set(m.get("shapes") or [])
        assert shapes, f"{label}: Cycles shows pass index {k}, which rtcore did not export ({m})"
        if shapes <= EXACT_SHAPES:
            # 1. Exact objects: not one pixel blamed, depth to float precision
            assert m["nearer"] == 0 and m["farther"] == 0, (
                f"{label}: {m['nearer']} pixels where rtcore sees it in front of what Cycles sees, "
                f"{m['farther']} where Cycles sees it and rtcore does not (IoU {m['iou']})")
            rel = m["depth_rel"]
            if rel["median"] is not None:
                assert rel["median"] <= 1e-5 and rel["p99"] <= 1e-4, f"{label}: relative depth error {rel}"
            # 3. Normals on flat faces (pixels inside a face: rays through an edge may take either face)
            if m.get("flat") and m["normal_deg_faces"]["max"] is not None:
                assert m["normal_deg_faces"]["max"] <= 0.1, f"{label}: normal error {m['normal_deg_faces']} degrees"
        else:
            # 2. Analytic against the inscribed mesh: covers more, never less
            if not any((name, n) in COVERS_LESS for n in names):
                assert m["farther"] == 0, (
                    f"{label} ({', '.join(sorted(shapes))}): {m['farther']} pixels where rtcore's analytic "
                    f"surface covers less than Cycles' mesh")
            if "iou_bound" in m:
                assert m["iou"] >= m["iou_bound"], (
                    f"{label}: IoU {m['iou']:.5f} below the tessellation bound {m['iou_bound']:.5f}")
            for n in names:
                if (name, n) in IOU_TABLE:
                    record(f"iou_{n}", f"{m['iou']:.5f} (CYCLES.md table {IOU_TABLE[(name, n)]})")


@pytest.mark.parametrize("name", QUICK)
def test_scene_quick(name, quick_results, record_property):
    check_scene(name, quick_results[name], record_property)


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW)
def test_scene_slow(name, slow_results, record_property):
    check_scene(name, slow_results[name], record_property)


#: Scenes of blend/ checked elsewhere: the path-mode goal scenes by ``compare --combined``
#: (test_compare_combined_blend.py, bench/path_goals.py), the 100k and 1M instance scatters by
#: bench/instances.py --scatter (their masks against Cycles', too big for a test), the
#: million-triangle scene and the camera-less error case by their own tests.
CHECKED_ELSEWHERE = {"million", "no_camera", "goal_cornell", "goal_glass", "goal_interior", "goal_spheres",
                     "scatter_100k", "scatter_1m"}


def test_every_scene_is_checked():
    """Every .blend of blend/ is in one of the lists (or :data:`CHECKED_ELSEWHERE`, or one of
    issue 10's scenes, which test_issue10_scenes.py checks)."""
    from .test_issue10_scenes import SCENES as ISSUE10

    built = {p.stem for p in BLEND.glob("*.blend")}
    assert built - set(QUICK) - set(SLOW) - set(ISSUE10) - CHECKED_ELSEWHERE == set()


def test_spheres_are_traced_analytically_with_a_bound(quick_results):
    """The spheres the IoU bounds are about are analytic in rtcore, and bounded; a UV sphere whose
    facets would show at this size (UV32: its largest gap projects over half a pixel) stays a mesh,
    as Cycles draws it (issue 21's Auto rule)."""
    objects = list(quick_results["spheres_uv"]["objects"].values())
    spheres = {n for m in objects for n in m["names"] if "sphere" in m["shapes"] and "iou_bound" in m}
    assert spheres == {"UV64", "UV128"}
    uv32 = [m for m in objects if "UV32" in m["names"]]
    assert uv32 and "sphere" not in uv32[0]["shapes"]


def test_empty_scene_sees_nothing(quick_results):
    r = quick_results["empty"]
    assert r["objects"] == {} and r["overall"]["differing"] == 0 and r["overall"]["pixels_cycles"] == 0


@pytest.mark.slow
def test_million_triangles_through_the_cli(tmp_path, record_property):
    """~1M triangles through ``rtcore compare --json``, with the picture."""
    cmd = [sys.executable, "-m", "rtcore", "compare", str(BLEND / "million.blend"), "--json", "--out", str(tmp_path)]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout)
    assert result["triangles"] >= 1_000_000
    assert (tmp_path / "million_compare.png").is_file()
    check_scene("million", result, record_property)
