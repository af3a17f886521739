"""The mesh attributes a material reads: its UV maps, colour attributes and named generic attributes, chosen as Cycles does.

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


#: Generic attribute types an Attribute node reads as colours, and the ``foreach_get`` field and width of each
_GENERIC_TYPES = {"FLOAT": ("value", 1), "INT": ("value", 1), "BOOLEAN": ("value", 1), "INT8": ("value", 1),
                  "FLOAT_VECTOR": ("vector", 3)}
#: 2D types, read as UV maps (Cycles' ``float2`` attributes)
_UV_TYPES = {"FLOAT2": "vector", "INT32_2D": "value"}


def referenced_names(materials, groups) -> frozenset:
    """The attribute and UV map names the shader nodes of ``materials`` and node ``groups`` name:
    Attribute nodes of the geometry, UV Map nodes, Normal Map and Tangent nodes' UV maps."""
    names = set()
    trees = [m.node_tree for m in materials if getattr(m, "node_tree", None) is not None]
    for tree in trees + [g for g in groups if getattr(g, "bl_idname", "") == "ShaderNodeTree"]:
        for node in tree.nodes:
            if node.bl_idname == "ShaderNodeAttribute" and getattr(node, "attribute_type", "GEOMETRY") == "GEOMETRY":
                names.add(node.attribute_name)
            elif node.bl_idname in ("ShaderNodeUVMap", "ShaderNodeNormalMap", "ShaderNodeTangent"):
                names.add(getattr(node, "uv_map", ""))
    names.discard("")
    return frozenset(names)


def file_attribute_names() -> frozenset:
    """:func:`referenced_names` of every material and node group of the open file."""
    import bpy

    return referenced_names(bpy.data.materials, bpy.data.node_groups)


def _domain_index(attribute, loops, verts, faces_of):
    """The attribute element of each triangle corner (3F,), or None for a domain Cycles does not read."""
    return {"CORNER": loops, "POINT": verts, "FACE": faces_of}.get(attribute.domain)


def _corner_reads(mesh, tris, names):
    """``(attribute, (3F,) element index)`` for each generic attribute of ``mesh`` named in ``names``
    (colour attributes excluded: :func:`corner_colors` reads them) whose data is whole."""
    attributes = getattr(mesh, "attributes", None)
    if attributes is None or not names or not len(tris):
        return
    colours = {a.name for a in getattr(mesh, "color_attributes", ())}
    n = len(tris)
    loops, verts, faces_of = (np.empty(n * 3, np.int32), np.empty(n * 3, np.int32), np.empty(n, np.int32))
    tris.foreach_get("loops", loops)
    tris.foreach_get("vertices", verts)
    tris.foreach_get("polygon_index", faces_of)
    faces_of = np.repeat(faces_of, 3)
    for name in sorted(names):
        attribute = attributes.get(name)
        if attribute is None or name in colours:
            continue
        index = _domain_index(attribute, loops, verts, faces_of)
        if index is not None and len(attribute.data) and index.max(initial=0) < len(attribute.data):
            yield attribute, index


def generic_colors(mesh, tris, names) -> dict:
    """The float, vector, integer and boolean attributes of ``mesh`` named in ``names``, per triangle
    corner as colours: name -> (F, 3, 4) float64 (a number ``f`` is ``(f, f, f, 1)``, a vector ``(x, y, z, 1)``)."""
    out = {}
    for attribute, index in _corner_reads(mesh, tris, names):
        kind = _GENERIC_TYPES.get(attribute.data_type)
        if kind is None:
            continue
        field, width = kind
        dtype = {"FLOAT": np.float32, "FLOAT_VECTOR": np.float32, "BOOLEAN": bool}.get(attribute.data_type, np.int32)
        raw = np.empty(len(attribute.data) * width, dtype)
        attribute.data.foreach_get(field, raw)
        values = raw.astype(np.float64)
        rgb = np.repeat(values.reshape(-1, 1), 3, axis=1) if width == 1 else values.reshape(-1, 3)
        rgba = np.concatenate((rgb, np.ones((len(rgb), 1))), axis=1)
        out[attribute.name] = rgba[index].reshape(-1, 3, 4)
    return out


def named_uvs(mesh, tris, names, default: str) -> dict:
    """The 2D attributes of ``mesh`` named in ``names`` (UV maps other than ``default``, the one the
    mesh's ``uvs`` hold), per triangle corner: name -> (F, 3, 2) float64; non-finite maps left out."""
    out = {}
    for attribute, index in _corner_reads(mesh, tris, names - {default}):
        field = _UV_TYPES.get(attribute.data_type)
        if field is None:
            continue
        raw = np.empty(len(attribute.data) * 2, np.float32 if attribute.data_type == "FLOAT2" else np.int32)
        attribute.data.foreach_get(field, raw)
        uv = raw.reshape(-1, 2).astype(np.float64)[index].reshape(-1, 3, 2)
        if np.isfinite(uv).all():
            out[attribute.name] = uv
    return out
