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
import contextlib
import os
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from rtcore.distributed import Input, Source
from rtcore.distributed import cli as distributed_cli
from rtcore.distributed.sources import sha256_of

from . import BlendError, blendfile


#: Blender's data whose file paths ``//`` makes relative to the .blend's folder.
PATH_DATA = ("libraries", "images", "volumes", "cache_files", "fonts", "sounds", "movieclips")


@dataclass
class _Opened:
    """A .blend opened on a worker: its bytes (the copy on disk is removed once Blender has
    read it), the path Blender knows it by, the camera's name and the last frame's report."""

    payload: dict
    path: Path
    camera: str
    report: list = field(default_factory=list)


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
        blendfile.check_blend_path(path)
        data = path.read_bytes()
        if not data.startswith(blendfile.BLEND_MAGIC):
            raise BlendError(f"{path}: not a .blend file (it does not start with a Blender header)")
        directory = str(path.resolve().parent)
        payload = {"name": path.name, "directory": directory, "shown": str(path.parent), "data": data}
        inp = Input(sha256_of(data), str(path), payload)
        return {frame: inp for frame in frames}

    def versions(self) -> dict:
        """bpy's installed version, read without importing it (the client never runs Blender)."""
        try:
            return {"bpy": metadata.version("bpy")}
        except metadata.PackageNotFoundError:
            return {"bpy": "not installed"}

    def open(self, payload) -> _Opened:
        _import_bpy()
        path, camera = self._load(payload)
        return _Opened(payload, path, camera)

    def _load(self, payload) -> tuple[Path, str]:
        """Open a private copy of the .blend (removed as soon as Blender has read it, however
        this ends), its ``//`` paths resolved against the original's folder; ``(path, camera)``."""
        folder = tempfile.mkdtemp(prefix="rtcore-blend-")
        path = Path(folder, payload["name"])
        try:
            path.write_bytes(payload["data"])
            blendfile.open_blend(path)
            resolve_relative_paths(payload["directory"])
            camera = blendfile.scene_camera(self.camera).name
            blendfile.set_resolution(self.width, self.height, self.percentage)
        except BlendError as exc:  # name the client's file, not the worker's copy
            raise BlendError(str(exc).replace(folder, payload.get("shown", payload["directory"]))) from None
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        return path, camera

    def frame(self, opened: _Opened, frame):
        import bpy

        from .bridge import export_rtcore

        if Path(bpy.data.filepath) != opened.path:  # another file was opened here since
            opened.path, opened.camera = self._load(opened.payload)
        blendfile.set_frame(frame)
        scene, camera, report, _ = export_rtcore(bpy.data.objects[opened.camera], cycles_samples=False)
        opened.report = report.lines()
        return scene, camera, {}

    def report(self, opened: _Opened) -> list:
        return list(opened.report)

    def close(self, opened: _Opened) -> None:
        opened.payload = None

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


def resolve_relative_paths(directory: str) -> None:
    """Make the open file's ``//`` paths (textures, libraries, caches...) absolute against
    ``directory``, the original .blend's folder rather than the private copy's, as a serial
    render finds them; libraries are loaded again from there. Packed and linked data keep theirs."""
    import bpy

    for collection in PATH_DATA:
        for block in getattr(bpy.data, collection, ()):
            path = getattr(block, "filepath", "") or ""
            if not path.startswith("//") or getattr(block, "packed_file", None) is not None \
                    or getattr(block, "library", None) is not None:
                continue
            block.filepath = os.path.normpath(os.path.join(directory, path[2:]))
            if collection == "libraries":
                with contextlib.suppress(RuntimeError):  # still missing: the export report says so
                    block.reload()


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
