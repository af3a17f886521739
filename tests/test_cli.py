"""The ``rtcore`` command line: renders, one-line errors, delegation, SIGINT."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rtcore import Camera, Scene, Sphere, render, scenefile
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
    expected = render(scene, camera, passes=EXR_PASSES, sphere="geometric")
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
    (["render", "{scene}", "-o", "{tmp}/o.exr", "--width", "-5"], 2, "argument --width: expected a positive integer"),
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


def _interrupt(path, out, signum, extra=(), wait=1.5, group=False):
    """Start a render, signal it (or, as Ctrl-C does, its whole process group)."""
    proc = subprocess.Popen(PY + ["render", str(path), "-o", str(out), *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, start_new_session=group)
    time.sleep(wait)                                  # imported, loaded, rendering
    assert proc.poll() is None, "the render finished before the signal: make it slower"
    sent = time.perf_counter()
    if group:
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=30)
    return proc.returncode, time.perf_counter() - sent, stdout, stderr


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
