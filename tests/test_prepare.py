"""Scene.prepare builds every structure once, before a render's workers start; walk() visits
every shape of the shape trees."""

import importlib
import os

import numpy as np
import pytest

from rtcore import CSG, Camera, Instance, Mesh, Scene, Sphere, TraceOptions, accel, render, workers
from rtcore.scene import walk

render_module = importlib.import_module("rtcore.render")
POOLS = ["fork", "spawn"] if workers.available() else ["spawn"]


def _grid_mesh(n, z=0.0):
    """An n x n quad grid in the plane z, 2 n^2 triangles."""
    xs = np.linspace(-1, 1, n + 1)
    X, Y = np.meshgrid(xs, xs)
    verts = np.stack((X.ravel(), Y.ravel(), np.full(X.size, z)), axis=1)
    k = np.arange(n * n)
    i, j = k // n, k % n
    a = i * (n + 1) + j
    faces = np.concatenate((np.stack((a, a + 1, a + n + 2), 1), np.stack((a, a + n + 2, a + n + 1), 1)))
    return Mesh(verts, faces)


def _scene():
    ground = _grid_mesh(12)
    rock = _grid_mesh(5, z=0.5)
    scene = Scene()
    scene.add(ground, name="ground", index=1)
    scene.add(Instance(rock, np.diag([0.5, 0.5, 1.0, 1.0])), name="rock-a", index=2)
    scene.add(Instance(rock, np.eye(4) + np.eye(4, k=3) * 0.3), name="rock-b", index=3)
    scene.add(CSG("difference", Sphere((0, 0, 1), 0.4), Instance(rock, np.eye(4))), name="cut", index=4)
    return scene, ground, rock


BUILD_LOG = "RTCORE_TEST_BUILD_LOG"  # where every process, parent or worker, logs its builds
_real_build = accel.build
_real_cast_shared = render_module._cast_shared


def _counting_build(name, lo, hi, **params):
    with open(os.environ[BUILD_LOG], "a") as f:  # one line per build, whatever process builds
        f.write(f"{os.getpid()} {name} {len(lo)}\n")
    return _real_build(name, lo, hi, **params)


def _cast_counting(job, work):
    """The spawned workers' tile function, counting their builds (and its own calls) too."""
    accel.build = _counting_build  # in the worker (its own fresh rtcore)
    with open(os.environ[BUILD_LOG], "a") as f:
        f.write(f"{os.getpid()} cast 0\n")
    return _real_cast_shared(job, work)


def _count_builds(monkeypatch, log):
    monkeypatch.setenv(BUILD_LOG, str(log))
    monkeypatch.setattr(accel, "build", _counting_build)  # here, and in forked workers
    monkeypatch.setattr(render_module, "_cast_shared", _cast_counting)  # pickled by name to spawned workers


@pytest.mark.parametrize("start_method", POOLS)
def test_a_render_on_two_workers_builds_each_structure_once_before_they_start(tmp_path, monkeypatch,
                                                                              start_method):
    log = tmp_path / "builds.log"
    _count_builds(monkeypatch, log)
    scene, ground, rock = _scene()
    camera = Camera.look_at((0, -4, 3), (0, 0, 0), fov_deg=50, width=64, height=48)
    # camera rays by traversal (the item buffer builds nothing at all: tests/test_item_buffer_render.py)
    two = render(scene, camera, passes=("index", "depth"), workers=2, tile_size=16, start_method=start_method,
                 camera_rays="traverse")
    lines = [line.split() for line in log.read_text().splitlines()]
    builds = [line for line in lines if line[1] != "cast"]
    # every build in this process (none in a worker), one per mesh, however often it is instanced
    assert {pid for pid, _, _ in builds} == {str(os.getpid())}
    assert sorted((name, int(n)) for _, name, n in builds) == sorted(
        [("bvh", len(ground.faces)), ("bvh", len(rock.faces))])
    if start_method == "spawn":  # the tiles were traced in the workers, which built nothing
        casts = [pid for pid, kind, _ in lines if kind == "cast"]
        assert len(set(casts)) == 2 and str(os.getpid()) not in casts
    # and the picture is the one a single process makes
    one = render(scene, camera, passes=("index", "depth"), workers=1, tile_size=16)
    for name in one:
        np.testing.assert_array_equal(two[name], one[name])
    assert (one["index"] == 4).any() and (one["index"] == 1).any()


@pytest.mark.parametrize("kind", ["bvh", "grid", "octree"])
def test_prepare_builds_the_structure_and_records_options_ask_for(kind):
    scene, ground, rock = _scene()
    options = TraceOptions(accel=kind, triangle="watertight")
    scene.prepare(options)
    for mesh in (ground, rock):
        assert set(mesh._structures) == {kind}
        assert "watertight" in mesh._records


def test_walk_is_pre_order_through_instances_and_csg():
    scene, ground, rock = _scene()
    roots = [o.shape for o in scene.objects]
    kinds = [s.kind for s in walk(*roots)]
    assert kinds == ["mesh", "instance", "mesh", "instance", "mesh", "csg", "sphere", "instance", "mesh"]
    once = list(walk(*roots, once=True))
    assert [s.kind for s in once] == ["mesh", "instance", "mesh", "instance", "csg", "sphere", "instance"]
    assert sum(s is rock for s in once) == 1
    post = list(walk(*roots, once=True, children_first=True))
    position = {id(s): k for k, s in enumerate(post)}
    for s in post:
        assert all(position[id(c)] < position[id(s)] for c in s.children())
    assert {id(s) for s in post} == {id(s) for s in once}


def test_walk_handles_deep_trees_without_recursion():
    shape = Sphere((0, 0, 0), 1)
    for _ in range(5000):
        shape = Instance(shape, np.eye(4))
    assert sum(1 for _ in walk(shape)) == 5001
    assert next(iter(walk(shape, children_first=True))).kind == "sphere"


def test_rtcore_render_with_workers_2_builds_each_structure_once(tmp_path, monkeypatch):
    from rtcore import cli, scenefile
    from rtcore.io.images import read_exr

    log = tmp_path / "builds.log"
    scene = Scene()
    ground, rock = _grid_mesh(12), _grid_mesh(5, z=0.5)
    scene.add(ground, name="ground", index=1)
    scene.add(rock, name="rock", index=2)
    camera = Camera.look_at((0, -4, 3), (0, 0, 0), fov_deg=50, width=64, height=48)
    path = scenefile.save(scene, tmp_path / "scene.json", camera)
    _count_builds(monkeypatch, log)
    pools = []
    for name, at in (("forked_map", 2), ("spawned_map", 3)):  # which pool ran, on how many processes (argument `at`)
        real = getattr(workers, name)
        monkeypatch.setattr(workers, name, lambda *a, real=real, name=name, at=at: pools.append((name, a[at])) or real(*a))
    out = tmp_path / "two.exr"
    assert cli.main(["render", str(path), "-o", str(out), "--passes", "depth,index", "--workers", "2",
                     "--tile-size", "16", "--camera-rays", "traverse", "-q"]) == 0
    assert [n for _, n in pools] == [2]
    builds = [line.split() for line in log.read_text().splitlines() if " cast " not in line]
    assert {pid for pid, _, _ in builds} == {str(os.getpid())}  # none in the workers
    assert sorted(int(n) for _, _, n in builds) == sorted([len(rock.faces), len(ground.faces)])
    assert set(np.unique(read_exr(out)["index"])) == {0.0, 1.0, 2.0}
