"""A .blend as an rtcore scene, for commands that want the scene itself (``rtcore explain X.blend``).

Entry point ``blend`` of ``rtcore.scene_loaders``: opens the file with scripts
off (:mod:`.blendfile`), exports it with the add-on's exporter as ``rtcore
render X.blend`` does (:func:`.bridge.export_rtcore`) and returns what
:func:`rtcore.scenefile.load` returns. The .blend is never saved.
"""

from __future__ import annotations

from rtcore.commandline import CommandError


def load_blend(path, *, width: int | None = None, height: int | None = None):
    """``(scene, camera, options)`` of the .blend at ``path`` through its scene camera;
    ``width``/``height`` override the render size (the other side follows the aspect)."""
    from . import blendfile

    try:
        blendfile.import_bpy()
    except ImportError as exc:
        raise CommandError(f"{path}: reading .blend files needs bpy: pip install bpy ({exc})") from None
    from .bridge import export_rtcore

    blendfile.open_blend(path)
    camera_obj = blendfile.scene_camera(None)
    blendfile.set_resolution(width, height)
    scene, camera, _, _ = export_rtcore(camera_obj, cycles_samples=False)
    return scene, camera, {}
