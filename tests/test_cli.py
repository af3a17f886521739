"""The ``rtcore`` command line: renders, one-line errors, delegation, SIGINT."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rtcore import Camera, Scene, Sphere, TraceOptions, render, scenefile
from rtcore import cli
from rtcore.io.images import EXR_PASSES, png_pixels, read_exr, read_png

from .test_scenefile import every_kind_scene
from .timing import STOP_SECONDS

ROOT = Path(__file__).resolve().parents[1]
PY = [sys.executable, "-m", "rtcore"]


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    scene, camera = every_kind_scene()
    path = tmp_path_factory.mktemp("cli") / "scene.json"
    scenefile.save(scene, path, camera)
    return scene, camera, path


def run(args, **kwargs):
    return subprocess.run(PY + [str(a) for a in args], capture_output=True, text=True, cwd=ROOT, timeout=120,
                          **kwargs)


def one_error_line(stderr: str) -> str:
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("rtcore: error: ") and "Traceback" not in stderr, stderr
    return lines[0]


# -- renders ----------------------------------------------------------------------------


def test_render_exr_matches_the_api(scene_file, tmp_path):
    scene, _, path = scene_file
    out = tmp_path / "out.exr"
    done = run(["render", path, "-o", out, "--width", 24, "--sphere", "geometric"])
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""                                   # no progress bar when stderr is not a terminal
    summary = done.stdout.splitlines()
    assert len(summary) == 1 and summary[0].startswith(f"rtcore: wrote {out} (24x18,")
    _, camera, _ = scenefile.load(path, width=24)
    expected = render(scene, camera, passes=EXR_PASSES, options=TraceOptions(sphere="geometric"))
    back = read_exr(out)
    assert set(back) == set(EXR_PASSES)
    for name, image in expected.items():
        want = image.astype(np.float32)
        if name == "depth":
            want = np.where(np.isinf(image), np.float32(1e10), want)
        assert np.array_equal(back[name], want), name


def test_render_png_and_passes_option(scene_file, tmp_path, capsys):
    scene, camera, path = scene_file
    png = tmp_path / "out.png"
    assert cli.main(["render", str(path), "-o", str(png), "-q"]) == 0
    assert capsys.readouterr().out == ""
    assert np.array_equal(read_png(png), png_pixels(render(scene, camera, passes=("combined",))["combined"]))
    exr = tmp_path / "two.exr"
    assert cli.main(["render", str(path), "-o", str(exr), "--passes", "depth,index", "--workers", "2",
                     "--tile-size", "16"]) == 0
    assert set(read_exr(exr)) == {"depth", "index"}
    assert "4 worker" not in capsys.readouterr().out


def test_scene_render_options_apply_and_cli_wins(tmp_path, capsys):
    scene = Scene()
    scene.add(Sphere((0, 0, 0), 1), index=1)
    path = tmp_path / "s.json"
    camera = Camera.look_at(eye=(0, -5, 0), target=(0, 0, 0), width=8, height=8)
    scenefile.save(scene, path, camera, options={"passes": ["index"], "accel": "none"})
    assert cli.main(["render", str(path), "-o", str(tmp_path / "a.exr")]) == 0
    assert set(read_exr(tmp_path / "a.exr")) == {"index"}
    assert "accel none" in capsys.readouterr().out
    assert cli.main(["render", str(path), "-o", str(tmp_path / "b.exr"), "--accel", "bvh"]) == 0
    assert "accel bvh" in capsys.readouterr().out


def test_validate(scene_file, capsys):
    _, _, path = scene_file
    assert cli.main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{path}: valid: 11 objects") and "camera 48x36" in out


def test_console_script_and_module_agree(scene_file, tmp_path):
    script = Path(sys.executable).with_name("rtcore")
    if not script.exists():
        pytest.skip("the rtcore console script is not installed in this environment")
    _, _, path = scene_file
    done = subprocess.run([str(script), "validate", str(path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout == run(["validate", path]).stdout


# -- errors -----------------------------------------------------------------------------


@pytest.mark.parametrize("args, status, expected", [
    (["render", "{scene}", "-o", "{tmp}/o.exr", "--bogus"], 2, "unrecognized arguments: --bogus"),
    (["render", "{scene}", "-o", "{tmp}/o.exr", "--width", "-5"], 2, "argument --width: expected 1 to 65536 pixels"),
    (["render", "{scene}", "-o", "{tmp}/o.exr", "--accel", "kdtree"], 2, "argument --accel: invalid choice: 'kdtree'"),
    (["render", "{scene}", "-o", "{tmp}/o.exr", "--passes", "beauty"], 2, "unknown pass 'beauty'"),
    (["render", "{scene}"], 2, "the following arguments are required: -o/--output"),
    ([], 2, "the following arguments are required: COMMAND"),
    (["frobnicate"], 2, "argument COMMAND: invalid choice: 'frobnicate'"),
    (["render", "{scene}", "-o", "{tmp}/o.jpg"], 1, "o.jpg: unsupported output format '.jpg'"),
    (["render", "{scene}", "-o", "{tmp}/missing/o.exr"], 1, "missing/o.exr: directory"),
    (["render", "{tmp}/nothing.json", "-o", "{tmp}/o.exr"], 1, "nothing.json: cannot read: No such file"),
    (["render", "{nocam}", "-o", "{tmp}/o.exr"], 1, "nocam.json: camera: the scene file has no camera"),
    (["render", "{scene}", "-o", "{tmp}/o.png", "--passes", "depth"], 1, "a PNG shows the combined pass"),
])
def test_expected_failures_are_one_line(args, status, expected, scene_file, tmp_path, capsys):
    nocam = tmp_path / "nocam.json"
    scenefile.save(Scene(), nocam)
    args = [a.format(scene=scene_file[2], tmp=tmp_path, nocam=nocam) for a in args]
    if status == 2:
        with pytest.raises(SystemExit) as info:
            cli.main(args)
        assert info.value.code == 2
    else:
        assert cli.main(args) == status
    captured = capsys.readouterr()
    assert expected in one_error_line(captured.err)
    assert not (tmp_path / "o.exr").exists() and not (tmp_path / "o.png").exists()


def test_usage_error_through_a_process(scene_file, tmp_path):
    done = run(["render", scene_file[2], "-o", tmp_path / "o.exr", "--frobnicate", "3"])
    assert done.returncode == 2
    assert "unrecognized arguments: --frobnicate 3" in one_error_line(done.stderr)


def test_internal_error_is_one_line_unless_debug(monkeypatch, capsys, scene_file, tmp_path):
    def broken(args):
        raise RuntimeError("something\nwent wrong")

    monkeypatch.setitem(cli.COMMANDS, "render", broken)
    argv = ["render", str(scene_file[2]), "-o", str(tmp_path / "o.exr")]
    assert cli.main(argv) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "internal error: RuntimeError: something went wrong (run with --debug" in line
    with pytest.raises(RuntimeError):
        cli.main(["--debug"] + argv)
    with pytest.raises(RuntimeError):
        cli.main(argv + ["--debug"])


def test_output_error_is_one_line(monkeypatch, capsys, scene_file, tmp_path):
    from rtcore.io import images

    def full(*args):
        raise OSError(28, "No space left on device", str(tmp_path / "o.exr"))

    monkeypatch.setattr(images, "_write_oiio", full)
    assert cli.main(["render", str(scene_file[2]), "-o", str(tmp_path / "o.exr"), "-q"]) == 1
    assert one_error_line(capsys.readouterr().err).endswith("o.exr: No space left on device")
    assert list(tmp_path.iterdir()) == []


# -- plug-ins ---------------------------------------------------------------------------


class FakeEntry:
    """An entry point whose load() returns ``target`` (or raises it)."""

    def __init__(self, name, target, value="fake_plugin:main"):
        self.name, self.target, self.value = name, target, value

    def load(self):
        if isinstance(self.target, BaseException):
            raise self.target
        return self.target


@pytest.fixture
def fake_plugins(monkeypatch):
    """``export``, ``compare`` and the ``.blend`` renderer as one fake plug-in recording its calls."""
    calls = []

    def command(argv, cancel):
        calls.append((argv, cancel))
        return 7

    groups = {cli.COMMANDS_GROUP: {n: FakeEntry(n, command) for n in ("export", "compare")},
              cli.RENDERERS_GROUP: {"blend": FakeEntry("blend", command)}}
    monkeypatch.setattr(cli, "plugins", lambda group: groups.get(group, {}))
    return calls, groups


def test_plugin_commands_get_the_arguments_and_the_cancel_event(fake_plugins):
    import threading

    calls, _ = fake_plugins
    assert cli.main(["export", "in.blend", "-o", "x.json", "--whatever"]) == 7
    assert cli.main(["--debug", "compare", "a", "b"]) == 7
    assert cli.main(["render", "--width", "10", "scene.BLEND", "-o", "out.exr"]) == 7
    assert [argv for argv, _ in calls] == [["export", "in.blend", "-o", "x.json", "--whatever"],
                                          ["compare", "a", "b", "--debug"],
                                          ["render", "--width", "10", "scene.BLEND", "-o", "out.exr"]]
    assert all(isinstance(cancel, threading.Event) and not cancel.is_set() for _, cancel in calls)


def test_blend_output_name_is_not_a_blend_input(fake_plugins, tmp_path, capsys):
    calls, _ = fake_plugins
    assert cli.main(["render", str(tmp_path / "none.json"), "-o", "x.blend"]) == 1
    assert calls == []
    assert "x.blend: refusing to write a .blend file" in capsys.readouterr().err


def test_plugin_that_cannot_import_is_one_line(fake_plugins, capsys):
    _, groups = fake_plugins
    missing = ImportError("No module named 'bpy'", name="bpy")
    groups[cli.COMMANDS_GROUP]["compare"] = FakeEntry("compare", missing)
    groups[cli.RENDERERS_GROUP]["blend"] = FakeEntry("blend", missing)
    assert cli.main(["compare", "x.blend"]) == 1
    assert one_error_line(capsys.readouterr().err) == "rtcore: error: 'rtcore compare' needs bpy: pip install bpy"
    assert cli.main(["render", "x.blend", "-o", "y.exr"]) == 1
    assert "rendering .blend files needs bpy: pip install bpy" in one_error_line(capsys.readouterr().err)


def test_plugin_errors_are_one_line_and_bugs_say_internal(fake_plugins, capsys):
    _, groups = fake_plugins

    def failing(error):
        def command(argv, cancel):
            raise error
        return command

    groups[cli.COMMANDS_GROUP]["export"] = FakeEntry("export", failing(cli.CommandError("x.blend: no camera")))
    assert cli.main(["export", "x.blend"]) == 1
    assert one_error_line(capsys.readouterr().err) == "rtcore: error: x.blend: no camera"
    groups[cli.COMMANDS_GROUP]["export"] = FakeEntry("export", failing(TypeError("a bug")))
    assert cli.main(["export", "x.blend"]) == 1
    assert "internal error: TypeError: a bug" in one_error_line(capsys.readouterr().err)


def test_installed_plugins_resolve():
    """pyproject.toml's entry points: the add-on's headless commands and the benchmark."""
    from bench.run import command

    commands = cli.plugins(cli.COMMANDS_GROUP)
    assert {"export", "compare", "bench"} <= set(commands)
    assert commands["bench"].load() is command
    assert cli.plugins(cli.RENDERERS_GROUP)["blend"].value == commands["compare"].value


def test_the_core_knows_no_plugin():
    """rtcore/ names neither the add-on nor the benchmark, and edits no sys.path."""
    for path in (ROOT / "rtcore").rglob("*.py"):
        text = path.read_text()
        for word in ("addon", "rtcore_blender", "bench/", "bench.run", "sys.path"):
            assert word not in text, f"{path.relative_to(ROOT)} mentions {word!r}"


def test_bench_through_the_console_script():
    script = Path(sys.executable).with_name("rtcore")
    if not script.exists():
        pytest.skip("the rtcore console script is not installed in this environment")
    done = subprocess.run([str(script), "bench", "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "usage: rtcore bench" in done.stdout, done.stderr


# -- signals ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def slow_scene(tmp_path_factory):
    """A render of several seconds: 200 spheres without acceleration."""
    rng = np.random.default_rng(1)
    scene = Scene()
    for k in range(200):
        scene.add(Sphere(rng.uniform(-3, 3, 3), 0.3), index=k + 1)
    camera = Camera.look_at(eye=(0, -12, 0), target=(0, 0, 0), width=400, height=300)
    path = tmp_path_factory.mktemp("slow") / "slow.json"
    scenefile.save(scene, path, camera, options={"accel": "none"})
    return path


def _readable(fd: int, seconds: float) -> bool:
    import select

    return bool(select.select([fd], [], [], seconds)[0])


def _read_all(fd: int) -> bytes:
    """What is left on a pty's master side once its writer has exited (the test keeps the slave
    side open, so nothing is lost to EIO; a pty passes data on asynchronously: wait until it is quiet)."""
    data = b""
    while _readable(fd, 1.0):
        data += os.read(fd, 65536)
    return data


def terminal_lines(data: bytes) -> list[str]:
    """The lines a terminal keeps of ``data``: without the progress bar that redraws itself
    (``rtcore:  25%|##   | 3/12 [00:01<00:03, 2.9tile/s]``)."""
    import re

    text = re.sub(r"\x1b\[[0-9;]*[A-Za-z]", "", data.decode(errors="replace"))
    text = re.sub(r"rtcore:\s*\d+%\|.*?\]", "", text)
    parts = [part.strip() for part in text.replace("\r", "\n").splitlines()]
    return [part for part in parts if part]


def start_rendering(args, group=False):
    """Start ``rtcore render ARGS`` with stderr on a terminal, and return once it says it is
    rendering: its progress bar appears (never a fixed wait). ``(process, pty master, bar text)``."""
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # (a bar needs columns)
    proc = subprocess.Popen(PY + [str(a) for a in args], stdout=subprocess.PIPE, stderr=slave, text=True,
                            cwd=ROOT, start_new_session=group)
    seen, deadline = b"", time.monotonic() + 120
    while b"%|" not in seen and time.monotonic() < deadline and proc.poll() is None:
        if _readable(master, 0.1):
            seen += os.read(master, 65536)
    assert b"%|" in seen, f"no progress bar: {seen!r} {proc.poll()}"
    return proc, (master, slave), seen


def _interrupt(path, out, signum, extra=(), group=False):
    """Start a render, wait until it renders, signal it (or, as Ctrl-C does, its whole process group)."""
    proc, (master, slave), seen = start_rendering(["render", path, "-o", out, *extra], group=group)
    assert proc.poll() is None, "the render finished before the signal: make it slower"
    sent = time.perf_counter()
    if group:
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    stdout, _ = proc.communicate(timeout=30)
    elapsed = time.perf_counter() - sent
    stderr = "\n".join(terminal_lines(seen + _read_all(master)))
    os.close(master)
    os.close(slave)
    return proc.returncode, elapsed, stdout, stderr


@pytest.mark.parametrize("extra, group", [((), False), (("--workers", "2", "--tile-size", "32"), False),
                                          (("--workers", "2", "--tile-size", "32"), True)],
                         ids=["1 worker", "2 workers", "2 workers, Ctrl-C to the group"])
def test_sigint_stops_at_once(slow_scene, tmp_path, extra, group):
    """Workers ignore SIGINT (the parent stops them): one message, no traceback."""
    out = tmp_path / "out.exr"
    status, elapsed, stdout, stderr = _interrupt(slow_scene, out, signal.SIGINT, extra, group=group)
    assert status == 130, stderr
    assert elapsed < STOP_SECONDS, f"took {elapsed:.2f} s to stop"
    assert stderr.strip().splitlines() == ["rtcore: interrupted"], stderr
    assert list(tmp_path.iterdir()) == []                # no output, no temporary file


def test_sigint_keeps_the_previous_output(slow_scene, tmp_path):
    out = tmp_path / "out.png"
    out.write_bytes(b"the previous render")
    status, _, _, stderr = _interrupt(slow_scene, out, signal.SIGINT)
    assert status == 130, stderr
    assert out.read_bytes() == b"the previous render"
    assert [p.name for p in tmp_path.iterdir()] == ["out.png"]


def test_sigterm_cleans_up(slow_scene, tmp_path):
    out = tmp_path / "out.exr"
    status, elapsed, _, stderr = _interrupt(slow_scene, out, signal.SIGTERM)
    assert status == 143 and "rtcore: terminated" in stderr
    assert elapsed < STOP_SECONDS
    assert list(tmp_path.iterdir()) == []


# -- Ctrl-C at any moment, workers that end with their parent ---------------------------------

#: Seconds after the start at which the signal comes: Python's start-up (0-0.05 s here, 0.1 s at a
#: load of 50), rtcore's imports (to about 0.5 s), the scene's load, the render.
MOMENTS = (0.0, 0.02, 0.05, 0.1, 0.2, 0.35, 0.6, 1.0, 1.6, 2.5)


def _command(form: str) -> list[str]:
    if form == "python -m":
        return PY
    script = Path(sys.executable).with_name("rtcore")
    if not script.exists():
        pytest.skip("the rtcore console script is not installed in this environment")
    return [str(script)]


def before_rtcore(status: int, stderr: str) -> bool:
    """Whether the signal came in Python's own start-up, before rtcore's first instruction: the
    default SIGINT (death by the signal, silent), or Python's KeyboardInterrupt with no frame of
    rtcore's (in ``site`` and its ``.pth`` files, e.g. an editable install's finder: status 1; or
    while the import system looks for the package: death by SIGINT)."""
    if status == -signal.SIGINT and stderr == "":
        return True
    return status in (1, -signal.SIGINT) and stderr.rstrip().endswith("KeyboardInterrupt") and \
        all(frame in BEFORE_THE_HANDLER for frame in re.findall(r'File "([^"]*/rtcore/[^"]*)", line (\d+)', stderr))


def _lines_of(module: str, *texts: str) -> set:
    """``(path, line number)`` of the lines of rtcore's ``module`` that start with ``texts``."""
    path = ROOT / "rtcore" / module
    lines = path.read_text(encoding="utf-8").splitlines()
    return {(str(path), str(k)) for k, line in enumerate(lines, start=1) if line.startswith(texts)}


#: The frames of rtcore that run before its first handler can exist: the package's import of
#: ``entry`` and ``entry``'s imports of the standard library (on a fresh clone they compile first)
BEFORE_THE_HANDLER = _lines_of("__init__.py", "from . import entry") | _lines_of("entry.py", "import ")


@pytest.mark.parametrize("form", ["console script", "python -m"])
def test_ctrl_c_at_any_moment_is_one_line_and_keeps_the_output(slow_scene, tmp_path, form):
    """(SIGINT as a terminal gives it to its children, even in a run started with it ignored: tests/conftest.py)"""
    command = _command(form)
    out = tmp_path / "out.png"
    outcomes = []
    for moment in MOMENTS:
        out.write_bytes(b"the previous render")
        proc = subprocess.Popen(command + ["render", str(slow_scene), "-o", str(out), "--camera-rays", "traverse"],
                                stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, cwd=ROOT)
        time.sleep(moment)  # a moment to sample, not a wait for readiness
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
        assert proc.returncode != 0, f"at {moment} s the render finished first: make it slower"
        clean = proc.returncode == 130 and stderr == "rtcore: interrupted\n" and stdout == ""
        assert clean or before_rtcore(proc.returncode, stderr), f"at {moment} s: {proc.returncode} {stderr}"
        assert out.read_bytes() == b"the previous render", moment
        assert [p.name for p in tmp_path.iterdir()] == ["out.png"], moment
        outcomes.append("130" if clean else "python start-up")
    # Python's own start-up is over within 1 s even on a machine 3x slower and busy
    assert outcomes[MOMENTS.index(1.0):] == ["130"] * 3, outcomes


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc and PR_SET_PDEATHSIG")
@pytest.mark.parametrize("signum, status", [(signal.SIGHUP, 129), (signal.SIGKILL, -signal.SIGKILL)],
                         ids=["SIGHUP", "SIGKILL"])
def test_forked_workers_end_with_their_parent(slow_scene, tmp_path, signum, status):
    """A closed terminal (SIGHUP) or any death of the parent ends its render workers."""
    # (traversed camera rays: an item-buffer frame of nothing but camera rays makes its tiles in this process)
    proc, (master, slave), _ = start_rendering(["render", slow_scene, "-o", tmp_path / "o.exr", "--workers", "2",
                                                "--tile-size", "32", "--camera-rays", "traverse"])
    deadline = time.monotonic() + 60
    while len(_children(proc.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    workers = _children(proc.pid)
    assert len(workers) >= 2, workers  # (and multiprocessing's resource tracker, if it runs)
    proc.send_signal(signum)
    assert proc.wait(timeout=30) == status
    deadline = time.monotonic() + STOP_SECONDS
    while any(map(_running, workers)) and time.monotonic() < deadline:
        time.sleep(0.02)
    os.close(master)
    os.close(slave)
    assert not any(map(_running, workers)), f"workers {workers} outlived their parent"
    assert list(tmp_path.iterdir()) == [] or signum == signal.SIGKILL


def test_the_entry_point_is_a_thin_shim():
    """Importing the console script's target imports neither NumPy nor the renderer: the command's
    signals are handled before the heavy imports."""
    code = "import sys, rtcore.cli; print(sorted(m for m in sys.modules if m.split('.')[0] in ('numpy', 'rtcore')))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "['rtcore', 'rtcore.cli', 'rtcore.commandline', 'rtcore.entry']"


def test_an_output_error_names_the_output_not_the_hidden_temporary_file(monkeypatch, capsys, scene_file, tmp_path):
    from rtcore.io import images

    def full(oiio, tmp, *args):  # what a writer raises: the name it was given (the temporary file)
        raise OSError(28, "No space left on device", str(tmp))

    monkeypatch.setattr(images, "_write_oiio", full)
    assert cli.main(["render", str(scene_file[2]), "-o", str(tmp_path / "o.exr"), "-q"]) == 1
    line = one_error_line(capsys.readouterr().err)
    assert line == f"rtcore: error: {tmp_path / 'o.exr'}: No space left on device", line
    assert list(tmp_path.iterdir()) == []


def test_a_rerender_keeps_the_files_permissions(scene_file, tmp_path):
    """A private (0600) output stays private; a hard link to it keeps the previous image (the
    new file is a new inode: atomic replacement, never a rewrite in place)."""
    out, link = tmp_path / "o.png", tmp_path / "link.png"
    out.write_bytes(b"previous")
    os.chmod(out, 0o600)
    os.link(out, link)
    assert cli.main(["render", str(scene_file[2]), "-o", str(out), "-q"]) == 0
    assert out.stat().st_mode & 0o777 == 0o600
    assert link.read_bytes() == b"previous" and out.read_bytes() != b"previous"


# -- messages that misled (issue 22) -----------------------------------------------------------


def test_a_long_name_is_shortened_in_the_error_line(tmp_path):
    from rtcore.commandline import error_message

    name = "n" * 1000
    line = error_message(ValueError(f"no object named {name!r} (cameras: Camera)"))
    assert len(line) < 250 and "(1002 characters)" in line and line.endswith("(cameras: Camera)")
    done = run(["render", tmp_path / f"{name}.json", "-o", tmp_path / "o.exr"])
    assert done.returncode == 1 and len(one_error_line(done.stderr)) < 400, done.stderr


def test_a_blends_negative_workers_is_refused_as_the_core_does(tmp_path):
    import importlib.util

    if importlib.util.find_spec("bpy") is None:
        pytest.skip("the .blend commands need bpy")
    for scene in ("x.blend", "x.json"):
        done = run(["render", tmp_path / scene, "-o", tmp_path / "o.exr", "--workers", "-3"])
        assert done.returncode == 2, (scene, done.stderr)
        assert "argument --workers: expected an integer >= 0, got '-3'" in one_error_line(done.stderr)


def test_bench_json_in_a_missing_folder_fails_before_the_benchmark():
    start = time.monotonic()
    done = run(["bench", "--quick", "--json", "/nonexistent/x.json"])
    assert done.returncode == 1
    assert one_error_line(done.stderr) == "rtcore: error: /nonexistent/x.json: directory /nonexistent does not exist"
    assert done.stdout == ""  # nothing was measured
    assert time.monotonic() - start < 60  # (the quick benchmark itself takes minutes)


def test_png_output_says_which_passes_it_does_not_write(scene_file, tmp_path, capsys):
    out = tmp_path / "o.png"
    assert cli.main(["render", str(scene_file[2]), "-o", str(out), "--passes", "combined,depth,index", "-q"]) == 0
    assert capsys.readouterr().err == (f"rtcore: note: {out} holds combined only; the passes depth, index are not "
                                       "written (an .exr holds them all)\n")
    assert out.is_file()
    assert cli.main(["render", str(scene_file[2]), "-o", str(tmp_path / "o.exr"), "--passes", "combined,depth",
                     "-q"]) == 0
    assert capsys.readouterr().err == ""
