"""Scene files: ``scene.json`` for the structure, ``scene.npz`` beside it for the arrays.

The format is documented in ``docs/scene-format.md``. In short::

    {"format": "rtcore-scene", "version": 2,
     "arrays": {"file": "scene.npz", "sha256": "..."},      # only if arrays are used
     "camera": {"model": "lecture" | "look_at" | "blender", ...} | null,
     "shapes": [{"kind": "sphere", "center": [0, 0, 1], "radius": 1}, ...],
     "objects": [{"name": "ball", "shape": 0, "index": 1, "material": "red"}, ...],
     "materials": {"red": {"node": "principled", "base_color": [0.8, 0.1, 0.1]}, ...},
     "images": [{"name": "mask.png", "pixels": {"npz": "image0.pixels"}, ...}, ...],
     "lights": [...], "world": {...}, "render": {...}}

Shapes form a table: each is written once and referred to by its position, by
objects and by instances and CSG nodes, which may only refer to EARLIER shapes
(so there are no cycles). A mesh shared by many instances is stored once.

:func:`save` writes both files atomically (the ``.npz`` first; the JSON records
its SHA-256 so a pair from two different saves is refused). :func:`load`
validates everything and raises :class:`SceneFileError` with a one-line message
naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import stat
from pathlib import Path

import numpy as np

from .. import accel
from ..camera import CAMERA_TYPES, PANORAMA_TYPES, SENSOR_FITS, Camera, PanoramicCamera
from ..shapes.instance import SINGULAR_CONDITION
from .. import materials as graphs
from ..io.atomic import atomic_open
from ..limits import MAX_IMAGE_SIDE, MAX_PASS_INDEX, MAX_SCENE_BYTES, MAX_WORKERS, MIN_POSITIVE, check_image_size
from ..rays import SPAWN_RULES, SPHERE_METHODS, TRIANGLE_TESTS
from ..passes import PASSES
from ..scene import DATA_FACES, LIGHT_KINDS, Light, Scene, World
from . import materials as material_file
from . import world as world_file
from .arrays import NpzArrays, check_npz, sha256
from .checker import Node, SceneFileError, one_line
from .shapes import load_shapes, shape_entries, shape_ref, shape_table

__all__ = ["FORMAT", "VERSION", "SceneFileError", "load", "loads_json", "save"]

FORMAT = "rtcore-scene"
VERSION = 2
#: The version a file with an instance array (kind ``instances``) is written as; other files stay
#: version 2, byte for byte as before.
VERSION_INSTANCES = 3
#: The version that added the world's node graph (``world.graph``)
VERSION_WORLD_GRAPH = 4
#: The version that added procedural textures and texture coordinates in materials, and a mesh's
#: texture space (``texspace``)
VERSION_PROCEDURAL = 5
#: The version that added an instance array's per-row Object Info values (``random``, ``colors``)
VERSION_INSTANCE_VALUES = 6

#: Versions this rtcore reads (version 1: plain materials only, no colour attributes; version 2:
#: no instance arrays).
READS = (1, 2, 3, 4, 5, 6)

TOP_REQUIRED = ("format", "version", "objects", "shapes")
TOP_OPTIONAL = ("arrays", "camera", "materials", "images", "lights", "world", "render")

#: Render options a scene file may carry, with their allowed values.
RENDER_OPTIONS = ("passes", "sphere", "triangle", "accel", "spawn", "threshold", "workers", "tile_size")

#: How a camera is given: the lecture's fields, look-at, Blender's camera data, or a panoramic camera.
CAMERA_MODELS = ("lecture", "look_at", "blender", "panoramic")
#: A panoramic camera's fields (:class:`rtcore.PanoramicCamera`), vectors by their lengths.
CAMERA_PANORAMIC = {"Loc": 3, "Dir": 3, "Right": 3, "Up": 3, "width": 0, "height": 0, "panorama_type": 0}
CAMERA_PANORAMIC_OPTIONAL = {
    "fisheye_fov": 1, "fisheye_lens": 1, "latitude_min": 1, "latitude_max": 1, "longitude_min": 1,
    "longitude_max": 1, "polynomial": 5, "cylinder_range": 4, "sensor_size": 2, "shift": 2, "sample_offset": 2,
    "clip_start": 1, "clip_end": 1,
}
#: A panoramic camera's fields that are sizes (> 0): a fisheye lens of 0 mm has no image.
PANORAMIC_SIZES = ("fisheye_fov", "fisheye_lens", "clip_end")
CAMERA_LECTURE = ("Loc", "Dir", "Right", "Up", "ProjDist", "Wp", "Hp", "width", "height")
CAMERA_LECTURE_OPTIONAL = ("orthographic", "shift", "sample_offset", "clip_start", "clip_end")
#: Blender camera fields that are sizes (> 0): a lens of 0 mm has no field of view.
BLENDER_CAMERA_SIZES = ("lens", "sensor_width", "sensor_height", "ortho_scale", "pixel_aspect_x", "pixel_aspect_y",
                        "clip_end")
CAMERA_BLENDER_OPTIONAL = (
    "type", "lens", "sensor_width", "sensor_height", "sensor_fit", "ortho_scale", "shift_x", "shift_y",
    "pixel_aspect_x", "pixel_aspect_y", "clip_start", "clip_end", "sample_offset",
)


# ======================================================================================
# Loading
# ======================================================================================


def _reject_duplicates(pairs):
    seen = {}
    for key, value in pairs:
        if key in seen:
            raise ValueError(f"duplicate key {key!r}")
        seen[key] = value
    return seen


def loads_json(text: str | bytes, label: str):
    """Decode scene JSON (``NaN``/``Infinity`` are decoded, then refused by field)."""
    try:
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        return json.loads(text, object_pairs_hook=_reject_duplicates)
    except UnicodeDecodeError as exc:
        raise SceneFileError(f"{label}: not UTF-8 text (byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise SceneFileError(f"{label}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    except ValueError as exc:
        raise SceneFileError(one_line(f"{label}: invalid JSON: {exc}")) from None
    except RecursionError:
        raise SceneFileError(f"{label}: invalid JSON: nested too deeply") from None


def load(path: str | os.PathLike, *, width: int | None = None, height: int | None = None):
    """Read and validate a scene file.

    Parameters
    ----------
    path : path-like
        The ``.json`` file (its ``.npz``, if any, is named inside it).
    width, height : int, optional
        Override the camera's resolution (see :func:`resize_spec`).

    Returns
    -------
    scene : Scene
    camera : Camera or None
    options : dict
        The file's ``render`` options (keys from :data:`RENDER_OPTIONS`).

    Raises
    ------
    SceneFileError
        One line naming the file and the field.
    """
    path = Path(path)
    label = str(path)
    data = _read_scene_bytes(path, label)
    root = Node(loads_json(data, label), "", label)
    top = root.fields(TOP_REQUIRED, TOP_OPTIONAL)
    fmt = top["format"]
    if fmt.value != FORMAT:
        fmt.fail(f"expected {FORMAT!r}, got {fmt.value!r} (not an rtcore scene file)")
    version = top["version"].integer()
    if version not in READS:
        top["version"].fail(f"version {version} is not supported (this rtcore reads versions "
                            f"{', '.join(map(str, READS))})")
    if version == 1 and "images" in top:
        top["images"].fail("version 1 files have no images (version 2 does)")

    arrays = _open_arrays(top.get("arrays"), path)
    try:
        shapes = load_shapes(top["shapes"], arrays, version)
        images = material_file.load_images(top["images"], arrays) if "images" in top else []
    finally:
        if arrays is not None:
            arrays.close()
    scene = Scene()
    if "materials" in top:
        for name, node in top["materials"].items():
            scene.materials[name] = material_file.load_material(node, images, version)
    for node in top["objects"].list():
        _add_object(scene, node, shapes)
    if "lights" in top:
        scene.lights = [_load_light(node) for node in top["lights"].list()]
    if "world" in top:
        scene.world = _load_world(top["world"], images, version)
    camera = None
    if "camera" in top and not top["camera"].optional():
        camera = _load_camera(top["camera"], width, height)
    options = _load_render_options(top["render"]) if "render" in top else {}
    return scene, camera, options


def _read_scene_bytes(path: Path, label: str) -> bytes:
    """The bytes of a scene file: a regular file of at most :data:`rtcore.limits.MAX_SCENE_BYTES`
    (not a device such as /dev/zero, a FIFO or a directory)."""
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise SceneFileError(f"{label}: is a directory, not a scene file")
        if not stat.S_ISREG(info.st_mode):
            raise SceneFileError(f"{label}: not a regular file (a device or a pipe), not a scene file")
        if info.st_size <= MAX_SCENE_BYTES:
            with open(path, "rb") as f:  # read(n) allocates n bytes first: ask only for what is there
                data = f.read(info.st_size + 1)
    except OSError as exc:
        raise SceneFileError(f"{label}: cannot read: {exc.strerror or exc}") from None
    if info.st_size > MAX_SCENE_BYTES or len(data) > MAX_SCENE_BYTES:
        raise SceneFileError(f"{label}: larger than {MAX_SCENE_BYTES // 2**20} MiB of JSON (the arrays belong in "
                             "its .npz)")
    return data


def _add_object(scene: Scene, node: Node, shapes: list) -> None:
    """One entry of ``objects``: a shape of the table, its name, pass index and material, and
    ``data_faces`` (which faces the data passes see: both, front, back or none; default both)."""
    f = node.fields(("shape",), ("name", "index", "material", "color", "random", "data_faces"))
    shape = shape_ref(f["shape"], shapes, len(shapes))
    name = f["name"].string() if "name" in f else None
    index = f["index"].integer(minimum=0, maximum=MAX_PASS_INDEX) if "index" in f else 0
    material = None
    if "material" in f and not f["material"].optional():
        material = f["material"].string()
        if material not in scene.materials:
            f["material"].fail(f"unknown material {material!r} (not in 'materials')")
    data_faces = f["data_faces"].string() if "data_faces" in f else "both"
    if data_faces not in DATA_FACES:
        f["data_faces"].fail(f"{data_faces!r}: expected one of {', '.join(DATA_FACES)}")
    obj = scene.add(shape, name=name, index=index, material=material, data_faces=data_faces)
    if "color" in f:  # what Object Info nodes read (version 5)
        obj.color = tuple(f["color"].vector(4).tolist())
    if "random" in f:
        obj.random = float(f["random"].number())


def _open_arrays(node: Node | None, path: Path) -> NpzArrays | None:
    if node is None or node.optional():
        return None
    f = node.fields(("file",), ("sha256",))
    name = f["file"].string()
    if not name or Path(name).name != name or name in (".", ".."):
        f["file"].fail(f"expected a plain file name beside the scene file, got {name!r}")
    digest = f["sha256"].string() if "sha256" in f else None
    if not path.with_name(name).is_file():
        f["file"].fail(f"no such file {name!r} beside the scene file (its arrays)")
    label = str(path.with_name(name))
    return NpzArrays(path.with_name(name), label, digest)


def _construct(node: Node, build):
    """Call a constructor; its ValueError/TypeError becomes this field's error."""
    try:
        return build()
    except (ValueError, TypeError) as exc:
        node.fail(str(exc))


#: The World's fields a scene file holds as numbers, colours, flags and names (its node graph, the
#: ``texture``, is the ``graph`` field: :mod:`rtcore.scenefile.world`)
WORLD_FIELDS = tuple(fd.name for fd in dataclasses.fields(World) if fd.name != "texture")


def _load_world(node: Node, images: list, version: int) -> World:
    """A World: every field of :data:`WORLD_FIELDS` optional, numbers or vectors of numbers, and
    (version 4) its node graph."""
    defaults = {fd.name: fd.default for fd in dataclasses.fields(World) if fd.name in WORLD_FIELDS}
    values = {}
    for name, value in node.fields((), tuple(defaults) + ("graph",)).items():
        if name == "graph":
            if version < VERSION_WORLD_GRAPH:
                value.fail(f"version {version} files have no world graph (version {VERSION_WORLD_GRAPH} does)")
            values["texture"] = world_file.load_graph(value, images)
            continue
        default = defaults[name]
        if isinstance(default, tuple):
            n = len(value.value) if isinstance(value.value, list) and len(value.value) in (3, 4) else len(default)
            values[name] = tuple(value.vector(n).tolist())
        elif isinstance(default, bool):
            values[name] = value.boolean()
        elif isinstance(default, str):
            values[name] = value.string()
        else:
            values[name] = value.number()
    return _construct(node, lambda: World(**values))


#: A light's yes/no fields
LIGHT_FLAGS = ("soft_falloff", "cast_shadow", "visible_camera", "visible_diffuse", "visible_glossy",
               "visible_transmission")


def _load_light(node: Node) -> Light:
    f = node.fields(("kind",), ("name", "color", "energy", "matrix", "size", "size_y", "shape", "spot_size",
                               "spot_blend", "angle") + LIGHT_FLAGS)
    values = {"kind": f["kind"].string(LIGHT_KINDS)}
    for name, value in f.items():
        if name == "kind":
            continue
        if name in ("name", "shape"):
            values[name] = value.string()
        elif name == "color":
            values[name] = tuple(value.vector(3).tolist())
        elif name == "matrix":
            values[name] = _light_matrix(value, values["kind"])
        elif name in LIGHT_FLAGS:
            values[name] = value.boolean()
        else:
            values[name] = _light_number(value, name)
    return _construct(node, lambda: Light(**values))


#: Blender's ranges of a light's sizes and angles (radians); energy may be any number.
LIGHT_RANGES = {"size": (0.0, None), "size_y": (0.0, None), "angle": (0.0, math.pi),
                "spot_size": (math.radians(1.0), math.pi), "spot_blend": (0.0, 1.0)}


def _light_number(node: Node, name: str) -> float:
    """A light's number within :data:`LIGHT_RANGES`; a size or angle is 0 or at least
    :data:`rtcore.limits.MIN_POSITIVE` (its square must not vanish)."""
    if name not in LIGHT_RANGES:
        return node.number()
    low, high = LIGHT_RANGES[name]
    v = node.number(nonnegative=True)
    if v < low or (high is not None and v > high) or 0 < v < MIN_POSITIVE:
        shown = f"{low:g} to {high:g}" if high is not None else f"0 or at least {MIN_POSITIVE:g}"
        node.fail(f"expected {shown}{' (0 or at least 1e-12)' if high is not None and low == 0 else ''}, got {v!r}")
    return v


#: Lights whose matrix gives a direction or a shape (its 3x3 part must be invertible).
ORIENTED_LIGHTS = ("sun", "spot", "area")


def _light_matrix(node: Node, kind: str) -> np.ndarray:
    """A light's 4x4 ``matrix_world``; a sun, spot or area light's must not be singular."""
    matrix = node.matrix(4, 4)
    if kind in ORIENTED_LIGHTS and not np.linalg.cond(matrix[:3, :3]) < SINGULAR_CONDITION:
        node.fail(f"a {kind} light's matrix is singular (a zero scale): it has no direction")
    return matrix


def _load_camera(node: Node, width: int | None, height: int | None) -> Camera:
    if not isinstance(node.value, dict):
        node.fail("expected an object or null")
    if "model" not in node.value:
        node.child("model", None).fail("missing required field")
    kind = node.child("model", node.value["model"]).string(CAMERA_MODELS)
    build = {"lecture": _lecture_camera, "look_at": _look_at_camera, "blender": _blender_camera,
             "panoramic": _panoramic_camera}[kind]
    return build(node, width, height)


def _panoramic_camera(node: Node, width: int | None, height: int | None) -> PanoramicCamera:
    """``model: "panoramic"``: :class:`rtcore.PanoramicCamera`'s own fields."""
    f = node.fields(("model",) + tuple(CAMERA_PANORAMIC), tuple(CAMERA_PANORAMIC_OPTIONAL))
    sizes = {**CAMERA_PANORAMIC, **CAMERA_PANORAMIC_OPTIONAL}
    args = {}
    for n, value in f.items():
        if n in ("width", "height"):
            args[n] = value.integer(minimum=1, maximum=MAX_IMAGE_SIDE)
        elif n == "panorama_type":
            args[n] = value.string(PANORAMA_TYPES)
        elif n != "model":
            args[n] = (value.number(positive=n in PANORAMIC_SIZES, nonnegative=n == "clip_start") if sizes[n] == 1
                       else tuple(value.vector(sizes[n]).tolist()))
    if "sensor_size" in args and not min(args["sensor_size"]) >= MIN_POSITIVE:
        f["sensor_size"].fail(f"expected two positive sizes (at least {MIN_POSITIVE:g}), "
                              f"got {list(args['sensor_size'])}")
    _check_directions(f, args)
    args["width"], args["height"] = resize_spec(args["width"], args["height"], width, height)
    return _construct(node, lambda: PanoramicCamera(**args))


def _check_directions(f: dict, args: dict) -> None:
    """A camera's ``Dir``, ``Right`` and ``Up``: a zero vector points nowhere."""
    for n in ("Dir", "Right", "Up"):
        if n in args and not np.abs(args[n]).max() >= MIN_POSITIVE:
            f[n].fail(f"expected a direction, got the zero vector {list(args[n])}")


def _lecture_camera(node: Node, width: int | None, height: int | None) -> Camera:
    """``model: "lecture"``: the lecture's own fields (``Loc``, ``Dir``, ... ``ProjDist``, ``Wp``, ``Hp``)."""
    f = node.fields(("model",) + CAMERA_LECTURE, CAMERA_LECTURE_OPTIONAL)
    args = {n: f[n].vector(3) for n in ("Loc", "Dir", "Right", "Up")}
    _check_directions(f, args)
    args.update({n: f[n].number(positive=True) for n in ("ProjDist", "Wp", "Hp")})
    args.update({n: f[n].integer(minimum=1, maximum=MAX_IMAGE_SIDE) for n in ("width", "height")})
    if "orthographic" in f:
        args["orthographic"] = f["orthographic"].boolean()
    for n in ("shift", "sample_offset"):
        if n in f:
            args[n] = tuple(f[n].vector(2).tolist())
    if "clip_start" in f and not f["clip_start"].optional():
        args["clip_start"] = f["clip_start"].number(nonnegative=True)
    if "clip_end" in f and not f["clip_end"].optional():
        args["clip_end"] = f["clip_end"].number(positive=True)
    args.update(_resized_lecture(args, width, height))
    return _construct(node, lambda: Camera(**args))


def _look_at_camera(node: Node, width: int | None, height: int | None) -> Camera:
    """``model: "look_at"``: eye, target, up and a horizontal field of view."""
    f = node.fields(("model", "eye", "target", "width", "height"), ("up", "fov_deg", "near"))
    args = {n: f[n].vector(3) for n in ("eye", "target", "up") if n in f}
    args.update({n: f[n].number(positive=True) for n in ("near",) if n in f})
    if "fov_deg" in f:  # a pinhole sees less than a half space
        args["fov_deg"] = f["fov_deg"].number(positive=True, below=180)
    w, h = f["width"].integer(minimum=1, maximum=MAX_IMAGE_SIDE), f["height"].integer(minimum=1, maximum=MAX_IMAGE_SIDE)
    args["width"], args["height"] = resize_spec(w, h, width, height)
    return _construct(node, lambda: Camera.look_at(**args))


def _blender_camera(node: Node, width: int | None, height: int | None) -> Camera:
    """``model: "blender"``: Blender's camera data and render settings (:meth:`Camera.blender`)."""
    f = node.fields(("model", "matrix_world", "res_x", "res_y"), CAMERA_BLENDER_OPTIONAL)
    args = {"matrix_world": f["matrix_world"].matrix(4, 4)}
    if not np.linalg.cond(args["matrix_world"][:3, :3]) < SINGULAR_CONDITION:
        f["matrix_world"].fail("singular (a zero scale): the camera has no view direction")
    w, h = f["res_x"].integer(minimum=1, maximum=MAX_IMAGE_SIDE), f["res_y"].integer(minimum=1, maximum=MAX_IMAGE_SIDE)
    args["res_x"], args["res_y"] = resize_spec(w, h, width, height)
    for n, value in f.items():
        if n in ("model", "matrix_world", "res_x", "res_y"):
            continue
        if n == "sample_offset":
            args[n] = tuple(value.vector(2).tolist())
        elif n == "sensor_fit":
            args[n] = value.string(SENSOR_FITS)
        elif n == "type":
            args[n] = value.string(CAMERA_TYPES)
        else:
            args[n] = value.number(positive=n in BLENDER_CAMERA_SIZES, nonnegative=n == "clip_start")
    return _construct(node, lambda: Camera.blender(**args))


def resize_spec(w: int, h: int, width: int | None, height: int | None) -> tuple[int, int]:
    """The new ``(width, height)``: a dimension not given follows the other's
    scale, so the picture keeps its aspect (both within :data:`rtcore.limits.MAX_IMAGE_SIDE`)."""
    if width is None and height is None:
        W, H = w, h
    elif height is None:
        W, H = width, max(1, round(h * width / w))
    elif width is None:
        W, H = max(1, round(w * height / h)), height
    else:
        W, H = width, height
    check_image_size(W, H, "resized image")
    return W, H


def _resized_lecture(args: dict, width: int | None, height: int | None) -> dict:
    """The lecture camera at another resolution: the same ``Wp`` (horizontal
    extent) and pixel aspect; ``Hp`` follows the new height."""
    if width is None and height is None:
        return {}
    w, h = args["width"], args["height"]
    W, H = resize_spec(w, h, width, height)
    pixel_aspect = (args["Hp"] / h) / (args["Wp"] / w)
    return {"width": W, "height": H, "Hp": args["Wp"] / W * H * pixel_aspect}


def _load_render_options(node: Node) -> dict:
    out = {}
    for name, value in node.fields((), RENDER_OPTIONS).items():
        if name == "passes":
            out[name] = tuple(v.string(PASSES) for v in value.list())
        elif name in ("sphere", "triangle", "accel", "spawn"):
            choices = {"sphere": SPHERE_METHODS, "triangle": TRIANGLE_TESTS, "accel": accel.available(),
                       "spawn": SPAWN_RULES}[name]
            out[name] = value.string(choices)
        elif name == "threshold":
            out[name] = value.number(positive=True)
        elif name == "tile_size":
            out[name] = value.integer(minimum=1, maximum=MAX_IMAGE_SIDE)
        else:
            out[name] = value.integer(minimum=1, maximum=MAX_WORKERS)
    return out


# ======================================================================================
# Saving
# ======================================================================================


def _vec(a) -> list:
    return np.asarray(a, dtype=np.float64).tolist()


def _camera_entry(camera: Camera) -> dict:
    if camera.panoramic:
        entry = {"model": "panoramic", "width": int(camera.width), "height": int(camera.height),
                 "panorama_type": camera.panorama_type}
        for name, size in {**CAMERA_PANORAMIC, **CAMERA_PANORAMIC_OPTIONAL}.items():
            if size:
                value = getattr(camera, name)
                entry[name] = float(value) if size == 1 else list(map(float, value))
        return entry
    entry = {"model": "lecture"}
    for name in ("Loc", "Dir", "Right", "Up"):
        entry[name] = _vec(getattr(camera, name))
    for name in ("ProjDist", "Wp", "Hp"):
        entry[name] = float(getattr(camera, name))
    entry.update(width=int(camera.width), height=int(camera.height), orthographic=bool(camera.orthographic),
                 shift=list(map(float, camera.shift)), sample_offset=list(map(float, camera.sample_offset)),
                 clip_start=None if camera.clip_start is None else float(camera.clip_start),
                 clip_end=None if math.isinf(camera.clip_end) else float(camera.clip_end))
    return entry


def _plain(value):
    """A dataclass field as JSON (tuples and arrays to lists)."""
    if isinstance(value, (tuple, list, np.ndarray)):
        return np.asarray(value, dtype=np.float64).tolist()
    if isinstance(value, (str, bool)):
        return value
    return float(value)


def to_json(scene: Scene, camera: Camera | None = None, options: dict | None = None) -> tuple[dict, dict]:
    """The scene as a JSON-ready dict and its arrays (member name -> array).

    The ``arrays`` field (with its ``sha256``) is added by :func:`save`.
    """
    table, index = shape_table(scene)
    arrays: dict[str, np.ndarray] = {}
    shapes = shape_entries(table, index, arrays)
    materials, images = material_file.materials_entry(scene.materials, arrays)
    objects = []
    for obj in scene.objects:
        entry = {"name": obj.name, "shape": index[id(obj.shape)], "index": int(obj.index)}
        if obj.data_faces != "both":
            entry["data_faces"] = obj.data_faces
        if obj.material is not None:
            entry["material"] = obj.material
            # A name the scene does not define renders with the default material: keep that explicit
            if obj.material not in materials:
                materials.update(material_file.materials_entry({obj.material: graphs.DEFAULT_MATERIAL}, arrays)[0])
        if tuple(obj.color) != (1.0, 1.0, 1.0, 1.0):
            entry["color"] = [float(c) for c in obj.color]
        if obj.random:
            entry["random"] = float(obj.random)
        objects.append(entry)
    data = {"format": FORMAT, "version": max([VERSION] + [type(shape).SINCE for shape in table])}
    texture_space = any(getattr(s, "texspace", None) is not None or getattr(s, "orco", None) is not None for s in table)
    if (material_file.uses_procedural(scene.materials) or texture_space
            or any("color" in entry or "random" in entry for entry in objects)):
        data["version"] = max(data["version"], VERSION_PROCEDURAL)
    if any(getattr(s, "has_values", lambda: False)() for s in table):  # an instance array's row values
        data["version"] = max(data["version"], VERSION_INSTANCE_VALUES)
    data["camera"] = None if camera is None else _camera_entry(camera)
    data["shapes"] = shapes
    data["objects"] = objects
    data["materials"] = materials
    if images:
        data["images"] = images
    data["lights"] = [{k: _plain(v) for k, v in dataclasses.asdict(light).items()} for light in scene.lights]
    data["world"] = {name: _plain(getattr(scene.world, name)) for name in WORLD_FIELDS}
    graph = world_file.graph_entry(scene.world, images, arrays)
    if graph is not None:
        data["world"]["graph"] = graph
        data["version"] = max(data["version"], VERSION_WORLD_GRAPH)
        if images:
            data["images"] = images
    if options:
        data["render"] = {k: (list(v) if isinstance(v, (tuple, list)) else v) for k, v in options.items()}
    return data, arrays


def _is_flat(value) -> bool:
    """Numbers, strings, and lists of them (vectors and matrices): one line."""
    if isinstance(value, list):
        return all(not isinstance(v, (dict, list)) or (isinstance(v, list) and _is_flat(v)) for v in value)
    return not isinstance(value, dict)


def dumps(data, level: int = 0) -> str:
    """JSON text with one field per line and vectors and matrices on one line each
    (NaN and infinity are refused, as strict JSON)."""
    pad, inner = " " * level, " " * (level + 1)
    if _is_flat(data) or not data:
        return json.dumps(data, allow_nan=False, separators=(", ", ": "))
    if isinstance(data, dict):
        items = [f"{inner}{json.dumps(k)}: {dumps(v, level + 1)}" for k, v in data.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    items = [f"{inner}{dumps(v, level + 1)}" for v in data]
    return "[\n" + ",\n".join(items) + "\n" + pad + "]"


def save(scene: Scene, path: str | os.PathLike, camera: Camera | None = None, options: dict | None = None) -> Path:
    """Write ``scene`` (and ``camera``, and render ``options``) to a scene file.

    Parameters
    ----------
    scene : Scene
    path : path-like
        The ``.json`` file; arrays go to the same name with ``.npz``.
    camera : Camera, optional
        Written in the lecture's terms (``model: "lecture"``), exactly.
    options : dict, optional
        Render options (keys from :data:`RENDER_OPTIONS`).

    Returns
    -------
    Path
        The JSON file written.
    """
    path = Path(path)
    npz_path = path.with_suffix(".npz")
    if npz_path == path:
        raise SceneFileError(f"{path}: the scene file must not end in .npz")
    if options:
        for key in options:
            if key not in RENDER_OPTIONS:
                raise SceneFileError(f"{path}: render option {key!r}: expected one of {', '.join(RENDER_OPTIONS)}")
    data, arrays = to_json(scene, camera, options)
    if arrays:
        # Arrays first, so that the JSON never names an .npz not fully written
        with atomic_open(npz_path, "wb", verify=check_npz) as f:
            np.savez(f, **arrays)
        data = {"format": data["format"], "version": data["version"],
                "arrays": {"file": npz_path.name, "sha256": sha256(npz_path)},
                **{k: v for k, v in data.items() if k not in ("format", "version")}}
    text = dumps(data)
    with atomic_open(path, "w", encoding="utf-8") as f:
        f.write(text + "\n")
    return path
