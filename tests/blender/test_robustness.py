"""What real .blend files from other projects broke (the probe of docs/robustness.md), each
rebuilt small by make_robust_blend.py and checked through ``python -m rtcore compare`` as a
user runs it: the framing camera of a file saved without one, a cut-out by a colour attribute's
Color, a mesh with NaN vertex positions, Cycles' Simplify > Culling."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
#: make_robust_blend.py's scenes, one per test
ROBUST_KINDS = ("framing", "vertex_colour_alpha", "nan_vertices", "culling")


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """``scene(kind)``: the path of a .blend built by make_robust_blend.py (once per module)."""
    folder = tmp_path_factory.mktemp("robust_scenes")
    built = {kind: folder / kind / f"{kind}.blend" for kind in ROBUST_KINDS}

    def make(kind: str) -> Path:
        if not any(path.is_file() for path in built.values()):  # all four in one Blender process
            done = subprocess.run([sys.executable, str(Path(__file__).with_name("make_robust_blend.py")), "--each",
                                   str(folder), *ROBUST_KINDS], capture_output=True, text=True, timeout=300)
            assert done.returncode == 0 and all(p.is_file() for p in built.values()), done.stderr[-2000:]
        return built[kind]

    return make


def compare(path, *args):
    """``rtcore compare PATH --json ARGS``: (completed process, result dict or None)."""
    done = subprocess.run([sys.executable, "-m", "rtcore", "compare", str(path), "--json", *map(str, args)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    lines = done.stdout.strip().splitlines()
    return done, (json.loads(lines[-1]) if lines else None)


def seen(result) -> dict[str, int]:
    """Object name -> the pixels Cycles shows of it."""
    return {n: m["pixels_cycles"] for m in result["objects"].values() for n in m["names"]}


def test_a_file_without_a_camera_is_framed_with_its_instances(scene):
    """--framing-camera frames what the depsgraph renders: the collection instance 10 units
    away is in the picture (a frame of the scene's objects alone left it out), and both
    engines agree; without the option the error names it."""
    path = scene("framing")
    done, _ = compare(path)
    assert done.returncode != 0
    assert "has no camera" in done.stderr and "--framing-camera" in done.stderr, done.stderr
    done, result = compare(path, "--framing-camera")
    assert done.returncode == 0, done.stderr[-2000:]
    assert result["camera"] == "rtcore framing camera"
    pixels = seen(result)
    assert pixels.get("Cube", 0) > 50 and pixels.get("Instancer/FarCube", 0) > 50, pixels
    assert result["verdict"]["passed"]
    # render and export take it too (the headless child's own opening of the file)
    out = path.with_suffix(".json")
    done = subprocess.run([sys.executable, "-m", "rtcore", "export", str(path), "--framing-camera", "-o", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "(2 objects, 0 lights, camera 96x72" in done.stdout, done.stderr[-2000:]
    # compare --combined takes it as well (the picture of a file saved without a camera)
    done, result = compare(path, "--framing-camera", "--combined", "--samples", 8, "--cycles-samples", 16,
                           "--width", 24)
    assert "Traceback" not in done.stderr and result is not None, done.stderr[-2000:]
    assert sorted(o["name"] for o in result["verdict"]["objects"]) == ["Cube", "Instancer/FarCube"], result


def test_a_colour_attributes_colour_as_alpha_is_cut_and_judged_by_its_band(scene):
    """glTF's 24_vertex_colors: a Color Attribute node's Color as the Principled Alpha (its
    luminance) crashed the export (NameError in cutout.vertex_cutout); cut where it reaches the
    threshold, rtcore's card is the part Cycles always sees, and Cycles' random stops on the rest
    of its band (opacity in (0, 0.5)) are named, not failed (they failed the verdict before)."""
    done, result = compare(scene("vertex_colour_alpha"))
    assert done.returncode == 0, done.stderr[-2000:]
    assert any(line.startswith("Card: approximated: vertex-alpha cut-out:") for line in result["report"]), \
        result["report"]
    card = result["objects"]["2"]
    assert card["cutout_band"] and card["pixels_rtcore"] > 1000
    # Cycles' stops on the band differ, and each is named: blamed in the band, or (since compare's
    # see-through ties) a tie with the card's own see-through part; none blamed outside the band
    assert card["differing"] > 100 and card["blamed_in_band"] == card["blamed"], card
    assert card["blamed_in_band"] + card["ties"] >= card["differing"], card
    assert result["verdict"]["passed"]


def test_a_mesh_with_nan_vertices_keeps_its_other_triangles(scene):
    """Cycles leaves out the triangles with a NaN or infinite corner and renders the rest; rtcore
    left the whole object out ("vertex positions that are NaN or infinite"), which failed it, and
    a position of 3.4e38 (Blender's infinity) crashed the BVH build (float32 overflow)."""
    done, result = compare(scene("nan_vertices"))
    assert done.returncode == 0, done.stderr[-2000:]
    note = [line for line in result["report"] if line.startswith("Broken: approximated:")]
    assert note and "triangles have a NaN or infinite vertex position" in note[0], result["report"]
    grid = result["objects"]["2"]
    assert grid["pixels_cycles"] > 500 and grid["judged_iou"] == 1.0, grid
    assert result["verdict"]["passed"]


def test_simplify_distance_culling_leaves_out_what_cycles_culls(scene):
    """Simplify > Culling > Distance: Cycles leaves out a flagged object farther than the margin,
    in view or not; rtcore drew it (286 px where Cycles shows the floor). The unflagged and the
    near flagged cube stay."""
    done, result = compare(scene("culling"))
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Far: skipped: culled by Simplify > Culling (farther than 12 from the camera): left out, as Cycles " \
           "leaves it out" in result["report"], result["report"]
    pixels = seen(result)
    assert pixels.get("Far", 0) == 0 and pixels["Near"] > 1000 and pixels["Middle"] > 60, pixels
    assert result["verdict"]["passed"]


def _saved_scene(path: Path) -> Path:
    """A small .blend (a cube and a camera) saved at ``path`` by this process's bpy."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    bpy.context.scene.collection.objects.link(camera)
    bpy.context.scene.camera = camera
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


class _Ops:
    """``bpy.ops`` whose ``wm.open_mainfile`` runs Blender's (or not) and then raises what bpy raises
    for a read that reported an error (godot-blender-exporter's material_cycle.blend: Blender opens it
    and Cycles renders it, with "1 sequence strips were not read ...")."""

    def __init__(self, real, read: bool):
        self.real, self.read, self.wm = real, read, self

    def open_mainfile(self, **keywords):
        if self.read:
            self.real.wm.open_mainfile(**keywords)
        raise RuntimeError("Error: 1 sequence strips were not read because they were in a channel larger than 128\n")


def test_a_file_blender_reads_with_errors_is_opened_and_the_errors_are_noted(tmp_path, monkeypatch):
    """Blender reads a file on after some read errors (the operator raises, the session is the
    file's): rtcore opened nothing and said "cannot read the .blend" where Blender and Cycles
    render it. Now it is opened, the errors in the export report; a read that failed (the session
    not replaced) is still the one-line error."""
    import bpy

    from rtcore_blender.headless import BlendError, blendfile
    from rtcore_blender.headless.bridge import export_rtcore

    path = _saved_scene(tmp_path / "read_with_errors.blend")
    other = _saved_scene(tmp_path / "other.blend")
    real = bpy.ops
    monkeypatch.setattr(bpy, "ops", _Ops(real, read=True))
    blendfile.open_blend(path)
    assert Path(bpy.data.filepath) == path and "Cube" in bpy.data.objects
    assert blendfile.READ_ERRORS == ["1 sequence strips were not read because they were in a channel larger than 128"]
    monkeypatch.setattr(bpy, "ops", real)
    _, _, report, _ = export_rtcore(blendfile.scene_camera())
    assert any("Blender reported while reading it: 1 sequence strips were not read" in line
               for line in report.lines()), report.lines()
    assert blendfile._SENTINEL not in bpy.data.texts  # not left in the file's session
    monkeypatch.setattr(bpy, "ops", _Ops(real, read=False))
    with pytest.raises(BlendError, match="cannot read the .blend: 1 sequence strips were not read"):
        blendfile.open_blend(other)
    assert Path(bpy.data.filepath) == path and blendfile._SENTINEL not in bpy.data.texts
    monkeypatch.setattr(bpy, "ops", real)
    blendfile.open_blend(other)  # a clean read: no errors left from the last one
    assert blendfile.READ_ERRORS == [] and Path(bpy.data.filepath) == other
