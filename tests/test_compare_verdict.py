"""compare's per-object verdict on hand-made passes (no bpy): ties only on shared edges,
coplanar surfaces blamed (on the approximated object where it meets an exact one), a lost object
named (with the reason it was skipped), the analytic bound kept in pixels, a cut-out's fringe
allowed on its edges only, small objects not judged."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtcore_blender.headless.compare import _log_pass_indices
from rtcore_blender.headless.metrics import Rendered, classify, compare_passes
from rtcore_blender.headless.summary import dumps, summary_lines
from rtcore_blender.headless.verdict import MIN_PIXELS, OUTLINE_FLIP_FRACTION, judge

H, W = 40, 60
FLOOR, BOX, DECAL = 1, 2, 3
EXACT = {"shapes": ["mesh"], "kind": "triangles", "flat": True}


def passes(index: np.ndarray, depth: np.ndarray) -> Rendered:
    """Passes with a +Z normal wherever an object is seen (background depth inf)."""
    normal = np.zeros(index.shape + (3,))
    normal[index > 0, 2] = 1.0
    return Rendered(depth=np.where(index > 0, depth, np.inf), index=index, normal=normal, seconds=1.0)


def floor_scene():
    """A floor (index 1) at depth 10 filling the image."""
    return np.full((H, W), FLOOR), np.full((H, W), 10.0)


def box_in_front(rows: slice, cols: slice):
    """Cycles' passes of the floor with a box at depth 6 over ``rows``, ``cols``."""
    index, depth = floor_scene()
    index[rows, cols] = BOX
    depth[rows, cols] = 6.0
    return passes(index, depth)


def facts(**extra) -> dict:
    base = {FLOOR: {"names": ["Floor"], **EXACT}, BOX: {"names": ["Box"], **EXACT},
            DECAL: {"names": ["Decal"], **EXACT}}
    base.update(extra)
    return base


def run(rt: Rendered, cy: Rendered, objects=None, **thresholds):
    result = compare_passes(rt, cy, objects if objects is not None else facts())
    result.update(file="scene.blend", camera="Camera", resolution=[W, H], triangles=0, threads=1,
                  times={"rtcore_s": 1.0, "rtcore_export_s": 0.1, "rtcore_render_s": 0.9, "cycles_s": 1.0,
                         "ratio": 1.0}, view_layer="ViewLayer")
    return result, judge(result, **thresholds)


def test_an_edge_two_objects_share_is_a_tie_and_nobody_fails():
    """Two coplanar halves meeting at a column; the engines put the edge one pixel apart."""
    index_rt, depth = floor_scene()
    index_cy = index_rt.copy()
    index_rt[:, 30:] = BOX
    index_cy[:, 31:] = BOX
    kinds = classify(passes(index_rt, depth), passes(index_cy, depth))
    assert kinds.ties[:, 30].all() and kinds.ties.sum() == H
    assert not kinds.coplanar.any() and not kinds.nearer.any() and not kinds.farther.any()
    result, verdict = run(passes(index_rt, depth), passes(index_cy, depth))
    assert result["overall"]["ties"] == H and result["overall"]["coplanar"] == 0
    assert verdict.passed, verdict.message()
    assert [o.judged_iou for o in verdict.objects] == [1.0, 1.0]


def test_a_decal_traced_opaque_where_cycles_sees_through_fails_by_name():
    """The issue's case: a plane on the floor, opaque in rtcore, a checkerboard cut-out in Cycles.
    Same depth everywhere, so the old rule counted every differing pixel a tie."""
    index_rt, depth = floor_scene()
    index_cy = index_rt.copy()
    index_rt[5:35, 10:50] = DECAL
    yy, xx = np.mgrid[5:35, 10:50]
    index_cy[5:35, 10:50] = np.where(((yy // 5 + xx // 5) % 2) == 0, DECAL, FLOOR)
    result, verdict = run(passes(index_rt, depth), passes(index_cy, depth))
    decal = result["objects"][str(DECAL)]
    # 600 px differ; only those on the decal's outline, where both images show both objects, tie
    assert decal["coplanar"] + decal["ties"] == 600 and decal["ties"] <= 2 * (30 + 40) // 2, decal
    assert decal["judged_iou"] < 0.52
    assert not verdict.passed
    failed = {o.names[0] for o in verdict.failures()}
    assert "Decal" in failed
    assert "Decal (index 3)" in verdict.message() and "at the same depth" in verdict.message()
    # the command line's table and exit data name it too
    lines = summary_lines(result | {"verdict": verdict.to_json()})
    assert any(line.startswith("  FAIL Decal (index 3)") for line in lines)
    assert "Decal (index 3)" in lines[-1] and lines[-1].startswith("verdict: FAIL")


def test_an_object_rtcore_lost_fails_and_the_floor_it_uncovers_does_not():
    """Cycles sees a box in front of the floor; rtcore sees the floor there (the box hidden)."""
    index_cy, depth_cy = floor_scene()
    index_cy[10:30, 20:40] = BOX
    depth_cy[10:30, 20:40] = 6.0
    index_rt, depth_rt = floor_scene()
    result, verdict = run(passes(index_rt, depth_rt), passes(index_cy, depth_cy))
    box, floor = result["objects"][str(BOX)], result["objects"][str(FLOOR)]
    assert box["farther"] == 400 and box["judged_iou"] == 0.0
    assert floor["iou"] < 1.0 and floor["judged_iou"] == 1.0  # its difference is the box's fault
    assert [o.label for o in verdict.failures()] == ["Box (index 2)"]
    assert verdict.to_json()["failures"] == ["Box (index 2)"]


def test_an_object_rtcore_did_not_export_is_named_as_such():
    objects = facts()
    objects[BOX] = {"names": ["Box"], "shapes": [], "kind": "not exported"}
    _, verdict = run(passes(*floor_scene()), box_in_front(slice(10, 30), slice(20, 40)), objects)
    (box,) = verdict.failures()
    assert box.kind == "not exported" and "did not export" in box.problems[0]
    # skipped on purpose: the export report's reason is repeated, and it still fails
    reason = "constant opacity 0.4 below the alpha threshold 0.5"
    objects[BOX] = {"names": ["Box"], "shapes": [], "kind": "not exported", "skipped": reason}
    _, verdict = run(passes(*floor_scene()), box_in_front(slice(10, 30), slice(20, 40)), objects)
    (box,) = verdict.failures()
    assert box.problems == [f"Cycles sees it on 400 px, rtcore skipped it: {reason}"]


def disk(radius: float) -> np.ndarray:
    yy, xx = np.mgrid[0:H, 0:W]
    return (yy + 0.5 - H / 2) ** 2 + (xx + 0.5 - W / 2) ** 2 <= radius ** 2


@pytest.mark.parametrize("bound, passes_", [(0.80, True), (0.99, False)])
def test_an_analytic_sphere_needs_its_tessellation_bound(bound, passes_):
    """rtcore's disk covers more than Cycles' (the inscribed mesh): nearer pixels, judged against rho**2."""
    index_rt, depth = floor_scene()
    index_cy = index_rt.copy()
    index_rt[disk(15.0)] = BOX
    index_cy[disk(14.0)] = BOX
    depth_rt = np.where(index_rt == BOX, 5.0, depth)
    depth_cy = np.where(index_cy == BOX, 5.0, depth)
    sphere = {"names": ["Ball"], "shapes": ["sphere"], "kind": "analytic", "iou_bound": bound}
    result, verdict = run(passes(index_rt, depth_rt), passes(index_cy, depth_cy), facts(**{}) | {BOX: sphere})
    ball = next(o for o in verdict.objects if o.names == ["Ball"])
    m = result["objects"][str(BOX)]
    n = ball.pixels
    allowed = int(np.ceil((1 - bound) * n) + np.ceil(OUTLINE_FLIP_FRACTION * 2 * np.sqrt(np.pi * n)))
    assert 0.80 < ball.judged_iou < 0.99 and ball.needs_iou == m["both"] / (m["both"] + allowed)
    assert ball.passed is passes_ is (m["blamed"] <= allowed)
    # a caller's threshold never asks an analytic sphere for more than its bound
    _, strict = run(passes(index_rt, depth_rt), passes(index_cy, depth_cy), facts() | {BOX: sphere}, iou=0.999)
    assert next(o for o in strict.objects if o.names == ["Ball"]).needs_iou == min(0.999, ball.needs_iou)


RHO2_UV_SPHERE = 0.9809662902832819  # Blender's 32 x 16 UV sphere (bridge.inscribed_ratio squared)


def small_sphere_scene(extra_px: int, chunk: int = 0):
    """Cycles' faceted sphere: a 90-px disc; rtcore's analytic one: the same disc with ``extra_px``
    pixels more on its outline, and ``chunk`` pixels of floor seen inside it (a real error)."""
    yy, xx = np.mgrid[0:H, 0:W]
    r2 = (yy + 0.5 - 20.3) ** 2 + (xx + 0.5 - 30.2) ** 2
    order = np.argsort(r2, axis=None)  # pixels by distance from the centre
    inside_cy = np.zeros(H * W, dtype=bool)
    inside_cy[order[:90]] = True
    inside_rt = np.zeros(H * W, dtype=bool)
    inside_rt[order[:90 + extra_px]] = True
    inside_rt[order[:chunk]] = False  # the floor through a hole at its centre
    index_cy, depth = floor_scene()
    index_rt = index_cy.copy()
    index_cy[inside_cy.reshape(H, W)] = BOX
    index_rt[inside_rt.reshape(H, W)] = BOX
    sphere = {"names": ["Ball"], "shapes": ["sphere"], "kind": "analytic", "iou_bound": RHO2_UV_SPHERE}
    rt = passes(index_rt, np.where(index_rt == BOX, 5.0, depth))
    cy = passes(index_cy, np.where(index_cy == BOX, 5.0, depth))
    return rt, cy, facts() | {BOX: sphere}


def test_a_small_sphere_may_differ_by_its_facets_and_outline_pixels_not_by_a_wrong_chunk():
    """The sweep's small spheres (71-110 px, 2-3 px more than Cycles' mesh: IoU 0.972-0.979 against
    rho**2 = 0.981) pass on pixel counts; 10 px of floor seen through the sphere do not."""
    rt, cy, objects = small_sphere_scene(extra_px=3)
    result, verdict = run(rt, cy, objects)
    ball = next(o for o in verdict.objects if o.names == ["Ball"])
    assert result["objects"][str(BOX)]["nearer"] == 3 and ball.judged_iou < RHO2_UV_SPHERE
    assert ball.passed, verdict.message()
    # 2 px for the facets (ceil(0.019 * 90)), 3 for the outline (ceil(0.081 * 2 sqrt(90 pi))): 5 allowed
    rt, cy, objects = small_sphere_scene(extra_px=0, chunk=10)
    result, verdict = run(rt, cy, objects)
    ball = next(o for o in verdict.objects if o.names == ["Ball"])
    assert result["objects"][str(BOX)]["farther"] == 10
    assert not ball.passed and "10 px blamed on it (5 allowed)" in ball.problems[0]
    # still 3 px more on the outline, with the chunk: fails
    _, verdict = run(*small_sphere_scene(extra_px=3, chunk=10))
    assert not next(o for o in verdict.objects if o.names == ["Ball"]).passed


def test_where_an_exact_box_meets_an_analytic_sphere_at_the_same_depth_the_sphere_is_blamed():
    """blenderseed duplis/03 at 400 px: an instanced box through an analytic sphere; pixels at the
    same depth off the edge they share were blamed on both, failing the exact box."""
    index_cy, depth = floor_scene()
    index_cy[10:30, 10:30] = BOX
    index_cy[10:30, 30:50] = DECAL
    depth = np.where(index_cy == FLOOR, 10.0, 5.0)
    index_rt = index_cy.copy()
    index_rt[20, 36] = BOX  # one engine sees the box's face where the other sees the sphere's
    index_rt[12, 40] = BOX
    sphere = {"names": ["Ball"], "shapes": ["sphere"], "kind": "analytic", "iou_bound": 0.98}
    result, verdict = run(passes(index_rt, depth), passes(index_cy, depth), facts() | {DECAL: sphere})
    box, ball = result["objects"][str(BOX)], result["objects"][str(DECAL)]
    assert box["coplanar"] == 0 and ball["coplanar"] == 2 and box["judged_iou"] == 1.0
    assert next(o for o in verdict.objects if o.names == ["Box"]).passed
    # two exact objects at the same depth: both blamed, as before
    result, verdict = run(passes(index_rt, depth), passes(index_cy, depth))
    assert result["objects"][str(BOX)]["coplanar"] == 2 and result["objects"][str(DECAL)]["coplanar"] == 2
    assert {o.names[0] for o in verdict.failures()} == {"Box", "Decal"}


def test_a_linear_cutout_may_differ_on_its_own_edges_only():
    """An exact mesh with holes of a Linear-filtered alpha: Cycles' single sample decides the pixels
    near the threshold, along the holes' edges; a wrong pixel inside the opaque part still fails."""
    index_cy, depth = floor_scene()
    index_cy[5:35, 10:50] = DECAL
    index_cy[15:25, 20:30] = FLOOR  # a hole
    depth = np.where(index_cy == DECAL, 6.0, 10.0)
    index_rt = index_cy.copy()
    fringe = [(15, 22), (24, 27), (18, 19)]  # on the hole's edge: two inside the hole, one on its rim
    for y, x in fringe:
        index_rt[y, x] = DECAL if index_cy[y, x] == FLOOR else FLOOR
    rt_depth = np.where(index_rt == DECAL, 6.0, 10.0)
    cutout = {"names": ["Decal"], **EXACT, "cutout_fringe": True}
    result, verdict = run(passes(index_rt, rt_depth), passes(index_cy, depth), facts() | {DECAL: cutout})
    decal = result["objects"][str(DECAL)]
    assert decal["blamed"] == decal["blamed_on_edges"] == 3
    assert verdict.passed, verdict.message()
    # the same pixels without the cut-out fact: an exact object, they fail it
    _, plain = run(passes(index_rt, rt_depth), passes(index_cy, depth))
    assert [o.names for o in plain.failures()] == [["Decal"]]
    # one more pixel wrong, in the middle of the opaque part: fails
    index_rt[8, 40] = FLOOR
    rt_depth = np.where(index_rt == DECAL, 6.0, 10.0)
    result, verdict = run(passes(index_rt, rt_depth), passes(index_cy, depth), facts() | {DECAL: cutout})
    decal = result["objects"][str(DECAL)]
    assert decal["blamed"] == 4 and decal["blamed_on_edges"] == 3
    assert [o.names for o in verdict.failures()] == [["Decal"]]
    assert "4 px blamed on it (3 allowed)" in verdict.failures()[0].problems[0]


def test_small_objects_are_listed_not_judged_and_thresholds_apply():
    index_rt, depth = floor_scene()
    small_box = box_in_front(slice(0, 5), slice(0, 10))  # 50 px: lost by rtcore, but below MIN_PIXELS
    _, verdict = run(passes(index_rt, depth), small_box)
    box = next(o for o in verdict.objects if o.names == ["Box"])
    assert box.pixels == 50 < MIN_PIXELS and not box.judged and box.passed and verdict.passed
    assert "not judged" in box.line()
    _, strict = run(passes(index_rt, depth), small_box, min_pixels=50)
    assert [o.names for o in strict.failures()] == [["Box"]]
    # an exact object's depth error over depth_rel fails
    _, deep = run(passes(index_rt, depth), passes(index_rt, depth * (1 + 1e-3)))
    assert not deep.passed and "relative depth error" in deep.failures()[0].problems[0]
    _, loose = run(passes(index_rt, depth), passes(index_rt, depth * (1 + 1e-3)), depth_rel=1e-2)
    assert loose.passed


def test_the_verdict_travels_in_the_json():
    result, verdict = run(passes(*floor_scene()), box_in_front(slice(10, 30), slice(20, 40)))
    loaded = json.loads(dumps(result | {"verdict": verdict.to_json()}))
    assert loaded["verdict"]["passed"] is False and loaded["verdict"]["failures"] == ["Box (index 2)"]
    box = next(o for o in loaded["verdict"]["objects"] if o["index"] == BOX)
    assert box["judged_iou"] == 0.0 and box["problems"]
    assert loaded["objects"][str(BOX)]["blamed"] == 400


def test_the_pass_index_note_is_one_line_and_the_names_come_with_verbose():
    names = [f"Object.{k:03d}" for k in range(100)]
    quiet, loud = [], []
    _log_pass_indices(names, quiet.append, verbose=False)
    _log_pass_indices(names, loud.append, verbose=True)
    assert len(quiet) == 1 and "100 object(s)" in quiet[0] and "Object.050" not in quiet[0]
    assert len(loud) == 2 and loud[1].endswith(", ".join(names))
    silent = []
    _log_pass_indices([], silent.append, verbose=True)
    assert silent == []


def test_the_pytest_plugin_loads_nothing_heavy():
    """pytest loads rtcore_blender.testing in every run (entry point pytest11): no bpy, no NumPy,
    no headless tools until a comparison runs; the library names still import from it."""
    import subprocess
    import sys

    code = ("import sys, rtcore_blender.testing as t\n"
            "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('bpy', 'numpy') "
            "or m.startswith('rtcore_blender.headless'))\n"
            "assert not heavy, heavy\n"
            "from rtcore_blender.testing import compare_with_cycles, Verdict, assert_matches_cycles\n"
            "assert compare_with_cycles.__module__ == 'rtcore_blender.headless.compare'\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_coincident_duplicates_are_judged_as_their_union_and_named_stochastic():
    """bv_testing's case: three cubes filling one box; rtcore reports one of them everywhere,
    Cycles' tie-break a mix. Each alone differs on most of its pixels; their union is the same."""
    CUBE, COPY, OTHER = 2, 3, 4
    index_rt, depth = floor_scene()
    index_cy = index_rt.copy()
    index_rt[5:35, 10:50] = CUBE
    yy, xx = np.mgrid[5:35, 10:50]
    index_cy[5:35, 10:50] = np.where(xx < 14, CUBE, np.where(yy < 12, OTHER, COPY))
    depth[5:35, 10:50] = 6.0
    box = [[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]
    cubes = {k: {"names": [name], "boxes": [box], **EXACT} for k, name in
             ((CUBE, "Cube"), (COPY, "Parent_Object"), (OTHER, "Cube.001"))}
    objects = {FLOOR: {"names": ["Floor"], "boxes": [[[-5, -5, 0], [5, 5, 0]]], **EXACT}, **cubes}
    result, verdict = run(passes(index_rt, depth), passes(index_cy, depth), objects)
    assert result["coincident"][0]["indices"] == [CUBE, COPY, OTHER]
    assert verdict.passed, verdict.message()
    cube = next(o for o in verdict.objects if o.index == CUBE)
    assert cube.stochastic.startswith("coincident with Parent_Object, Cube.001") and cube.judged_iou == 1.0
    assert "shown on 100% of it by rtcore, 10% by Cycles" in cube.stochastic
    assert any("stochastic (coincident with" in line for line in summary_lines(result | {"verdict": verdict.to_json()}))
    # The union must still be right: a copy that rtcore lost where Cycles shows it fails
    index_rt[5:35, 40:50] = FLOOR
    depth_rt = np.where(index_rt == FLOOR, 10.0, 6.0)
    result, verdict = run(passes(index_rt, depth_rt), passes(index_cy, depth), objects)
    assert not verdict.passed and {"Cube", "Parent_Object", "Cube.001"} <= {o.names[0] for o in verdict.failures()}
    # Not overlapping solids sharing a face plane (a flat decal, a copy inside with no face in the
    # cube's planes, a copy beside it touching its face): judged alone
    for copy, other in (([[-1, -1, -1], [1, 1, -1]], [[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]]),
                        ([[1, -1, -1], [3, 1, 1]], [[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]])):
        objects[COPY], objects[OTHER] = dict(objects[COPY], boxes=[copy]), dict(objects[OTHER], boxes=[other])
        result, verdict = run(passes(index_rt, depth), passes(index_cy, depth), objects)
        assert result["coincident"] == [] and not verdict.passed


def test_a_panel_poking_out_of_a_box_in_its_side_planes_is_coincident_with_it():
    """godot-blender-exporter's invisible_objects.blend: a rig's thin panel (x on [-0.8, 0.8], z
    below the box) whose sides lie in its physics box's side planes; on 50 px of the shared plane
    Cycles reports the panel and rtcore the box (a tie-break), and the box failed alone (nested
    boxes only were coincident). Overlapping solids with a face plane in common are."""
    BOX, PANEL = 2, 3
    index_rt, depth = floor_scene()
    index_rt[5:35, 10:50] = BOX
    index_cy = index_rt.copy()
    index_cy[20:30, 10:15] = PANEL  # the shared side plane: the same depth
    depth[5:35, 10:50] = 6.0
    objects = {FLOOR: {"names": ["Floor"], "boxes": [[[-5, -5, 0], [5, 5, 0]]], **EXACT},
               BOX: {"names": ["Physics"], "boxes": [[[-0.8, -0.8, 1.65], [0.8, 0.8, 4.05]]], **EXACT},
               PANEL: {"names": ["Mesh"], "boxes": [[[-0.8, -0.1, 0.95], [0.8, 0.1, 3.36]]], **EXACT}}
    result, verdict = run(passes(index_rt, depth), passes(index_cy, depth), objects)
    assert result["coincident"][0]["indices"] == [BOX, PANEL]
    assert verdict.passed, verdict.message()
    # The same panel moved off the box's planes (inside it): a wrong object, judged alone
    objects[PANEL] = dict(objects[PANEL], boxes=[[[-0.7, -0.1, 0.95], [0.7, 0.1, 3.36]]])
    result, verdict = run(passes(index_rt, depth), passes(index_cy, depth), objects)
    assert result["coincident"] == [] and not verdict.passed


def test_an_opacity_below_the_threshold_is_a_stipple_in_cycles_and_judged_stochastic():
    """Measured (docs/addon.md): Cycles writes a card of constant opacity 0.16 on 6.9 % of its
    pixels, other ones with each seed; rtcore leaves it out (the alpha threshold's rule)."""
    objects = facts()
    reason = "constant opacity 0.16 below the alpha threshold 0.5: Cycles' data passes see through it"
    objects[BOX] = {"names": ["Collider"], "shapes": [], "kind": "not exported", "skipped": reason}
    index_cy, depth_cy = floor_scene()
    stipple = np.random.default_rng(3).random((20, 30)) < 0.07
    index_cy[10:30, 20:50][stipple] = BOX
    depth_cy[10:30, 20:50][stipple] = 6.0
    result, verdict = run(passes(*floor_scene()), passes(index_cy, depth_cy), objects, min_pixels=20)
    assert result["objects"][str(BOX)]["clustered"] < 0.4
    assert verdict.passed, verdict.message()
    collider = next(o for o in verdict.objects if o.index == BOX)
    assert collider.judged and collider.stochastic.startswith("opacity below the alpha threshold")
    assert f"{int(stipple.sum())} scattered px" in collider.line()
    # A dense stipple (opacity 0.49: half its footprint, clustered like a surface) passes by its footprint
    reason = reason.replace("0.16", "0.49")
    objects[BOX] = dict(objects[BOX], skipped=reason)
    index_cy, depth_cy = floor_scene()
    dense = np.random.default_rng(3).random((20, 30)) < 0.5
    index_cy[10:30, 20:50][dense], depth_cy[10:30, 20:50][dense] = BOX, 6.0
    for footprint, passed in ((None, False), (600, True), (int(dense.sum()), False)):  # the last: a solid patch
        result = compare_passes(passes(*floor_scene()), passes(index_cy, depth_cy), objects)
        result["objects"][str(BOX)]["footprint"] = footprint
        result.update(file="scene.blend", camera="Camera", resolution=[W, H], triangles=0, threads=1,
                      times={"rtcore_s": 1.0, "rtcore_export_s": 0.1, "rtcore_render_s": 0.9, "cycles_s": 1.0,
                             "ratio": 1.0}, view_layer="ViewLayer")
        assert result["objects"][str(BOX)]["clustered"] > 0.6
        assert judge(result, min_pixels=20).passed is passed, footprint


def test_a_silhouette_through_the_sample_point_is_a_graze_not_a_wrong_pixel():
    """A ray tangent to a sphere: rtcore's sample misses or hits by its float64 rounding, Cycles'
    float32 the other way; a ray 0.0015 px away (the cameras' agreement) sees what Cycles saw, so
    compare counts the pixel a tie (measured: bp_coco at 1920 px, gltf_01 at 160 px: one such pixel each)."""
    from rtcore import Camera, Scene, Sphere, render
    from rtcore.rays import TraceOptions

    from rtcore_blender.headless.bridge import grazing_pixels

    camera = Camera.look_at((0, -10, 0), (0, 0, 0), fov_deg=30, width=W, height=H)
    x, y = 45, 20
    ray = camera.rays(np.array([x]), np.array([y]))
    O, D = ray.origins[0], ray.directions[0]
    # The sphere about the origin whose surface the pixel's ray just touches
    radius = float(np.linalg.norm(np.cross(-O, D)))
    scene = Scene()
    scene.add(Sphere((0.0, 0.0, 0.0), radius), name="Ball", index=BOX)
    mine = render(scene, camera, passes=("depth", "index", "normal"))
    rt = Rendered(depth=mine["depth"], index=mine["index"].astype(np.int64), normal=mine["normal"], seconds=1.0)
    tangent = float(-(O @ D)) * float(D @ camera.Dir)
    flipped_index, flipped_depth = rt.index.copy(), rt.depth.copy()
    flipped_index[y, x] = 0 if rt.index[y, x] else BOX
    flipped_depth[y, x] = np.inf if rt.index[y, x] else tangent
    # And a pixel wrong for real: well inside the sphere's disc
    flipped_index[H // 2, W // 2], flipped_depth[H // 2, W // 2] = 0, np.inf
    cy = Rendered(depth=flipped_depth, index=flipped_index, normal=rt.normal, seconds=1.0)
    grazes = grazing_pixels(scene, camera, rt, cy, TraceOptions())
    assert grazes[y, x] and grazes.sum() == 1
    result = compare_passes(rt, cy, {BOX: {"names": ["Ball"], **EXACT}}, grazes)
    assert result["overall"]["grazes"] == 1 and result["objects"][str(BOX)]["blamed"] == 1  # the real one


def test_a_linear_cutout_may_have_lone_stipple_dots_outside_it_and_the_floor_is_not_blamed():
    """Below the threshold Cycles' one sample stops on the fringe at random (measured: 6.9 % at
    opacity 0.16): lone dots of the decal where rtcore sees the floor under it, at the same depth."""
    index_cy, depth = floor_scene()
    index_cy[10:30, 10:40] = DECAL
    index_rt = index_cy.copy()
    for y, x in ((6, 20), (33, 15), (20, 44)):  # lone dots two or more pixels outside its edge
        index_cy[y, x] = DECAL
    cutout = {"names": ["Decal"], **EXACT, "cutout_fringe": True}
    result, verdict = run(passes(index_rt, depth), passes(index_cy, depth), facts() | {DECAL: cutout})
    decal, floor = result["objects"][str(DECAL)], result["objects"][str(FLOOR)]
    assert decal["blamed_stipple"] == 3 and floor["blamed"] == 0
    assert verdict.passed, verdict.message()
    # Two dots side by side are a patch, not a stipple: they fail it
    index_cy[6, 21] = DECAL
    result, verdict = run(passes(index_rt, depth), passes(index_cy, depth), facts() | {DECAL: cutout})
    assert result["objects"][str(DECAL)]["blamed_stipple"] == 2
    assert [o.names for o in verdict.failures()] == [["Decal"]]


def test_behind_a_volume_cycles_background_is_stochastic_and_anything_else_is_judged():
    """Measured (docs/addon.md): Cycles' one sample scatters in a volume and writes nothing there,
    so behind a 2 m cube of Principled Volume of density 0.3 it shows the floor on 61 % of the
    pixels and the background on the rest; rtcore leaves the volume out and draws the floor."""
    behind = np.zeros((H, W), dtype=bool)
    behind[10:30, 20:50] = True
    index_cy, depth_cy = floor_scene()
    scattered = np.random.default_rng(5).random((20, 30)) < 0.4
    index_cy[10:30, 20:50][scattered] = 0
    rt, cy = passes(*floor_scene()), passes(index_cy, depth_cy)
    before = judge(run(rt, cy)[0])
    assert [o.names for o in before.failures()] == [["Floor"]]  # without the volume's footprint
    result = compare_passes(rt, cy, facts(), behind_volume=behind)
    result.update(file="scene.blend", volumes=["Smoke"])
    floor = result["objects"][str(FLOOR)]
    assert floor["behind_volume"] == int(scattered.sum()) and floor["blamed"] == 0 and floor["judged_iou"] == 1.0
    verdict = judge(result)
    assert verdict.passed, verdict.message()
    line = next(o for o in verdict.objects if o.index == FLOOR).line()
    assert f"stochastic (behind a volume (Smoke): Cycles' one sample scattered in it on {int(scattered.sum())} px " \
           "of it and wrote the background there" in line
    result.update(camera="Camera", resolution=[W, H], triangles=0, threads=1, view_layer="ViewLayer",
                  times={"rtcore_s": 1.0, "rtcore_export_s": 0.1, "rtcore_render_s": 0.9, "cycles_s": 1.0, "ratio": 1.0})
    assert "volumes, not drawn (Cycles' data passes never show one): Smoke" in summary_lines(result)
    # Outside the footprint the background is rtcore's fault; behind it, another object is too
    index_cy[2, 2] = 0
    index_cy[15, 25] = BOX
    depth_cy[15, 25] = 6.0
    result = compare_passes(rt, passes(index_cy, depth_cy), facts(), behind_volume=behind)
    result.update(file="scene.blend", volumes=["Smoke"])
    assert result["objects"][str(FLOOR)]["blamed"] == 1 and result["objects"][str(BOX)]["blamed"] == 1
    assert {o.label for o in judge(result, min_pixels=1).failures()} == {"Floor (index 1)", "Box (index 2)"}


def test_coincident_faces_of_one_mesh_with_other_normals_are_a_tie_not_a_normal_error():
    """Godot's living_room: an n-gon and the quads over it hold the same triangles, the n-gon's
    flat normal 0.3° off; Cycles shows the quads' normal on pixels where rtcore hits the n-gon.
    A face whose own normal is off still fails."""
    from rtcore import Camera, Mesh, Scene, render
    from rtcore.rays import TraceOptions

    from rtcore_blender.headless.face_ties import coincident_faces
    from rtcore_blender.headless.metrics import normal_outliers

    camera = Camera.look_at((0, -10, 0), (0, 0, 0), fov_deg=30, width=W, height=H)
    corners = np.array([[-5.0, 0, -5], [5, 0, -5], [5, 0, 5], [-5, 0, 5]])
    tilt = np.radians(0.3)
    tilted = np.array([np.sin(tilt), -np.cos(tilt), 0.0])
    wall = np.array([0.0, -1.0, 0.0])
    faces = np.array([[0, 1, 2], [0, 2, 3]] * 2)
    for twice in (True, False):
        normals = np.array([tilted] * 6 + [wall] * 6).reshape(4, 3, 3)
        scene = Scene()
        scene.add(Mesh(corners, faces if twice else faces[:2], normals=normals if twice else normals[:2]),
                  name="Wall", index=FLOOR)
        mine = render(scene, camera, passes=("depth", "index", "normal"))
        rt = Rendered(depth=mine["depth"], index=mine["index"].astype(np.int64), normal=mine["normal"], seconds=1.0)
        shown = tilted if np.allclose(rt.normal[H // 2, W // 2], wall) else wall  # the other face's
        cy = Rendered(depth=rt.depth, index=rt.index, normal=np.where(rt.index[..., None] > 0, shown, 0.0),
                      seconds=1.0)
        if not twice:  # one face only: its normal is wrong
            cy.normal[:] = wall
        outliers = normal_outliers(rt, cy)
        assert outliers.sum() > 0.9 * H * W
        ties = coincident_faces(scene, camera, cy, outliers, TraceOptions())
        objects = {FLOOR: {"names": ["Wall"], **EXACT}}
        result = compare_passes(rt, cy, objects, face_ties=ties)
        result.update(file="scene.blend")
        if twice:
            assert ties.sum() == outliers.sum() and result["objects"][str(FLOOR)]["face_ties"] == ties.sum()
            assert judge(result).passed and not judge(compare_passes(rt, cy, objects)).passed  # failed before
        else:
            assert ties.sum() == 0 and not judge(result).passed
            assert "normals inside flat faces off by up to 0.300 degrees" in judge(result).message()


def test_outside_its_texel_fringe_a_linear_lookup_agrees_with_the_texel_squares_rtcore_traces():
    """Cycles' Linear lookup weighs the 2x2 texels around the point: where they all lie on one side
    of the threshold, so does the interpolated opacity, and rtcore's texel squares (the nearest
    texel's side) are exact; only the fringe (:func:`in_fringe`) can differ."""
    from rtcore_blender.headless.cutout_fringe import in_fringe

    rng = np.random.default_rng(11)
    alpha = rng.random((12, 16)) ** 2
    opaque = alpha >= 0.5
    uv = rng.random((20000, 2))
    # Cycles' bilinear lookup (repeat), texel centres at (i + 0.5) / W
    x, y = uv[:, 0] * 16 - 0.5, uv[:, 1] * 12 - 0.5
    i, j = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - i, y - j
    lerp = lambda jj, ii: alpha[jj % 12, ii % 16]  # noqa: E731
    bilinear = ((1 - fy) * ((1 - fx) * lerp(j, i) + fx * lerp(j, i + 1))
                + fy * ((1 - fx) * lerp(j + 1, i) + fx * lerp(j + 1, i + 1)))
    nearest = opaque[np.floor(uv[:, 1] * 12).astype(int) % 12, np.floor(uv[:, 0] * 16).astype(int) % 16]
    fringe = in_fringe(uv, opaque, 2)
    assert ((bilinear >= 0.5) == nearest)[~fringe].all()
    assert ((bilinear >= 0.5) != nearest)[fringe].any() and 0.2 < fringe.mean() < 0.8
    # An opaque block's middle is no fringe; its corner texel's outer side is
    block = np.zeros((8, 8), dtype=bool)
    block[2:6, 2:6] = True
    assert in_fringe(np.array([[0.5, 0.5], [2.4 / 8, 2.4 / 8], [1.9 / 8, 4 / 8]]), block, 2).tolist() == \
        [False, True, True]
    assert not in_fringe(np.array([[0.5, 0.5]]), block, 4)[0] and in_fringe(np.array([[3.4 / 8, 0.5]]), block, 4)[0]


def test_a_linear_cutout_may_differ_in_its_texel_fringe_only():
    """bp_callab at 400 px: a lone pixel inside each logo where Cycles' lookup opens a one-texel gap
    and rtcore's texel squares do not (and the reverse): no edge of the mask in either image, but in
    the texel fringe (blamed_in_fringe). The same pixel outside the fringe fails."""
    index_cy, depth = floor_scene()
    index_cy[10:30, 10:40] = DECAL
    index_rt = index_cy.copy()
    index_cy[20, 25] = FLOOR  # Cycles sees the floor through a sub-pixel gap
    cutout = {"names": ["Decal"], **EXACT, "cutout_fringe": True}
    fringe = np.zeros((H, W), dtype=bool)
    rt, cy = passes(index_rt, depth), passes(index_cy, depth)
    for in_it in (False, True):
        fringe[20, 25] = in_it
        result = compare_passes(rt, cy, facts() | {DECAL: cutout}, texel_fringe=fringe)
        result.update(file="scene.blend")
        decal = result["objects"][str(DECAL)]
        assert decal["blamed"] == 1 and decal["blamed_on_edges"] == 0 and decal["blamed_in_fringe"] == int(in_it)
        assert judge(result).passed == in_it and result["objects"][str(FLOOR)]["blamed"] == 0


def test_a_closest_or_vertex_alpha_cutout_may_differ_in_its_band_only():
    """A cut-out whose edges are Cycles' own (a Closest texture, a colour attribute's opacity:
    ``cutout_band``): a block of pixels where Cycles stops on it at random passes when every one
    of them is in its band (the opacity there in (0, threshold): blamed_in_band), on its edges or
    not, and fails when one is not; where both see it on two of its layers (its back through its
    cut front) the depth there is no error in the band and one elsewhere."""
    index_cy, depth = floor_scene()
    index_cy[10:30, 10:40] = DECAL
    depth[10:30, 10:40] = 8.0  # a card over the floor
    index_rt = index_cy.copy()
    index_cy[10:30, 40:44] = DECAL  # Cycles' random stops beside the cut: a strip, not lone dots
    depth_cy = depth.copy()
    depth_cy[10:30, 40:44] = 8.0
    depth_cy[15:18, 20:23] = 7.2  # Cycles stopped on the front where rtcore sees the card's back
    cutout = {"names": ["Decal"], **EXACT, "cutout_band": True}
    rt, cy = passes(index_rt, depth), passes(index_cy, depth_cy)
    band = np.zeros((H, W), dtype=bool)
    band[10:30, 40:44] = True
    band[15:18, 20:23] = True
    for leave_out in (None, (20, 42), (slice(15, 18), slice(20, 23))):
        fringe = band.copy()
        if leave_out is not None:
            fringe[leave_out] = False
        result = compare_passes(rt, cy, facts() | {DECAL: cutout}, texel_fringe=fringe)
        result.update(file="scene.blend")
        decal = result["objects"][str(DECAL)]
        assert decal["blamed"] == 80 and decal["blamed_in_band"] == (79 if leave_out == (20, 42) else 80)
        assert decal["band_layers"] == (9 if leave_out is None or leave_out == (20, 42) else 0)
        assert judge(result).passed == (leave_out is None), judge(result).message()
    # Without the fact (an opaque object) the same strip fails, band or not
    result = compare_passes(rt, cy, facts() | {DECAL: {"names": ["Decal"], **EXACT}}, texel_fringe=band)
    result.update(file="scene.blend")
    assert not judge(result).passed


def test_the_band_is_where_cycles_one_sample_may_stop_or_not():
    """in_band: an interpolated opacity in (0, threshold) or on the threshold; in_fringe with the
    partial texels: a Closest lookup is in the band on a texel of opacity in (0, threshold) only."""
    from rtcore_blender.headless.cutout_fringe import in_band, in_fringe

    assert in_band(np.array([0.0, 1e-6, 0.3, 0.4995, 0.5, 0.5005, 0.6, 1.0]), 0.5).tolist() == \
        [False, True, True, True, True, True, False, False]
    alpha = np.array([[0.0, 0.2], [0.7, 1.0]])  # row 0 at v = 0
    opaque, partial = alpha >= 0.5, (alpha > 0) & (alpha < 0.5)
    uv = np.array([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75], [0.74, 0.26]])
    assert in_fringe(uv, opaque, 1, partial).tolist() == [False, True, False, False, True]
    assert in_fringe(uv, opaque, 1).tolist() == [False] * 5  # one texel never straddles


def test_the_pixels_behind_a_volume_are_those_whose_ray_crosses_it_before_the_surface():
    """headless/volumes.behind_volumes: a Volume object's bounding box (Blender's corner order) in
    front of a wall, behind it, and around the camera; a NaN corner crosses nothing."""
    from rtcore import Camera
    from rtcore.rays import TraceOptions

    from rtcore_blender.headless.volumes import BOX_FACES, behind_volumes

    camera = Camera.look_at((0, -10, 0), (0, 0, 0), fov_deg=30, width=W, height=H)
    box = np.array([[-1, -1, -1], [-1, -1, 1], [-1, 1, 1], [-1, 1, -1],
                    [1, -1, -1], [1, -1, 1], [1, 1, 1], [1, 1, -1]], dtype=np.float64)[BOX_FACES]
    wall = np.full((H, W), 15.0)  # planar depth of a wall 5 m behind the box
    behind = behind_volumes(camera, [("Cloud", box)], wall, TraceOptions())
    rows, cols = np.nonzero(behind)
    assert behind[H // 2, W // 2] and not behind[0, 0] and 0.1 < behind.mean() < 0.5
    assert abs(rows.mean() - (H - 1) / 2) < 1 and abs(cols.mean() - (W - 1) / 2) < 1  # centred
    assert not behind_volumes(camera, [("Cloud", box)], np.full((H, W), 5.0), TraceOptions()).any()  # in front
    broken = box.copy()
    broken[0, 0, 0] = np.nan
    assert behind_volumes(camera, [("Cloud", broken)], wall, TraceOptions()).sum() == behind.sum()
    inside = Camera.look_at((0, 0, 0), (0, 1, 0), fov_deg=30, width=W, height=H)
    assert behind_volumes(inside, [("Cloud", box)], np.full((H, W), 0.5), TraceOptions()).all()
    assert behind_volumes(camera, [], wall, TraceOptions(), everywhere=True).all()


def test_a_surface_coincident_with_a_see_through_one_is_a_tie_where_cycles_went_past_both():
    """The Bevy workflow's pillars: an opaque box and its collider of opacity 0.16, face on face.
    Cycles met the collider first, went on past it and so past the pillar's face at that distance:
    it shows the wall behind (and the pillar's own back faces); rtcore's tie-break shows the pillar.
    Those pixels (:func:`see_through_ties`' mask) are ties, and out of the depth figures."""
    PILLAR, COLLIDER = BOX, DECAL
    index_rt, depth_rt = floor_scene()
    index_rt[5:35, 20:40], depth_rt[5:35, 20:40] = PILLAR, 6.0
    index_cy, depth_cy = floor_scene()
    index_cy[5:35, 20:30], depth_cy[5:35, 20:30] = PILLAR, 8.0  # its back faces
    index_cy[10, 35], depth_cy[10, 35] = COLLIDER, 6.0  # the collider's stipple over it
    seen_through = np.zeros((H, W), dtype=bool)
    seen_through[5:35, 20:40] = True
    objects = facts()
    for mask, passed in ((None, False), (seen_through, True)):
        result = compare_passes(passes(index_rt, depth_rt), passes(index_cy, depth_cy), objects, see_through=mask)
        pillar = result["objects"][str(PILLAR)]
        if mask is not None:
            pillar["see_through_partners"] = ["Collider"]
        result.update(file="scene.blend", camera="Camera", resolution=[W, H], triangles=0, threads=1,
                      times={"rtcore_s": 1.0, "rtcore_export_s": 0.1, "rtcore_render_s": 0.9, "cycles_s": 1.0,
                             "ratio": 1.0}, view_layer="ViewLayer")
        verdict = judge(result)
        judged = next(o for o in verdict.objects if o.index == PILLAR)
        assert verdict.passed is passed, verdict.message()
    assert pillar["see_through_ties"] == 600 and pillar["depth_rel"]["p99"] is None, pillar
    assert judged.stochastic.startswith("coincident with a surface the data passes see through (Collider)")
    # Pixels off the see-through surface are still blamed: rtcore's pillar over the floor there
    seen_through[5:35, 36:40] = False
    result = compare_passes(passes(index_rt, depth_rt), passes(index_cy, depth_cy), objects, see_through=seen_through)
    assert result["objects"][str(PILLAR)]["nearer"] == 120


def test_two_cards_in_one_plane_are_coincident_and_a_lifted_decal_is_not():
    """The Bevy workflow's level2: a collider plane and the plane it was copied from, at one height;
    Cycles reports one, rtcore the other. make_compare_blend's decal, 1e-4 above a 20-unit floor, is
    a decal: judged alone."""
    from rtcore_blender.headless.metrics import coincident_cards

    collider = {"boxes": [[[-6.1839, -2.2725, 0.0124], [6.0798, 2.1686, 0.0124]]]}
    plane = {"boxes": [[[-6.1839, -2.2933, 0.0124], [6.0798, 2.1478, 0.0124]]]}
    assert coincident_cards(collider, plane)
    floor, decal = {"boxes": [[[-10, -10, 0], [10, 10, 0]]]}, {"boxes": [[[-2, -2.5, 1e-4], [2, 0.5, 1e-4]]]}
    assert not coincident_cards(floor, decal)
    beside = {"boxes": [[[6.2, -2, 0.0124], [9, 2, 0.0124]]]}  # one plane, no overlap
    upright = {"boxes": [[[-6, 0, 0], [6, 0, 3]]]}  # flat along another axis
    box = {"boxes": [[[-1, -1, -1], [1, 1, 1]]]}
    assert not coincident_cards(collider, beside) and not coincident_cards(collider, upright)
    assert not coincident_cards(box, box)


def test_see_through_ties_are_found_where_a_see_through_face_meets_the_nearer_hit_either_way():
    """:func:`see_through_ties` on a traced scene: a pillar box, its see-through collider of the same
    box (data_faces "none") and a wall behind. Cycles past both (it shows the wall) or rtcore past
    both (rtcore shows the wall, Cycles the pillar): ties on the pillar either way; a collider moved
    off the pillar's faces makes none."""
    from rtcore import Box, Camera, Scene, see_through
    from rtcore.rays import TraceOptions

    from rtcore_blender.headless.see_through_ties import see_through_ties

    camera = Camera.look_at((0, -10, 0), (0, 0, 0), fov_deg=30, width=W, height=H)
    options = TraceOptions()

    def traced(scene):
        ys, xs = np.mgrid[0:H, 0:W]
        rays = camera.rays(xs.ravel(), ys.ravel())
        hits = see_through.data_intersect(scene, rays, options)
        index = np.where(hits.hit, scene.pass_index(hits.obj), 0).reshape(H, W)
        depth = np.where(hits.hit, camera.planar_depth(rays, np.where(hits.hit, hits.t, 0.0)), np.inf)
        return passes(index, depth.reshape(H, W))

    def scene_of(collider_box, pillar=True):
        scene = Scene()
        scene.add(Box((-4, 3, -4), (4, 4, 4)), name="Wall", index=FLOOR)
        if pillar:
            scene.add(Box((-1, -1, -1), (1, 1, 1)), name="Pillar", index=BOX)
        scene.add(Box(*collider_box), name="Collider", index=DECAL, data_faces="none")
        return scene

    same = ((-1, -1, -1), (1, 1, 1))
    scene, wall_only = scene_of(same), traced(scene_of(same, pillar=False))
    with_pillar = traced(scene)
    pillar = with_pillar.index == BOX
    for rt, cy in ((with_pillar, wall_only), (wall_only, with_pillar)):
        ties, partners = see_through_ties(scene, camera, rt, cy, options)
        assert (ties == pillar).all() and partners == {BOX: ["Collider"]}
    moved = scene_of(((-1.2, -1.2, -1.2), (1.2, 1.2, 1.2)))
    ties, partners = see_through_ties(moved, camera, traced(moved), wall_only, options)
    assert not ties.any() and partners == {}
