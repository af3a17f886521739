"""rtcore compare on the files that broke it (issue 12): the compositor on, two view layers,
a deliberately wrong export (an object hidden from rtcore only, a cut-out plane traced opaque),
the size options, the pass-index note; and compare as a library (compare_with_cycles).

The scenes are built by make_compare_blend.py in their own process; compare runs
through ``python -m rtcore compare`` as a user runs it."""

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
#: make_compare_blend.py's scenes the tests use
COMPARE_KINDS = ("plain", "layers", "compositor", "decal", "noindex", "collider", "untitled")


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """``scene(kind)``: the path of a .blend built by make_compare_blend.py (once per module)."""
    folder = tmp_path_factory.mktemp("compare_scenes")
    built = {kind: folder / kind / f"{kind}.blend" for kind in COMPARE_KINDS}

    def make(kind: str) -> Path:
        if not any(path.is_file() for path in built.values()):  # all of them in one Blender process
            done = subprocess.run([sys.executable, str(Path(__file__).with_name("make_compare_blend.py")), "--each",
                                   str(folder), *COMPARE_KINDS], capture_output=True, text=True, timeout=300)
            assert done.returncode == 0 and all(p.is_file() for p in built.values()), done.stderr[-2000:]
        return built[kind]

    return make


def compare(path, *args, wrong: str | None = None):
    """``rtcore compare PATH --json ARGS``: (completed process, result dict or None)."""
    env = {k: v for k, v in os.environ.items() if k != HOOK}
    if wrong:
        env[HOOK] = wrong
    done = subprocess.run([sys.executable, "-m", "rtcore", "compare", str(path), "--json", *map(str, args)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    lines = done.stdout.strip().splitlines()
    return done, (json.loads(lines[-1]) if lines else None)


def names_seen(result) -> set[str]:
    return {n for m in result["objects"].values() for n in m["names"]}


def test_compare_with_the_compositor_on(scene):
    """Render Layers -> Glare -> Composite: Cycles' EXR holds a Composite layer before the view layer."""
    done, result = compare(scene("compositor"))
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["view_layer"] == "ViewLayer" and names_seen(result) == {"Floor", "Cube", "Sphere"}
    assert result["verdict"]["passed"] and all(o["judged"] for o in result["verdict"]["objects"])


def test_two_view_layers_each_compared_by_name(scene):
    path = scene("layers")
    done, active = compare(path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert active["view_layer"] == "Cubes" and names_seen(active) == {"Floor", "Cube"}
    done, other = compare(path, "--view-layer", "Spheres")
    assert done.returncode == 0, done.stderr[-2000:]
    assert other["view_layer"] == "Spheres" and names_seen(other) == {"Floor", "Sphere"}
    sphere = other["objects"]["3"]
    # A flat-shaded UV sphere is traced as its mesh (Auto keeps it: Cycles shades each facet), so exact
    assert other["verdict"]["passed"] and sphere["shapes"] == ["mesh"] and sphere["iou"] == 1.0


def test_an_unknown_view_layer_is_one_line(scene):
    done, _ = compare(scene("layers"), "--view-layer", "Nope")
    assert done.returncode == 1
    (line,) = done.stderr.strip().splitlines()
    assert "no view layer 'Nope'" in line and "'Cubes', 'Spheres'" in line and "Traceback" not in done.stderr


def test_an_object_hidden_from_rtcore_only_fails_by_name(scene):
    path = scene("plain")
    done, good = compare(path)
    assert done.returncode == 0 and good["verdict"]["passed"], done.stderr[-2000:]
    done, wrong = compare(path, wrong="hide:Cube")
    assert done.returncode == 1, done.stderr[-2000:]
    assert wrong["verdict"]["failures"] == ["Cube (index 2)"]
    cube = next(o for o in wrong["verdict"]["objects"] if o["names"] == ["Cube"])
    assert cube["kind"] == "not exported" and "did not export" in cube["problems"][0]
    assert done.stderr.strip().splitlines()[-1] == \
        f"rtcore: error: {path}: rtcore differs from Cycles on Cube (index 2)"


def test_a_cutout_plane_traced_opaque_fails_by_name(scene):
    """The decal lies 1e-4 above the floor (the same depth for compare): where Cycles sees the floor
    through its cut-out and rtcore sees it opaque, the pixels are coplanar, not ties."""
    done, wrong = compare(scene("decal"), wrong="opaque:Decal")
    assert done.returncode == 1, done.stderr[-2000:]
    assert "Decal (index 4)" in wrong["verdict"]["failures"]
    decal = wrong["objects"]["4"]
    assert decal["coplanar"] > 500 and decal["coplanar"] > 10 * decal["ties"], decal
    assert "Decal (index 4)" in done.stderr.strip().splitlines()[-1]


def test_a_file_whose_render_result_is_named_otherwise_compares(scene):
    """Stunt Rally's bmw_m3_gt3.blend (2.70) names its Render Result image "Untitled": a render
    writes into that image, and compare read bpy.data.images["Render Result"] (KeyError)."""
    done, result = compare(scene("untitled"))
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["verdict"]["passed"] and {"Floor", "Cube", "Sphere"} <= names_seen(result)


def test_a_box_in_a_faint_collider_of_its_shape_and_two_cards_in_one_plane_pass(scene):
    """The Bevy workflow's blueprints (6 of its 11 files failed): Cycles meets the collider
    (opacity 0.16), goes on past it and past the box's face at that very distance, and shows the
    floor; rtcore's tie-break shows the box. Two cards in one plane: each engine reports one."""
    done, result = compare(scene("collider"))
    assert done.returncode == 0, done.stderr[-3000:]
    pillar, card, copy = (result["objects"][k] for k in ("2", "5", "6"))
    assert pillar["see_through_ties"] > 0.9 * pillar["pixels_rtcore"], pillar  # Cycles went past both
    assert pillar["see_through_partners"] == ["Collider"]
    verdicts = {o["names"][0]: o for o in result["verdict"]["objects"]}
    assert verdicts["Pillar"]["stochastic"].startswith("coincident with a surface the data passes see through")
    assert "coincident with CardCopy" in verdicts["Card"]["stochastic"], verdicts["Card"]
    assert card["pixels_rtcore"] > 100 and copy["pixels_cycles"] > 100  # a tie-break each way
    # The rock, of a collection in no view layer: named, its reason read, Cycles' dense stipple
    rock = result["objects"]["7"]
    assert rock["names"] == ["Rock"] and "below the alpha threshold" in rock["skipped"], rock
    assert rock["clustered"] > 0.6 and 0 < rock["pixels_cycles"] <= 0.8 * rock["footprint"], rock
    assert verdicts["Rock"]["stochastic"].startswith("opacity below the alpha threshold"), verdicts["Rock"]
    # The collider traced opaque by rtcore is no see-through surface: it fails by name
    done, wrong = compare(scene("collider"), wrong="opaque:Collider")
    assert done.returncode == 1 and "Collider (index 4)" in wrong["verdict"]["failures"], done.stderr[-2000:]


@pytest.mark.parametrize("args, size", [(["--width", 48], [48, 36]), (["--percentage", 50], [48, 36]),
                                        (["--width", 60, "--height", 30, "--percentage", 50], [30, 15])])
def test_size_options(scene, args, size):
    done, result = compare(scene("plain"), *args)
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["resolution"] == size


def test_the_pass_index_note_is_one_line_and_verbose_names_them(scene):
    path = scene("noindex")
    done, _ = compare(path)
    notes = [line for line in done.stderr.splitlines() if "pass index 0" in line]
    assert done.returncode == 0 and len(notes) == 1 and "5 object(s)" in notes[0] and "Block" not in notes[0]
    done, _ = compare(path, "--verbose")
    assert done.returncode == 0
    assert "given an index: Block0, Block1, Block2, Block3, Block4" in done.stderr


def test_compare_with_cycles_as_a_library(scene, tmp_path, monkeypatch):
    from rtcore_blender.headless.compare import compare_with_cycles

    verdict = compare_with_cycles(scene("plain"), out_dir=tmp_path)
    assert verdict.passed and verdict.failures() == []
    assert sorted(n for o in verdict.objects for n in o.names) == ["Cube", "Floor", "Sphere"]
    assert Path(verdict.picture).is_file() and Path(verdict.picture).parent == tmp_path
    json.dumps(verdict.to_json())
    monkeypatch.setenv(HOOK, "hide:Sphere")
    wrong = compare_with_cycles(scene("plain"), iou=0.98)
    assert not wrong.passed and [o.label for o in wrong.failures()] == ["Sphere (index 3)"]
    assert "Sphere (index 3)" in wrong.message()
