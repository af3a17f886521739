"""The field sweep of issue 22: every numeric field of the scene format x hostile values.

:func:`base_scenes` gives one small scene file per camera model, holding every
shape kind, every material, world and light field and the render options;
:func:`cases` lists ``(scene name, field path, value)``: each numeric leaf of
the JSON (each component of a vector or matrix) replaced by each of
:data:`HOSTILE`. :func:`run_case` renders one case in this process through the
command line (``rtcore render ... --mode trace``) and returns its exit status,
its stderr, its time and its peak memory (tracemalloc: NumPy's allocations
included).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import io
import json
import time
import tracemalloc
import warnings
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from rtcore import cli
from rtcore import materials as graphs
from rtcore.scene import Light, World
from rtcore.scenefile import WORLD_FIELDS

#: NaN, +-inf, +-1e308, 0, -1, the smallest subnormal, 2^70 and 1e-300 (the issue's list).
HOSTILE = (float("nan"), float("inf"), float("-inf"), 1e308, -1e308, 0, -1, 5e-324, 2**70, 1e-300)

I4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
LIGHT_AT = [[1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, -3.0], [0.0, 0.0, 1.0, 4.0], [0.0, 0.0, 0.0, 1.0]]
#: Blender's camera at (0, -6, 1) looking along +y (its -z towards the scene).
BLENDER_AT = [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, -6.0], [0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]]


def _plain(value):
    if hasattr(value, "tolist"):
        return value.tolist()
    return list(value) if isinstance(value, tuple) else value


def _shader(cls, name: str, **given) -> dict:
    """A shader node of the scene file with every input a constant (its default, ``given`` over them)."""
    out = {"node": name}
    for fd in dataclasses.fields(cls):
        default = fd.default_factory() if fd.default_factory is not dataclasses.MISSING else fd.default
        value = getattr(default, "value", default)
        if isinstance(value, (int, float, tuple, list)) and not isinstance(value, bool):
            out[fd.name] = _plain(value)
    return {**out, **given}


def _fields(cls, **given) -> dict:
    """Every field of a dataclass with its default (numbers and vectors), ``given`` over them."""
    out = {}
    for fd in dataclasses.fields(cls):
        default = fd.default_factory() if fd.default_factory is not dataclasses.MISSING else fd.default
        if default is dataclasses.MISSING or fd.name in ("kind", "name"):
            continue
        out[fd.name] = _plain(default)
    return {**out, **given}


def _shapes() -> list:
    tetra = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    return [
        {"kind": "plane", "normal": [0, 0, 1], "d": 1.0},
        {"kind": "rectangle", "corner": [-2, 1, -0.5], "edge_u": [1, 0, 0], "edge_v": [0, 0, 1]},
        {"kind": "sphere", "center": [0, 0, 0.5], "radius": 0.6},
        {"kind": "quadric", "A": 1, "B": 1, "C": 1, "D": 0, "E": 0, "F": 0, "G": 0, "H": 0, "I": 0, "J": -0.25,
         "clip": [[-1, -1, -1], [1, 1, 1]]},
        {"kind": "box", "b1": [1, -0.5, -0.5], "b2": [1.5, 0, 0]},
        {"kind": "mesh", "vertices": tetra, "faces": [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
         "normals": tetra, "uvs": [[0, 0], [1, 0], [0, 1], [1, 1]], "smooth": True},
        {"kind": "spheres", "centers": [[-1, 0, 1], [-1.3, 0, 1]], "radii": [0.2, 0.1]},
        {"kind": "curves", "points": [[0.5, 0, 1], [0.8, 0, 1.5], [1, 0, 2]], "radii": [0.05, 0.04, 0.03],
         "offsets": [0, 3]},
        {"kind": "instance", "shape": 5, "matrix": [[0.5, 0, 0, -1], [0, 0.5, 0, 0], [0, 0, 0.5, 0], [0, 0, 0, 1]]},
        {"kind": "csg", "op": "difference", "a": 4, "b": 2},
    ]


def _base(camera: dict) -> dict:
    shapes = _shapes()
    return {
        "format": "rtcore-scene", "version": 2, "camera": camera, "shapes": shapes,
        "objects": [{"name": f"o{k}", "shape": k, "index": k + 1, "material": "mg"[k % 2]} for k in range(len(shapes))],
        "materials": {
            "m": _shader(graphs.Principled, "principled", base_color=[0.8, 0.5, 0.2], metallic=0.5,
                         transmission=0.2, emission=[0.1, 0.1, 0.1], emission_strength=0.5, coat_weight=0.2,
                         sheen_weight=0.2),
            "g": _shader(graphs.Glass, "glass"),
        },
        "lights": [
            {"kind": "point", **_fields(Light, matrix=LIGHT_AT, size=0.1)},
            {"kind": "sun", **_fields(Light, energy=2.0, angle=0.05)},
            {"kind": "spot", **_fields(Light, matrix=LIGHT_AT, size=0.1)},
            {"kind": "area", **_fields(Light, matrix=LIGHT_AT, size=0.5, size_y=0.25)},
        ],
        "world": {k: v for k, v in _fields(World).items() if k in WORLD_FIELDS},
        "render": {"threshold": 1e-6, "tile_size": 8},
    }


CAMERAS = {
    "lecture": {"model": "lecture", "Loc": [0, -6, 1], "Dir": [0, 1, 0], "Right": [1, 0, 0], "Up": [0, 0, 1],
                "ProjDist": 1.0, "Wp": 1.0, "Hp": 0.75, "width": 8, "height": 6, "shift": [0, 0],
                "sample_offset": [0.5, 0.5], "clip_start": 0.1, "clip_end": 100.0},
    "look_at": {"model": "look_at", "eye": [0, -6, 1], "target": [0, 0, 0.5], "up": [0, 0, 1], "fov_deg": 50.0,
                "near": 0.1, "width": 8, "height": 6},
    "blender": {"model": "blender", "matrix_world": BLENDER_AT, "res_x": 8, "res_y": 6, "type": "PERSP",
                "lens": 50.0, "sensor_width": 36.0, "sensor_height": 24.0, "ortho_scale": 6.0, "shift_x": 0.0,
                "shift_y": 0.0, "pixel_aspect_x": 1.0, "pixel_aspect_y": 1.0, "clip_start": 0.1,
                "clip_end": 100.0, "sample_offset": [0.5, 0.5]},
    "panoramic": {"model": "panoramic", "Loc": [0, -6, 1], "Dir": [0, 1, 0], "Right": [1, 0, 0], "Up": [0, 0, 1],
                  "width": 8, "height": 6, "panorama_type": "EQUIRECTANGULAR", "latitude_min": -1.5,
                  "latitude_max": 1.5, "longitude_min": -3.0, "longitude_max": 3.0, "shift": [0, 0],
                  "sample_offset": [0.5, 0.5], "clip_start": 0.1, "clip_end": 100.0},
}

#: Panoramic projections with fields of their own: the fisheyes' lens, field of view, sensor
#: and polynomial, the cylinder's range.
PANORAMAS = {
    "fisheye": {"panorama_type": "FISHEYE_EQUISOLID", "fisheye_fov": 3.0, "fisheye_lens": 10.5,
                "sensor_size": [36.0, 24.0]},
    "polynomial": {"panorama_type": "FISHEYE_LENS_POLYNOMIAL", "polynomial": [0.0, 0.02, 0.0, 0.0, 0.0],
                   "fisheye_fov": 3.0, "sensor_size": [36.0, 24.0]},
    "cylindrical": {"panorama_type": "CENTRAL_CYLINDRICAL", "cylinder_range": [-3.0, 3.0, -1.0, 1.0]},
}


def base_scenes() -> dict[str, dict]:
    """One scene per camera model (the ``blender`` one also in ``ORTHO``, the panoramic one per projection)."""
    scenes = {name: _base(copy.deepcopy(camera)) for name, camera in CAMERAS.items()}
    scenes["blender_ortho"] = _base({**copy.deepcopy(CAMERAS["blender"]), "type": "ORTHO"})
    core = {k: v for k, v in CAMERAS["panoramic"].items() if not k.startswith(("latitude", "longitude"))}
    for name, fields in PANORAMAS.items():
        scenes[name] = _base({**copy.deepcopy(core), **copy.deepcopy(fields)})
    return copy.deepcopy(scenes)  # no list shared with the module's constants or another field


def numeric_leaves(value, path=()):
    """Paths (tuples of keys and indices) of every number in a JSON value (not booleans)."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield from numeric_leaves(item, path + (key,))
    elif isinstance(value, list):
        for k, item in enumerate(value):
            yield from numeric_leaves(item, path + (k,))
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield path


def cases() -> list[tuple[str, tuple, object]]:
    """``(scene, path, value)``: the camera fields of every model; every other field in the lecture scene."""
    out = []
    for name, scene in base_scenes().items():
        for path in numeric_leaves(scene):
            if name != "lecture" and path[0] != "camera":
                continue
            out += [(name, path, value) for value in HOSTILE]
    return out


def case_id(case) -> str:
    name, path, value = case
    return f"{name}:{'.'.join(map(str, path))}={value!r}"


def mutated(case) -> dict:
    name, path, value = case
    data = base_scenes()[name]
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


def run_case(case, folder: Path) -> dict:
    """Render one case through ``rtcore render`` in this process; RuntimeWarnings are errors."""
    if not hasattr(cli.plugins, "cache_info"):  # entry points read once, not per case (0.15 s each)
        cli.plugins = functools.lru_cache(maxsize=None)(cli.plugins)
    scene = folder / "scene.json"
    scene.write_text(json.dumps(mutated(case)))
    out, err = io.StringIO(), io.StringIO()
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with redirect_stdout(out), redirect_stderr(err):
                try:
                    status = cli.main(["render", str(scene), "-o", str(folder / "out.png"), "-q", "--mode", "trace",
                                       "--max-depth", "1"])
                except SystemExit as exc:  # a usage error
                    status = exc.code
        seconds = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return {"status": status, "stderr": err.getvalue(), "stdout": out.getvalue(), "seconds": seconds, "peak": peak}
