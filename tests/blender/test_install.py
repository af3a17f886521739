"""The built zip installs and enables through Blender's own extension install
operator; register, unregister, register again leaves nothing behind (must-show 3)."""

import sys
import zipfile
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .conftest import MODULE  # noqa: E402


def footprint():
    """Everything the add-on puts into Blender: classes, properties, panel engines."""
    engines = [c for c in bpy.types.RenderEngine.__subclasses__() if getattr(c, "bl_idname", "") == "RTCORE"]
    return {
        "types": sorted(n for n in dir(bpy.types) if "rtcore" in n.lower()),
        "engines": sorted(c.__name__ for c in engines if c.is_registered),
        "props": sorted(t for t in ("Scene", "Object") if "rtcore" in getattr(bpy.types, t).bl_rna.properties.keys()),
        "compat": sorted(
            p.__name__
            for p in bpy.types.Panel.__subclasses__()
            if p.is_registered and "RTCORE" in getattr(p, "COMPAT_ENGINES", ())
        ),
    }


def test_zip_vendors_rtcore_unchanged(built_zip, source_root):
    with zipfile.ZipFile(built_zip) as zf:
        names = zf.namelist()
        assert names[0] == "blender_manifest.toml"
        core = sorted(n for n in names if n.startswith("rtcore/"))
        expected = sorted(
            "rtcore/" + p.relative_to(source_root / "rtcore").as_posix()
            for p in (source_root / "rtcore").rglob("*")  # its modules and data (rtcore/bsdf's tables)
            if p.is_file() and "__pycache__" not in p.parts
        )
        assert core == expected
        for name in core:
            assert zf.read(name) == (source_root / name).read_bytes(), name
        assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]


def test_installed_enabled_and_vendored(addon):
    assert MODULE in bpy.context.preferences.addons.keys()
    # The add-on renders with its own vendored copy, not the checkout's rtcore
    vendored = Path(addon.core.rtcore.__file__).resolve()
    assert vendored.parent.parent == Path(addon.__file__).resolve().parent
    assert str(vendored).startswith(bpy.utils.user_resource("EXTENSIONS"))
    bpy.context.scene.render.engine = "RTCORE"
    assert bpy.context.scene.render.engine == "RTCORE"


def test_register_unregister_register_leaves_nothing(addon):
    registered = footprint()
    assert registered["engines"] == ["RTCoreRenderEngine"]
    assert registered["props"] == ["Object", "Scene"]
    assert {"RENDER_PT_format", "DATA_PT_lens", "EEVEE_MATERIAL_PT_surface", "RENDER_PT_rtcore"} <= set(registered["compat"])
    try:
        bpy.ops.preferences.addon_disable(module=MODULE)
        gone = footprint()
        assert gone == {"types": [], "engines": [], "props": [], "compat": []}
        with pytest.raises(TypeError):
            bpy.context.scene.render.engine = "RTCORE"
    finally:
        bpy.ops.preferences.addon_enable(module=MODULE)
    assert footprint() == registered
    # Unregister/register through the module itself, twice over
    module = sys.modules[MODULE]
    module.unregister()
    assert footprint() == {"types": [], "engines": [], "props": [], "compat": []}
    module.register()
    assert footprint() == registered


class FakeLayout:
    """Records what a panel's draw() asks for (no GPU or window needed)."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = self.use_property_decorate = self.active = False

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties.keys(), name
        self.log.append(name)

    def label(self, text="", **kwargs):
        self.log.append(f"label:{text}")

    def column(self, **kwargs):
        return self


def test_panels_draw_every_setting(fresh_scene, addon):
    from types import SimpleNamespace

    cube = bpy.data.objects.new("Cube", bpy.data.meshes.new("Cube"))
    fresh_scene.collection.objects.link(cube)
    cube.rtcore.primitive = "QUADRIC"
    context = SimpleNamespace(scene=fresh_scene, object=cube, engine="RTCORE")
    drawn = {}
    for panel in addon.ui.CLASSES:
        assert panel.poll(context)
        log = []
        panel.draw(SimpleNamespace(layout=FakeLayout(log)), context)
        drawn[panel.__name__] = log
    assert drawn["RENDER_PT_rtcore"] == ["mode", "accel", "camera_rays", "shadow_rays", "sphere", "triangle", "samples",
                                         "max_depth", "threshold", "workers", "viewport_scale"]
    assert drawn["OBJECT_PT_rtcore_primitive"] == ["primitive"] + ["quadric"] * 10
    addon.engine.LAST_REPORTS[fresh_scene.name] = ["rtcore export: 1 mesh; 1 skipped", "Smoke: skipped: volumes"]
    log = []
    addon.ui.RENDER_PT_rtcore_report.draw(SimpleNamespace(layout=FakeLayout(log)), context)
    assert log == ["label:rtcore export: 1 mesh; 1 skipped", "label:Smoke: skipped: volumes"]
    assert not addon.ui.RENDER_PT_rtcore.poll(SimpleNamespace(engine="CYCLES"))
