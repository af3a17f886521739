"""Cycles as the referee: the exact, deterministic recipe of docs/cycles-facts.md, rendered, read back.

CPU, 1 sample, no adaptive sampling, no denoising, seed 0 (not animated), a
BOX filter 0.01 px wide, no motion blur, no depth of field, no stereoscopy (one
view, the mono camera), and the data passes (:data:`metrics.DATA_PASSES`) saved
to a multilayer EXR that :func:`rtcore.io.images.read_exr` reads back and
:mod:`rtcore.passes` converts to rtcore's conventions (Depth's 1e10 background
to inf). Motion blur and depth of field are off because rtcore traces neither
(the export report notes them): the comparison measures geometry, not blur.
Every setting is changed in memory only (compare works on the file opened in
memory; the .blend is never saved).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from . import BlendError
from .blendfile import quiet_stdout
from .metrics import DATA_PASSES, Rendered


def render_view_layer(scene, name: str | None = None):
    """The view layer to render: the one named ``name``, else the context's if
    it belongs to ``scene`` (the file's active layer), else the scene's first.

    Raises
    ------
    BlendError
        ``scene`` has no view layer named ``name`` (the line lists its layers).
    """
    import bpy

    if name is not None:
        layer = scene.view_layers.get(name)
        if layer is None:
            found = ", ".join(repr(v.name) for v in scene.view_layers)
            raise BlendError(f"{bpy.data.filepath}: scene {scene.name!r} has no view layer {name!r} (found {found})")
        return layer
    layer = bpy.context.view_layer
    return layer if layer in scene.view_layers.values() else scene.view_layers[0]


def configure_cycles(scene, camera_obj, threads: int = 1, view_layer=None) -> None:
    """Set ``scene`` (in memory) to the exact, deterministic Cycles recipe,
    rendering ``view_layer`` only (default :func:`render_view_layer`)."""
    scene.camera = camera_obj
    r = scene.render
    r.engine = "CYCLES"
    r.threads_mode = "FIXED"
    r.threads = max(1, int(threads))
    r.use_border = False
    r.use_persistent_data = False
    c = scene.cycles
    c.device = "CPU"
    c.samples = 1
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.seed = 0
    c.use_animated_seed = False
    c.pixel_filter_type = "BOX"
    c.filter_width = 0.01
    # What rtcore does not trace: the frame's instant through a pinhole, one view
    r.use_motion_blur = False
    if camera_obj.type == "CAMERA":
        camera_obj.data.dof.use_dof = False
    if hasattr(r, "use_multiview"):  # a stereo render's Render Result cannot be saved as one EXR
        r.use_multiview = False
    rendered = view_layer if view_layer is not None else render_view_layer(scene)
    for layer in scene.view_layers:
        layer.use = layer == rendered
        layer.use_pass_z = layer.use_pass_object_index = layer.use_pass_normal = True
        layer.use_pass_position = True
    im = r.image_settings
    # bpy 5 rejects the multilayer format unless the media type is set first
    if hasattr(im, "media_type"):
        im.media_type = "MULTI_LAYER_IMAGE"
    im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"
    im.exr_codec = "ZIP"


def render_result():
    """The image the last render wrote: Blender's Render Result, whatever the file named it (Stunt
    Rally's bmw_m3_gt3.blend, saved by 2.70, calls its own "Untitled"; a render reuses it)."""
    import bpy

    return next((image for image in bpy.data.images if image.type == "RENDER_RESULT"), None) \
        or bpy.data.images["Render Result"]


def render_cycles(camera_obj, threads: int = 1, workdir=None, view_layer=None) -> Rendered:
    """Render the current scene's data passes of ``view_layer`` (default
    :func:`render_view_layer`) with Cycles and read them back by the layer's
    name (with the compositor on, the EXR holds a ``Composite`` layer too)."""
    import bpy

    from rtcore.io.images import read_exr
    from rtcore.passes import PASSES

    scene = bpy.context.scene
    view_layer = view_layer if view_layer is not None else render_view_layer(scene)
    configure_cycles(scene, camera_obj, threads, view_layer)
    with tempfile.TemporaryDirectory(dir=workdir, prefix="rtcore-cycles-") as tmp:
        path = Path(tmp) / "cycles.exr"
        start = time.perf_counter()
        with quiet_stdout():
            bpy.ops.render.render(write_still=False)
            rendered = time.perf_counter()
            render_result().save_render(filepath=str(path), scene=scene)
        seconds = time.perf_counter() - start
        passes = read_exr(path, layer=view_layer.name)
    missing = [p for p in DATA_PASSES if p not in passes]
    if missing:
        raise BlendError(f"Cycles' EXR lacks the pass(es) {', '.join(missing)} of view layer {view_layer.name!r} "
                         f"(found {', '.join(passes)})")
    images = {name: PASSES[name].from_file(passes[name]) for name in DATA_PASSES}
    return Rendered(**images, seconds=seconds,
                    detail={"render_s": rendered - start, "save_s": seconds - (rendered - start)})
