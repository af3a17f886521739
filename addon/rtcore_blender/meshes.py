"""Read a Blender mesh into NumPy arrays: the triangles, and what of the optional
corner data (split normals, the render UV map, colour attributes, the other UV maps and
attributes shader nodes name) is there to read.

Real files hold meshes whose optional data is broken: a UV map with no data
(``len(layer.uv)`` is 0 while the mesh has corners: meshes in edit mode read
that way), a UV attribute on another domain, normals that are not numbers.
None of these drops a face: the attribute is left out and a note says why.
Every array's length is checked against the collection it comes from before
``foreach_get`` reads it, so no read raises on a length mismatch. Only the
positions and the triangles themselves are required.

The evaluated mesh of an object in edit mode is a wrapper around the edit
BMesh whose arrays are empty or stale: :func:`needs_to_mesh` tells the
exporter to read such a mesh through ``Object.to_mesh()``, as Blender's own
exporters do.
"""

from __future__ import annotations

import numpy as np

from .material.attributes import corner_colors, generic_colors, named_uvs, uv_layer as material_uv_layer


def needs_to_mesh(mesh) -> bool:
    """Whether an evaluated mesh must be read through ``Object.to_mesh()`` (edit mode)."""
    return bool(getattr(mesh, "is_editmode", False))


def read(collection, attribute: str, count: int, dtype) -> np.ndarray:
    """``collection.foreach_get(attribute)`` into a flat array of ``count`` items of ``dtype``."""
    out = np.empty(count, dtype=dtype)
    collection.foreach_get(attribute, out)
    return out


#: The per-triangle dictionaries of :func:`mesh_arrays` (name -> (F, 3, k) corner values)
FACE_DICTS = ("colors", "uv_layers", "tangents")


def map_face_dicts(arrays: dict, change) -> dict:
    """``{key: {name: change(values)}}`` for each of :data:`FACE_DICTS` (for picking or interpolating triangles)."""
    return {key: {name: change(values) for name, values in (arrays.get(key) or {}).items()} for key in FACE_DICTS}


def mesh_arrays(mesh, notes: list[str] | None = None, uv_layer=None, attributes: frozenset = frozenset(),
                tangents=()) -> dict:
    """A Blender mesh's triangles as NumPy arrays (no per-vertex Python loop).

    Parameters
    ----------
    mesh : bpy.types.Mesh
    notes : list of str, optional
        Receives one line per optional attribute left out, and why.
    uv_layer : bpy.types.MeshUVLoopLayer, optional
        The UV map read as ``uvs`` (default: the render one).
    attributes : frozenset of str
        The attribute and UV map names shader nodes name (:func:`.attributes.referenced_names`).
    tangents : sequence of str
        The UV maps whose MikkTSpace tangents to read ('': the render map; :func:`corner_tangents`:
        ``mesh.calc_tangents`` writes them into ``mesh``, so give a copy, ``Object.to_mesh()``).

    Returns
    -------
    dict
        ``vertices`` (V, 3) float64, ``faces`` (F, 3) int64, ``normals``
        (F, 3, 3) corner normals or None (all faces flat with no custom normals,
        or no usable normals), ``uvs`` (F, 3, 2) or None, ``material_index`` (F,) int32,
        ``smooth`` (F,) bool (the triangle is shaded smooth), ``colors``
        (colour attribute name -> (F, 3, 4) corner colours; the generic attributes in
        ``attributes`` as colours too), ``uv_layers`` (the other UV maps in ``attributes``:
        name -> (F, 3, 2)) and ``default_uv`` (the name of the map ``uvs`` holds), ``tangents`` (UV map name -> (F, 3, 4)
        corner tangents and bitangent signs).
    """
    notes = notes if notes is not None else []
    mesh.calc_loop_triangles()
    tris = mesh.loop_triangles
    nv, nt = len(mesh.vertices), len(tris)
    # Vertex positions and triangle corners (loose edges and vertices have no triangle)
    co = read(mesh.vertices, "co", nv * 3, np.float32)
    faces = read(tris, "vertices", nt * 3, np.int32)
    smooth = read(tris, "use_smooth", nt, bool)
    material_index = read(tris, "material_index", nt, np.int32)
    layer = uv_layer if uv_layer is not None else material_uv_layer(mesh)
    default_uv = layer.name if layer is not None else ""
    arrays = {
        "vertices": co.reshape(nv, 3).astype(np.float64),
        "faces": faces.reshape(nt, 3).astype(np.int64),
        "normals": corner_normals(tris, smooth, notes, getattr(mesh, "normals_domain", None)),
        "uvs": corner_uvs(mesh, tris, notes, layer),
        "material_index": material_index,
        "smooth": smooth,
        "colors": {**generic_colors(mesh, tris, attributes), **corner_colors(mesh, tris)},
        "uv_layers": named_uvs(mesh, tris, attributes, default_uv),
        "default_uv": default_uv,
        # Blender's texture space, which Generated coordinates span (Cycles' mesh_texture_space)
        "texspace": (tuple(mesh.texspace_location), tuple(mesh.texspace_size)),
        "tangents": corner_tangents(mesh, tris, tangents, notes),
    }
    return drop_non_finite(arrays, notes)


#: Largest vertex coordinate traced: rtcore's structures sum two box corners in float32 (whose
#: largest value is 3.4e38), and Blender stores an infinite position as that largest value.
MAX_COORDINATE = 1e37


def drop_non_finite(arrays: dict, notes: list[str]) -> dict:
    """``arrays`` (:func:`mesh_arrays`) without the triangles that have a NaN or infinite corner,
    as Cycles' BVH leaves them out (a primitive whose bounds are not finite) and renders the rest
    (a coordinate beyond :data:`MAX_COORDINATE`, Blender's infinity, counts as infinite);
    the positions that are not finite are replaced by a finite one of the mesh (the vertex count,
    which the Vector pass matches across frames, is kept). A note says how many were dropped."""
    vertices = arrays["vertices"]
    with np.errstate(invalid="ignore"):
        finite = (np.abs(vertices) <= MAX_COORDINATE).all(axis=1)
    if finite.all() or not finite.any():
        return arrays  # all finite, or nothing to keep (refused whole: mesh_shapes.primitive_from_arrays)
    keep = finite[arrays["faces"]].all(axis=1)
    out = dict(arrays, vertices=np.where(finite[:, None], vertices, vertices[np.argmax(finite)]))
    for key in ("faces", "normals", "uvs", "material_index", "smooth"):
        out[key] = None if arrays.get(key) is None else arrays[key][keep]
    out.update(map_face_dicts(arrays, lambda values: values[keep]))
    notes.append(f"{int((~keep).sum())} of {len(keep)} triangles have a NaN or infinite vertex position (or one "
                 f"beyond {MAX_COORDINATE:g}): left out, as Cycles leaves them out")
    return out


def corner_normals(tris, smooth: np.ndarray, notes: list[str], domain: str | None = None):
    """``(F, 3, 3)`` split normals of the triangles, or None when every face is flat.

    ``domain`` is the mesh's ``normals_domain`` (Blender 4.1 on): ``"FACE"`` when all faces
    are flat, ``"POINT"`` when all are smooth (the vertex normals), ``"CORNER"`` when sharp
    edges, mixed shading or custom normals make them differ per corner: Cycles then shades
    with the corner normals, flat-shaded faces' custom normals included. Without it (None),
    the triangles' smooth flags decide.
    """
    nt = len(tris)
    flat = domain == "FACE" if domain is not None else not smooth.any()
    if flat or not nt:
        return None
    # Split normals: sharp edges and custom normals included
    normals = read(tris, "split_normals", nt * 9, np.float32).reshape(nt, 3, 3).astype(np.float64)
    if not np.isfinite(normals).all():
        notes.append("its normals hold NaN or infinite values: traced flat")
        return None
    return normals


def corner_tangents(mesh, tris, names, notes: list[str]) -> dict:
    """UV map name -> ``(F, 3, 4)`` MikkTSpace tangents (object space) and bitangent signs at the
    triangles' corners, as Blender computes them for Cycles (``Mesh.calc_tangents``). A name the
    mesh has no UV map of is left out with a note (Cycles then shades with the smooth normal), as is
    a mesh whose tangents cannot be computed."""
    out = {}
    nt, corners = len(tris), len(mesh.loops)
    if not nt or not names:
        return out
    loops = read(tris, "loops", nt * 3, np.int32)
    for name in names:
        layer = material_uv_layer(mesh, name)
        if layer is None or len(layer.uv) != corners:
            notes.append(f"a Normal Map reads UV map {name or '(the render one)'}, which the mesh has not"
                         f"{'' if layer is None else ' whole'}: the smooth normal used there, as in Cycles")
            continue
        try:
            per_corner = loop_tangents(mesh, layer.name)
        except (RuntimeError, AttributeError, ValueError) as error:
            notes.append(f"tangents of UV map {layer.name} not computed ({str(error).strip()}): its Normal Map "
                         "shades with the smooth normal")
            continue
        values = per_corner[loops].reshape(nt, 3, 4).astype(np.float64)
        if np.isfinite(values).all():
            out[name] = values
    return out


def loop_tangents(mesh, uv_map: str) -> np.ndarray:
    """``(corners, 4)`` MikkTSpace tangents and bitangent signs of ``mesh``'s corners for UV map
    ``uv_map`` (``Mesh.calc_tangents``, which writes them into ``mesh``). Blender computes them for
    triangles and quads only; a mesh with n-gons is triangulated first in a temporary mesh (removed
    again), as Cycles computes its tangents on triangles, each corner taking its n-gon corner's."""
    corners = len(mesh.loops)
    if all(p.loop_total <= 4 for p in mesh.polygons):
        mesh.calc_tangents(uvmap=uv_map)
        return _read_loop_tangents(mesh, corners)
    import bmesh
    import bpy

    bm = bmesh.new()
    temporary = None
    try:
        bm.from_mesh(mesh)
        origin = bm.loops.layers.int.new("rtcore_corner")
        for face in bm.faces:  # (bmesh keeps the mesh's corner order face by face)
            for k, loop in enumerate(face.loops):
                loop[origin] = mesh.polygons[face.index].loop_start + k
        bmesh.ops.triangulate(bm, faces=[f for f in bm.faces if len(f.verts) > 4])
        temporary = bpy.data.meshes.new("rtcore tangents (temporary)")
        bm.to_mesh(temporary)
        temporary.calc_tangents(uvmap=uv_map)
        found = _read_loop_tangents(temporary, len(temporary.loops))
        source = read(temporary.attributes["rtcore_corner"].data, "value", len(temporary.loops), np.int32)
    finally:
        bm.free()
        if temporary is not None:
            bpy.data.meshes.remove(temporary)
    out = np.zeros((corners, 4), np.float32)
    out[source] = found
    return out


def _read_loop_tangents(mesh, corners: int) -> np.ndarray:
    tangent = read(mesh.loops, "tangent", corners * 3, np.float32).reshape(-1, 3)
    sign = read(mesh.loops, "bitangent_sign", corners, np.float32)
    return np.concatenate((tangent, sign[:, None]), axis=1)


def corner_uvs(mesh, tris, notes: list[str], layer=None):
    """``(F, 3, 2)`` UVs of ``layer`` (default: the render UV map, as Cycles) at the triangles' corners, or None.

    None, with a note, when the map holds no data or not one value per
    corner; None, silently, when the mesh has no UV map or no triangles.
    """
    layer = layer if layer is not None else material_uv_layer(mesh)
    nt, corners = len(tris), len(mesh.loops)
    if layer is None or not nt:
        return None
    uv = _uv_values(mesh, layer, corners)
    if uv is None:
        notes.append(f"UV map {layer.name} holds {len(layer.uv)} values for {corners} corners: traced without UVs")
        return None
    loops = read(tris, "loops", nt * 3, np.int32)
    if loops.min() < 0 or loops.max() >= corners:
        notes.append(f"UV map {layer.name}: triangle corners outside the mesh's {corners} corners: traced without UVs")
        return None
    uvs = uv.reshape(-1, 2)[loops].reshape(nt, 3, 2).astype(np.float64)
    if not np.isfinite(uvs).all():
        notes.append(f"UV map {layer.name} holds NaN or infinite values: traced without UVs")
        return None
    return uvs


def _uv_values(mesh, layer, corners: int):
    """The map's ``(corners·2,)`` float32 values, from the layer or its corner attribute, or None."""
    if len(layer.uv) == corners:
        return read(layer.uv, "vector", corners * 2, np.float32)
    attribute = mesh.attributes.get(layer.name)
    if (attribute is not None and attribute.domain == "CORNER" and attribute.data_type == "FLOAT2"
            and len(attribute.data) == corners):
        return read(attribute.data, "vector", corners * 2, np.float32)
    return None
