"""Panels: Render Properties > rtcore (+ export report), Object Properties > rtcore primitive,
and the standard panels shown for RTCORE through ``COMPAT_ENGINES``."""

import bpy

from . import engine
from .core import rtcore

ENGINE = "RTCORE"

#: Standard panels that do not list BLENDER_RENDER but that an rtcore user needs
#: (materials, world, light); those listing BLENDER_RENDER (dimensions, output,
#: colour management, camera, light) are found by that.
EXTRA_PANELS = (
    "EEVEE_MATERIAL_PT_context_material",
    "EEVEE_MATERIAL_PT_surface",
    "EEVEE_WORLD_PT_surface",
    "DATA_PT_EEVEE_light",
)

#: Panels we added RTCORE to (to take it out again on unregister).
_COMPAT_ADDED: list = []


def compat_panels():
    """The registered panel classes RTCORE should share."""
    panels = []
    for panel in bpy.types.Panel.__subclasses__():
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if not isinstance(engines, set):
            continue
        if "BLENDER_RENDER" in engines or panel.__name__ in EXTRA_PANELS:
            panels.append(panel)
    return panels


def add_compat_engines():
    for panel in compat_panels():
        if ENGINE not in panel.COMPAT_ENGINES:
            panel.COMPAT_ENGINES.add(ENGINE)
            _COMPAT_ADDED.append(panel)


def remove_compat_engines():
    while _COMPAT_ADDED:
        _COMPAT_ADDED.pop().COMPAT_ENGINES.discard(ENGINE)


class RTCorePanel:
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    COMPAT_ENGINES = {ENGINE}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES


class RENDER_PT_rtcore(RTCorePanel, bpy.types.Panel):
    bl_label = "rtcore"
    bl_context = "render"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.rtcore
        layout.prop(settings, "mode")
        layout.prop(settings, "accel")
        layout.prop(settings, "camera_rays")
        layout.prop(settings, "shadow_rays")
        layout.prop(settings, "sphere")
        layout.prop(settings, "triangle")
        col = layout.column()
        col.prop(settings, "samples")
        sub = col.column()
        sub.active = settings.mode == "TRACE"
        sub.prop(settings, "max_depth")
        col.prop(settings, "threshold")
        col.prop(settings, "workers")
        col.prop(settings, "viewport_scale")


class RENDER_PT_rtcore_report(RTCorePanel, bpy.types.Panel):
    bl_label = "Export Report"
    bl_context = "render"
    bl_parent_id = "RENDER_PT_rtcore"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        lines = engine.LAST_REPORTS.get(context.scene.name)
        col = self.layout.column(align=True)
        if not lines:
            col.label(text="Render once (F12) to see what was exported")
            return
        col.label(text=lines[0], icon="INFO")
        for line in lines[1:]:
            col.label(text=line, icon="ERROR" if ": skipped:" in line else "DOT")


class OBJECT_PT_rtcore_primitive(RTCorePanel, bpy.types.Panel):
    bl_label = "rtcore primitive"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.object is not None and context.object.type == "MESH"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        settings = context.object.rtcore
        layout.prop(settings, "primitive")
        if settings.primitive == "QUADRIC":
            col = layout.column(align=True)
            for k, letter in enumerate(rtcore.shapes.quadric.COEFFICIENTS):
                col.prop(settings, "quadric", index=k, text=letter)


CLASSES = (RENDER_PT_rtcore, RENDER_PT_rtcore_report, OBJECT_PT_rtcore_primitive)
