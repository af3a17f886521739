"""The Blender side of a headless run, in its own process (``python -m rtcore_blender.headless.child``).

The parent (:mod:`.process`) writes one pickled job on this process's stdin;
the answers go back as a stream of pickled messages on the pipe the job names:

``("stage", text)``              what Blender does now (named in the parent's line if it dies)
``("log", text)``                a line for the parent's stderr
``("frames", [frame, ...])``     the frames a render will send
``("view", dict)``               a render's colour management (:func:`.colour.view_settings`), for PNGs
``("settings", dict)``           the file's rtcore samples and max depth
``("scene", frame, scene, camera, report_lines, seconds)``  an exported frame
``("result", dict)``             compare's result
``("error", text)``              an expected failure (one line); ``("bug", text, traceback)``: a bug
``("done",)``                    all sent

It imports bpy as soon as it starts, before its job arrives (the parent starts it before
it parses its own command line, :func:`.process.start_early`). In the end the process ends
with ``os._exit``: it never runs bpy's exit-time clean-up, which waits for ever on a file with a Python-expression driver (its
``delayed_close`` thread) and frees simulation caches that can make Mantaflow
abort. It ignores SIGINT (the parent stops it), dies with its parent (Linux),
and ``RTCORE_TEST_BLENDER_ABORT=STAGE`` (a test hook: ``open``, ``frame:N``,
``export``, ``cycles``, ``exit``) makes it call ``os.abort()`` at that stage.
"""

from __future__ import annotations

import ctypes
import os
import pickle
import signal
import sys
import traceback

#: Environment variable of the test hook: the stage at which to call os.abort().
ABORT_HOOK = "RTCORE_TEST_BLENDER_ABORT"


class Channel:
    """The message stream to the parent, and the stage the child is at."""

    def __init__(self, fd: int):
        self.stream = os.fdopen(fd, "wb")

    def send(self, *message) -> None:
        pickle.dump(message, self.stream, protocol=pickle.HIGHEST_PROTOCOL)
        self.stream.flush()

    def stage(self, key: str, text: str) -> None:
        """Tell the parent what comes next (``text``); the test hook aborts at ``key``."""
        self.send("stage", text)
        if os.environ.get(ABORT_HOOK) == key:
            os.abort()


# -- jobs ---------------------------------------------------------------------------------


def _open(job: dict, channel: Channel):
    from . import blendfile

    channel.stage("open", "opening the file")
    blendfile.open_blend(job["scene"])
    camera_obj = blendfile.scene_camera(job.get("camera"), framing=bool(job.get("framing_camera")))
    blendfile.set_resolution(job.get("width"), job.get("height"), job.get("percentage"))
    return camera_obj


def _export(camera_obj, channel: Channel, frame, first: bool, settings: bool = False, motion: bool = False) -> None:
    from . import blendfile
    from .bridge import export_rtcore

    channel.stage(f"frame:{frame}", f"evaluating frame {frame}")
    blendfile.set_frame(frame)
    channel.stage("export", f"exporting frame {frame}")
    scene, camera, report, seconds = export_rtcore(camera_obj, cycles_samples=False, motion=motion)
    if settings:  # the file's samples and max depth (the command line's options override them)
        import bpy

        channel.send("settings", _own_settings(bpy.context.scene))
    channel.send("scene", frame, scene, camera, report.lines() if first else [], seconds)


def _own_settings(scene) -> dict:
    """The file's rtcore samples and max depth: the registered settings, else the ID
    properties the file keeps (only those set; unset ones are the defaults); and path mode's
    bounces, the file's Cycles Light Paths settings."""
    from ..settings import cycles_bounces

    bounces = {"bounces": cycles_bounces(scene)}
    own = getattr(scene, "rtcore", None)
    if own is not None:
        return {"samples": int(own.samples), "max_depth": int(own.max_depth), **bounces}
    # Blender 5 keeps the properties of bpy.props apart from the user's ID properties
    system = scene.bl_system_properties_get() if hasattr(scene, "bl_system_properties_get") else scene
    stored = system.get("rtcore") if system is not None else None
    found = {} if stored is None else {k: int(stored[k]) for k in ("samples", "max_depth") if k in stored}
    return {**found, **bounces}


def run_render(job: dict, channel: Channel) -> None:
    """Export each frame of the render for the parent to trace."""
    import bpy

    camera_obj = _open(job, channel)
    if job.get("frames"):
        frames = list(job["frames"])
    else:
        frames = [job["frame"] if job.get("frame") is not None else bpy.context.scene.frame_current]
    channel.send("frames", frames)
    from .colour import view_settings

    channel.send("view", view_settings(bpy.context.scene))  # PNGs follow the scene's colour management
    for k, frame in enumerate(frames):
        _export(camera_obj, channel, frame, first=k == 0, settings=k == 0, motion=bool(job.get("motion")))


def run_export(job: dict, channel: Channel) -> None:
    """Export one frame (default the file's current one)."""
    import bpy

    camera_obj = _open(job, channel)
    frame = job.get("frame")
    _export(camera_obj, channel, frame if frame is not None else bpy.context.scene.frame_current, first=True)


def run_compare(job: dict, channel: Channel) -> None:
    """The whole comparison with Cycles (rtcore's render of the data passes included; with
    ``combined``, the pictures of :mod:`.combined_render`)."""
    from .combined_render import combined_job
    from .compare import compare_job

    run = combined_job if job.get("combined") else compare_job
    result = run(job, log=lambda text: channel.send("log", text), stage=channel.stage)
    channel.send("result", result)


JOBS = {"render": run_render, "export": run_export, "compare": run_compare}


# -- the process --------------------------------------------------------------------------


def die_with_parent(parent: int) -> None:
    """Be killed when the parent dies, however it dies (Linux ``PR_SET_PDEATHSIG``)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
    if os.getppid() != parent:  # it died before that
        os._exit(1)


def run(job: dict, channel: Channel) -> int:
    """Run ``job``, every outcome as a message; returns the exit status."""
    from rtcore.commandline import error_message, expected_errors

    from .blendfile import import_bpy

    try:
        import_bpy()
        JOBS[job["command"]](job, channel)
        channel.send("done")
    except BrokenPipeError:  # the parent is gone
        return 1
    except expected_errors() as exc:
        channel.send("error", error_message(exc))
    except Exception as exc:  # a bug: the parent reports it in one line (--debug: this traceback)
        channel.send("bug", f"{type(exc).__name__}: {error_message(exc)}", traceback.format_exc())
    channel.stage("exit", "closing Blender")
    return 0


def _import_bpy_early() -> None:
    """Import bpy before the job arrives (the parent may start this process before it has parsed
    its command line); a failure is reported when the job runs (:func:`run` imports it again)."""
    try:
        from .blendfile import import_bpy

        import_bpy()
    except Exception:  # noqa: BLE001 (reported by run(), with the channel to report it on)
        pass


def main() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(os.getppid())
    _import_bpy_early()
    try:
        job = pickle.load(sys.stdin.buffer)
    except EOFError:  # the parent needed no Blender after all (an error, --help): started early for nothing
        os._exit(0)
    die_with_parent(job["parent"])
    status = 1
    try:
        status = run(job, Channel(job["fd"]))
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)


if __name__ == "__main__":
    main()
