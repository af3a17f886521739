"""Export a scene exactly as F12 does, from a script or a headless run.

``context.evaluated_depsgraph_get()`` evaluates for the *viewport*: particle
systems at their display percentage, Subdivision at its viewport levels,
modifiers and instancers shown for the viewport. Blender has no Python call
that makes a render-mode depsgraph; a render makes one. So
:func:`export_as_render` does what ``blender -b file.blend -f 1`` does: it
renders the scene with the RTCORE engine (``bpy.ops.render.render``), and the
engine, seeing a pending :class:`Capture`, runs the same ``export_scene`` call
F12 runs on its render depsgraph, hands the result over and renders nothing.

Every change made for it (render engine, scene camera, compositing and
sequencer switched off) is in memory and undone before returning; the .blend
is never written. The RTCORE engine is registered for the call when it is not
(a headless run that imports the add-on without enabling it).
"""

from __future__ import annotations

import contextlib

class Capture:
    """One export requested from the engine's next render."""

    def __init__(self, camera_object=None, resolution=None, view_layer: str = "", motion: bool = False):
        self.camera_object = camera_object
        self.motion = motion  # read the neighbouring frames too (the Vector pass: .motion)
        self.resolution = resolution
        self.view_layer = view_layer  # the layer wanted: the engine's calls for others render nothing
        self.result = None  # (rtcore.Scene, rtcore.Camera or None, ExportReport)
        self.error: BaseException | None = None
        self.mode = None  # the depsgraph's evaluation mode ("RENDER")

    def take(self, depsgraph, camera_override=None, engine=None) -> None:
        """Run F12's export on the render depsgraph (called by the engine for each view layer)."""
        from .exporter import export_scene

        if self.result is not None or self.error is not None or depsgraph.view_layer.name != self.view_layer:
            return
        self.mode = depsgraph.mode
        try:
            self.result = export_scene(depsgraph, self.camera_object or camera_override, resolution=self.resolution,
                                       engine=engine if self.motion else None)
        except BaseException as error:  # re-raised by export_as_render, outside Blender's render loop
            self.error = error


def export_as_render(camera_object=None, *, scene=None, view_layer=None, resolution=None, motion=False):
    """Export ``scene`` evaluated for a render, as F12 exports it.

    Parameters
    ----------
    camera_object : bpy.types.Object, optional
        Camera to render through (default: the scene camera).
    scene : bpy.types.Scene, optional
        Default ``bpy.context.scene``.
    view_layer : bpy.types.ViewLayer, optional
        The view layer evaluated (default: the context's, if in ``scene``, else
        the scene's first).
    resolution : (int, int), optional
        Override the render resolution × percentage.
    motion : bool
        Also read the frames before and after, for the Vector pass (:mod:`.motion`).

    Returns
    -------
    (rtcore.Scene, rtcore.Camera, ExportReport)
        What :func:`.exporter.export_scene` returns for F12's depsgraph.

    Raises
    ------
    ValueError
        The scene has no camera (Blender renders nothing then), or the
        exporter's own one-line errors (a panoramic camera).
    """
    import bpy

    from .engine import CAPTURES

    scene = scene or bpy.context.scene
    camera_object = camera_object or scene.camera
    if camera_object is None:
        raise ValueError(f"scene {scene.name!r} has no camera (set one, or pass a camera object)")
    if view_layer is None:
        view_layer = bpy.context.view_layer if bpy.context.view_layer in scene.view_layers.values() else scene.view_layers[0]
    capture = Capture(camera_object, resolution, view_layer.name, motion)
    with _rtcore_engine(), _render_settings(scene, camera_object, view_layer):
        CAPTURES.append(capture)
        try:
            bpy.ops.render.render(write_still=False, scene=scene.name)
        finally:
            CAPTURES.clear()
    if capture.error is not None:
        raise capture.error
    if capture.result is None:
        raise RuntimeError("the RTCORE engine was not called by the render (is another RTCORE engine registered?)")
    return capture.result


@contextlib.contextmanager
def _render_settings(scene, camera_object, view_layer):
    """The scene set to render ``view_layer`` with RTCORE through ``camera_object``,
    nothing after the render (no compositor, no sequencer); restored on exit."""
    render = scene.render
    saved = {"camera": scene.camera, "engine": render.engine}
    uses = {layer.name: layer.use for layer in scene.view_layers}
    post = {name: getattr(render, name) for name in ("use_compositing", "use_sequencer") if hasattr(render, name)}
    try:
        scene.camera = camera_object
        render.engine = "RTCORE"
        # Only the layer asked for, even if it is switched off for renders
        for layer in scene.view_layers:
            layer.use = layer.name == view_layer.name
        for name in post:
            setattr(render, name, False)
        yield
    finally:
        for name, value in post.items():
            setattr(render, name, value)
        for layer in scene.view_layers:
            layer.use = uses[layer.name]
        render.engine = saved["engine"]
        scene.camera = saved["camera"]


@contextlib.contextmanager
def _rtcore_engine():
    """This module's RTCORE engine registered for the duration (if it is not already)."""
    import bpy

    from .engine import RTCoreRenderEngine

    if RTCoreRenderEngine.is_registered:
        yield
        return
    others = [c for c in bpy.types.RenderEngine.__subclasses__()
              if getattr(c, "bl_idname", "") == "RTCORE" and c is not RTCoreRenderEngine and c.is_registered]
    bpy.utils.register_class(RTCoreRenderEngine)  # replaces another RTCORE engine, if any
    try:
        yield
    finally:
        bpy.utils.unregister_class(RTCoreRenderEngine)
        for other in others:
            bpy.utils.register_class(other)
