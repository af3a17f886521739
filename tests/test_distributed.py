"""Frames and tiles on Dask distributed (issue 14, must-show 1-5), with scene files.

The animation is a sequence of scene files ``s_0001.json`` ... ``s_0008.json``
(a sphere moving over a floor, a jittered mesh from its ``.npz``), 160x120: two
render tiles a frame, so a worker can be caught after its first tile. The
reference of every comparison is the plain serial render (:func:`rtcore.render`
and :func:`write_passes`, no rtcore.distributed involved); images must be
pixel-identical, pass by pass.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from rtcore import Camera, Mesh, Plane, Scene, Sphere, render, scenefile  # noqa: E402
from rtcore import distributed as rd  # noqa: E402
from rtcore.distributed import run as run_module  # noqa: E402
from rtcore.distributed.cluster import LOCAL_SCHEDULER  # noqa: E402
from rtcore.io.images import passes_for, read_exr, read_png, write_passes  # noqa: E402
from rtcore.scenefile import SceneFileError  # noqa: E402
from tests.distributed_hooks import FrameHooks, command  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FRAMES = list(range(1, 9))
#: Generous bounds (a machine 3x slower and busy): cluster start-up, a whole 8-frame run.
RUN_SECONDS = 240


# -- the animation and its serial render --------------------------------------------------


def frame_scene(frame: int, width: int = 160, height: int = 120):
    """Frame ``frame`` of the animation: the ball moves right, the mesh turns."""
    rng = np.random.default_rng(14)
    scene = Scene()
    scene.add(Sphere(center=(-1.8 + 0.45 * frame, 0.0, 1.0), radius=1.0), name="ball", index=1)
    scene.add(Plane(normal=(0, 0, 1), d=0), name="floor", index=2)
    # A small jittered mesh, turning with the frame (stored in the .npz)
    angle = 0.3 * frame
    base = rng.uniform(-0.6, 0.6, (12, 3))
    turn = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    vertices = base @ turn.T + (1.6, 1.0, 1.2)
    faces = rng.integers(0, 12, (16, 3))
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    scene.add(Mesh(vertices, faces), name="shard", index=3)
    camera = Camera.look_at(eye=(0, -7, 2.2), target=(0, 0, 0.9), up=(0, 0, 1), fov_deg=45, width=width,
                            height=height)
    return scene, camera


def serial_render(scene_path: Path, out: Path) -> None:
    """The reference: ``rtcore render`` of one scene file, in this process, without rtcore.distributed."""
    scene, camera, options = scenefile.load(scene_path)
    images = render(scene, camera, passes_for(out, options.get("passes")), workers=1)
    write_passes(out, images)


@pytest.fixture(scope="module")
def animation(tmp_path_factory):
    """``(pattern of the scene files, folder of the serial EXR frames)``."""
    folder = tmp_path_factory.mktemp("animation")
    for frame in FRAMES:
        scene, camera = frame_scene(frame)
        scenefile.save(scene, folder / f"s_{frame:04d}.json", camera=camera)
    reference = folder / "serial"
    reference.mkdir()
    for frame in FRAMES:
        serial_render(folder / f"s_{frame:04d}.json", reference / f"f_{frame:04d}.exr")
    return folder / "s_####.json", reference


def assert_same_exr(path: Path, reference: Path) -> None:
    got, expected = read_exr(path), read_exr(reference)
    assert sorted(got) == sorted(expected), (path, sorted(got))
    for name, image in expected.items():
        assert np.array_equal(got[name], image), f"{path}: pass {name} differs from the serial render"


def assert_frames_equal_serial(out: Path, reference: Path, frames=FRAMES) -> None:
    for frame in frames:
        assert_same_exr(out / f"f_{frame:04d}.exr", reference / f"f_{frame:04d}.exr")


def names(folder: Path) -> set[str]:
    """Every entry of ``folder``, hidden temporary files included."""
    return set(os.listdir(folder))


def frame_names(frames=FRAMES) -> set[str]:
    return {f"f_{frame:04d}.exr" for frame in frames}


def rtcore(*args, env=None, timeout=RUN_SECONDS):
    return subprocess.run([sys.executable, "-m", "rtcore", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, env={**os.environ, **(env or {})}, timeout=timeout)


def one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("rtcore: error: ") and "Traceback" not in stderr, stderr
    return lines[0]


# -- frame specs, names, options (no cluster) ----------------------------------------------


def test_frame_specs_and_numbered_names():
    assert rd.parse_frames("1-4,7,10..12") == [1, 2, 3, 4, 7, 10, 11, 12]
    assert rd.parse_frames("3") == [3] and rd.parse_frames("2-3,3") == [2, 3]
    for bad in ("", "a-b", "5-2", "1-"):
        with pytest.raises(ValueError):
            rd.parse_frames(bad)
    assert rd.frame_path("out/f_####.exr", 7) == Path("out/f_0007.exr")
    assert rd.frame_path("out/f_##_v#.png", 12) == Path("out/f_##_v12.png")  # the last run of #
    assert rd.frame_path("out.exr", 12) == Path("out0012.exr")
    assert rd.parse_cluster("local:3") == 3 and rd.parse_cluster("local") == (os.cpu_count() or 1)
    for bad in ("local:0", "remote:2", "local:x"):
        with pytest.raises(ValueError):
            rd.parse_cluster(bad)


def test_serial_frames_without_a_cluster_equal_the_reference(animation, tmp_path):
    pattern, reference = animation
    report = rd.render_frames(pattern, "2-4", tmp_path / "f_####.exr")
    assert [p.name for p in report.written] == ["f_0002.exr", "f_0003.exr", "f_0004.exr"]
    assert report.failed == {} and report.retries == 0 and report.workers == 1
    assert_frames_equal_serial(tmp_path, reference, [2, 3, 4])
    assert names(tmp_path) == frame_names([2, 3, 4])


def test_several_frames_need_a_numbered_input(animation, tmp_path):
    pattern, _ = animation
    single = str(pattern).replace("####", "0001")
    with pytest.raises(SceneFileError, match="holds one frame"):
        rd.render_frames(single, "1-2", tmp_path / "f_####.exr")
    done = rtcore("render", pattern, "-o", tmp_path / "f_####.exr", "--frames", "1-9")
    assert done.returncode == 1
    assert "s_0009.json: no such file" in one_error_line(done.stderr)
    assert names(tmp_path) == set()  # every input is checked before anything renders


def test_workers_option_is_refused_on_a_cluster(animation, tmp_path):
    pattern, _ = animation
    done = rtcore("render", pattern, "-o", tmp_path / "f_####.exr", "--frames", "1-2", "--cluster", "local:1",
                  "--workers", "2")
    assert done.returncode == 1
    assert "--workers does not apply" in one_error_line(done.stderr)


# -- must-show 1: local:2 ------------------------------------------------------------------


def test_local_cluster_frames_are_identical_to_serial(animation, tmp_path):
    pattern, reference = animation
    done = rtcore("render", pattern, "-o", tmp_path / "f_####.exr", "--frames", "1-8", "--cluster", "local:2")
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert done.stdout.strip() == done.stdout.strip().splitlines()[0]
    assert done.stdout.startswith("rtcore: 8 frames: 8 file(s) written, 0 retries;")
    assert "on 2 worker(s)" in done.stdout
    assert names(tmp_path) == frame_names()
    assert_frames_equal_serial(tmp_path, reference)


class MovingBall(rd.Source):
    """The animation as one input (as a .blend is): its frames can go in chunks."""

    def inputs(self, frames):
        shared = rd.Input("moving-ball", "moving ball", b"")
        return {frame: shared for frame in frames}

    def open(self, payload):
        return "opened"

    def frame(self, opened, frame):
        assert opened == "opened"
        return (*frame_scene(frame), {})


def test_chunks_of_frames_are_identical_to_serial(animation, tmp_path):
    _, reference = animation
    with rd.connect(cluster="local:2") as client:
        report = rd.render_frames(MovingBall(), FRAMES, tmp_path / "f_####.exr", client, chunk=3)
    assert sorted(p.name for p in report.written) == sorted(frame_names())
    assert report.workers == 2 and not report.failed
    assert_frames_equal_serial(tmp_path, reference)


# -- must-show 2: an external scheduler, a worker SIGKILLed mid-frame ------------------------


def _dask(*args, env=None, log=None):
    executable = Path(sys.executable).with_name("dask")
    return subprocess.Popen([str(executable), *map(str, args)], env={**os.environ, **(env or {})},
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.fixture
def external_cluster(tmp_path):
    """A ``dask scheduler`` and two ``dask worker`` processes (nanny, one thread
    each) on loopback, as docs/distributed.md starts them; the workers hold
    frame 3 after its first tile on its first attempt (test hook: a worker plugin, which the
    workers import from this repository)."""
    distributed = pytest.importorskip("distributed")
    file = tmp_path / "scheduler.json"
    hold = tmp_path / "hold"
    hold.mkdir()
    log = open(tmp_path / "dask.log", "wb")
    processes = [_dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                       file, log=log)]
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)
    try:
        deadline = time.monotonic() + RUN_SECONDS
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        for k in range(2):
            processes.append(_dask("worker", "--scheduler-file", file, "--nthreads", "1", "--nworkers", "1",
                                   "--no-dashboard", "--name", f"w{k}", env={"PYTHONPATH": path}, log=log))
        client = distributed.Client(scheduler_file=str(file), timeout="60s")
        client.wait_for_workers(2, timeout=RUN_SECONDS)
        FrameHooks(hold="3", hold_dir=hold).register(client)
        yield client, hold
        client.close()
    finally:
        for process in reversed(processes):
            _stop(process)
        log.close()


def test_external_scheduler_worker_killed_mid_frame_writes_each_frame_once(animation, tmp_path, external_cluster,
                                                                         monkeypatch):
    client, hold = external_cluster
    pattern, reference = animation
    out = tmp_path / "out"
    out.mkdir()
    writes = Counter()
    write = run_module.write_frame

    def counted(path, data):
        writes[Path(path).name] += 1
        write(path, data)

    monkeypatch.setattr(run_module, "write_frame", counted)
    killed = []

    def kill_the_held_worker():
        marker = hold / "frame-3"
        deadline = time.monotonic() + RUN_SECONDS
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.1)  # the pid is written right after the marker is created
        pid = int(marker.read_text())
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    killer = threading.Thread(target=kill_the_held_worker, daemon=True)
    killer.start()
    report = rd.render_frames(pattern, FRAMES, out / "f_####.exr", client)
    killer.join(timeout=RUN_SECONDS)
    assert killed, "frame 3 never started"
    assert report.failed == {}
    assert report.retries >= 1  # frame 3 ran again after its worker died
    assert writes == Counter(frame_names()), writes  # every frame written exactly once
    assert names(out) == frame_names()  # nothing but the frames
    assert_frames_equal_serial(out, reference)


def test_scheduler_option_renders_on_the_external_cluster(animation, tmp_path, external_cluster):
    client, _ = external_cluster
    pattern, reference = animation
    out = tmp_path / "out"
    out.mkdir()
    done = rtcore("render", pattern, "-o", out / "f_####.exr", "--frames", "4-5", "--scheduler",
                  client.scheduler.address)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("rtcore: 2 frames: 2 file(s) written, 0 retries;") and "on 2 worker(s)" in done.stdout
    assert names(out) == frame_names([4, 5])
    assert_frames_equal_serial(out, reference, [4, 5])


# -- must-show 3: a poison frame --------------------------------------------------------


def test_poison_frame_is_reported_and_the_others_written(animation, tmp_path):
    pattern, reference = animation
    argv, env = command("render", pattern, "-o", tmp_path / "f_####.exr", "--frames", "1-8", "--cluster", "local:2",
                        kill="3")
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, env=env, timeout=RUN_SECONDS)
    assert done.returncode == 1, done.stderr
    line = one_error_line(done.stderr)
    assert "1 of 8 frame(s) failed: frame 3: its task killed" in line and "KilledWorker" in line, line
    assert f"killed {rd.ALLOWED_FAILURES + 1} worker(s)" in line
    assert "the other 7 frame(s) were written" in line
    assert "7 file(s) written" in done.stdout and "1 failed" in done.stdout
    others = [f for f in FRAMES if f != 3]
    assert names(tmp_path) == frame_names(others)
    assert_frames_equal_serial(tmp_path, reference, others)


def test_a_chunk_that_kills_its_workers_is_retried_frame_by_frame(animation, tmp_path):
    _, reference = animation
    with rd.connect(cluster="local:2") as client:
        FrameHooks(kill="6").register(client)
        report = rd.render_frames(MovingBall(), FRAMES, tmp_path / "f_####.exr", client, chunk=4)
    assert list(report.failed) == [6] and "KilledWorker" in report.failed[6]
    # Frames 5-8 failed together first, then one by one: only 6 failed again. (An innocent frame
    # that Dask had just assigned to the worker frame 6 killed counts a retry too, so at least.)
    assert report.retries >= 2 * (rd.ALLOWED_FAILURES + 1)
    others = [f for f in FRAMES if f != 6]
    assert names(tmp_path) == frame_names(others)
    assert_frames_equal_serial(tmp_path, reference, others)


def test_an_innocent_frame_that_shares_a_dying_worker_is_not_blamed(animation, tmp_path):
    # One worker, two threads: frame 6 kills the worker every time with whatever frame runs beside
    # it, so Dask counts the neighbour's deaths too; only the frame that kills its worker alone fails.
    distributed = pytest.importorskip("distributed")
    import dask

    _, reference = animation
    frames = FRAMES
    with dask.config.set(LOCAL_SCHEDULER):
        with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=":0",
                                      silence_logs=50) as local, distributed.Client(local) as client:
            FrameHooks(kill="6").register(client)
            report = rd.render_frames(MovingBall(), frames, tmp_path / "f_####.exr", client, chunk=1)
    assert list(report.failed) == [6] and "KilledWorker" in report.failed[6]
    others = [f for f in frames if f != 6]
    assert names(tmp_path) == frame_names(others)
    assert_frames_equal_serial(tmp_path, reference, others)


def test_forward_tracing_is_refused(animation, tmp_path):
    pattern, _ = animation
    done = rtcore("render", pattern, "-o", tmp_path / "f_####.exr", "--frames", "1-2", "--mode", "forward")
    assert done.returncode == 1
    assert "not forward tracing" in one_error_line(done.stderr)
    assert names(tmp_path) == set()


def test_a_broken_input_names_the_clients_file(animation, tmp_path):
    pattern, reference = animation
    folder = tmp_path / "scenes"
    folder.mkdir()
    for frame in (1, 2):
        for suffix in (".json", ".npz"):
            name = f"s_{frame:04d}{suffix}"
            (folder / name).write_bytes((pattern.parent / name).read_bytes())
    text = (folder / "s_0002.json").read_text().replace('"radius": 1.0', '"radius": -1.0', 1)
    (folder / "s_0002.json").write_text(text)
    out = tmp_path / "out"
    out.mkdir()
    done = rtcore("render", folder / "s_####.json", "-o", out / "f_####.exr", "--frames", "1-2", "--cluster",
                  "local:1")
    assert done.returncode == 1
    line = one_error_line(done.stderr)
    assert f"frame 2: {folder / 's_0002.json'}" in line and "radius" in line, line
    assert "rtcore-input-" not in line  # not the worker's private copy
    assert names(out) == frame_names([1])
    assert_frames_equal_serial(out, reference, [1])


# -- must-show 4: Ctrl-C, then --resume ----------------------------------------------------


def test_ctrl_c_then_resume_is_identical_to_serial(animation, tmp_path):
    pattern, reference = animation
    out, hold = tmp_path / "out", tmp_path / "hold"
    out.mkdir()
    hold.mkdir()
    # Frame 5 stops after its first tile: Ctrl-C comes while it is being rendered
    argv, env = command("render", pattern, "-o", out / "f_####.exr", "--frames", "1-8", "--cluster", "local:2",
                        hold="5", hold_dir=hold)
    process = subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    deadline = time.monotonic() + RUN_SECONDS
    while not (hold / "frame-5").exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    assert (hold / "frame-5").exists(), process.communicate()
    os.killpg(process.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole process group
    stdout, stderr = process.communicate(timeout=RUN_SECONDS)
    assert process.returncode == 130, stderr
    assert stderr.strip() == "rtcore: interrupted", stderr  # no worker traceback
    before = {name: (out / name).stat().st_mtime_ns for name in names(out)}
    assert set(before) <= frame_names() - {"f_0005.exr"}  # whole frames only, no partial file
    assert before, "no frame was written before Ctrl-C"

    done = rtcore("render", pattern, "-o", out / "f_####.exr", "--frames", "1-8", "--cluster", "local:2",
                  "--resume")
    assert done.returncode == 0, done.stderr
    assert f"{8 - len(before)} file(s) written, {len(before)} already written (resumed)" in done.stdout
    assert {name: (out / name).stat().st_mtime_ns for name in before} == before  # left as they were
    assert names(out) == frame_names()
    assert_frames_equal_serial(out, reference)


# -- must-show 5: tiles of one image ------------------------------------------------------


def test_tiles_with_samples_equal_one_process(tmp_path):
    """Blocks of one render tile each, 4 samples (jitter seeded per tile), every EXR pass."""
    scene, camera = frame_scene(4, width=300, height=200)
    source = tmp_path / "scene.json"
    scenefile.save(scene, source, camera=camera)
    passes = passes_for(tmp_path / "x.exr")
    expected = render(scene, camera, passes, samples=4, mode="trace", workers=1)
    with rd.connect(cluster="local:2") as client:
        report = rd.render_tiles(source, tmp_path / "big.exr", client, samples=4, mode="trace", block=1)
    assert report.total == 6 and not report.failed and report.workers == 2
    got = read_exr(tmp_path / "big.exr")
    write_passes(tmp_path / "one.exr", expected)
    for name, image in read_exr(tmp_path / "one.exr").items():
        assert np.array_equal(got[name], image), name
    assert names(tmp_path) == {"scene.json", "scene.npz", "big.exr", "one.exr"}


@pytest.mark.slow
def test_split_tiles_of_a_4096_image_equals_the_single_process_render(tmp_path):
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 1), radius=1), name="ball", index=1)
    scene.add(Plane(normal=(0, 0, 1), d=0), name="floor", index=2)
    camera = Camera.look_at(eye=(0, -6, 2), target=(0, 0, 1), up=(0, 0, 1), fov_deg=40, width=4096, height=4096)
    source = tmp_path / "poster.json"
    scenefile.save(scene, source, camera=camera)
    done = rtcore("render", source, "-o", tmp_path / "poster.png", "--split", "tiles", "--cluster", "local:2",
                  timeout=3 * RUN_SECONDS)
    assert done.returncode == 0, done.stderr
    assert "64 blocks: 1 file(s) written" in done.stdout  # of 4x4 render tiles: 512 pixels
    serial_render(source, tmp_path / "single.png")
    assert np.array_equal(read_png(tmp_path / "poster.png"), read_png(tmp_path / "single.png"))


# -- versions ---------------------------------------------------------------------------


def _pretend_version(version):
    import rtcore

    rtcore.__version__ = version


def test_a_worker_with_another_rtcore_is_refused(animation, tmp_path):
    pattern, _ = animation
    with rd.connect(cluster="local:2") as client:
        other = sorted(client.scheduler_info()["workers"])[1]
        client.run(_pretend_version, "0.0.1-other", workers=[other])
        with pytest.raises(rd.WorkerMismatch) as caught:
            rd.render_frames(pattern, FRAMES, tmp_path / "f_####.exr", client)
    message = str(caught.value)
    assert message.startswith(f"worker {other}: rtcore 0.0.1-other (the client has ")
    assert "\n" not in message
    assert names(tmp_path) == set()


def test_a_failure_line_names_frames_once_per_reason():
    report = rd.Report("frame", 8, failed={1: "disk full", 2: "disk full", 3: "disk full", 5: "no camera",
                                           7: "disk full"})
    assert report.failure() == ("5 of 8 frame(s) failed: frames 1-3, 7: disk full; frame 5: no camera; "
                                "the other 3 frame(s) were written")
    current = rd.Report("frame", 1, failed={None: "a .blend without a camera"})
    assert current.failure() == ("1 of 1 frame(s) failed: the current frame: a .blend without a camera; "
                                 "the other 0 frame(s) were written")


class _Scheduler:
    """A stand-in for the scheduler's answers: its workers' cores and its event log."""

    def __init__(self):
        self.ncores, self.events = {}, [(1.0, {"action": "add-worker", "worker": "tcp://a"})]

    def answer(self, question, **arguments):
        return self.ncores if question == "ncores" else self.events


def test_an_empty_cluster_ends_the_run_only_when_no_worker_joined_meanwhile(monkeypatch):
    # A nanny restarting a worker that its task kills at once leaves the cluster empty at every
    # look: the run must wait on while workers keep joining, and end once none has joined for long.
    from rtcore.distributed import futures

    clock = [0.0]
    monkeypatch.setattr(futures.time, "monotonic", lambda: clock[0])
    scheduler, run = _Scheduler(), futures.RunFutures.__new__(futures.RunFutures)
    run.ask, run.work, run.waiting = scheduler.answer, {}, []
    alone = run._check_workers(None)
    for joined in range(2, 12):  # a worker joins and dies between every two looks, 60 s apart
        clock[0] += 60
        scheduler.events.append((float(joined), {"action": "add-worker", "worker": f"tcp://{joined}"}))
        alone = run._check_workers(alone)
    scheduler.ncores = {"tcp://up": 1}
    assert run._check_workers(alone) is None
    scheduler.ncores = {}
    alone = run._check_workers(None)
    clock[0] += futures.NO_WORKER_SECONDS + 1
    with pytest.raises(rd.DistributedError, match="no worker for"):
        run._check_workers(alone)
