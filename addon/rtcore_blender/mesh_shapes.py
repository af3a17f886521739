"""Evaluated mesh arrays into rtcore shapes: recognised primitives, sphere facets, cut-outs, material parts.

An object's "rtcore primitive" panel (:func:`primitive_settings`) says what its
mesh becomes: Auto recognises Blender's primitive meshes (:mod:`.recognize`), Mesh
keeps the triangles, the others force an analytic shape; a sphere's facets show
when the render resolves them, and an alpha mask keeps the opaque part. The
arrays are those of :func:`.meshes.mesh_arrays`.
"""

from __future__ import annotations

import hashlib

import numpy as np

from . import cutout, recognize
from .alpha_clip import interpolate
from .core import rtcore
from .errors import ExportSkip
from .material import VertexAlphaMask
from .meshes import FACE_DICTS, MAX_COORDINATE, map_face_dicts, mesh_arrays


def shaded_smooth(arrays) -> bool:
    """Whether every triangle of the mesh arrays is shaded smooth."""
    smooth = arrays.get("smooth")
    return bool(len(smooth) and smooth.all()) if smooth is not None else True


def mesh_shape(arrays):
    """The :class:`rtcore.Mesh` of mesh arrays (:func:`.meshes.mesh_arrays`): its UV maps named when
    shader nodes name others than the render one, its colour attributes for Color Attribute nodes."""
    colors = arrays.get("colors") or {}  # for Color Attribute and Attribute nodes (rtcore.shade)
    default = arrays.get("default_color") or ""
    others = arrays.get("uv_layers") or {}
    named = {**({arrays.get("default_uv") or "UVMap": arrays["uvs"]} if arrays["uvs"] is not None else {}), **others}
    return rtcore.Mesh(
        arrays["vertices"],
        arrays["faces"],
        normals=arrays["normals"],
        uvs=arrays["uvs"] if not others else None,
        uv_layers=named if others else None,
        default_uv=next(iter(named)) if others and arrays["uvs"] is not None else "",
        smooth=arrays["normals"] is not None,
        colors=colors,
        default_color=default if default in colors else "",
        texspace=arrays.get("texspace"),
        orco=arrays.get("orco"),
        tangents=arrays.get("tangents") or {},
    )


def part_arrays(arrays, pick) -> dict:
    """The mesh arrays of the triangles ``pick`` (F,) bool, with only the vertices they use."""
    faces = arrays["faces"][pick]
    used, faces = np.unique(faces, return_inverse=True)
    out = {"vertices": arrays["vertices"][used], "faces": faces.reshape(-1, 3)}
    for name in ("normals", "uvs", "material_index", "smooth"):
        value = arrays.get(name)
        out[name] = None if value is None else value[pick]
    out.update(map_face_dicts(arrays, lambda values: values[pick]))
    out["default_color"] = arrays.get("default_color", "")
    out["default_uv"] = arrays.get("default_uv", "")
    out["texspace"] = arrays.get("texspace")  # the whole mesh's (Generated coordinates span it)
    out["orco"] = None if arrays.get("orco") is None else arrays["orco"][used]
    return out


def content_digest(arrays, primitive: str, quadric) -> str:
    """A hash of a mesh's arrays and its primitive setting (same hash, same shape)."""
    h = hashlib.blake2b(digest_size=20)
    h.update(repr((primitive, quadric)).encode())
    for name in ("vertices", "faces", "normals", "uvs"):
        value = arrays[name]
        h.update(name.encode() + (b"-" if value is None else np.ascontiguousarray(value).tobytes()))
    for key in FACE_DICTS:  # colour attributes, other UV maps, tangents (shade reads them)
        for name, value in sorted((arrays.get(key) or {}).items()):
            h.update(key.encode() + name.encode() + np.ascontiguousarray(value).tobytes())
    h.update(b"default uv " + str(arrays.get("default_uv") or "").encode())
    h.update(b"default colour " + str(arrays.get("default_color") or "").encode())
    h.update(b"texture space " + repr(arrays.get("texspace")).encode())
    orco = arrays.get("orco")
    h.update(b"orco " + (b"-" if orco is None else np.ascontiguousarray(orco).tobytes()))
    return h.hexdigest()


def primitive_settings(obj):
    """(primitive, quadric coefficients) of an object's "rtcore primitive" panel,
    read from the original object (the user's choice; evaluated copies may lag)."""
    original = getattr(obj, "original", None) or obj
    settings = getattr(original, "rtcore", None)
    if settings is None:
        return "AUTO", None
    return settings.primitive, tuple(settings.quadric)


def primitive_from_arrays(arrays, primitive: str, quadric):
    """``(kind, shape)`` for an object's mesh arrays and its primitive setting."""
    with np.errstate(invalid="ignore"):
        finite = (np.abs(arrays["vertices"]) <= MAX_COORDINATE).all()
    if primitive in ("AUTO", "MESH") and not finite:
        raise ExportSkip("the evaluated mesh has vertex positions that are NaN or infinite")
    if primitive == "AUTO":
        found = recognize.recognize(arrays["vertices"], arrays["faces"], smooth=shaded_smooth(arrays))
        if found is not None:
            return found
        return "mesh", mesh_shape(arrays)
    if primitive == "MESH":
        return "mesh", mesh_shape(arrays)
    return primitive.lower(), recognize.forced_primitive(primitive, arrays["vertices"], quadric)


def analytic_from_mesh(mesh, primitive, quadric):
    """The analytic primitive of a mesh under the object's setting, or None."""
    if primitive == "MESH":
        return None
    if primitive in ("PLANE", "QUADRIC"):
        return recognize.forced_primitive(primitive, np.zeros((0, 3)), quadric)
    arrays = mesh_arrays(mesh)
    if primitive == "AUTO":
        found = recognize.recognize(arrays["vertices"], arrays["faces"], smooth=shaded_smooth(arrays))
        return None if found is None else found[1]
    return recognize.forced_primitive(primitive, arrays["vertices"], quadric)


def sphere_or_facets(kind, shape, matrix, facets, camera):
    """A sphere Auto recognised, or its mesh where the facets show at the render's resolution through
    ``camera`` (:func:`.recognize.facets_visible`: Cycles draws them); ``facets``: :attr:`.ShapeCache.facets`."""
    sphere, deviation, mesh = facets.get(id(shape), (None, 0.0, None))
    if kind != "sphere" or sphere is not shape or camera is None:
        return kind, shape
    M = np.asarray(matrix, dtype=np.float64)
    scale = float(np.linalg.norm(M[:3, :3], axis=0).max())
    center = M[:3, :3] @ np.asarray(shape.center, dtype=np.float64) + M[:3, 3]
    if recognize.facets_visible(deviation * scale, center, float(shape.radius) * scale, camera):
        return "mesh", mesh
    return kind, shape


def cutout_shape(arrays, mask, notes: list[str], cache, below: bool = False):
    """``("mesh", shape)`` of the opaque texels of ``mask``, ``(reason, None)`` if none is; None: trace it
    solid. ``notes`` receives what was approximated; ``cache.built`` counts the meshes made.
    ``below``: the rest instead, where the opacity stays below the threshold (what Combined
    draws and the data passes see through; None when there is none)."""
    if isinstance(mask, VertexAlphaMask):  # the triangles clipped by the interpolated opacity
        clipped, note = cutout.vertex_cutout(arrays, mask, below)
        if clipped is not None and not len(clipped["faces"]):
            return (None if below else (note, None))
        notes.extend([note] if note and not below else [])
        return None if clipped is None else ("mesh", mesh_shape(clipped))
    if arrays["uvs"] is None:
        notes.extend([] if below else [f"alpha mask of {mask.material} needs UVs: traced opaque"])
        return None
    opaque = mask.opaque()
    found = cutout.cutout_mesh(arrays["vertices"], arrays["faces"], arrays["uvs"], ~opaque if below else opaque,
                               mask.extension, True)
    if found is None:
        notes.extend([] if below else [f"alpha mask of {mask.material}: too many texels under the faces: traced opaque"])
        return None
    vertices, faces, source, bary = found
    cache.built += 1
    if below:
        if not len(faces):
            return None
    elif not len(faces):
        return f"its alpha ({mask.image.name}) is below {mask.threshold:g} everywhere: fully transparent", None
    else:
        exact = "" if mask.interpolation == "Closest" else f" ({mask.interpolation} {cutout.INTERPOLATED_EDGES})"
        notes.append(f"alpha cut-out: {len(faces) // 2} runs of {mask.image.name} texels with opacity >= "
                     f"{mask.threshold:g}{exact}")
    # The pieces keep their triangles' corner normals, UVs and colours (what the material reads)
    pieces = {"vertices": vertices, "faces": faces, "default_color": arrays.get("default_color"),
              "default_uv": arrays.get("default_uv")}
    for key in ("normals", "uvs"):
        pieces[key] = None if arrays.get(key) is None else interpolate(arrays[key], source, bary)
    pieces.update(map_face_dicts(arrays, lambda values: interpolate(values, source, bary)))
    return "mesh", mesh_shape(pieces)
