"""The .blend source of a distributed render: ``rtcore render X.blend --frames 1-250 --cluster local:4``.

:class:`BlendSource` is what :mod:`rtcore.distributed` asks for (it never
names this module: the ``.blend`` command line passes the source, and the
entry-point group ``rtcore.sources`` registers it for
``rtcore.distributed.render_frames("X.blend", ...)``). The client ships the
.blend's bytes; a worker writes them to a private folder, opens that copy with
scripts off and exports each frame through the add-on's exporter, exactly as
``rtcore render X.blend --frame N`` does in one process. Workers need bpy (the
client's version) and the add-on; the .blend must be self-contained (textures
and libraries packed), since workers see no file of the client's.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from rtcore.distributed import Input, Source
from rtcore.distributed import cli as distributed_cli
from rtcore.distributed.sources import sha256_of

from . import BlendError, blendfile


@dataclass
class _Opened:
    """A .blend opened on a worker: its private copy and the camera's name."""

    folder: str
    path: Path
    camera: str


class BlendSource(Source):
    """A .blend file, every frame of it.

    Parameters
    ----------
    path : path-like
    camera : str, optional
        Camera object to render (default: the scene camera).
    width, height, percentage : int, optional
        Override the render size (a missing side follows the file's aspect ratio; percentage scales it).
    """

    #: bpy holds one open file: a worker keeps the last .blend it opened.
    keep_open = 1

    def __init__(self, path, camera: str | None = None, width: int | None = None, height: int | None = None,
                 percentage: int | None = None):
        self.path, self.camera, self.width, self.height = str(path), camera, width, height
        self.percentage = percentage

    def inputs(self, frames: list) -> dict:
        path = Path(self.path)
        if not path.is_file():
            raise BlendError(f"{path}: no such file")
        data = path.read_bytes()
        if not data.startswith(blendfile.BLEND_MAGIC):
            raise BlendError(f"{path}: not a .blend file (it does not start with a Blender header)")
        inp = Input(sha256_of(data), str(path), {"name": path.name, "directory": str(path.parent), "data": data})
        return {frame: inp for frame in frames}

    def versions(self) -> dict:
        """bpy's installed version, read without importing it (the client never runs Blender)."""
        try:
            return {"bpy": metadata.version("bpy")}
        except metadata.PackageNotFoundError:
            return {"bpy": "not installed"}

    def open(self, payload) -> _Opened:
        _import_bpy()
        folder = tempfile.mkdtemp(prefix="rtcore-blend-")
        path = Path(folder, payload["name"])
        path.write_bytes(payload["data"])
        try:
            camera = self._load(path)
        except BlendError as exc:  # name the client's file, not the worker's copy
            shutil.rmtree(folder, ignore_errors=True)
            raise BlendError(str(exc).replace(folder, payload["directory"])) from None
        return _Opened(folder, path, camera)

    def _load(self, path: Path) -> str:
        blendfile.open_blend(path)
        camera = blendfile.scene_camera(self.camera).name
        blendfile.set_resolution(self.width, self.height, self.percentage)
        return camera

    def frame(self, opened: _Opened, frame):
        import bpy

        from .bridge import export_rtcore

        if Path(bpy.data.filepath).resolve() != opened.path.resolve():  # another file was opened here since
            self._load(opened.path)
        blendfile.set_frame(frame)
        scene, camera, _, _ = export_rtcore(bpy.data.objects[opened.camera], cycles_samples=False)
        return scene, camera, {}

    def close(self, opened: _Opened) -> None:
        shutil.rmtree(opened.folder, ignore_errors=True)

    def output_settings(self, opened: _Opened) -> dict:
        """The scene's colour management (PNGs are written through it, as ``rtcore render X.blend`` does)."""
        import bpy

        from .colour import view_settings

        return view_settings(bpy.context.scene)

    def write(self, path, images: dict, settings) -> Path:
        from . import colour

        if settings is not None and not Path(settings["config"]).is_file():
            # A tiles split assembled on a client whose bpy lives elsewhere than the worker's
            settings = {**settings, "config": colour.blender_config()}
        return colour.write_output(path, images, settings)


def _import_bpy():
    """bpy, in a worker process too. A worker spawned by a client that had
    imported bpy inherits its ``sys.path``, on which bpy's own
    ``bpy/<version>/scripts/modules`` comes first: ``import bpy`` would find
    the Python half there (and fail on ``_bpy``). Those folders go, bpy is
    imported, and it puts them back itself."""
    try:
        return blendfile.import_bpy()
    except ModuleNotFoundError as exc:
        if exc.name != "_bpy":
            raise
    sys.modules.pop("bpy", None)
    sys.path[:] = [p for p in sys.path if not ("bpy" in Path(p).parts and "scripts" in Path(p).parts)]
    return blendfile.import_bpy()


# -- the .blend command line's distributed options ------------------------------------------


def add_options(parser) -> None:
    """Add ``--cluster``, ``--scheduler``, ``--split``, ``--chunk`` and ``--resume``
    to the ``render`` parser (which has its own ``--frame`` and ``--frames``)."""
    distributed_cli.add_options(parser, frames=False)


def wanted(args) -> bool:
    """Whether ``args`` ask for a cluster, a tiles split or a resume."""
    return distributed_cli.wanted(args, own_frames=False)


def run(args, cancel) -> int:
    """Render the .blend ``args`` name on the cluster (or resume it here)."""
    source = BlendSource(args.scene, camera=args.camera, width=args.width, height=args.height,
                         percentage=args.percentage)
    output = args.output or Path(args.scene).stem + ".exr"
    return distributed_cli.run(args, source, cancel, output=output)
