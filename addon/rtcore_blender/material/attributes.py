"""The mesh attributes a material reads: its UV map and its colour attributes, chosen as Cycles does.

Cycles' default UV map (``ATTR_STD_UV``, what an Image Texture without a UV Map
node reads) is the mesh's *render* UV map (``active_render``; intern/cycles/blender/mesh.cpp,
``attr_create_uv_map``), not the one active for editing; its default colour (a Color
Attribute node without a name) is the mesh's default colour attribute.
"""

from __future__ import annotations

import numpy as np


def uv_layer(mesh, name: str = ""):
    """The UV map a texture reads: ``name``, else the render one (else the active one), or None."""
    if name:
        return mesh.uv_layers.get(name)
    for layer in mesh.uv_layers:
        if layer.active_render:
            return layer
    return mesh.uv_layers.active


def default_color_name(mesh) -> str:
    """The colour attribute a Color Attribute node without a name reads ("" if none)."""
    return getattr(getattr(mesh, "color_attributes", None), "default_color_name", "") or ""


def corner_colors(mesh, tris) -> dict:
    """Every colour attribute of ``mesh`` per triangle corner: name -> (F, 3, 4) float64 (linear)."""
    out = {}
    attributes = getattr(mesh, "color_attributes", None)
    if attributes is None or not len(tris):
        return out
    loops = np.empty(len(tris) * 3, np.int32)
    tris.foreach_get("loops", loops)
    verts = np.empty(len(tris) * 3, np.int32)
    tris.foreach_get("vertices", verts)
    for attribute in attributes:
        size = len(attribute.data)
        if attribute.domain == "CORNER":
            index = loops
        elif attribute.domain == "POINT":
            index = verts
        else:
            continue
        values = np.empty(size * 4, np.float32)
        if size == 0 or index.max(initial=0) >= size:
            continue
        attribute.data.foreach_get("color", values)
        out[attribute.name] = values.reshape(size, 4)[index].reshape(-1, 3, 4).astype(np.float64)
    return out
