"""The render engine ``RTCORE``: F12 and the rendered viewport."""

from __future__ import annotations

import time

import bpy
import numpy as np

from . import exporter, viewport
from .camera import border_region
from .core import rtcore
from .settings import cycles_bounces, render_arguments, trace_options

#: Scene name -> lines of the last export report (shown by the panel; kept in
#: memory, never in bpy.data, so the .blend is not changed by a render).
LAST_REPORTS: dict[str, list[str]] = {}

#: Exports requested from the next render instead of a picture
#: (:class:`.render_export.Capture`: how a script gets F12's export).
CAPTURES: list = []


#: View layer pass flags -> the pass the Render Result then holds too (the light passes are path mode's)
LAYER_PASSES = {"use_pass_vector": "vector", "use_pass_diffuse_color": "diffcol", "use_pass_glossy_color": "glosscol",
                "use_pass_emit": "emit", "use_pass_environment": "env", "use_pass_diffuse_direct": "diffdir",
                "use_pass_diffuse_indirect": "diffind", "use_pass_glossy_direct": "glossdir",
                "use_pass_glossy_indirect": "glossind", "use_pass_ambient_occlusion": "ao",
                "use_pass_transmission_color": "transcol", "use_pass_transmission_direct": "transdir",
                "use_pass_transmission_indirect": "transind"}


def render_result_passes(layer=None) -> list:
    """The rows of :data:`rtcore.passes.PASSES` the Render Result holds (Combined, Depth, ...);
    Vector, the colour and the light passes too when the view layer ``layer`` asks for them
    (:data:`LAYER_PASSES`)."""
    table = rtcore.passes
    asked = tuple(name for flag, name in LAYER_PASSES.items() if getattr(layer, flag, False))
    return [table.PASSES[name] for name in table.RENDER_RESULT_PASSES + asked]


def publish_report(scene_name: str, report) -> list[str]:
    """Keep the report for the panel, print it (headless runs), return its lines."""
    lines = report.lines()
    LAST_REPORTS[scene_name] = lines
    for line in lines:
        print(line)
    return lines


def to_blender_rows(value: np.ndarray, row) -> np.ndarray:
    """A pass tile (rows from the top) as Blender's ``(h·w, channels)`` float32, rows
    from the bottom, the background as Blender writes it (Depth ``1e10``).

    Parameters
    ----------
    value : (h, w) or (h, w, C) array
        One pass of a tile, as :func:`rtcore.render` makes it.
    row : rtcore.passes.Pass
        Its row of the pass table.
    """
    return np.ascontiguousarray(row.to_file(value[::-1])).reshape(-1, len(row.channels))


def set_rect(render_pass, rows: np.ndarray) -> None:
    """Write ``rows`` (from :func:`to_blender_rows`) into a Render Result pass in one call
    (``foreach_set``: the assignment ``rect = rows`` converts element by element, 13 of the 37 s
    of F12 on the demo at 1280x720)."""
    rect = render_pass.rect
    if hasattr(rect, "foreach_set"):
        rect.foreach_set(rows.ravel())
    else:  # (older bpy_prop_array)
        render_pass.rect = rows


class EscPressed:
    """Blender's Esc (``RenderEngine.test_break``) as the cancel signal rtcore.render
    checks between tiles: ``is_set()``, as a :class:`threading.Event`."""

    def __init__(self, engine):
        self.engine = engine

    def is_set(self) -> bool:
        return self.engine.should_stop()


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
        for row in render_result_passes(renderlayer):
            self.register_pass(scene, renderlayer, row.blender, len(row.channels), row.channels, row.blender_type)

    # -- F12 ----------------------------------------------------------------------------

    def render(self, depsgraph):
        if CAPTURES:  # a script asked for F12's export, not a picture
            CAPTURES[0].take(depsgraph, self.camera_override, engine=self)
            return
        scene = depsgraph.scene
        settings = scene.rtcore
        started = time.perf_counter()
        try:
            vector = depsgraph.view_layer.use_pass_vector  # the neighbouring frames too (.motion)
            rt_scene, camera, report = exporter.export_scene(depsgraph, self.camera_override,
                                                             engine=self if vector else None)
            kwargs = render_arguments(settings)
            if kwargs["mode"] == "path":
                kwargs["bounces"] = cycles_bounces(scene)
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
        except (ValueError, rtcore.workers.WorkerDied) as error:  # one-line errors: the user's, a dead worker
            self.report({"ERROR"}, f"rtcore: {error}")
            return
        self.update_stats("rtcore", f"done in {time.perf_counter() - started:.2f} s")

    def render_tiles(self, scene, layer_name, rt_scene, camera, options, kwargs, workers):
        """Render tile by tile into the Render Result (border honoured)."""
        W, H = camera.width, camera.height
        region = border_region(scene.render, W, H)
        # The Render Result covers the border only; its origin is the border's bottom-left
        ox, oy = (region[0], H - region[3]) if region is not None else (0, 0)

        rows = render_result_passes(scene.view_layers.get(layer_name))

        def progress(done, total, tile, passes):
            x0, y0, x1, y1 = tile
            result = self.begin_result(x0 - ox, (H - y1) - oy, x1 - x0, y1 - y0, layer=layer_name)
            layer = result.layers[0]
            for row in rows:
                set_rect(layer.passes[row.blender], to_blender_rows(passes[row.name], row))
            self.end_result(result)
            self.update_progress(done / total)
            self.update_stats("rtcore", f"tile {done}/{total}")

        rtcore.render(
            rt_scene,
            camera,
            passes=[row.name for row in rows],
            options=options,
            workers=workers,
            start_method="spawn",  # fresh Python workers: forking a multi-threaded Blender is not safe
            region=region,
            progress=progress,
            cancel=EscPressed(self),
            **kwargs,
        )

    def should_stop(self) -> bool:
        """Whether the user asked to stop (Esc): checked between tiles."""
        return bool(self.test_break())

    # -- rendered viewport ----------------------------------------------------------------

    def view_update(self, context, depsgraph):
        """Export what changed and render the view: all of the viewport's work."""
        if self.session is None:
            self.session = viewport.ViewportSession()
        self.session.update(depsgraph)
        if self.session.render_view(context.region, context.region_data, depsgraph.scene.rtcore):
            self.tag_redraw()

    def view_draw(self, context, depsgraph):
        """Draw the last image, and ask for a ``view_update`` when the view moved
        since (Blender sends no update for a view change). Never renders."""
        stale = self.session is None or self.session.draw(self, context.region, context.region_data, depsgraph.scene)
        if stale:
            self.tag_update()


CLASSES = (RTCoreRenderEngine,)
