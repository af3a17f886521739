"""Real .blend files written by other projects (../shared/realworld, see its SOURCES.md; never
committed): exported as F12 exports them, they show what Cycles renders. Skipped when absent."""

import importlib
import os
from collections import Counter
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .test_render_export import placed_names  # noqa: E402

REALWORLD = Path(os.environ.get("RTCORE_REALWORLD", Path(__file__).resolve().parents[3] / "shared" / "realworld"))
FILES = sorted(REALWORLD.glob("*.blend")) if REALWORLD.is_dir() else []


def skip_unreadable(path):
    """Skip a file saved in the 5.x format when this Blender cannot read it (before 4.5: measured
    with 4.2.23, whose open_blend then names the file's version in its one line)."""
    from rtcore_blender.headless.blendfile import saved_version  # (addon/ is on sys.path: conftest.py)

    saved = saved_version(path)
    if bpy.app.version < (4, 5, 0) and saved is not None and saved >= (5, 0):
        pytest.skip(f"{path.name} was saved by Blender {saved[0]}.{saved[1]}: Blender {bpy.app.version_string} "
                    "cannot read the 5.x file format")


def need(name):
    path = REALWORLD / name
    if not path.is_file():
        pytest.skip(f"{path} is not here (real files are not committed)")
    return path


@pytest.fixture
def tools(addon):
    """(open_blend, export_as_render, export_scene) of the installed add-on."""
    blendfile = importlib.import_module(f"{addon.__name__}.headless.blendfile")
    render_export = importlib.import_module(f"{addon.__name__}.render_export")

    def as_render():
        with blendfile.quiet_stdout():
            return render_export.export_as_render()

    def as_viewport():
        return addon.exporter.export_scene(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")

    return blendfile.open_blend, as_render, as_viewport


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_real_file_exports_without_a_reading_error(path, tools):
    open_blend, as_render, _ = tools
    skip_unreadable(path)
    open_blend(path)
    scene, camera, report = as_render()
    assert camera is not None
    for line in report.lines():
        assert "foreach_get" not in line and "mismatch" not in line, line
    # Every mesh object with faces that the render shows is traced
    meshes = {o.name for o in bpy.data.objects if o.type == "MESH" and len(o.data.polygons)}
    assert not (meshes & set(report.reasons())), report.lines()


def test_hidden_particle_emitter(tools):
    """blenderseed's emitter has Show Instancer off for renders: only its particles are traced."""
    open_blend, as_render, as_viewport = tools
    open_blend(need("as_particle_emitter.blend"))
    names = Counter(o.name for o in as_render()[0].objects)
    assert "Cube" not in names and bpy.data.objects["Cube"].show_instancer_for_render is False
    assert names["Cube/Suzanne"] > 0
    # Display at 100 %: the viewport export has the same particles, and hides the emitter too
    assert Counter(o.name for o in as_viewport()[0].objects) == names


def test_full_export_render_settings(tools):
    """BlendLuxCore's full export: particles at 17 % display, a hidden vertex instancer,
    Subdivision at viewport level 1 / render level 2, hair."""
    open_blend, as_render, as_viewport = tools
    open_blend(need("lux_full_export_nofluid.blend"))
    scene, _, report = as_render()
    names, viewport = Counter(placed_names(scene.objects)), Counter(placed_names(as_viewport()[0].objects))
    # Every living particle, not the 17 % the viewport shows
    system = bpy.data.objects["Plane"].particle_systems[0]
    alive = sum(1 for p in system.particles if p.alive_state == "ALIVE")
    assert system.settings.display_percentage == 17
    assert names["Plane/particle_testobject"] == alive > 4 * viewport["Plane/particle_testobject"] > 0
    # The vertex instancer hides itself: one cube per vertex, no parent mesh
    dots = bpy.data.objects["dupliverts"]
    assert "dupliverts" not in names and names["dupliverts/Cube.017"] == len(dots.data.vertices)
    # Cube.021 at its render level: as many faces as the viewport export with that level set
    faces = {o.name: len(o.shape.shape.faces if o.shape.kind == "instance" else o.shape.faces)
             for o in scene.objects if o.name == "Cube.021"}
    subdivision = next(m for m in bpy.data.objects["Cube.021"].modifiers if m.type == "SUBSURF")
    assert subdivision.levels < subdivision.render_levels
    subdivision.levels = subdivision.render_levels  # in memory only
    shape = next(o.shape for o in as_viewport()[0].objects if o.name == "Cube.021")
    assert faces["Cube.021"] == len(shape.shape.faces if shape.kind == "instance" else shape.faces)
    # Hair is traced, as its own object of strands
    assert names["hairObject/hair"] == 1 and "hairObject/hair" not in report.reasons()


def test_cut_out_logo(tools):
    """BlenderProc's calibration plate: two logo planes whose image alpha (Mix with a Transparent
    BSDF) cuts out the lettering are traced as their opaque texels."""
    open_blend, as_render, _ = tools
    open_blend(need("bp_callab.blend"))
    scene, _, report = as_render()
    for name in ("Plane", "Plane.001"):
        assert any(e.name == name and e.reason.startswith("alpha cut-out") for e in report.entries), name
        shape = next(o.shape for o in scene.objects if o.name == name)
        mesh = shape.shape if shape.kind == "instance" else shape
        assert mesh.kind == "mesh" and len(mesh.faces) > 1000  # runs of texels, not the one quad


def test_every_material_slot(tools):
    """Godot's player: one mesh whose slot 1 is the pupil; every slot's faces keep their material."""
    open_blend, as_render, _ = tools
    open_blend(need("gd_player.blend"))
    scene, _, report = as_render()
    obj = bpy.data.objects["Sphere.001"]
    used = {s.material.name for s in obj.material_slots if s.material is not None}
    parts = {o.material for o in scene.objects if o.name == "Sphere.001"}
    assert len(used) > 1 and parts == used and "several materials" not in str(report)
