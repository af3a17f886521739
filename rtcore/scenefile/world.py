"""The scene file's world graph (``world.graph``, version 4): :mod:`rtcore.world` nodes to JSON and back.

The graph is its root shader written as nested objects, images by their place in the file's
``images`` table::

    "world": {"graph": {"node": "mix_shader",
                        "fac": {"node": "light_path", "output": "Is Camera Ray"},
                        "a": {"node": "background", "color": [1, 1, 1], "strength": 2.0},
                        "b": {"node": "background", "color": {"node": "sky", "sun_elevation": 0.3}}}}

A node's inputs are numbers, colours or vectors ([3] or [4]) or another node (``output``: which of
its outputs, default its first); ``a`` and ``b`` of the shader mixes are shaders or ``null``.
Fields left out take the node's defaults.
"""

from __future__ import annotations

import numpy as np

from .. import world as world_graphs
from ..world import nodes as wn
from .checker import Node

#: Scene-file node name -> (class, its fields' kinds: input, shader, name, flag, number, matrix,
#: positions, colors, image) and its outputs (the first the default)
NODES = {
    "background": (wn.Background, {"color": "input", "strength": "input"}, ("Background",)),
    "add_shader": (wn.AddShader, {"a": "shader", "b": "shader"}, ("Shader",)),
    "mix_shader": (wn.MixShader, {"fac": "input", "a": "shader", "b": "shader"}, ("Shader",)),
    "texture_coordinate": (wn.TextureCoordinate, {}, wn.TextureCoordinate.OUTPUTS),
    "light_path": (wn.LightPath, {}, wn.LightPath.OUTPUTS),
    "mapping": (wn.Mapping, {"vector": "input", "matrix": "matrix", "translate": "flag", "normalize": "flag"},
                ("Vector",)),
    "environment": (world_graphs.EnvironmentTexture, {"image": "image", "projection": "name", "mapping": "matrix",
                                                      "vector": "input"}, ("Color", "Alpha")),
    "sky": (world_graphs.SkyTexture, {"sun_elevation": "number", "sun_rotation": "number", "sun_size": "number",
                                      "sun_intensity": "number", "sun_disc": "flag", "altitude": "number",
                                      "air_density": "number", "dust_density": "number", "ozone_density": "number",
                                      "vector": "input", "layout": "name", "scattering": "name"}, ("Color",)),
    "preetham": (world_graphs.PreethamSky, {"sun_direction": "vector", "turbidity": "number", "vector": "input"},
                 ("Color",)),
    "hosek_wilkie": (world_graphs.HosekWilkieSky, {"sun_direction": "vector", "turbidity": "number",
                                                   "ground_albedo": "number", "vector": "input"}, ("Color",)),
    "gradient": (wn.GradientTexture, {"gradient_type": "name", "vector": "input"}, ("Fac", "Color")),
    "checker": (wn.CheckerTexture, {"vector": "input", "color1": "input", "color2": "input", "scale": "input"},
                ("Color", "Fac", "Factor")),
    "color_ramp": (wn.ColorRamp, {"positions": "positions", "colors": "colors", "interpolation": "name",
                                  "fac": "input"}, ("Color", "Alpha")),
    "mix": (wn.MixColor, {"blend_type": "name", "fac": "input", "a": "input", "b": "input", "clamp_factor": "flag",
                          "clamp_result": "flag", "data_type": "name"}, ("Result",)),
}
NODE_NAMES = {cls: name for name, (cls, _, _) in NODES.items()}
SHADERS = ("background", "add_shader", "mix_shader")
#: Deepest nesting a file's graph may have
MAX_DEPTH = 64


# -- loading --------------------------------------------------------------------------------


def load_graph(node: Node, images: list):
    """The world's root shader of ``world.graph`` (null: none, a uniform world)."""
    if node.optional():
        return None
    return _shader(node, images, 0)


def _shader(node: Node, images: list, depth: int):
    if node.optional():
        return None
    if not isinstance(node.value, dict) or node.value.get("node") not in SHADERS:
        node.fail(f"expected a world shader ({{\"node\": ...}}: {', '.join(SHADERS)}) or null")
    return _node(node, images, depth, shader=True)[0]


def _node(node: Node, images: list, depth: int, shader: bool = False):
    """``(node, output)`` of a node object (``output`` allowed where it is an input)."""
    if depth > MAX_DEPTH:
        node.fail(f"world graph nested more than {MAX_DEPTH} deep")
    kind = node.child("node", node.value.get("node")).string(tuple(NODES))
    cls, kinds, outputs = NODES[kind]
    f = node.fields(("node",) + (("image",) if kind == "environment" else ()),
                    tuple(k for k in kinds if k != "image") + (() if shader else ("output",)))
    args = {name: _field(value, kinds[name], images, depth) for name, value in f.items()
            if name not in ("node", "output")}
    output = f["output"].string(outputs) if "output" in f else outputs[0]
    try:
        return cls(**args), output
    except (ValueError, TypeError) as exc:
        node.fail(str(exc))


def _field(node: Node, kind: str, images: list, depth: int):
    if kind == "shader":
        return _shader(node, images, depth + 1)
    if kind == "input":
        return _input(node, images, depth)
    if kind == "name":
        return node.string()
    if kind == "flag":
        return node.boolean()
    if kind == "number":
        return node.number()
    if kind == "matrix":
        return node.matrix(4, 4)
    if kind == "vector":
        return tuple(node.vector(3).tolist())
    if kind == "positions":
        return np.array([e.number() for e in node.list()], dtype=np.float64)
    if kind == "colors":
        return np.array([e.vector(4) for e in node.list()], dtype=np.float64).reshape(-1, 4)
    k = node.integer(minimum=0)  # image
    if k >= len(images):
        node.fail(f"unknown image {k} (the images table has {len(images)})")
    return images[k]


def _input(node: Node, images: list, depth: int):
    """A node's input: a number, a vector of 3 or 4 numbers, or ``{"node": ..., "output": ...}``."""
    v = node.value
    if isinstance(v, list):
        if len(v) not in (3, 4):
            node.fail(f"expected a number, 3 or 4 numbers, or a node, got a list of {len(v)}")
        return tuple(node.vector(len(v))[:3].tolist())
    if isinstance(v, dict):
        if v.get("node") in SHADERS:
            node.fail(f"a shader ({v['node']}) where a value is expected")
        made, output = _node(node, images, depth + 1)
        return wn.Socket(made, output)
    return node.number()


# -- saving ---------------------------------------------------------------------------------


def graph_entry(world, images: list, arrays: dict):
    """The JSON of the world's graph (its texture under its strength as a Background when the
    texture is a colour node; None for a uniform world); images appended to ``images``."""
    if world_graphs.is_uniform(world):
        return None
    return _entry(world_graphs.as_shader(world), images, {}, arrays, None)


def _entry(node, images, index, arrays, output):
    if node is None:
        return None
    if type(node) not in NODE_NAMES:
        raise TypeError(f"world graph: {type(node).__name__} is not a world node (expected one of "
                        f"{', '.join(cls.__name__ for cls in NODE_NAMES)})")
    name = NODE_NAMES[type(node)]
    _, kinds, outputs = NODES[name]
    entry = {"node": name}
    for field, kind in kinds.items():
        entry[field] = _value(getattr(node, field), kind, images, index, arrays)
    if output is not None and output != outputs[0]:
        entry["output"] = output
    return {k: v for k, v in entry.items() if v is not None or kinds.get(k) == "shader"}


def _value(value, kind, images, index, arrays):
    from .materials import image_entry

    if kind == "shader":
        return _entry(value, images, index, arrays, None)
    if kind == "image":
        return image_entry(value, images, index, arrays)
    if isinstance(value, wn.Socket):
        return _entry(value.node, images, index, arrays, value.output)
    if value is None or isinstance(value, (str, bool)):
        return value
    a = np.asarray(value, dtype=np.float64)
    return float(a) if a.ndim == 0 else a.tolist()


__all__ = ["NODES", "graph_entry", "load_graph"]
