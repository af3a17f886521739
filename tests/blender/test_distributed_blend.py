"""A .blend animation on Dask distributed (issue 14, must-show 1 for .blend files).

The reference is the serial headless render, ``rtcore render X.blend --frames
1-8`` (Blender in its child process, rtcore here); the distributed run ships the
.blend's bytes to the workers, which open a private copy and export each frame
through the add-on. Images must be pixel-identical, pass by pass.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bpy")
pytest.importorskip("distributed")

from rtcore import distributed as rd  # noqa: E402
from rtcore.io.images import read_exr  # noqa: E402

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
RUN_SECONDS = 300

#: An 8-frame animation: a cube moving and turning over a floor, a sphere rising; 160x120, Cycles set.
BUILD = r"""
import math, sys
import bpy
bpy.ops.wm.read_homefile(use_empty=True)
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 160, 120, 100
scene.frame_start, scene.frame_end = 1, 8
camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
camera.location, camera.rotation_euler = (0, -9, 3), (math.radians(75), 0, 0)
scene.collection.objects.link(camera)
scene.camera = camera
bpy.ops.mesh.primitive_cube_add(location=(-2, 0, 0.5), size=1.0)
cube = bpy.context.active_object
cube.pass_index = 1
bpy.ops.mesh.primitive_uv_sphere_add(location=(2, 1, 0.5), radius=0.6)
ball = bpy.context.active_object
ball.pass_index = 2
for frame in range(1, 9):
    cube.location.x, cube.rotation_euler.z = -2 + 0.5 * frame, 0.3 * frame
    ball.location.z = 0.5 + 0.2 * frame
    cube.keyframe_insert("location", frame=frame)
    cube.keyframe_insert("rotation_euler", frame=frame)
    ball.keyframe_insert("location", frame=frame)
bpy.ops.mesh.primitive_plane_add(location=(0, 0, 0), size=10)
bpy.context.active_object.pass_index = 3
scene.frame_set(1)
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1], copy=True)
"""


def rtcore(*args, timeout=RUN_SECONDS):
    return subprocess.run([sys.executable, "-m", "rtcore", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def animation(tmp_path_factory):
    """``(the .blend, folder of its serial frames f_0001.exr ... f_0008.exr)``."""
    folder = tmp_path_factory.mktemp("blend_animation")
    blend = folder / "anim.blend"
    subprocess.run([sys.executable, "-c", BUILD, str(blend)], check=True, capture_output=True, timeout=RUN_SECONDS)
    reference = folder / "serial"
    reference.mkdir()
    done = rtcore("render", blend, "-o", reference / "f_####.exr", "--frames", "1-8", "-q")
    assert done.returncode == 0, done.stderr
    return blend, reference


def assert_same_exr(path: Path, reference: Path) -> None:
    got, expected = read_exr(path), read_exr(reference)
    assert sorted(got) == sorted(expected)
    for name, image in expected.items():
        assert np.array_equal(got[name], image), f"{path}: pass {name} differs from the serial render"


def test_blend_animation_on_local_cluster_is_identical_to_serial(animation, tmp_path):
    blend, reference = animation
    before = sha256(blend)
    done = rtcore("render", blend, "-o", tmp_path / "f_####.exr", "--frames", "1-8", "--cluster", "local:2")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("rtcore: 8 frames: 8 file(s) written, 0 retries;"), done.stdout
    assert set(os.listdir(tmp_path)) == {f"f_{frame:04d}.exr" for frame in range(1, 9)}
    for frame in range(1, 9):
        assert_same_exr(tmp_path / f"f_{frame:04d}.exr", reference / f"f_{frame:04d}.exr")
    # The frames differ (the animation is exported per frame), and the .blend was never written
    assert not np.array_equal(read_exr(tmp_path / "f_0001.exr")["index"], read_exr(tmp_path / "f_0008.exr")["index"])
    assert sha256(blend) == before


def test_blend_trace_mode_and_samples_reach_the_workers(animation, tmp_path):
    blend, _ = animation
    options = ("--frames", "2-3", "--mode", "trace", "--samples", "4", "--max-depth", "2")
    serial = rtcore("render", blend, "-o", tmp_path / "s_####.exr", *options, "-q")
    done = rtcore("render", blend, "-o", tmp_path / "d_####.exr", *options, "--cluster", "local:2")
    assert serial.returncode == 0 and done.returncode == 0, (serial.stderr, done.stderr)
    for frame in (2, 3):
        assert_same_exr(tmp_path / f"d_{frame:04d}.exr", tmp_path / f"s_{frame:04d}.exr")
    # 4 jittered samples of trace mode are not the cast frame
    cast = rtcore("render", blend, "-o", tmp_path / "c_####.exr", "--frames", "2-2", "-q")
    assert cast.returncode == 0
    assert not np.array_equal(read_exr(tmp_path / "c_0002.exr")["combined"], read_exr(tmp_path / "d_0002.exr")["combined"])


def test_blend_pngs_follow_the_scenes_colour_management(animation, tmp_path):
    """The file's view transform (AgX here, Blender's default) on workers and for a tiles split."""
    from rtcore.io.images import png_pixels, read_png

    blend, reference = animation
    serial = rtcore("render", blend, "-o", tmp_path / "s_####.png", "--frames", "2-3", "-q")
    frames = rtcore("render", blend, "-o", tmp_path / "d_####.png", "--frames", "2-3", "--cluster", "local:2")
    tiles = rtcore("render", blend, "-o", tmp_path / "t_####.png", "--frame", "2", "--split", "tiles", "--cluster",
                   "local:2")
    assert serial.returncode == frames.returncode == tiles.returncode == 0, (frames.stderr, tiles.stderr)
    for frame in (2, 3):
        assert np.array_equal(read_png(tmp_path / f"d_{frame:04d}.png"), read_png(tmp_path / f"s_{frame:04d}.png"))
    assert np.array_equal(read_png(tmp_path / "t_0002.png"), read_png(tmp_path / "s_0002.png"))
    # Not plain sRGB: the view transform changed the picture
    plain = png_pixels(read_exr(reference / "f_0002.exr")["combined"])
    assert not np.array_equal(read_png(tmp_path / "d_0002.png")[..., :3], plain[..., :3])


def test_blend_frames_and_tiles_through_the_api(animation, tmp_path):
    """``render_frames("X.blend", ...)`` finds the add-on's source by its entry
    point; a tiles split of frame 5 equals the serial frame 5."""
    blend, reference = animation
    with rd.connect(cluster="local:2") as client:
        report = rd.render_frames(blend, "2-3", tmp_path / "f_####.exr", client)
        tiles = rd.render_tiles(blend, tmp_path / "tiles5.exr", client, frame=5, block=1)
    assert sorted(p.name for p in report.written) == ["f_0002.exr", "f_0003.exr"]
    assert not report.failed and not tiles.failed and tiles.total == 2
    for frame in (2, 3):
        assert_same_exr(tmp_path / f"f_{frame:04d}.exr", reference / f"f_{frame:04d}.exr")
    assert_same_exr(tmp_path / "tiles5.exr", reference / "f_0005.exr")


#: Run on one worker (by value: this module imports bpy, which a worker must not do on unpickling it):
#: the bpy version it reads becomes 3.6.0.
PRETEND_BPY = """
from importlib import metadata
from rtcore_blender.headless import distributed

class Metadata:
    PackageNotFoundError = metadata.PackageNotFoundError

    @staticmethod
    def version(name):
        return "3.6.0"

distributed.metadata = Metadata
"""


def test_a_worker_with_another_bpy_is_refused(animation, tmp_path):
    blend, _ = animation
    with rd.connect(cluster="local:2") as client:
        other = sorted(client.scheduler_info()["workers"])[0]
        client.run(exec, PRETEND_BPY, {}, workers=[other])
        with pytest.raises(rd.WorkerMismatch) as caught:
            rd.render_frames(blend, "1-2", tmp_path / "f_####.exr", client)
    assert str(caught.value) == (f"worker {other}: bpy 3.6.0 (the client has {metadata.version('bpy')}); "
                                 "every worker needs the client's versions")
    assert os.listdir(tmp_path) == []


# -- issue 22: the same image on a cluster, its report, no copy left behind ----------------------

#: A plane textured from ``//ext/tex.png`` (a file beside the .blend, not packed) and a ball whose
#: texture ``//ext/missing.png`` does not exist (magenta, and a report line), 64x48.
TEXTURED = r"""
import math, os, sys
import bpy
import numpy as np
bpy.ops.wm.read_homefile(use_empty=True)
scene = bpy.context.scene
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 64, 48, 100
camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
camera.location, camera.rotation_euler = (0, -6, 2), (math.radians(72), 0, 0)
scene.collection.objects.link(camera)
scene.camera = camera
blend = sys.argv[-1]
folder = os.path.join(os.path.dirname(blend), "ext")
os.makedirs(folder, exist_ok=True)
image = bpy.data.images.new("tex", 8, 8)
pixels = np.zeros((8, 8, 4), np.float32)
pixels[..., 0] = np.linspace(0, 1, 8)[None, :]
pixels[..., 1] = np.linspace(0, 1, 8)[:, None]
pixels[..., 3] = 1
image.pixels[:] = pixels.ravel()
image.filepath_raw = os.path.join(folder, "tex.png")
image.file_format = "PNG"
image.save()
def textured(name, path):
    material = bpy.data.materials.new(name)
    material.use_nodes = True
    tree = material.node_tree
    node = tree.nodes.new("ShaderNodeTexImage")
    node.image = bpy.data.images.load(path, check_existing=False) if os.path.exists(path) else bpy.data.images.new(name, 4, 4)
    if not os.path.exists(path):
        node.image.source = "FILE"
        node.image.filepath = path
    tree.links.new(node.outputs["Color"], tree.nodes["Principled BSDF"].inputs["Base Color"])
    return material
bpy.ops.mesh.primitive_plane_add(size=4, location=(0, 0, 0), rotation=(math.radians(90), 0, 0))
plane = bpy.context.active_object
plane.data.materials.append(textured("Textured", os.path.join(folder, "tex.png")))
plane.pass_index = 1
bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(1.2, -1, 1.2))
ball = bpy.context.active_object
ball.data.materials.append(textured("Missing", os.path.join(folder, "missing.png")))
ball.pass_index = 2
bpy.ops.file.make_paths_relative()
bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True, relative_remap=True)
"""


def test_cluster_finds_relative_textures_reports_and_leaves_no_copy(tmp_path):
    folder = tmp_path / "project"
    folder.mkdir()
    blend = folder / "textured.blend"
    subprocess.run([sys.executable, "-c", TEXTURED, str(blend)], check=True, capture_output=True, timeout=RUN_SECONDS)
    assert (folder / "ext" / "tex.png").is_file()
    temp = tmp_path / "tmp"
    temp.mkdir()
    env = {**os.environ, "TMPDIR": str(temp)}
    run = lambda *args: subprocess.run([sys.executable, "-m", "rtcore", "render", str(blend), *map(str, args)],  # noqa: E731
                                       cwd=ROOT, capture_output=True, text=True, timeout=RUN_SECONDS, env=env)
    serial = run("-o", tmp_path / "serial.exr", "--passes", "combined,index", "-q")
    cluster = run("-o", tmp_path / "cluster.exr", "--passes", "combined,index", "--frames", "1-1", "--cluster",
                  "local:1")
    assert serial.returncode == 0 and cluster.returncode == 0, (serial.stderr, cluster.stderr)
    # The same image: the texture found beside the original .blend, not magenta
    assert_same_exr(tmp_path / "cluster.exr", tmp_path / "serial.exr")
    image = read_exr(tmp_path / "cluster.exr")
    green = image["combined"][..., 1][image["index"] == 1]
    assert green.size and np.ptp(green) > 0.02, green  # the texture's green ramp (magenta has no green)
    # The export report (the missing texture) reaches the user as in the serial render
    report = [line for line in serial.stderr.splitlines() if line.strip()]
    assert any("image Missing is missing" in line for line in report), serial.stderr
    assert all(line in cluster.stderr.splitlines() for line in report), cluster.stderr
    # No private copy of the .blend left in the temporary folder
    assert not [p.name for p in temp.rglob("rtcore-blend-*")], list(temp.rglob("*"))


#: lib.blend holds a collection Props; main.blend instances it (linked, relative path) and has a camera.
LINKED = r"""
import bpy, sys, os
folder = sys.argv[-1]
bpy.ops.wm.read_homefile(use_empty=True)
coll = bpy.data.collections.new("Props")
bpy.context.scene.collection.children.link(coll)
mesh = bpy.data.meshes.new("m")
mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 0, 1)], [], [(0, 1, 2)])
coll.objects.link(bpy.data.objects.new("Tri", mesh))
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(folder, "lib.blend"))
bpy.ops.wm.read_homefile(use_empty=True)
with bpy.data.libraries.load(os.path.join(folder, "lib.blend"), link=True, relative=True) as (src, dst):
    dst.collections = ["Props"]
empty = bpy.data.objects.new("PropsInstance", None)
empty.instance_type, empty.instance_collection = "COLLECTION", dst.collections[0]
bpy.context.scene.collection.objects.link(empty)
camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
camera.location, camera.rotation_euler = (0.3, -5, 0.3), (1.5708, 0, 0)
bpy.context.scene.collection.objects.link(camera)
bpy.context.scene.camera = camera
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(folder, "main.blend"), relative_remap=True)
"""


def test_a_missing_library_is_named_in_the_report(tmp_path):
    subprocess.run([sys.executable, "-c", LINKED, str(tmp_path)], check=True, capture_output=True, timeout=RUN_SECONDS)
    found = rtcore("render", tmp_path / "main.blend", "-o", tmp_path / "found.exr", "--width", "32")
    assert found.returncode == 0 and "is missing" not in found.stderr, found.stderr
    (tmp_path / "lib.blend").unlink()
    done = rtcore("render", tmp_path / "main.blend", "-o", tmp_path / "o.exr", "--width", "32")
    assert done.returncode == 0, done.stderr
    assert "library //lib.blend: skipped: the file is missing: what the .blend links from it (Props)" in done.stderr


def test_a_directory_or_fifo_given_as_blend_says_what_it_is(tmp_path):
    folder = tmp_path / "shot.blend"
    folder.mkdir()
    fifo = tmp_path / "pipe.blend"
    os.mkfifo(fifo)
    for path, what in ((folder, "is a directory"), (fifo, "is a FIFO")):
        for extra in ((), ("--frames", "1-2", "--cluster", "local:1")):
            done = rtcore("render", path, "-o", tmp_path / "o_####.exr", *extra)
            assert done.returncode == 1, done.stderr
            lines = done.stderr.strip().splitlines()
            assert lines == [f"rtcore: error: {path}: {what}, not a .blend file"], (extra, done.stderr)
