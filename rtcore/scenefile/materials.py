"""The scene file's ``materials`` and ``images``: shader graphs to JSON and back.

A material is its graph (:mod:`rtcore.materials`) written as nested objects::

    "materials": {
      "red": {"node": "principled", "base_color": [0.8, 0.1, 0.1], "metallic": 0.0},
      "decal": {"node": "mix", "factor": {"image": 0, "output": "Alpha"},
                "a": {"node": "transparent"}, "b": {"node": "diffuse", "color": {"attribute": "Col"}}},
      "void": null
    },
    "images": [{"name": "mask.png", "pixels": {"npz": "image0.pixels"}, "interpolation": "Closest", ...}]

A shader's inputs are numbers, colours ([3] or [4]), an image of the ``images``
table (its ``Color`` or ``Alpha``; ``"alpha_linked": false`` when the node's Alpha is
unused, so its Color is premultiplied), a colour attribute of the mesh (by name), a Geometry
node's output (``{"geometry": "Normal"}``), or a
colour or number node (:mod:`rtcore.material_nodes`: ``{"value_node": "mix_color", "blend":
"MULTIPLY", "factor": 1.0, "a": ..., "b": ...}``, its settings as they are, its inputs as
inputs; a BSDF's ``normal`` is such a value too, e.g. ``{"value_node": "normal_map", "space":
"TANGENT", "uv_map": "", "color": {"image": 0}, "strength": 1.0}`` or ``"bump"``: :mod:`rtcore.normal_map`,
left out for the shading normal); ``null`` is no closure. Inputs left out take the node's defaults. Version 1's
plain materials (``{"base_color": [...], "metallic": ...}``, no ``node``) load as
a Principled of constants.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import material_nodes as nodes
from .. import materials as graphs
from .. import procedural
from ..normal_map import Bump, NormalMap
from ..textures import ALPHA_MODES, EXTENSIONS, INTERPOLATIONS, ImageTexture
from .arrays import read_array
from ..limits import POSITIVE_INPUTS
from .checker import Node

#: Scene-file node name -> graph node class.
NODES = {"principled": graphs.Principled, "diffuse": graphs.Diffuse, "glossy": graphs.Glossy,
         "glass": graphs.Glass, "transparent": graphs.Transparent, "emission": graphs.Emission,
         "translucent": graphs.Translucent, "sheen": graphs.Sheen,
         "mix": graphs.Mix, "add": graphs.Add}
NODE_NAMES = {cls: name for name, cls in NODES.items()}

#: The shader-valued fields (the others are values).
SHADER_FIELDS = ("a", "b")

#: Fields that are a name (a node's setting, not an input).
STRING_FIELDS = ("distribution",)

#: Fields of a version 1 plain material.
PLAIN_FIELDS = ("base_color", "metallic", "roughness", "transmission", "ior", "emission", "emission_strength")

OUTPUTS = ("Color", "Alpha", "Fac")

#: Scene-file name -> colour or number node class (:mod:`rtcore.material_nodes`).
VALUE_NODES = {"mix_color": nodes.MixColor, "mix_float": nodes.MixFloat, "math": nodes.Math,
               "invert": nodes.Invert, "gamma": nodes.Gamma, "bright_contrast": nodes.BrightContrast,
               "to_bw": nodes.ToBW, "separate": nodes.Separate, "combine": nodes.Combine, "clamp": nodes.Clamp,
               "map_range": nodes.MapRange, "color_ramp": nodes.ColorRamp, "vector_math": nodes.VectorMath,
               "average": nodes.Average, "facing": nodes.Facing, "mapping": nodes.Mapping,
               "checker": nodes.Checker, "noise_texture": procedural.NoiseTexture,
               "voronoi_texture": procedural.VoronoiTexture, "gradient_texture": procedural.GradientTexture,
               "white_noise_texture": procedural.WhiteNoiseTexture,
               "magic_texture": procedural.MagicTexture, "wave_texture": procedural.WaveTexture,
               "brick_texture": procedural.BrickTexture, "hue_saturation": nodes.HueSaturation,
               "rgb_curves": nodes.RGBCurves, "normal_map": NormalMap, "bump": Bump,
               "vector_rotate": nodes.VectorRotate, "vector_transform": procedural.VectorTransform}
VALUE_NODE_NAMES = {cls: name for name, cls in VALUE_NODES.items()}


# -- loading --------------------------------------------------------------------------------


def load_images(node: Node, arrays) -> list[ImageTexture]:
    """The ``images`` table: pixels (H, W, 4) inline or in the .npz, and how they are read."""
    images = []
    for entry in node.list():
        f = entry.fields(("pixels",), ("name", "interpolation", "extension", "colorspace", "alpha_mode", "tiles"))
        pixels = read_array(f["pixels"], arrays, "float", ((None, None, 4),))
        if 0 in pixels.shape:
            f["pixels"].fail(f"expected at least one pixel, got shape {pixels.shape}")
        tiles = None
        if "tiles" in f:  # a UDIM image: [{"number": 1001, "pixels": ...}, ...]
            tiles = {}
            for tile in f["tiles"].list():
                t = tile.fields(("number", "pixels"), ())
                tiles[t["number"].integer(minimum=1001)] = read_array(t["pixels"], arrays, "float",
                                                                      ((None, None, 4),)).astype(np.float32)
        images.append(ImageTexture(
            pixels.astype(np.float32),
            f["interpolation"].string(INTERPOLATIONS) if "interpolation" in f else "Linear",
            f["extension"].string(EXTENSIONS) if "extension" in f else "REPEAT",
            f["colorspace"].string() if "colorspace" in f else "sRGB",
            f["name"].string() if "name" in f else "",
            f["alpha_mode"].string(ALPHA_MODES) if "alpha_mode" in f else "STRAIGHT", tiles))
    return images


def load_material(node: Node, images: list, version: int):
    """One entry of ``materials``: a graph (version 1: the plain fields too)."""
    if version == 1 or (isinstance(node.value, dict) and "node" not in node.value):
        if version != 1:
            node.child("node", None).fail("missing required field (a shader node: "
                                          f"{', '.join(NODES)}; or null)")
        values = {}
        for name, value in node.fields((), PLAIN_FIELDS).items():
            if name in ("base_color", "emission"):
                n = len(value.value) if isinstance(value.value, list) and len(value.value) in (3, 4) else 3
                values[name] = tuple(value.vector(n).tolist())
            else:
                values[name] = value.number(positive=name in POSITIVE_INPUTS)
        return graphs.Material(**values)
    return _shader(node, images, 0)


def _shader(node: Node, images: list, depth: int):
    if node.optional():
        return None
    if depth > 64:
        node.fail("shader graph nested more than 64 deep")
    if not isinstance(node.value, dict) or "node" not in node.value:
        node.fail("expected a shader node ({\"node\": ...}) or null")
    cls = NODES[node.child("node", node.value["node"]).string(tuple(NODES))]
    names = [fd.name for fd in dataclasses.fields(cls)]
    required = [fd.name for fd in dataclasses.fields(cls) if fd.default is dataclasses.MISSING
                and fd.default_factory is dataclasses.MISSING]
    f = node.fields(["node"] + required, [n for n in names if n not in required])
    args = {}
    for name, value in f.items():
        if name == "node":
            continue
        if name in STRING_FIELDS:
            args[name] = value.string()
            continue
        args[name] = (_shader(value, images, depth + 1) if name in SHADER_FIELDS
                      else _value(value, images, positive=name in POSITIVE_INPUTS))
    return cls(**args)


def _value(node: Node, images: list, positive: bool = False):
    """A shader input: a number, a colour, ``{"image": k, "output": ...}`` or ``{"attribute": name, ...}``
    (a number ``positive``: an IOR)."""
    v = node.value
    if isinstance(v, list):
        if len(v) not in (3, 4):
            node.fail(f"expected a number, a colour of 3 or 4 numbers, or an input node, got a list of {len(v)}")
        return graphs.Constant(tuple(node.vector(len(v)).tolist()))
    if not isinstance(v, dict):
        return graphs.Constant(node.number(positive=positive))
    if "value_node" in v:
        return _value_node(node, images)
    if "image" in v:
        f = node.fields(("image",), ("output", "alpha_linked", "mapping", "vector"))
        k = f["image"].integer(minimum=0)
        if k >= len(images):
            f["image"].fail(f"unknown image {k} (the images table has {len(images)})")
        return graphs.Image(images[k], f["output"].string(OUTPUTS) if "output" in f else "Color",
                            f["alpha_linked"].boolean() if "alpha_linked" in f else True,
                            _mapping(f["mapping"]) if "mapping" in f else None,
                            _value(f["vector"], images) if "vector" in f else None)
    if "uv_map" in v:
        return graphs.UVMap(node.fields(("uv_map",), ())["uv_map"].string())
    if "geometry" in v:
        return graphs.Geometry(node.fields(("geometry",), ())["geometry"].string(graphs.GEOMETRY_OUTPUTS))
    if "object_info" in v:
        return procedural.ObjectInfo(node.fields(("object_info",), ())["object_info"].string(procedural.OBJECT_INFO))
    if "texture_coordinate" in v:
        f = node.fields(("texture_coordinate",), ("object_from_world", "window"))
        matrix = (tuple(tuple(row) for row in f["object_from_world"].vector(16).reshape(4, 4).tolist())
                  if "object_from_world" in f else None)
        view = tuple(f["window"].vector(5).tolist()) if "window" in f else None
        return procedural.TextureCoordinate(f["texture_coordinate"].string(procedural.COORDINATES), matrix, view)
    if "light_path" in v:
        outputs = tuple(graphs.LIGHT_PATH_CAMERA) + ("Ray Length",)
        return graphs.LightPath(node.fields(("light_path",), ())["light_path"].string(outputs))
    f = node.fields(("attribute",), ("output",))
    return graphs.ColorAttribute(f["attribute"].string(), f["output"].string(OUTPUTS) if "output" in f else "Color")


def _mapping(node: Node) -> tuple:
    """An image's Mapping: ``[type, [location], [rotation], [scale]]``."""
    kind, location, rotation, scale = node.list(4)
    return (kind.string(nodes.MAPPINGS), tuple(location.vector(3).tolist()), tuple(rotation.vector(3).tolist()),
            tuple(scale.vector(3).tolist()))


def _value_node(node: Node, images: list):
    """A colour or number node: ``{"value_node": name, settings..., inputs...}``."""
    cls = VALUE_NODES[node.child("value_node", node.value["value_node"]).string(tuple(VALUE_NODES))]
    fds = dataclasses.fields(cls)
    required = [fd.name for fd in fds if fd.default is dataclasses.MISSING]
    f = node.fields(["value_node"] + required, [fd.name for fd in fds if fd.name not in required])
    args = {}
    for name, value in f.items():
        if name == "value_node":
            continue
        if name not in nodes.SETTINGS + procedural.SETTINGS:
            args[name] = _value(value, images)
        elif name == "positions":
            args[name] = tuple(float(x.number()) for x in value.list())
        elif name == "colors":
            args[name] = tuple(tuple(x.vector(4).tolist()) for x in value.list())
        elif name == "placement":
            args[name] = tuple(tuple(x.vector(3).tolist()) for x in value.list(3))
        elif name == "camera_from_world":  # (a Vector Transform's camera: 4 rows of 4)
            args[name] = tuple(tuple(x.vector(4).tolist()) for x in value.list(4))
        elif name == "table":
            args[name] = tuple(tuple(x.vector(3).tolist()) for x in value.list())
        elif name in ("min_x", "max_x"):
            args[name] = float(value.number())
        elif name in ("row_offset", "row_squash"):  # a Brick Texture's (amount, frequency)
            amount, frequency = value.list(2)
            args[name] = (float(amount.number()), frequency.integer(minimum=0))
        elif isinstance(value.value, bool):
            args[name] = value.boolean()
        elif isinstance(value.value, int):
            args[name] = value.integer()
        else:
            args[name] = value.string()
    return cls(**args)


# -- saving ---------------------------------------------------------------------------------


def materials_entry(scene_materials: dict, arrays: dict) -> tuple[dict, list]:
    """``(materials, images)`` of the JSON: every graph, its images once each (pixels into ``arrays``)."""
    images: list[dict] = []
    index: dict[int, int] = {}
    out = {name: _shader_entry(graph, images, index, arrays) for name, graph in scene_materials.items()}
    return out, images


def _shader_entry(shader, images: list, index: dict, arrays: dict):
    if shader is None:
        return None
    if type(shader) not in NODE_NAMES:
        raise TypeError(f"material: {type(shader).__name__} is not a shader node (expected one of "
                        f"{', '.join(cls.__name__ for cls in NODE_NAMES)})")
    entry = {"node": NODE_NAMES[type(shader)]}
    for fd in dataclasses.fields(shader):
        value = getattr(shader, fd.name)
        if fd.name in ("normal", "coat_normal") and value is None:  # (no Normal input: the shading normal)
            continue
        if fd.name in STRING_FIELDS:
            entry[fd.name] = str(value)
        elif fd.name in SHADER_FIELDS:
            entry[fd.name] = _shader_entry(value, images, index, arrays)
        else:
            entry[fd.name] = _value_entry(value, images, index, arrays)
    return entry


def _value_entry(node, images: list, index: dict, arrays: dict):
    if isinstance(node, graphs.Constant):
        v = node.value
        return np.asarray(v, dtype=np.float64).tolist() if isinstance(v, (tuple, list, np.ndarray)) else float(v)
    if isinstance(node, graphs.ColorAttribute):
        return {"attribute": node.name, "output": node.output}
    if isinstance(node, graphs.Geometry):
        return {"geometry": node.output}
    if isinstance(node, graphs.LightPath):
        return {"light_path": node.output}
    if isinstance(node, procedural.ObjectInfo):
        return {"object_info": node.output}
    if isinstance(node, procedural.TextureCoordinate):
        entry = {"texture_coordinate": node.output}
        if node.object_from_world is not None:
            entry["object_from_world"] = np.asarray(node.object_from_world, dtype=np.float64).ravel().tolist()
        if node.window is not None:
            entry["window"] = [float(v) for v in node.window]
        return entry
    if type(node) in VALUE_NODE_NAMES:
        entry = {"value_node": VALUE_NODE_NAMES[type(node)]}
        for fd in dataclasses.fields(node):
            v = getattr(node, fd.name)
            if v is None:  # (an optional input left out: a Bump without a Normal)
                continue
            entry[fd.name] = (json_setting(v) if fd.name in nodes.SETTINGS + procedural.SETTINGS
                              else _value_entry(v, images, index, arrays))
        return entry
    if isinstance(node, graphs.Image):
        entry = {"image": image_entry(node.texture, images, index, arrays), "output": node.output}
        if not node.alpha_linked:
            entry["alpha_linked"] = False
        if node.mapping is not None:
            entry["mapping"] = json_setting(tuple(node.mapping))
        if node.vector is not None:
            entry["vector"] = _value_entry(node.vector, images, index, arrays)
        return entry
    if isinstance(node, graphs.UVMap):
        return {"uv_map": node.name}
    raise TypeError(f"material input: {type(node).__name__} is not a value node")


def uses_procedural(scene_materials: dict) -> bool:
    """Whether any graph holds a procedural texture, a texture coordinate or a Normal Map or Bump node
    (:data:`VERSION_PROCEDURAL <rtcore.scenefile.VERSION_PROCEDURAL>` files do; a mesh's tangents too)."""
    kinds = procedural.NODE_TYPES + (procedural.TextureCoordinate, procedural.ObjectInfo, nodes.HueSaturation,
                                     nodes.RGBCurves, NormalMap, Bump)
    stack = list(scene_materials.values())
    while stack:
        node = stack.pop()
        if isinstance(node, kinds):
            return True
        if dataclasses.is_dataclass(node) and not isinstance(node, type):
            stack.extend(getattr(node, fd.name) for fd in dataclasses.fields(node))
    return False


def image_entry(texture, images: list, index: dict, arrays: dict) -> int:
    """The place of ``texture`` in the ``images`` table, added (its pixels into ``arrays``) if new."""
    if id(texture) not in index:
        k = index[id(texture)] = len(images)
        key = f"image{k}.pixels"
        arrays[key] = np.asarray(texture.pixels, dtype=np.float32)
        images.append({"name": texture.name, "pixels": {"npz": key}, "interpolation": texture.interpolation,
                       "extension": texture.extension, "colorspace": texture.colorspace,
                       "alpha_mode": texture.alpha_mode})
        if texture.tiles is not None:
            for number, tile in texture.tiles.items():
                arrays[f"image{k}.tile{number}"] = _rgba(tile)
            images[-1]["tiles"] = [{"number": int(number), "pixels": {"npz": f"image{k}.tile{number}"}}
                                   for number in texture.tiles]
    return index[id(texture)]


def _rgba(pixels) -> np.ndarray:
    """(H, W, 4) float32 of (H, W, 1, 3 or 4) pixels (grey repeated, alpha 1 added), as the table holds them."""
    return np.asarray(ImageTexture(pixels).pixels, dtype=np.float32)


def json_setting(v):
    """A node's setting as JSON: a name, a flag, a number, or (nested) tuples as lists."""
    if isinstance(v, tuple):
        return [json_setting(x) for x in v]
    return v
