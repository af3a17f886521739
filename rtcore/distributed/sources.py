"""What a distributed render reads: a :class:`Source` says where each frame's
input comes from (on the client) and how a worker opens it and gets a frame's
scene from it (on the worker, which has no access to the client's files).

The core knows one kind, :class:`SceneFiles` (``scene.json``, or a numbered
sequence ``scene_####.json``: one file per frame). Other kinds plug in through
the entry-point group :data:`SOURCES_GROUP` (name: the input file's suffix),
like ``rtcore render``'s renderers; the Blender add-on registers its .blend
source there.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path

from ..scenefile import SceneFileError
from .frames import frame_path, has_frame_marks

#: Entry-point group of the source kinds other packages add, by input suffix (no dot).
SOURCES_GROUP = "rtcore.sources"


@dataclass(frozen=True)
class Input:
    """One input as the client ships it: its content hash, its name for
    messages and the bytes a worker needs to open it (no shared storage)."""

    key: str
    label: str
    payload: object


class Source:
    """A kind of input. Instances are pickled to the workers, so they hold only
    small settings (a camera name, a resolution), never the opened input.

    Client side: :meth:`inputs`, :meth:`versions`, :meth:`write` (a tiles
    split). Worker side: :meth:`open` (called once per input hash and worker,
    the result cached), :meth:`frame`, :meth:`report`, :meth:`output_settings`, :meth:`write`,
    :meth:`close`, :meth:`versions`.
    """

    #: How many opened inputs a worker keeps (by hash) before closing the oldest.
    keep_open = 4

    def inputs(self, frames: list[int]) -> dict[int, Input]:
        """Frame -> its :class:`Input` (frames sharing one input share the object)."""
        raise NotImplementedError

    def versions(self) -> dict[str, str]:
        """Versions of what this kind needs besides rtcore, which every worker
        must match (the client compares them)."""
        return {}

    def open(self, payload):
        """Open an input from its payload; returns whatever :meth:`frame` reads."""
        raise NotImplementedError

    def frame(self, opened, frame: int):
        """``(scene, camera, options)`` of ``frame``: the options are the
        input's own render options (a scene file's ``render`` block), which the
        command line's override."""
        raise NotImplementedError

    def close(self, opened) -> None:
        """Release an opened input the worker no longer keeps."""

    def report(self, opened) -> list[str]:
        """Worker side: lines about the last frame :meth:`frame` made, for the user (a .blend's
        export report: what was skipped, a missing texture); by default none."""
        return []

    def output_settings(self, opened):
        """Worker side: plain (picklable) settings :meth:`write` needs, or None."""
        return None

    def write(self, path, images: dict, settings) -> Path:
        """Write ``images`` to ``path`` (on a worker for a frame, on the client
        for an assembled tiles split): by default :func:`rtcore.io.images.write_passes`."""
        from ..io.images import write_passes

        return write_passes(path, images)


def sha256_of(*parts: bytes) -> str:
    """Hex SHA-256 of the parts, each prefixed by its length (so that splits differ)."""
    h = hashlib.sha256()
    for part in parts:
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    return h.hexdigest()


class SceneFiles(Source):
    """rtcore scene files: ``scene.json`` (one image) or ``scene_####.json``
    (frame N reads ``scene_000N.json``, as output patterns do), each with the
    ``.npz`` of arrays it names.

    Parameters
    ----------
    pattern : path-like
    width, height : int, optional
        Override the cameras' resolution, as ``rtcore render --width/--height``.
    """

    def __init__(self, pattern: str | os.PathLike, width: int | None = None, height: int | None = None):
        self.pattern = str(pattern)
        self.width, self.height = width, height

    def path(self, frame: int) -> Path:
        return frame_path(self.pattern, frame) if has_frame_marks(self.pattern) else Path(self.pattern)

    def inputs(self, frames: list[int]) -> dict[int, Input]:
        if len(frames) > 1 and not has_frame_marks(self.pattern):
            raise SceneFileError(f"{self.pattern}: a scene file holds one frame; name a numbered sequence "
                                 "such as scene_####.json to render several")
        return {frame: self._read(self.path(frame)) for frame in frames}

    @staticmethod
    def _read(path: Path) -> Input:
        if not path.is_file():
            raise SceneFileError(f"{path}: no such file")
        data = path.read_bytes()
        files = {path.name: data}
        arrays = _arrays_name(data)
        if arrays is not None:
            npz = path.parent / arrays
            if not npz.is_file():
                raise SceneFileError(f"{npz}: no such file (the arrays of {path})")
            files[arrays] = npz.read_bytes()
        parts = [part for name, blob in sorted(files.items()) for part in (name.encode(), blob)]
        payload = {"main": path.name, "directory": str(path.parent), "files": files}
        return Input(sha256_of(*parts), str(path), payload)

    def open(self, payload):
        from .. import scenefile

        # The files in a private folder, loaded, then removed: every array is read by then
        with tempfile.TemporaryDirectory(prefix="rtcore-input-") as folder:
            for name, blob in payload["files"].items():
                Path(folder, name).write_bytes(blob)
            try:
                scene, camera, options = scenefile.load(Path(folder, payload["main"]), width=self.width,
                                                        height=self.height)
            except SceneFileError as exc:
                # Name the client's file, not the worker's copy
                raise SceneFileError(str(exc).replace(folder, payload["directory"])) from None
        if camera is None:
            label = Path(payload["directory"], payload["main"])
            raise SceneFileError(f"{label}: camera: the scene file has no camera to render from")
        return scene, camera, options

    def frame(self, opened, frame: int):
        return opened


def _arrays_name(data: bytes) -> str | None:
    """The ``.npz`` file a scene file's JSON names, if it can be read (the
    worker's loader reports a broken file in full)."""
    try:
        arrays = json.loads(data).get("arrays")
        name = arrays.get("file") if isinstance(arrays, dict) else None
    except (ValueError, AttributeError):
        return None
    return name if isinstance(name, str) and name and Path(name).name == name else None


def source_for(path: str | os.PathLike, **settings) -> Source:
    """The :class:`Source` reading ``path``: scene files (``.json``) or a kind
    registered under its suffix in :data:`SOURCES_GROUP`.

    Raises
    ------
    SceneFileError
        No kind reads that suffix.
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix == "json":
        return SceneFiles(path, **settings)
    kinds = {entry.name: entry for entry in entry_points(group=SOURCES_GROUP)}
    if suffix not in kinds:
        known = ", ".join(f".{name}" for name in ("json", *sorted(kinds)))
        raise SceneFileError(f"{path}: no distributed source reads .{suffix} files (known: {known})")
    return kinds[suffix].load()(path, **settings)
