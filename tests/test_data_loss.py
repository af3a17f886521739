"""Issue 22, data loss: a full disk never installs a short file nor reports
success, ``--resume`` keeps only frames that read back whole, and no command
writes over its input or any .blend."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from rtcore import Camera, Scene, Sphere, cli, scenefile
from rtcore.io import atomic, images
from rtcore.io.atomic import ShortWriteError

ROOT = Path(__file__).resolve().parents[1]


def noise(h=32, w=48, seed=1):
    """(h, w, 4) float32 linear RGBA that compresses badly (a PNG as large as its pixels)."""
    return np.random.default_rng(seed).random((h, w, 4)).astype(np.float32)


def truncating(original):
    """A fault-injected image writer: writes, then loses the second half of the file (a full disk
    that libpng does not notice)."""
    def write(oiio, tmp, spec, pixels, path):
        original(oiio, tmp, spec, pixels, path)
        os.truncate(tmp, tmp.stat().st_size // 2)
    return write


# -- every writer verifies before the rename ---------------------------------------------


@pytest.mark.parametrize("name", ["out.png", "out.exr"])
def test_a_short_image_is_never_installed(tmp_path, monkeypatch, name):
    target = tmp_path / name
    images.write_passes(target, {"combined": noise(seed=1)})
    before = target.read_bytes()
    monkeypatch.setattr(images, "_write_oiio", truncating(images._write_oiio))
    with pytest.raises(ShortWriteError, match=str(target)):
        images.write_passes(target, {"combined": noise(seed=2)})
    assert target.read_bytes() == before
    assert os.listdir(tmp_path) == [name]  # no temporary file left either


def test_a_heatmap_and_a_display_png_are_verified(tmp_path, monkeypatch):
    monkeypatch.setattr(images, "_write_oiio", truncating(images._write_oiio))
    with pytest.raises(ShortWriteError):
        images.write_heatmap(tmp_path / "h.png", np.arange(64.0).reshape(8, 8))
    with pytest.raises(ShortWriteError):
        images.write_uint8(tmp_path / "d.png", np.zeros((8, 8, 3), np.uint8))
    assert not list(tmp_path.iterdir())


def test_the_render_command_does_not_say_wrote_for_a_short_file(tmp_path, monkeypatch, capsys):
    scene = Scene()
    scene.add(Sphere((0, 0, 0), 1), name="ball", index=1)
    path = scenefile.save(scene, tmp_path / "s.json", Camera.look_at(eye=(0, -5, 0), target=(0, 0, 0),
                                                                    width=16, height=12))
    out = tmp_path / "out.png"
    assert cli.main(["render", str(path), "-o", str(out), "-q"]) == 0
    before = out.read_bytes()
    monkeypatch.setattr(images, "_write_oiio", truncating(images._write_oiio))
    assert cli.main(["render", str(path), "-o", str(out)]) == 1
    captured = capsys.readouterr()
    assert "wrote" not in captured.out
    assert captured.err.count("\n") == 1 and "truncated" in captured.err and str(out) in captured.err
    assert out.read_bytes() == before


def test_atomic_open_refuses_bytes_that_did_not_reach_the_disk(tmp_path, monkeypatch):
    target = tmp_path / "s.json"
    target.write_text("old")
    real_fsync = os.fsync

    def losing_fsync(fd):  # a file system that drops the tail of a write
        try:
            os.ftruncate(fd, 3)
        except OSError:
            pass  # a read-only descriptor (the directory, the re-check)
        real_fsync(fd)

    monkeypatch.setattr(atomic.os, "fsync", losing_fsync)
    with pytest.raises(ShortWriteError, match="only 3 of 1000 bytes"):
        with atomic.atomic_open(target, "w", encoding="utf-8") as f:
            f.write("x" * 1000)
    assert target.read_text() == "old"


def test_scene_arrays_are_read_back_before_the_json_names_them(tmp_path, monkeypatch):
    from .test_scenefile import every_kind_scene

    scene, camera = every_kind_scene()
    path = scenefile.save(scene, tmp_path / "s.json", camera)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    real_savez = np.savez

    def damaging_savez(f, **arrays):  # the archive's data damaged on its way to the disk
        real_savez(f, **arrays)
        f.seek(100)
        f.write(b"\0" * 64)
        f.seek(0, os.SEEK_END)

    monkeypatch.setattr(np, "savez", damaging_savez)
    with pytest.raises(ShortWriteError):
        scenefile.save(scene, path, camera)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


# -- a real full disk: a small tmpfs in a private mount namespace ---------------------------

FULL_DISK = textwrap.dedent("""
    import os, subprocess, sys
    import numpy as np
    from rtcore.io import images
    disk = sys.argv[1]
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "none", disk], check=True)
    target = os.path.join(disk, "out.png")
    small = np.zeros((8, 8, 3), np.float32)
    images.write_png(target, small)
    before = open(target, "rb").read()
    with open(os.path.join(disk, "filler"), "wb") as f:   # fill the disk, leaving ~40 KB
        try:
            f.write(b"x" * (216 * 1024))
        except OSError:
            pass
    big = np.random.default_rng(0).random((256, 256, 3)).astype(np.float32)   # ~200 KB as a PNG
    try:
        images.write_png(target, big)
        print("WROTE", os.path.getsize(target))
    except OSError as exc:
        print("REFUSED", " ".join(str(exc).split()))
    print("KEPT" if open(target, "rb").read() == before else "REPLACED")
    print("FILES", sorted(os.listdir(disk)))
""")


def _can_mount_tmpfs() -> bool:
    if shutil.which("unshare") is None or shutil.which("mount") is None:
        return False
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=64k none /tmp"],
                           capture_output=True, timeout=30)
    return probe.returncode == 0


@pytest.mark.skipif(sys.platform != "linux" or not _can_mount_tmpfs(), reason="needs unshare -rm and tmpfs")
def test_png_on_a_full_tmpfs_keeps_the_previous_image(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    done = subprocess.run(["unshare", "-rm", sys.executable, "-c", FULL_DISK, str(disk)], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("REFUSED") and "out.png" in lines[0], done.stdout
    assert ".tmp" not in lines[0]  # the message names the output, not the hidden temporary file
    assert lines[1] == "KEPT", done.stdout
    assert lines[2] == "FILES ['filler', 'out.png']", done.stdout


# -- --resume keeps only frames that read back whole ------------------------------------------


def test_is_whole_image(tmp_path):
    whole = images.write_png(tmp_path / "a.png", noise())
    exr = images.write_exr(tmp_path / "a.exr", {"combined": noise(), "depth": noise()[..., 0]})
    assert images.is_whole_image(whole) and images.is_whole_image(exr)
    for path in (whole, exr):
        short = tmp_path / f"short{path.suffix}"
        short.write_bytes(path.read_bytes()[: path.stat().st_size * 2 // 3])
        assert not images.is_whole_image(short)
    (tmp_path / "empty.exr").write_bytes(b"")
    assert not images.is_whole_image(tmp_path / "empty.exr")
    assert not images.is_whole_image(tmp_path / "missing.png")


def test_resume_renders_again_the_frames_that_are_short(tmp_path, capsys):
    scene = Scene()
    scene.add(Sphere((0, 0, 0), 1), name="ball", index=1)
    camera = Camera.look_at(eye=(0, -5, 0), target=(0, 0, 0), width=16, height=12)
    for k in (1, 2, 3):
        scenefile.save(scene, tmp_path / f"s_{k:04d}.json", camera)
    out = tmp_path / "out"
    out.mkdir()
    args = ["render", str(tmp_path / "s_####.json"), "-o", str(out / "f_####.png"), "--frames", "1-3"]
    assert cli.main(args + ["-q"]) == 0
    good = (out / "f_0002.png").read_bytes()
    (out / "f_0001.png").write_bytes(b"")                    # what a full disk left before
    (out / "f_0002.png").write_bytes(good[: len(good) // 2])  # a short frame
    kept = (out / "f_0003.png").stat().st_mtime_ns
    capsys.readouterr()
    assert cli.main(args + ["--resume"]) == 0
    assert "2 file(s) written, 1 already written (resumed)" in capsys.readouterr().out
    assert (out / "f_0002.png").read_bytes() == good
    assert images.is_whole_image(out / "f_0001.png")
    assert (out / "f_0003.png").stat().st_mtime_ns == kept


# -- the input is never an output ---------------------------------------------------------


def _scene(tmp_path):
    scene = Scene()
    scene.add(Sphere((0, 0, 0), 1), name="ball", index=1)
    return scenefile.save(scene, tmp_path / "s.json", Camera.look_at(eye=(0, -5, 0), target=(0, 0, 0),
                                                                    width=8, height=6))


@pytest.mark.parametrize("output", ["x.blend", "x.blend1", "X.BLEND"])
def test_no_command_writes_a_blend(tmp_path, capsys, output):
    from rtcore.commandline import CommandError, check_output

    with pytest.raises(CommandError, match="refusing to write a .blend"):
        check_output(tmp_path / output, suffixes=())
    path = _scene(tmp_path)
    assert cli.main(["explain", str(path), "--pixel", "1", "1", "--plot", str(tmp_path / output)]) in (1, 2)
    assert not (tmp_path / output).exists()


def test_an_output_that_is_the_input_is_refused_also_through_links(tmp_path):
    from rtcore.commandline import CommandError, check_output

    source = tmp_path / "scene.json"
    source.write_text("{}")
    (tmp_path / "link.json").symlink_to(source)
    os.link(source, tmp_path / "hard.json")
    for output in (source, tmp_path / "link.json", tmp_path / "hard.json", tmp_path / "." / "scene.json"):
        with pytest.raises(CommandError, match="the output is the input"):
            check_output(output, suffixes=(), inputs=(source,))
    assert check_output(tmp_path / "other.json", suffixes=(), inputs=(source,)) == tmp_path / "other.json"
    assert source.read_text() == "{}"


def _blend(tmp_path) -> Path:
    pytest.importorskip("bpy")
    blend = tmp_path / "cube.blend"
    shutil.copy(sorted((ROOT / "blend").glob("*.blend"))[0], blend)
    return blend


@pytest.mark.parametrize("how", ["same", "symlink", "hardlink"])
def test_export_never_overwrites_the_blend(tmp_path, capsys, how):
    blend = _blend(tmp_path)
    before = blend.read_bytes()
    output = {"same": blend, "symlink": tmp_path / "link.json", "hardlink": tmp_path / "hard.json"}[how]
    if how == "symlink":
        output.symlink_to(blend)
    elif how == "hardlink":
        os.link(blend, output)
    assert cli.main(["export", str(blend), "-o", str(output)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ("the output is the input" in err or "refusing to write a .blend" in err), err
    assert blend.read_bytes() == before


def test_render_of_a_blend_never_overwrites_it(tmp_path, capsys):
    blend = _blend(tmp_path)
    before = blend.read_bytes()
    link = tmp_path / "link.png"
    link.symlink_to(blend)
    assert cli.main(["render", str(blend), "-o", str(link)]) == 1
    assert "the output is the input" in capsys.readouterr().err
    assert blend.read_bytes() == before
