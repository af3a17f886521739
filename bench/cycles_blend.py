"""rtcore against Cycles on whole .blend renders: mask + depth, 1280x720, 2 threads each, whole processes.

Usage::

    python bench/cycles_blend.py [--quick] [--runs N] [--scenes NAME ...] [--json FILE]

Each engine is timed as a whole process from its start to its exit (Python and bpy start-up,
opening the .blend, the scene's evaluation, structures, the render and writing a multilayer
EXR included), the two engines alternated run by run, medians and the ratio of the medians:

* **rtcore**: ``python -m rtcore render X.blend -o OUT.exr --passes index,depth --width 1280 --height 720
  --workers 2 -q`` (Blender evaluates and exports in its child process, rtcore traces on 2
  worker processes and writes the EXR);
* **Cycles**: a Python process with bpy (this module's ``--cycles``) that opens the file the way
  rtcore does (scripts not run), sets the referee's recipe (``rtcore compare``: CPU, 1 sample,
  no adaptive sampling, no denoising, seed 0, a 0.01 px box filter) with 2 threads, only the
  Object Index and Z passes, no light bounces (its cheapest render of those passes), and writes
  them to a multilayer EXR.

Both outputs are read back: the fraction of pixels whose object index agrees says that both
rendered the same picture. Scenes (built by this module's ``--build`` in a child process, into a
temporary folder, or from ``blend/``):

* ``demo``: ``blend/demo.blend`` (a few objects);
* ``suzanne-subsurf``: ``blend/suzanne_subsurf.blend``;
* ``mesh-145k``: an icosphere of 81,920 triangles, Suzanne subdivided 3 times (62,976) and a floor;
* ``instances-240``: geometry nodes instance an icosphere of 320 triangles on the 240 points of a
  20x12 grid (issue 13's case), and a floor.

The child processes get every CPU, whatever this process is pinned to (``rtcore bench`` pins
itself to one).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve()

WIDTH, HEIGHT, THREADS = 1280, 720, 2


class BenchError(Exception):
    """A child process of the benchmark failed (one line: what, and the end of its stderr)."""

#: name -> (.blend in the repository, or None: built by ``--build NAME``), what it is
SCENES = {
    "demo": (ROOT / "blend" / "demo.blend", "blend/demo.blend"),
    "suzanne-subsurf": (ROOT / "blend" / "suzanne_subsurf.blend", "blend/suzanne_subsurf.blend"),
    "mesh-145k": (None, "icosphere 81,920 + Suzanne subdivided 3x 62,976 triangles + floor"),
    "instances-240": (None, "geometry nodes: 240 instances of a 320-triangle icosphere + floor"),
}
QUICK_SCENES = ["demo", "instances-240"]
FULL_SCENES = list(SCENES)


# -- in a child process with bpy ----------------------------------------------------------


def _build(name: str, out: str) -> None:
    """Build scene ``name`` and save it to ``out`` (run with bpy, in a child process)."""
    import math

    import bpy
    from mathutils import Vector

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = WIDTH, HEIGHT, 100
    scene.world = bpy.data.worlds.new("World")
    data = bpy.data.cameras.new("Camera")
    camera = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(camera)
    camera.location = (0.0, -7.5, 3.2)
    camera.rotation_euler = (Vector((0.0, 0.0, 0.7)) - camera.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = camera
    bpy.ops.mesh.primitive_plane_add(size=20.0)
    bpy.context.object.name, bpy.context.object.pass_index = "Floor", 1
    if name == "mesh-145k":
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=7, radius=1.0, location=(-1.3, 0.0, 1.05))
        bpy.context.object.name, bpy.context.object.pass_index = "Ico80k", 2
        bpy.ops.mesh.primitive_monkey_add(location=(1.3, 0.0, 1.05), rotation=(0.0, 0.0, math.radians(-20)))
        monkey = bpy.context.object
        monkey.name, monkey.pass_index = "Suzanne63k", 3
        mod = monkey.modifiers.new("Subdivision", "SUBSURF")
        mod.levels = mod.render_levels = 3
    elif name == "instances-240":
        bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, 0.0, 0.3))
        holder = bpy.context.object
        holder.name, holder.pass_index = "Instances240", 2
        tree = bpy.data.node_groups.new("Instances240", "GeometryNodeTree")
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
        nodes, links = tree.nodes, tree.links
        grid = nodes.new("GeometryNodeMeshGrid")
        grid.inputs["Size X"].default_value, grid.inputs["Size Y"].default_value = 9.5, 5.5
        grid.inputs["Vertices X"].default_value, grid.inputs["Vertices Y"].default_value = 20, 12
        points = nodes.new("GeometryNodeMeshToPoints")
        ball = nodes.new("GeometryNodeMeshIcoSphere")
        ball.inputs["Radius"].default_value, ball.inputs["Subdivisions"].default_value = 0.22, 3
        inst = nodes.new("GeometryNodeInstanceOnPoints")
        out_node = nodes.new("NodeGroupOutput")
        links.new(grid.outputs["Mesh"], points.inputs["Mesh"])
        links.new(points.outputs["Points"], inst.inputs["Points"])
        links.new(ball.outputs["Mesh"], inst.inputs["Instance"])
        links.new(inst.outputs["Instances"], out_node.inputs[0])
        holder.modifiers.new("Instances", "NODES").node_group = tree
    else:
        raise SystemExit(f"bench/cycles_blend.py: no scene {name!r} to build")
    bpy.ops.wm.save_as_mainfile(filepath=out)


def _open(path: str) -> None:
    """Open ``path`` as rtcore's headless commands do (scripts not run)."""
    sys.path.insert(0, str(ROOT / "addon"))
    from rtcore_blender.headless.blendfile import open_blend

    open_blend(path)


def _cycles(path: str, out: str, threads: int, width: int, height: int) -> None:
    """Render ``path``'s Object Index and Z passes with Cycles to the EXR ``out`` (with bpy)."""
    import bpy

    _open(path)
    from rtcore_blender.headless.blendfile import set_resolution
    from rtcore_blender.headless.cycles import configure_cycles, render_view_layer

    scene = bpy.context.scene
    set_resolution(width, height)
    layer = render_view_layer(scene)
    configure_cycles(scene, scene.camera, threads, layer)
    layer.use_pass_normal = layer.use_pass_position = False  # mask + depth only
    scene.cycles.max_bounces = 0
    bpy.ops.render.render(write_still=False)
    bpy.data.images["Render Result"].save_render(filepath=out, scene=scene)


def _split(path: str, width: int, height: int, workers: int) -> dict:
    """Where a whole ``rtcore render`` goes, step by step in one process (with bpy): bpy's
    import, opening the file, the export, the structures' build, the render, the EXR."""
    start = time.perf_counter()
    import bpy  # noqa: F401

    steps = {"import_bpy_s": time.perf_counter() - start}
    t0 = time.perf_counter()
    _open(path)
    steps["open_s"] = time.perf_counter() - t0
    from rtcore_blender.headless.blendfile import scene_camera, set_resolution
    from rtcore_blender.headless.bridge import export_rtcore

    from rtcore.io.images import write_exr
    from rtcore.render import render

    set_resolution(width, height)
    scene, camera, _, steps["export_s"] = export_rtcore(scene_camera(None))
    t0 = time.perf_counter()
    scene.prepare()
    steps["build_s"] = time.perf_counter() - t0
    for n in sorted({1, workers}):
        t0 = time.perf_counter()
        images = render(scene, camera, ("index", "depth"), workers=n, start_method="spawn" if n > 1 else None)
        steps[f"render_{n}_workers_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        write_exr(Path(tmp) / "out.exr", images)
    steps["write_exr_s"] = time.perf_counter() - t0
    steps["objects"] = len(scene.objects)
    return steps


def _f12(path: str, width: int, height: int, workers: int) -> dict:
    """Where F12 with engine RTCORE goes, step by step in one Blender (bpy) process: bpy's import,
    the add-on's registration, opening the file, then inside the render operator the export
    (evaluation and mesh reading), rtcore's render (workers, camera rays, tiles into the Render
    Result) and the rest (Blender's own set-up and the result's write)."""
    start = time.perf_counter()
    import bpy

    steps = {"import_bpy_s": time.perf_counter() - start}
    t0 = time.perf_counter()
    sys.path.insert(0, str(ROOT / "addon"))
    import rtcore_blender
    from rtcore_blender import engine, exporter

    rtcore_blender.register()
    steps["register_addon_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    _open(path)
    steps["open_s"] = time.perf_counter() - t0
    scene = bpy.context.scene
    scene.render.engine = "RTCORE"
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = width, height, 100
    scene.rtcore.workers = workers
    layer = bpy.context.view_layer
    layer.use_pass_z, layer.use_pass_object_index, layer.use_pass_normal = True, True, False
    timed = {"export_s": 0.0, "render_s": 0.0}

    def timing(key, function):
        def run(*args, **kwargs):
            t = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                timed[key] += time.perf_counter() - t
        return run

    exporter.export_scene = timing("export_s", exporter.export_scene)
    engine.rtcore.render = timing("render_s", engine.rtcore.render)
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=False)
    total = time.perf_counter() - t0
    steps.update(timed)
    steps["blender_rest_s"] = total - timed["export_s"] - timed["render_s"]
    steps["f12_s"] = total
    steps["whole_s"] = time.perf_counter() - start
    return steps


def _headless(path: str, width: int, height: int, workers: int) -> dict:
    """Where a real ``rtcore render X.blend --passes index,depth`` goes (its two processes), step
    by step, from the command's call (Python's own start-up is not in it): until the Blender child
    starts (the parent's imports and parsing before it), until the exported scene arrives (the
    child's bpy import, open, evaluation, mesh reading, the scene's way back; the parent's imports
    and parsing after the child's start overlap it), rtcore's render, the EXR, the exit."""
    start = time.perf_counter()
    marks = {}
    from rtcore_blender.headless import cli, colour, process

    enter, messages, write, original = (process.BlenderProcess.__enter__, process.BlenderProcess.messages,
                                        colour.write_output, getattr(process, "start_early", None))

    def timed_enter(self):
        marks.setdefault("child_started", time.perf_counter())
        return enter(self)

    def early():
        marks.setdefault("child_started", time.perf_counter())
        original()

    def timed_messages(self):
        for message in messages(self):
            if message[0] == "scene":
                marks["scene_received"] = time.perf_counter()
            yield message

    def timed_write(*args, **kwargs):
        marks["write_began"] = time.perf_counter()
        out = write(*args, **kwargs)
        marks["write_done"] = time.perf_counter()
        return out

    process.BlenderProcess.__enter__, process.BlenderProcess.messages = timed_enter, timed_messages
    colour.write_output = timed_write
    if hasattr(cli, "start_early"):
        cli.start_early = early
    with tempfile.TemporaryDirectory() as tmp:
        cli.main(["render", path, "-o", str(Path(tmp) / "out.exr"), "--passes", "index,depth", "--width", str(width),
                  "--height", str(height), "--workers", str(workers), "-q"], None)
    end = time.perf_counter()
    return {"until_the_child_starts_s": marks["child_started"] - start,
            "until_the_scene_arrives_s": marks["scene_received"] - marks["child_started"],
            "render_s": marks["write_began"] - marks["scene_received"],
            "write_exr_s": marks["write_done"] - marks["write_began"], "exit_s": end - marks["write_done"],
            "total_s": end - start}


def _count(path: str) -> dict:
    """Triangles and object instances the render of ``path`` sees (with bpy)."""
    import bpy

    _open(path)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    triangles = instances = 0
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type != "MESH" or not obj.visible_camera:
            continue
        mesh = obj.data
        mesh.calc_loop_triangles()
        triangles += len(mesh.loop_triangles)
        instances += 1
    return {"triangles": triangles, "objects": instances}


# -- timing, in this process --------------------------------------------------------------


def _every_cpu() -> None:
    """A child's CPU set: every CPU (this process may be pinned to one)."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, range(os.cpu_count() or 1))


def _child(args: list[str], what: str) -> str:
    """Run a helper child process (not timed); its last line of output."""
    done = subprocess.run([sys.executable, str(HERE), *args], capture_output=True, text=True,
                          preexec_fn=_every_cpu)
    if done.returncode != 0:
        raise BenchError(f"{what} failed: {_last_line(done.stderr)}")
    return done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""


def _last_line(text: str) -> str:
    """The last non-empty line of a child's stderr (its error), or a note that it said nothing."""
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1].strip() if lines else "no message"


def child_environment() -> dict:
    """The timed processes' environment: this one's, but for ``PYTHONDONTWRITEBYTECODE``, so that
    the warm-up run leaves the bytecode every later run reads, as an installed package has it (with
    it set, each run compiled rtcore's sources again: ~1 s of CPU on the loaded machine)."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def timed_process(command: list[str]) -> dict:
    """Wall seconds and CPU seconds (user + system of it and its children) of one whole process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, preexec_fn=_every_cpu, env=child_environment())
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise BenchError(f"{' '.join(command)} failed: {_last_line(done.stderr)}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu}


def commands(path: Path, folder: Path, width: int, height: int, threads: int) -> dict[str, list[str]]:
    """The two whole-process commands for ``path``: ``{"rtcore": [...], "cycles": [...]}``."""
    return {
        "rtcore": [sys.executable, "-m", "rtcore", "render", str(path), "-o", str(folder / "rtcore.exr"), "--passes", "index,depth",
                   "--width", str(width), "--height", str(height), "--workers", str(threads), "-q"],
        "cycles": [sys.executable, str(HERE), "--cycles", str(path), str(folder / "cycles.exr"),
                   str(threads), str(width), str(height)],
    }


def agreement(folder: Path) -> dict:
    """How far the two EXRs agree: the fraction of pixels of equal object index, and the
    median relative depth difference where both hit."""
    from rtcore.io.images import read_exr
    from rtcore.passes import PASSES

    ours = read_exr(folder / "rtcore.exr")
    theirs = read_exr(folder / "cycles.exr")
    index = {k: PASSES["index"].from_file(p["index"]) for k, p in (("ours", ours), ("theirs", theirs))}
    depth = {k: PASSES["depth"].from_file(p["depth"]) for k, p in (("ours", ours), ("theirs", theirs))}
    both = np.isfinite(depth["ours"]) & np.isfinite(depth["theirs"])
    rel = np.abs(depth["ours"][both] - depth["theirs"][both]) / depth["theirs"][both]
    return {"index_agree": float((index["ours"] == index["theirs"]).mean()),
            "depth_rel_median": float(np.median(rel)) if both.any() else None}


def measure_scene(name: str, folder: Path, runs: int, log, width=WIDTH, height=HEIGHT, threads=THREADS) -> dict:
    """Both engines on scene ``name``, alternated ``runs`` times (after one untimed warm-up each)."""
    path, description = SCENES[name]
    if path is None:
        path = folder / f"{name}.blend"
        _child(["--build", name, str(path)], f"building {name}")
    counts = json.loads(_child(["--count", str(path)], f"counting {name}'s triangles"))
    cmd = commands(path, folder, width, height, threads)
    for engine in ("rtcore", "cycles"):  # warm-up: file caches, bytecode (child_environment)
        timed_process(cmd[engine])
    times = {"rtcore": [], "cycles": []}
    for _ in range(runs):
        for engine in ("rtcore", "cycles"):
            times[engine].append(timed_process(cmd[engine]))
    row = {"scene": name, "description": description, **counts, "width": width, "height": height,
           "threads": threads, "runs": runs, **agreement(folder)}
    for engine, values in times.items():
        row[f"{engine}_s"] = float(np.median([v["wall_s"] for v in values]))
        row[f"{engine}_cpu_s"] = float(np.median([v["cpu_s"] for v in values]))
        row[f"{engine}_runs_s"] = [round(v["wall_s"], 3) for v in values]
    row["ratio"] = row["rtcore_s"] / row["cycles_s"]
    row["ratio_pairs"] = [round(a["wall_s"] / b["wall_s"], 3) for a, b in zip(times["rtcore"], times["cycles"])]
    log(f"cycles .blend {name} ({counts['triangles']:,} triangles, {counts['objects']} objects): rtcore "
        f"{row['rtcore_s']:.2f} s, Cycles {row['cycles_s']:.2f} s (wall medians of {runs}), ratio {row['ratio']:.2f}; "
        f"index agrees on {row['index_agree']:.4f} of the pixels")
    return row


def measure(log, quick: bool = False, runs: int | None = None, scenes=None) -> list[dict]:
    """Every scene's row (see :func:`measure_scene`); ``quick``: two scenes, one run each. A scene
    whose child process fails (no bpy, a broken file) is skipped with one line."""
    runs = runs or (1 if quick else 3)
    rows = []
    with tempfile.TemporaryDirectory(prefix="rtcore-cycles-blend-") as tmp:
        for name in scenes or (QUICK_SCENES if quick else FULL_SCENES):
            try:
                rows.append(measure_scene(name, Path(tmp), runs, log))
            except BenchError as exc:
                log(f"cycles .blend {name}: skipped ({exc})")
    return rows


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--build"]:
        _build(argv[1], argv[2])
        os._exit(0)  # bpy may hang at interpreter exit
    if argv[:1] == ["--cycles"]:
        _cycles(argv[1], argv[2], int(argv[3]), int(argv[4]), int(argv[5]))
        os._exit(0)
    if argv[:1] == ["--split"]:
        print(json.dumps(_split(argv[1], int(argv[2]), int(argv[3]), int(argv[4]))), flush=True)
        os._exit(0)
    if argv[:1] == ["--f12"]:
        print(json.dumps(_f12(argv[1], int(argv[2]), int(argv[3]), int(argv[4]))), flush=True)
        os._exit(0)
    if argv[:1] == ["--headless"]:
        print(json.dumps(_headless(argv[1], int(argv[2]), int(argv[3]), int(argv[4]))), flush=True)
        os._exit(0)
    if argv[:1] == ["--count"]:
        print(json.dumps(_count(argv[1])), flush=True)
        os._exit(0)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two scenes, one run each")
    parser.add_argument("--runs", type=int, help="timed runs of each engine (default 3)")
    parser.add_argument("--scenes", nargs="+", choices=sorted(SCENES))
    parser.add_argument("--json", type=Path, help="write the rows as JSON")
    args = parser.parse_args(argv)
    rows = measure(lambda m: print(m, flush=True), args.quick, args.runs, args.scenes)
    if args.json:
        from rtcore.io.atomic import atomic_open

        with atomic_open(args.json, "w") as f:
            f.write(json.dumps({"machine": f"{platform.machine()}, {os.cpu_count()} CPUs", "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
