"""Point clouds, particle hair and Curves objects against Cycles, object by object.

The scenes are built by make_points_curves.py in their own process (mesh to
points, geometry-nodes distributed points, particle hair with and without
children and placed by collection instances, a Curves ring, the strands with
both of Cycles' curve shapes) and compared by compare's library
call (:func:`rtcore_blender.headless.compare.compare_with_cycles`). Targets of
issue 10: every object of 60 px or more has IoU >= 0.98, no object appears that
Cycles does not show, at most 1% of the pixels see another object.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

MAKE = Path(__file__).with_name("make_points_curves.py")
CASES = [("m2p", "RIBBONS"), ("gn_points", "RIBBONS"), ("hair", "RIBBONS"), ("hair", "THICK"),
         ("hair_children", "RIBBONS"), ("hair_children", "THICK"), ("hair_instanced", "RIBBONS"),
         ("hair_instanced", "THICK"), ("curves", "RIBBONS"), ("curves", "THICK"), ("strand_end", "THICK")]


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """``made(kind, shape)``: the path of a .blend built by make_points_curves.py (once per module;
    every case of :data:`CASES` at the first call, in one process)."""
    folder = tmp_path_factory.mktemp("points_curves")
    built = {}

    def make(kind, shape, count=0):
        path = folder / f"{kind}_{shape}_{count}.blend"
        if not built:
            done = subprocess.run([sys.executable, str(MAKE), "--each", str(folder), *(f"{k}:{s}" for k, s in CASES)],
                                  capture_output=True, text=True, timeout=600)
            paths = [folder / f"{k}_{s}_0.blend" for k, s in CASES]
            assert done.returncode == 0 and all(p.is_file() for p in paths), done.stderr[-2000:]
            built.update((p, True) for p in paths)
        if path not in built:
            done = subprocess.run([sys.executable, str(MAKE), kind, str(path), str(count), shape],
                                  capture_output=True, text=True, timeout=300)
            assert done.returncode == 0 and path.is_file(), done.stderr[-2000:]
            built[path] = True
        return path

    return make


@pytest.mark.parametrize("kind,shape", CASES, ids=[f"{k}-{s.lower()}" for k, s in CASES])
def test_against_cycles(made, kind, shape):
    from rtcore_blender.headless.compare import compare_with_cycles

    verdict = compare_with_cycles(made(kind, shape), width=320)
    result = verdict.result
    objects = result["objects"]
    # The object under test (index 2) is exported and traced as points or strands
    assert objects["2"]["kind"] == "analytic" and objects["2"]["pixels_cycles"] > 2000
    assert set(objects["2"]["shapes"]) <= {"spheres", "curves"}
    for index, entry in objects.items():
        # No object that Cycles does not show; every object of 60 px or more at IoU >= 0.98
        assert entry["pixels_cycles"] > 0, index
        if max(entry["pixels_rtcore"], entry["pixels_cycles"]) >= 60:
            assert entry["iou"] >= 0.98, (index, entry["iou"])
    assert result["overall"]["differing"] <= 0.01 * result["overall"]["pixels"]
    if kind == "strand_end":
        # Seen through both open ends, as in Cycles: well under a closed tube's silhouette at 5°
        # (the end ellipse pi·r²·cos 5° plus 2r·L·sin 5°, in pixels of 1.5 / 320)
        closed = (np.pi * 0.3**2 * np.cos(np.radians(5)) + 0.6 * 2 * np.sin(np.radians(5))) / (1.5 / 320) ** 2
        assert objects["2"]["pixels_cycles"] < 0.7 * closed and objects["2"]["iou"] > 0.999
    assert verdict.passed, verdict.message()
    assert not any("skipped" in line for line in result["report"])


def _import_addon_export(addon):
    import importlib

    return importlib.import_module(f"{addon.__name__}.exporter")


def test_report_names_what_is_not_traced(fresh_scene, addon):
    """Emitter paths (Cycles draws none either) and Bezier curves (control points as keys) are reported."""
    exporter = _import_addon_export(addon)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    fresh_scene.collection.objects.link(cam)
    fresh_scene.camera = cam
    bpy.ops.mesh.primitive_plane_add(size=2)
    emitter = bpy.context.active_object
    emitter.name = "Emitter"
    emitter.modifiers.new("Sparks", "PARTICLE_SYSTEM")
    emitter.particle_systems[0].settings.render_type = "PATH"
    data = bpy.data.hair_curves.new("Bent")
    data.add_curves([4, 4])
    data.position_data.foreach_set("vector", np.random.default_rng(1).normal(size=24).astype(np.float32))
    if not hasattr(data, "set_types"):  # (writing the curve_type attribute instead crashes 4.2.23: measured)
        pytest.skip(f"bpy {bpy.app.version_string} cannot make a Bezier curve in Python (no Curves.set_types)")
    data.set_types(type="BEZIER", indices=(0,))
    fresh_scene.collection.objects.link(bpy.data.objects.new("Bent", data))
    scene, _, report = exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    lines = report.lines()
    assert "Emitter/Sparks: skipped: particle paths of an emitter: Cycles does not render them either" in lines
    assert any(line.startswith("Bent: approximated: 1 Bezier curves: traced through their control points")
               for line in lines)
    curves = next(o for o in scene.objects if o.name == "Bent").shape
    assert curves.kind == "curves" and len(curves.offsets) == 3 and curves.profile in ("ribbon", "round")
    # Without a radius attribute the points take Cycles' 0.005
    assert np.allclose(curves.radii, 0.005)
