"""Scene files: exact round trips of every shape kind, and the catalogue of bad files.

Every bad file must be answered by ONE line naming the file and the field, both
from :func:`rtcore.scenefile.load` and through the command line (a subprocess),
with a non-zero exit status.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from rtcore import (
    CSG, PASSES, Box, Camera, Instance, Light, Material, Mesh, Plane, Quadric, Rectangle, Scene, Sphere, render,
)
from rtcore import scenefile, tolerances
from rtcore.scenefile import SceneFileError

ROOT = Path(__file__).resolve().parents[1]


def rotation(rng) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q


def random_matrix(rng, scale=1.0) -> np.ndarray:
    """A world_from_object with rotation, non-uniform scale, shear and translation."""
    M = np.eye(4)
    shear = np.eye(3)
    shear[0, 1] = rng.uniform(-0.3, 0.3)
    M[:3, :3] = rotation(rng) @ np.diag(rng.uniform(0.5, 1.5, 3) * scale) @ shear
    M[:3, 3] = rng.uniform(-1, 1, 3)
    return M


def tetra_mesh(rng, smooth=False, extras=False) -> Mesh:
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64) + rng.normal(0, 0.05, (4, 3))
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    normals = uvs = None
    if extras:
        normals = V - V.mean(axis=0)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        uvs = rng.uniform(0, 1, (4, 2))
    return Mesh(V, F, normals=normals, uvs=uvs, smooth=smooth)


def every_kind_scene(seed: int = 7):
    """A scene holding every shape kind (plane, rectangle, sphere, quadric, box,
    mesh, instance, CSG), a mesh shared by several instances, and nested nodes."""
    rng = np.random.default_rng(seed)
    scene = Scene()
    scene.materials["red"] = Material(base_color=(0.8, 0.1, 0.1), roughness=0.3)
    scene.materials["blue"] = Material(base_color=(0.1, 0.2, 0.9, 1.0))
    scene.add(Plane((0, 0, 1), 0.5), name="floor", index=1)
    scene.add(Rectangle((-3, 2, -0.4), (1.5, 0, 0), (0, 0, 1.2)), name="card", index=2, material="blue")
    scene.add(Sphere((0.3, 0.2, 0.6), 0.7), name="ball", index=3, material="red")
    scene.add(Quadric.ellipsoid((-1.8, 0.5, 0.4), (0.5, 0.3, 0.8)), name="egg", index=4)
    scene.add(Quadric.cylinder(0.25, (1.8, 1.0, 0), "z", clip=[[1.4, 0.6, -0.5], [2.2, 1.4, 1.2]]),
              name="post", index=5)
    scene.add(Box((1.0, -1.5, -0.5), (1.6, -0.9, 0.3)), name="crate", index=6)
    mesh = tetra_mesh(rng, smooth=True, extras=True)
    for k in range(3):
        M = random_matrix(rng, 0.6)
        M[:3, 3] += (-1.5 + 1.5 * k, -1.2, 0.8)
        scene.add(Instance(mesh, M), name=f"tet{k}", index=7 + k)
    scene.add(tetra_mesh(rng), name="bare", index=10)
    lens = CSG("intersection", Sphere((0, 0, 0), 0.5), Sphere((0.3, 0, 0), 0.5))
    holed = CSG("difference", Box((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)), Sphere((0, 0, 0), 0.62))
    scene.add(CSG("union", Instance(lens, random_matrix(rng, 0.8)), Instance(holed, random_matrix(rng, 0.8))),
              name="csg", index=11)
    scene.lights.append(Light("point", name="lamp", energy=50.0, matrix=random_matrix(rng)))
    scene.lights.append(Light("spot", name="spot", color=(1, 0.9, 0.8), spot_size=0.6))
    scene.world.color = (0.1, 0.2, 0.3)
    camera = Camera.look_at(eye=(0.5, -7, 3), target=(0, 0, 0.3), width=48, height=36, fov_deg=55)
    return scene, camera


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    scene, camera = every_kind_scene()
    path = tmp_path_factory.mktemp("scene") / "scene.json"
    scenefile.save(scene, path, camera, options={"accel": "bvh", "passes": ["combined", "depth"]})
    return scene, camera, path


# -- round trip ---------------------------------------------------------------------------


def test_round_trip_renders_identically(saved):
    scene, camera, path = saved
    loaded, cam2, options = scenefile.load(path)
    assert options == {"accel": "bvh", "passes": ("combined", "depth")}
    kinds = {o.shape.kind for o in loaded.objects}
    assert kinds == {"plane", "rectangle", "sphere", "quadric", "box", "instance", "mesh", "csg"}
    for attr in ("Loc", "Dir", "Right", "Up"):
        assert np.array_equal(getattr(cam2, attr), getattr(camera, attr))
    for attr in ("ProjDist", "Wp", "Hp", "width", "height", "orthographic", "shift", "sample_offset",
                 "clip_start", "clip_end"):
        assert getattr(cam2, attr) == getattr(camera, attr)
    a = render(scene, camera, passes=PASSES)
    b = render(loaded, cam2, passes=PASSES)
    assert (a["index"] > 0).sum() > 0.5 * a["index"].size   # the picture is not empty
    assert set(np.unique(a["index"])) >= set(range(1, 12))     # every object is visible
    for name in PASSES:
        assert np.array_equal(a[name], b[name]), name


def test_round_trip_keeps_every_field(saved):
    scene, _, path = saved
    loaded, _, _ = scenefile.load(path)
    assert [(o.name, o.index, o.material) for o in loaded.objects] == \
        [(o.name, o.index, o.material) for o in scene.objects]
    assert loaded.materials == scene.materials
    assert loaded.world == scene.world
    for a, b in zip(scene.lights, loaded.lights):
        assert (a.kind, a.name, a.color, a.energy, a.spot_size) == (b.kind, b.name, b.color, b.energy, b.spot_size)
        assert np.array_equal(a.matrix, b.matrix)
    mesh_a = scene.objects[6].shape.shape
    mesh_b = loaded.objects[6].shape.shape
    for attr in ("vertices", "faces", "normals", "uvs"):
        assert np.array_equal(getattr(mesh_a, attr), getattr(mesh_b, attr)), attr
    assert mesh_b.smooth is True
    quadric_a, quadric_b = scene.objects[4].shape, loaded.objects[4].shape
    assert [getattr(quadric_a, c) for c in "ABCDEFGHIJ"] == [getattr(quadric_b, c) for c in "ABCDEFGHIJ"]
    assert np.array_equal(quadric_a.clip, quadric_b.clip)


def test_shared_mesh_is_stored_once(saved):
    _, _, path = saved
    data = json.loads(path.read_text())
    meshes = [s for s in data["shapes"] if s["kind"] == "mesh"]
    assert len(meshes) == 2                                    # the shared one and "bare"
    instances = [s for s in data["shapes"] if s["kind"] == "instance"]
    shared = {s["shape"] for s in instances[:3]}
    assert len(shared) == 1
    with np.load(path.with_suffix(".npz"), allow_pickle=False) as npz:
        assert sum(k.endswith(".vertices") for k in npz.files) == 2
    loaded, _, _ = scenefile.load(path)
    assert loaded.objects[6].shape.shape is loaded.objects[7].shape.shape is loaded.objects[8].shape.shape


def test_references_point_backwards(saved):
    _, _, path = saved
    data = json.loads(path.read_text())
    for k, s in enumerate(data["shapes"]):
        for ref in ("shape", "a", "b"):
            if ref in s and isinstance(s[ref], int):
                assert s[ref] < k


def test_camera_models_match_constructors(tmp_path):
    M = np.eye(4)
    M[:3, 3] = (1, -5, 2)
    M[:3, :3] = rotation(np.random.default_rng(3))
    cameras = {
        "look_at": ({"eye": [0, -6, 2], "target": [0, 0, 1], "up": [0, 0, 1], "fov_deg": 40, "width": 32,
                     "height": 24, "near": 0.2},
                    Camera.look_at(eye=(0, -6, 2), target=(0, 0, 1), up=(0, 0, 1), fov_deg=40, width=32, height=24,
                                   near=0.2)),
        "blender": ({"matrix_world": M.tolist(), "res_x": 30, "res_y": 40, "type": "ORTHO", "ortho_scale": 4.0,
                     "sensor_fit": "VERTICAL", "shift_x": 0.1, "clip_start": 0.5, "sample_offset": [0.5005, 0.4995]},
                    Camera.blender(M, res_x=30, res_y=40, type="ORTHO", ortho_scale=4.0, sensor_fit="VERTICAL",
                                   shift_x=0.1, clip_start=0.5, sample_offset=(0.5005, 0.4995))),
    }
    for model, (spec, expected) in cameras.items():
        path = tmp_path / f"{model}.json"
        path.write_text(json.dumps({"format": "rtcore-scene", "version": 1, "shapes": [], "objects": [],
                                    "camera": {"model": model, **spec}}))
        _, camera, _ = scenefile.load(path)
        a, b = camera.rays(), expected.rays()
        assert np.array_equal(a.origins, b.origins) and np.array_equal(a.directions, b.directions), model
        assert np.array_equal(a.tmin, b.tmin) and np.array_equal(a.tmax, b.tmax), model


def test_resolution_override_keeps_the_picture(saved):
    _, camera, path = saved
    _, wide, _ = scenefile.load(path, width=96)
    assert (wide.width, wide.height) == (96, 72)
    assert wide.Wp == camera.Wp and wide.Hp == pytest.approx(camera.Hp, rel=1e-15)
    # The centre of pixel 2k + 1 of the doubled image is 3/4 across pixel k of the original
    ys, xs = np.mgrid[0:36, 0:48]
    big = wide.plane_points(2 * xs.ravel() + 1, 2 * ys.ravel() + 1)
    small = camera.plane_points(xs.ravel() + 0.25, ys.ravel() + 0.25)
    assert np.allclose(big, small, rtol=0, atol=1e-15)
    _, square, _ = scenefile.load(path, width=20, height=20)
    assert (square.width, square.height) == (20, 20) and square.Hp == pytest.approx(square.Wp)


def test_hand_written_inline_arrays(tmp_path):
    path = tmp_path / "inline.json"
    path.write_text(json.dumps({
        "format": "rtcore-scene", "version": 1,
        "shapes": [{"kind": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "faces": [[0, 1, 2]]}],
        "objects": [{"shape": 0, "index": 1}]}))
    scene, camera, options = scenefile.load(path)
    assert camera is None and options == {}
    assert scene.objects[0].shape.vertices.dtype == np.float64
    assert np.array_equal(scene.objects[0].shape.faces, [[0, 1, 2]])


def test_save_refuses_unknown_shape_kind(tmp_path):
    class Odd(Sphere):
        kind = "odd"

    scene = Scene()
    scene.add(Odd((0, 0, 0), 1))
    with pytest.raises(SceneFileError, match="kind 'odd'"):
        scenefile.save(scene, tmp_path / "odd.json")
    assert not list(tmp_path.iterdir())


# -- the catalogue of bad files -----------------------------------------------------------


def _base(tmp_path: Path) -> Path:
    """A small valid scene with a mesh in the .npz and an instance."""
    rng = np.random.default_rng(11)
    scene = Scene()
    mesh = tetra_mesh(rng)
    scene.add(Sphere((0, 0, 0), 1), name="ball", index=1)
    scene.add(Instance(mesh, random_matrix(rng)), name="tet", index=2)
    camera = Camera.look_at(eye=(0, -6, 1), target=(0, 0, 0), width=8, height=6)
    path = tmp_path / "scene.json"
    scenefile.save(scene, path, camera)
    return path


def _edit(fn):
    """A case that edits the decoded JSON."""
    def apply(path: Path):
        data = json.loads(path.read_text())
        fn(data)
        path.write_text(json.dumps(data))
    return apply


def _write_npz(path: Path, members: dict, raw: dict | None = None, keep_sha=False):
    """Rewrite the scene's .npz with ``members`` (arrays) and ``raw`` (bytes)."""
    npz = path.with_suffix(".npz")
    with zipfile.ZipFile(npz, "w") as zf:
        for key, array in members.items():
            with zf.open(key + ".npy", "w") as f:
                np.lib.format.write_array(f, np.asarray(array), allow_pickle=True)
        for key, blob in (raw or {}).items():
            zf.writestr(key, blob)
    if not keep_sha:
        _drop_sha(path)


def _drop_sha(path: Path):
    data = json.loads(path.read_text())
    data["arrays"].pop("sha256", None)
    path.write_text(json.dumps(data))


def _npz_arrays(path: Path) -> dict:
    with np.load(path.with_suffix(".npz"), allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _replace_array(key_end: str, value):
    def apply(path: Path):
        arrays = _npz_arrays(path)
        key = next(k for k in arrays if k.endswith(key_end))
        arrays[key] = value(arrays[key]) if callable(value) else value
        _write_npz(path, arrays)
    return apply


class Boom:
    """Unpickling this would create the file named by MARKER."""

    def __reduce__(self):
        return (open, (os.environ.get("RTCORE_TEST_MARKER", "/nonexistent/marker"), "w"))


def _pickled(path: Path):
    arrays = _npz_arrays(path)
    key = next(k for k in arrays if k.endswith(".vertices"))
    arrays[key] = np.array([Boom(), Boom()], dtype=object)
    _write_npz(path, arrays)


def _too_large(path: Path):
    # A header claiming 10^9 x 3 float64 with no data behind it: refused from the header
    arrays = _npz_arrays(path)
    key = next(k for k in arrays if k.endswith(".vertices"))
    del arrays[key]
    import io
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (tolerances.MAX_ARRAY_ELEMENTS // 3 + 1, 3)})
    _write_npz(path, arrays, raw={key + ".npy": header.getvalue()})


def _truncate(suffix: str, keep: float, drop_sha: bool):
    def apply(path: Path):
        target = path.with_suffix(suffix)
        blob = target.read_bytes()
        target.write_bytes(blob[: int(len(blob) * keep)])
        if drop_sha:
            _drop_sha(path)
    return apply


def _set(*keys, value):
    def fn(data):
        node = data
        for key in keys[:-1]:
            node = node[key]
        node[keys[-1]] = value
    return _edit(fn)


def _delete(*keys):
    def fn(data):
        node = data
        for key in keys[:-1]:
            node = node[key]
        del node[keys[-1]]
    return _edit(fn)


# Shape table of the base scene: 0 sphere, 1 mesh, 2 instance
BAD_FILES = {
    "wrong format": (_set("format", value="blender-scene"), "scene.json: format: expected 'rtcore-scene'"),
    "wrong version": (_set("version", value=99), "scene.json: version: version 99 is not supported"),
    "version as string": (_set("version", value="1"), "scene.json: version: expected an integer"),
    "missing objects": (_delete("objects"), "scene.json: objects: missing required field"),
    "missing radius": (_delete("shapes", 0, "radius"), "scene.json: shapes[0].radius: missing required field"),
    "misspelt field": (_edit(lambda d: d["shapes"][0].update(raduis=1)), "scene.json: shapes[0]: unknown field 'raduis'"),
    "radius wrong type": (_set("shapes", 0, "radius", value="big"), "scene.json: shapes[0].radius: expected a number"),
    "radius negative": (_set("shapes", 0, "radius", value=-1), "scene.json: shapes[0].radius: expected a positive"),
    "center too short": (_set("shapes", 0, "center", value=[0, 0]), "scene.json: shapes[0].center: expected 3 elements"),
    "unknown shape index": (_set("objects", 0, "shape", value=12), "scene.json: objects[0].shape: unknown shape index 12"),
    "forward reference": (_set("shapes", 2, "shape", value=2), "scene.json: shapes[2].shape: shape index 2 must refer to an earlier"),
    "unknown kind": (_set("shapes", 0, "kind", value="torus"), "scene.json: shapes[0].kind: 'torus' is not one of"),
    "NaN in a matrix": (_edit(lambda d: d["shapes"][2]["matrix"][1].__setitem__(2, float("nan"))),
                        "scene.json: shapes[2].matrix[1][2]: expected a finite number, got nan"),
    "inf in the camera": (_edit(lambda d: d["camera"]["Loc"].__setitem__(0, float("inf"))),
                          "scene.json: camera.Loc[0]: expected a finite number, got inf"),
    "matrix last row": (_edit(lambda d: d["shapes"][2]["matrix"][3].__setitem__(0, 1.0)),
                        "scene.json: shapes[2].matrix: the last row must be"),
    "matrix 3x4": (_edit(lambda d: d["shapes"][2].update(matrix=d["shapes"][2]["matrix"][:3])),
                   "scene.json: shapes[2].matrix: expected 4 elements, got 3"),
    "truncated JSON": (_truncate(".json", 0.6, False), "scene.json: invalid JSON at line"),
    "binary JSON": (lambda p: p.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe"), "scene.json: not UTF-8 text"),
    "JSON list": (lambda p: p.write_text("[1, 2]"), "scene.json: expected an object, got a list of 2"),
    "duplicate key": (lambda p: p.write_text(p.read_text().replace('"version": 2', '"version": 2, "version": 2', 1)),
                      "scene.json: invalid JSON: duplicate key 'version'"),
    "unknown shader node": (_set("materials", value={"m": {"node": "toon"}}),
                            "scene.json: materials.m.node: 'toon' is not one of"),
    "plain material in version 2": (_set("materials", value={"m": {"base_color": [1, 0, 0]}}),
                                    "scene.json: materials.m.node: missing required field"),
    "unknown image": (_set("materials", value={"m": {"node": "diffuse", "color": {"image": 0}}}),
                      "scene.json: materials.m.color.image: unknown image 0"),
    "shader input wrong type": (_set("materials", value={"m": {"node": "diffuse", "color": "red"}}),
                                "scene.json: materials.m.color: expected a number"),
    "unknown material": (_set("objects", 0, "material", value="gold"), "scene.json: objects[0].material: unknown material 'gold'"),
    "camera width 0": (_set("camera", "width", value=0), "scene.json: camera.width: expected an integer >= 1"),
    "camera model": (_set("camera", "model", value="fisheye"), "scene.json: camera.model: 'fisheye' is not one of"),
    "unknown pass": (_set("render", value={"passes": ["beauty"]}), "scene.json: render.passes[0]: 'beauty' is not one of"),
    "light kind": (_set("lights", value=[{"kind": "laser"}]), "scene.json: lights[0].kind: 'laser' is not one of"),
    "npz path escapes": (_set("arrays", "file", value="../other.npz"), "scene.json: arrays.file: expected a plain file name"),
    "vertices wrong shape": (_replace_array(".vertices", lambda a: a[:, :2]),
                             "scene.json: shapes[1].vertices: scene.npz array 'shape1.vertices': expected shape (N, 3), got (4, 2)"),
    "vertices wrong dtype": (_replace_array(".vertices", lambda a: a.astype(np.int32)),
                             "scene.json: shapes[1].vertices: scene.npz array 'shape1.vertices': expected floating-point numbers, got dtype int32"),
    "faces wrong dtype": (_replace_array(".faces", lambda a: a.astype(np.float64)),
                          "scene.json: shapes[1].faces: scene.npz array 'shape1.faces': expected integers, got dtype float64"),
    "face index out of range": (_replace_array(".faces", lambda a: np.where(a == 3, 9, a)),
                                "scene.json: shapes[1].faces: face 1 [0, 1, 9]: vertex index out of range [0, 4)"),
    "NaN in vertices": (_replace_array(".vertices", lambda a: np.where(np.arange(12).reshape(4, 3) == 4, np.nan, a)),
                        "scene.json: shapes[1].vertices: holds NaN or infinite values (first at (1, 1))"),
    "pickled arrays": (_pickled, "scene.npz: array 'shape1.vertices': holds Python objects"),
    "too-large array header": (_too_large, "scene.npz: array 'shape1.vertices': 200000001 elements"),
    "truncated npz": (_truncate(".npz", 0.5, True), "scene.npz: not a readable .npz archive"),
    "truncated npz, hash kept": (_truncate(".npz", 0.5, False), "scene.npz: content does not match the scene file"),
    "npz missing": (lambda p: p.with_suffix(".npz").unlink(), "scene.json: arrays.file: no such file 'scene.npz'"),
    "array missing from npz": (_set("shapes", 1, "vertices", value={"npz": "nothing"}),
                               "scene.json: shapes[1].vertices: array 'nothing' is not in"),
    "npz member not npy": (lambda p: _write_npz(p, _npz_arrays(p), raw={"notes.txt": b"hello"}),
                           "scene.npz: member 'notes.txt': not an .npy array"),
    "garbage npy header": (lambda p: _write_npz(p, _npz_arrays(p), raw={"junk.npy": b"\x93NUMPY\x01\x00zz"}),
                           "scene.npz: member 'junk.npy': unreadable array header"),
}


@pytest.fixture
def marker(tmp_path, monkeypatch):
    path = tmp_path / "unpickled-marker"
    monkeypatch.setenv("RTCORE_TEST_MARKER", str(path))
    return path


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_one_line_error(case, tmp_path, marker):
    mutate, expected = BAD_FILES[case]
    path = _base(tmp_path)
    scenefile.load(path)                                       # valid before the damage
    mutate(path)
    with pytest.raises(SceneFileError) as info:
        scenefile.load(path)
    message = str(info.value)
    assert "\n" not in message
    assert expected in message, message
    assert not marker.exists()                                 # nothing was unpickled


def test_catalogue_size():
    assert len(BAD_FILES) >= 30


#: The cases run as subprocesses in the quick suite (all of them under ``-m slow``).
CLI_CASES = ("wrong version", "missing radius", "vertices wrong shape", "vertices wrong dtype", "pickled arrays",
             "NaN in a matrix", "truncated JSON", "truncated npz", "face index out of range", "too-large array header")


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_through_cli_main(case, tmp_path, marker, capsys):
    """Every bad file through the command line's main(), in this process."""
    from rtcore import cli

    mutate, expected = BAD_FILES[case]
    path = _base(tmp_path)
    mutate(path)
    out = tmp_path / "out.exr"
    assert cli.main(["render", str(path), "-o", str(out)]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and captured.err.startswith("rtcore: error: "), captured.err
    assert expected in captured.err
    assert not out.exists()


def test_bad_files_through_the_cli(tmp_path, marker):
    """The must-show bad files, each through its own ``python -m rtcore render`` process."""
    _run_cli_cases(tmp_path, CLI_CASES, marker)


@pytest.mark.slow
def test_every_bad_file_through_the_cli(tmp_path, marker):
    """The whole catalogue, each through its own process."""
    _run_cli_cases(tmp_path, sorted(BAD_FILES), marker)


def _run_cli_cases(tmp_path, cases, marker):
    runs = {}
    for k, case in enumerate(cases):
        folder = tmp_path / f"case{k}"
        folder.mkdir()
        mutate, expected = BAD_FILES[case]
        path = _base(folder)
        mutate(path)
        out = folder / "out.exr"
        runs[case] = (subprocess.Popen([sys.executable, "-m", "rtcore", "render", str(path), "-o", str(out)],
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                       cwd=ROOT), expected, out)
    for case, (proc, expected, out) in runs.items():
        stdout, stderr = proc.communicate(timeout=600)  # a hang guard: every case starts at once, on a busy machine
        assert proc.returncode == 1, (case, stderr)
        lines = stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("rtcore: error: "), (case, stderr)
        assert expected in lines[0], (case, lines[0])
        assert "Traceback" not in stderr and stdout == ""
        assert not out.exists()
    assert not marker.exists()


def test_pickle_payload_really_is_dangerous(tmp_path, marker):
    """The control: unpickling the payload WOULD create the marker."""
    pickle.loads(pickle.dumps(Boom()))
    assert marker.exists()


# -- fuzzing ------------------------------------------------------------------------------

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-20, 20) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=5) | st.sampled_from(["mesh", "instance", "csg", "lecture", "union", "point"]),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
    max_leaves=8,
)


def _paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(value, list):
        for k, v in enumerate(value):
            yield from _paths(v, prefix + (k,))


@pytest.fixture(scope="module")
def fuzz_base(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    path = _base(folder)
    data = json.loads(path.read_text())
    data["arrays"].pop("sha256")
    return folder, data, sorted(_paths(data), key=str)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzzed_files_load_or_fail_in_one_line(fuzz_base, data):
    """Any value at any place of a valid file: it loads, or one SceneFileError line."""
    folder, base, paths = fuzz_base
    doc = json.loads(json.dumps(base))
    for _ in range(data.draw(st.integers(1, 3))):
        where = data.draw(st.sampled_from(paths))
        value = data.draw(JSON_VALUES)
        if not where:
            doc = value
            continue
        node = doc
        try:
            for key in where[:-1]:
                node = node[key]
            if data.draw(st.booleans()) and isinstance(node, dict):
                node.pop(where[-1], None)
            else:
                node[where[-1]] = value
        except (KeyError, IndexError, TypeError):
            pass
    path = folder / "fuzz.json"
    path.write_text(json.dumps(doc))
    try:
        scenefile.load(path)
    except SceneFileError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(path))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flips=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(1, 255)), min_size=1, max_size=4),
       cut=st.none() | st.floats(0, 1))
def test_fuzzed_npz_bytes_fail_in_one_line(fuzz_base, flips, cut):
    """Damaged .npz bytes (no hash to catch them): loads, or one SceneFileError line."""
    folder, base, _ = fuzz_base
    blob = bytearray((folder / "scene.npz").read_bytes())
    for where, xor in flips:
        blob[int(where * len(blob))] ^= xor
    if cut is not None:
        blob = blob[: int(cut * len(blob))]
    path = folder / "bytes.json"
    doc = json.loads(json.dumps(base))
    doc["arrays"]["file"] = "bytes.npz"
    path.write_text(json.dumps(doc))
    (folder / "bytes.npz").write_bytes(bytes(blob))
    try:
        scenefile.load(path)
    except SceneFileError as exc:
        assert "\n" not in str(exc) and "bytes." in str(exc)


def test_a_panoramic_camera_round_trips(tmp_path):
    from rtcore import PanoramicCamera, Scene, Sphere
    from rtcore.scenefile import load, save

    camera = PanoramicCamera.blender(np.eye(4), res_x=24, res_y=12, panorama_type="FISHEYE_LENS_POLYNOMIAL",
                                     polynomial=(0.0, -0.02, 0.0, 1e-6, 0.0), fisheye_fov=2.0, shift=(0.1, 0.0),
                                     sample_offset=(0.5005, 0.4995))
    scene = Scene()
    scene.add(Sphere((0.0, 0.0, -3.0), 1.0))
    _, loaded, _ = load(save(scene, tmp_path / "pano.json", camera=camera))
    assert isinstance(loaded, PanoramicCamera) and loaded.panorama_type == camera.panorama_type
    np.testing.assert_array_equal(loaded.rays().directions, camera.rays().directions)
    _, half, _ = load(tmp_path / "pano.json", width=12)
    assert half.shape == (6, 12) and half.polynomial == camera.polynomial
