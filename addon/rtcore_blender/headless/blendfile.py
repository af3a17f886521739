"""Blender itself: quiet C output, a .blend opened with scripts off, its camera, size and frame."""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import sys
from pathlib import Path

from . import BlendError

#: Blender object types that can be rendered (the others never show in IndexOB).
GEOMETRY_TYPES = ("MESH", "CURVE", "SURFACE", "META", "FONT", "CURVES", "POINTCLOUD", "VOLUME", "GREASEPENCIL")

#: First bytes of the .blend files Blender writes: plain, gzip and zstd.
BLEND_MAGIC = (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd")


@contextlib.contextmanager
def quiet_stdout():
    """Silence what Blender's C code prints (``Read blend``, Cycles' progress) on
    stdout and stderr for the duration, so that stdout stays clean for ``--json``
    and errors stay one line. ``RTCORE_BLENDER_VERBOSE=1`` keeps it."""
    if os.environ.get("RTCORE_BLENDER_VERBOSE"):
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    libc = ctypes.CDLL(None)
    saved = os.dup(1), os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        libc.fflush(None)
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def import_bpy():
    """``bpy``, imported quietly (bpy 5 logs its colour management set-up on stdout)."""
    with quiet_stdout():
        import bpy
    return bpy


def saved_version(path) -> tuple[int, int] | None:
    """``(major, minor)`` of the Blender that saved ``path``, from its header (plain,
    gzip or zstd), or None when it cannot be read.

    Headers: ``BLENDER-v304`` (up to 4.x: pointer size, endianness, ``304`` = 3.4) and
    ``BLENDER17-01v0502`` (from 5.0: header size, format version, endianness, ``0502`` = 5.2).
    """
    import gzip
    import re

    try:
        with open(path, "rb") as f:
            head = f.read(4096)
        if head.startswith(b"\x1f\x8b"):
            with gzip.open(path, "rb") as f:
                head = f.read(32)
        elif head.startswith(b"\x28\xb5\x2f\xfd"):
            import zstandard  # (a dependency of the bpy module)

            with open(path, "rb") as f, zstandard.ZstdDecompressor().stream_reader(f) as z:
                head = z.read(32)
    except (OSError, EOFError, ImportError, ValueError):
        return None
    if head[:7] != b"BLENDER":
        return None
    if match := re.match(rb"BLENDER\d\d-\d\d[vV](\d\d)(\d\d)", head):
        return int(match[1]), int(match[2])
    if match := re.match(rb"BLENDER[-_][vV](\d)(\d\d)", head):
        return int(match[1]), int(match[2])
    return None


def check_blend_path(path) -> None:
    """Refuse, in one line, a path that is no regular file: missing, a directory, a FIFO or a device.

    Raises
    ------
    BlendError
    """
    import stat

    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise BlendError(f"{path}: no such file") from None
    except OSError as exc:
        raise BlendError(f"{path}: cannot read: {exc.strerror}") from None
    if stat.S_ISDIR(mode):
        raise BlendError(f"{path}: is a directory, not a .blend file")
    if not stat.S_ISREG(mode):
        kind = "a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode) else "a device"
        raise BlendError(f"{path}: is {kind}, not a .blend file")


#: What Blender reported as errors while reading the file :func:`open_blend` opened last, though it
#: read the file (e.g. "1 sequence strips were not read because they were in a channel larger than
#: 128": Blender opens the rest and Cycles renders it); the export report names them.
READ_ERRORS: list[str] = []

#: The name of the text block :func:`open_blend` leaves in the session it replaces: still there
#: after a failed read, gone after one that replaced the session with the file.
_SENTINEL = "rtcore: before open_mainfile"


def open_blend(path) -> None:
    """Open ``path`` in the running bpy with embedded scripts NOT run.

    Auto-run is switched off in the preferences first and the file is opened
    with ``use_scripts=False``, whatever the file or the preferences say. A file
    Blender reads while it reports errors (the operator raises, yet the session is
    the file's) is opened, as Blender opens it; the errors go to :data:`READ_ERRORS`.

    Raises
    ------
    BlendError
        The file is missing, unreadable, or not a .blend Blender can read.
    """
    import bpy

    path = Path(path)
    check_blend_path(path)
    with open(path, "rb") as f:
        head = f.read(12)
    if not head.startswith(BLEND_MAGIC):
        raise BlendError(f"{path}: not a .blend file (it does not start with a Blender header)")
    bpy.context.preferences.filepaths.use_scripts_auto_execute = False
    READ_ERRORS.clear()
    bpy.data.texts.new(_SENTINEL)  # in the session the file replaces (never in the file)
    try:
        with quiet_stdout():
            result = bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False, use_scripts=False)
    except RuntimeError as exc:  # how bpy operators report a failure, or errors of a read that went on
        reason = " ".join(str(exc).split()).removeprefix("Error: ") or "unknown error"
        if _read_anyway(path):
            READ_ERRORS.append(reason)
            result = {"FINISHED"}
        else:
            saved = saved_version(path)
            if saved is not None and saved > tuple(bpy.app.version[:2]):
                reason = (f"it was saved by Blender {saved[0]}.{saved[1]}, which this Blender "
                          f"{bpy.app.version_string} cannot read (a newer file format)")
            raise BlendError(f"{path}: cannot read the .blend: {reason}") from None
    if "FINISHED" not in result:
        raise BlendError(f"{path}: cannot read the .blend")
    if bpy.data.filepath and Path(bpy.data.filepath).resolve() != path.resolve():
        raise BlendError(f"{path}: Blender opened {bpy.data.filepath} instead")
    # A truncated file may open partially: it must still have a scene
    if bpy.context.scene is None or not bpy.data.scenes:
        raise BlendError(f"{path}: the .blend holds no scene (truncated or damaged)")


def _read_anyway(path: Path) -> bool:
    """Whether the session is now ``path``'s though ``open_mainfile`` raised: the session was
    replaced (:data:`_SENTINEL` gone) by that file, with a scene."""
    import bpy

    if bpy.data.texts.get(_SENTINEL) is not None:  # the old session: the read failed
        bpy.data.texts.remove(bpy.data.texts[_SENTINEL])
        return False
    return bool(bpy.data.filepath) and Path(bpy.data.filepath).resolve() == path.resolve() and bool(bpy.data.scenes)


def scene_camera(camera_name: str | None = None, framing: bool = False):
    """The object to render through: ``camera_name`` or the scene's camera. Any object, as
    Cycles and F12 render through any (an Empty or a mesh with Cycles' default camera:
    :func:`..camera.camera_settings`); a camera of a type rtcore does not render is refused.
    With ``framing``, a scene without a camera gets :func:`framing_camera` (in memory)."""
    import bpy

    from ..camera import camera_settings

    scene = bpy.context.scene
    if camera_name is not None:
        obj = bpy.data.objects.get(camera_name)
        if obj is None:
            cameras = ", ".join(o.name for o in bpy.data.objects if o.type == "CAMERA") or "none"
            raise BlendError(f"{bpy.data.filepath}: no object named {camera_name!r} (cameras: {cameras})")
    elif scene.camera is None and framing:
        obj = framing_camera()
    elif scene.camera is None:
        raise BlendError(f"{bpy.data.filepath}: scene {scene.name!r} has no camera (set one, or pass --camera NAME "
                         "or --framing-camera)")
    else:
        obj = scene.camera
    try:
        camera_settings(obj)
    except ValueError as error:  # a panoramic camera: the line F12 shows
        raise BlendError(f"{bpy.data.filepath}: {error}") from None
    return obj


#: Name of the camera :func:`framing_camera` adds.
FRAMING_CAMERA = "rtcore framing camera"


def framing_camera():
    """A perspective camera (50 mm) added in memory and made the scene's, looking from the
    front-right and above at the world bounding box of everything the render shows (the
    evaluated depsgraph's objects and instances: geometry nodes, collection instances,
    particles), for files saved without a camera. The .blend is never saved."""
    import bpy
    from mathutils import Vector

    scene = bpy.context.scene
    depsgraph = bpy.context.evaluated_depsgraph_get()
    corners = []
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type not in GEOMETRY_TYPES or (not inst.is_instance and ob.original.hide_render):
            continue
        matrix = inst.matrix_world.copy()
        corners.extend(matrix @ Vector(c) for c in ob.bound_box)
    low = Vector([min(c[k] for c in corners) for k in range(3)]) if corners else Vector((-1, -1, -1))
    high = Vector([max(c[k] for c in corners) for k in range(3)]) if corners else Vector((1, 1, 1))
    centre, radius = (low + high) / 2, max((high - low).length / 2, 1e-3)
    cam = bpy.data.objects.new(FRAMING_CAMERA, bpy.data.cameras.new(FRAMING_CAMERA))
    direction = Vector((1.0, -1.0, 0.7)).normalized()
    cam.location = centre + direction * radius / 0.30  # sin of a little under the half-FOV of 50 mm on 24 mm
    cam.rotation_euler = (-direction).to_track_quat("-Z", "Y").to_euler()
    cam.data.clip_start, cam.data.clip_end = radius * 0.01, radius * 100
    scene.collection.objects.link(cam)
    scene.camera = cam
    return cam


def set_resolution(width: int | None, height: int | None, percentage: int | None = None) -> None:
    """Override the render size in memory (the .blend is not saved); a missing
    side follows the file's aspect ratio; ``percentage`` then scales the size
    as Blender's Resolution % does."""
    import bpy

    r = bpy.context.scene.render
    if width is not None or height is not None:
        w = r.resolution_x * r.resolution_percentage / 100.0
        h = r.resolution_y * r.resolution_percentage / 100.0
        if width is None:
            width = max(1, round(w * height / h))
        if height is None:
            height = max(1, round(h * width / w))
        r.resolution_x, r.resolution_y, r.resolution_percentage = int(width), int(height), 100
    if percentage is not None:
        r.resolution_percentage = int(percentage)


def set_frame(frame: int | None) -> None:
    """Evaluate the scene at ``frame`` (None: the file's current frame)."""
    import bpy

    if frame is not None:
        with quiet_stdout():
            bpy.context.scene.frame_set(frame)


def ensure_pass_indices() -> list[str]:
    """Give every renderable object whose pass index is 0 (the background's)
    an unused index, in memory only; returns the names changed."""
    import bpy

    objects = [o for o in bpy.data.objects if o.type in GEOMETRY_TYPES]
    used = {o.pass_index for o in objects}
    changed = []
    nxt = max(used | {0}) + 1
    for obj in sorted(objects, key=lambda o: o.name):
        if obj.pass_index == 0:
            obj.pass_index = nxt
            nxt += 1
            changed.append(obj.name)
    return changed


def file_hash(path: Path) -> str | None:
    """SHA-256 of the file (None if it is missing): proof the .blend was not written."""
    if not path.is_file():
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()
