"""Render a folder of real .blend files in each mode: does every run end cleanly?

Usage::

    python bench/unseen_render_sweep.py DIR [DIR ...] [--files NAME ...] [--modes cast,trace,path]
                                        [--width 48] [--samples 2] [--timeout 300] [--json FILE] [--cli]
    python bench/unseen_render_sweep.py --table FILE.json

Each file runs in its own bpy process (a crash or a hang is that file's rows). By default that
process does what ``rtcore render FILE --framing-camera --width W --mode M`` does, once per mode
on one opening and export (the file is opened and exported as the render's Blender child does,
:func:`rtcore_blender.headless.bridge.export_rtcore`, and rendered as ``cmd_render`` renders,
one worker, path mode with ``--samples S``): Blender starts once per file instead of once per
mode. ``--cli`` runs the command line itself instead, ``python -m rtcore render FILE -o OUT.png
--framing-camera --width W --mode M --workers 1``, one process per file and mode (slower; its
child process and one-line errors are the user's). A run's outcome is one of:

* ``ok``: the picture written;
* ``error``: a user's error in one line (``BlendError`` and the other expected errors of
  :func:`rtcore.commandline.expected_errors`: a file this Blender cannot read, a camera rtcore
  does not render; with ``--cli``: exit status 1 and one line ``rtcore: error: ...``);
* ``internal``: any other exception (a bug; the CLI reports it in one line as ``internal error``);
* ``crash``: the process died (a signal, a traceback, more than one line from the CLI, no
  picture) or ``timeout``.

The summary is one line per mode: runs, ok, one-line errors, internal errors, crashes and
timeouts. A folder that does not exist is skipped with a note (the probe sets are never in the
repository).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.unseen_compare import probe_files

ROOT = Path(__file__).resolve().parent.parent

#: The outcomes, in the summary's order.
OUTCOMES = ("ok", "error", "internal", "crash", "timeout")


def outcome(returncode: int, stderr: str, written: bool) -> str:
    """The outcome of one ``rtcore render`` from its exit status, its stderr and whether the picture exists."""
    lines = [s for s in stderr.splitlines() if s.strip()]
    if returncode == 0:
        return "ok" if written else "crash"
    if returncode != 1 or len(lines) != 1 or not lines[0].startswith("rtcore: error: "):
        return "crash"
    return "internal" if "internal error" in lines[0] else "error"


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "addon")])}


def render_cli(path: Path, mode: str, width: int, samples: int, timeout: float) -> dict:
    """One file's ``rtcore render`` in ``mode`` (the command line, in a child process)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.png"
        command = [sys.executable, "-m", "rtcore", "render", str(path), "-o", str(out), "--framing-camera",
                   "--width", str(width), "--mode", mode, "--workers", "1", "-q"]
        command += ["--samples", str(samples)] if mode == "path" else []
        start = time.perf_counter()
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=_env())
        except subprocess.TimeoutExpired:
            return {"file": path.name, "mode": mode, "outcome": "timeout", "wall_s": timeout,
                    "line": f"timed out after {timeout:.0f} s"}
        lines = [s for s in done.stderr.splitlines() if s.strip()]
        return {"file": path.name, "mode": mode, "outcome": outcome(done.returncode, done.stderr, out.is_file()),
                "returncode": done.returncode, "wall_s": round(time.perf_counter() - start, 2),
                "line": lines[-1] if lines else ""}


def render_modes(path: str, modes: list[str], width: int, samples: int, out: str) -> list[dict]:
    """Inside bpy: open ``path`` and export it once as the render's child does, then render each
    of ``modes`` as ``cmd_render`` does; one row per mode (an exception is that mode's row, or every
    mode's when it came from the opening or the export)."""
    import traceback

    import bpy

    from rtcore import options
    from rtcore.commandline import error_message, expected_errors
    from rtcore.io.images import passes_for
    from rtcore.render import render
    from rtcore_blender.headless import blendfile, colour
    from rtcore_blender.headless.bridge import export_rtcore
    from rtcore_blender.headless.child import _own_settings

    def failed(exc: BaseException) -> dict:
        kind = "error" if isinstance(exc, expected_errors()) else "internal"
        return {"outcome": kind, "line": f"{type(exc).__name__}: {error_message(exc)}",
                **({"traceback": traceback.format_exc(limit=-4)} if kind == "internal" else {})}

    try:
        with blendfile.quiet_stdout():
            blendfile.open_blend(path)
            camera_obj = blendfile.scene_camera(None, framing=True)
            blendfile.set_resolution(width, None)
            scene, camera, _, _ = export_rtcore(camera_obj, cycles_samples=False)
        own, view = _own_settings(bpy.context.scene), colour.view_settings(bpy.context.scene)
    except Exception as exc:  # the opening or the export: every mode's row
        return [{"mode": mode, **failed(exc)} for mode in modes]
    rows = []
    for mode in modes:
        settings = options.merge(None, own, {"mode": mode, "samples": samples if mode == "path" else None})
        start = time.perf_counter()
        try:
            target = Path(out) / f"{mode}.png"
            images = render(scene, camera, passes_for(target, None), options=options.trace_options(settings),
                            mode=mode, workers=1, tile_size=settings["tile_size"], photons=settings["photons"],
                            samples=settings["samples"], max_depth=settings["max_depth"],
                            camera_rays=settings["camera_rays"], bounces=settings["bounces"])
            colour.write_output(target, images, view)
            row = {"outcome": "ok" if target.is_file() else "crash", "line": ""}
        except Exception as exc:
            row = failed(exc)
        rows.append({"mode": mode, **row, "wall_s": round(time.perf_counter() - start, 2)})
    return rows


def render_file(path: Path, modes: list[str], width: int, samples: int, timeout: float) -> list[dict]:
    """One file's rows: :func:`render_modes` in a child process (its death is every mode's crash)."""
    with tempfile.TemporaryDirectory() as tmp:
        command = [sys.executable, __file__, "--one", str(path), "--modes", ",".join(modes), "--width", str(width),
                   "--samples", str(samples), "--out", tmp]
        start = time.perf_counter()
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=_env())
        except subprocess.TimeoutExpired:
            return [{"file": path.name, "mode": m, "outcome": "timeout", "line": f"timed out after {timeout:.0f} s"}
                    for m in modes]
        line = next((s for s in done.stdout.splitlines() if s.startswith("[")), None)
        if line is None:
            errors = [s for s in done.stderr.splitlines() if s.strip()]
            last = errors[-1] if errors else f"exit status {done.returncode}"
            return [{"file": path.name, "mode": m, "outcome": "crash", "returncode": done.returncode, "line": last,
                     "wall_s": round(time.perf_counter() - start, 2)} for m in modes]
        return [{"file": path.name, **row} for row in json.loads(line)]


def summary(rows: list[dict]) -> list[str]:
    """One line per mode: how many runs ended in each outcome."""
    lines = []
    for mode in dict.fromkeys(r["mode"] for r in rows):
        mine = [r for r in rows if r["mode"] == mode]
        counts = {k: sum(r["outcome"] == k for r in mine) for k in OUTCOMES}
        lines.append(f"{mode}: {len(mine)} runs, {counts['ok']} ok, {counts['error']} one-line errors, "
                     f"{counts['internal']} internal errors, {counts['crash']} crashes, {counts['timeout']} timeouts")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="*", type=Path, help="folders of .blend files")
    parser.add_argument("--files", nargs="+", help="only these file names (in the folders)")
    parser.add_argument("--modes", default="cast,trace,path", help="comma-separated render modes")
    parser.add_argument("--width", type=int, default=48)
    parser.add_argument("--samples", type=int, default=2, help="path mode's samples per pixel")
    parser.add_argument("--timeout", type=float, default=300.0)
    parser.add_argument("--json", type=Path, help="write the rows as JSON (appended to as each file ends)")
    parser.add_argument("--cli", action="store_true", help="run 'python -m rtcore render' per file and mode")
    parser.add_argument("--table", type=Path, help="only print the summary of this JSON")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # the child: one file, rows as one JSON line
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    modes = args.modes.split(",")
    if args.one:
        print(json.dumps(render_modes(args.one, modes, args.width, args.samples, args.out)), flush=True)
        return 0
    if args.table:
        rows = json.loads(args.table.read_text())
    else:
        files = probe_files(args.folders, args.files)
        rows = []
        for path in files:
            new = ([render_cli(path, m, args.width, args.samples, args.timeout) for m in modes] if args.cli
                   else render_file(path, modes, args.width, args.samples, args.timeout))
            rows.extend(new)
            for row in new:
                print(json.dumps(row), flush=True)
            if args.json:
                args.json.write_text(json.dumps(rows, indent=1))
    for line in summary(rows):
        print(line)
    return 0


if __name__ == "__main__":
    if __package__ in (None, ""):  # run as a script (the child): the repository's packages importable
        sys.path[:0] = [str(ROOT), str(ROOT / "addon")]
    sys.exit(main())
