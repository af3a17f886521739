"""The render engine ``RTCORE``: F12 and the rendered viewport."""

from __future__ import annotations

import time

import bpy
import numpy as np

from . import exporter, viewport
from .core import rtcore

#: Passes of the Render Result: (Blender name, channels, channel ids, type, rtcore pass).
PASSES = (
    ("Combined", 4, "RGBA", "COLOR", "combined"),
    ("Depth", 1, "Z", "VALUE", "depth"),
    ("IndexOB", 1, "X", "VALUE", "index"),
    ("Normal", 3, "XYZ", "VECTOR", "normal"),
)
#: What Blender (Cycles) writes to the Depth pass where nothing is hit.
DEPTH_BACKGROUND = 1e10

#: Scene name -> lines of the last export report (shown by the panel; kept in
#: memory, never in bpy.data, so the .blend is not changed by a render).
LAST_REPORTS: dict[str, list[str]] = {}


def trace_options(settings) -> rtcore.TraceOptions:
    """The :class:`rtcore.TraceOptions` of the scene's rtcore settings."""
    return rtcore.TraceOptions(
        sphere=settings.sphere,
        triangle=settings.triangle,
        accel=settings.accel,
        threshold=float(settings.threshold),
    )


def render_arguments(settings) -> dict:
    """Keyword arguments of ``rtcore.render`` for the mode, samples and max depth settings."""
    return {"mode": settings.mode.lower(), "samples": int(settings.samples), "max_depth": int(settings.max_depth)}


def publish_report(scene_name: str, report) -> list[str]:
    """Keep the report for the panel, print it (headless runs), return its lines."""
    lines = report.lines()
    LAST_REPORTS[scene_name] = lines
    for line in lines:
        print(line)
    return lines


def to_blender_rows(value: np.ndarray, name: str) -> np.ndarray:
    """A pass tile (rows from the top) as Blender's ``(h·w, channels)`` float32, rows from the bottom."""
    value = value[::-1]
    if name == "depth":
        value = np.where(np.isfinite(value), value, DEPTH_BACKGROUND)
    channels = 1 if value.ndim == 2 else value.shape[2]
    return np.ascontiguousarray(value, dtype=np.float32).reshape(-1, channels)


class RTCoreRenderEngine(bpy.types.RenderEngine):
    bl_idname = "RTCORE"
    bl_label = "rtcore"
    bl_use_preview = False
    bl_use_postprocess = True
    bl_use_shading_nodes_custom = False
    bl_use_eevee_viewport = True

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.session = None

    # -- passes -------------------------------------------------------------------------

    def update_render_passes(self, scene=None, renderlayer=None):
        for name, channels, chan_id, kind, _ in PASSES:
            self.register_pass(scene, renderlayer, name, channels, chan_id, kind)

    # -- F12 ----------------------------------------------------------------------------

    def render(self, depsgraph):
        scene = depsgraph.scene
        settings = scene.rtcore
        started = time.perf_counter()
        try:
            rt_scene, camera, report = exporter.export_scene(depsgraph, self.camera_override)
            kwargs = render_arguments(settings)
            publish_report(scene.name, report)
            if camera is None:
                self.report({"ERROR"}, "rtcore: the scene has no camera")
                return
            if report.skipped:
                self.report({"WARNING"}, f"{report.summary()} (see Render Properties > rtcore > Export Report)")
            layer = depsgraph.view_layer.name
            self.render_tiles(scene, layer, rt_scene, camera, trace_options(settings), kwargs, settings.workers or None)
        except rtcore.Cancelled:
            self.update_stats("rtcore", "cancelled")
            return
        except (ValueError, TypeError) as error:
            self.report({"ERROR"}, f"rtcore: {error}")
            return
        self.update_stats("rtcore", f"done in {time.perf_counter() - started:.2f} s")

    def render_tiles(self, scene, layer_name, rt_scene, camera, options, kwargs, workers):
        """Render tile by tile into the Render Result (border honoured)."""
        W, H = camera.width, camera.height
        region = exporter.border_region(scene.render, W, H)
        # The Render Result covers the border only; its origin is the border's bottom-left
        ox, oy = (region[0], H - region[3]) if region is not None else (0, 0)

        def progress(done, total, tile, passes):
            x0, y0, x1, y1 = tile
            result = self.begin_result(x0 - ox, (H - y1) - oy, x1 - x0, y1 - y0, layer=layer_name)
            layer = result.layers[0]
            for blender_name, _, _, _, name in PASSES:
                layer.passes[blender_name].rect = to_blender_rows(passes[name], name)
            self.end_result(result)
            self.update_progress(done / total)
            self.update_stats("rtcore", f"tile {done}/{total}")

        rtcore.render(
            rt_scene,
            camera,
            passes=[p[4] for p in PASSES],
            options=options,
            workers=workers,
            region=region,
            progress=progress,
            cancel=self.should_stop,
            **kwargs,
        )

    def should_stop(self) -> bool:
        """Whether the user asked to stop (Esc): checked between tiles."""
        return bool(self.test_break())

    # -- rendered viewport ----------------------------------------------------------------

    def view_update(self, context, depsgraph):
        if self.session is None:
            self.session = viewport.ViewportSession()
        self.session.update(depsgraph)

    def view_draw(self, context, depsgraph):
        if self.session is None:
            self.session = viewport.ViewportSession()
            self.session.update(depsgraph)
        self.session.draw(self, context, depsgraph)


CLASSES = (RTCoreRenderEngine,)
