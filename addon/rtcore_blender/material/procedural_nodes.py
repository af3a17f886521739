"""Blender's procedural texture, coordinate and colour-adjusting nodes as rtcore's (:mod:`rtcore.procedural`).

:func:`texture_node` reads a Noise, Voronoi, Gradient or White Noise Texture node (socket names
and settings of Blender 4.2 to 5.x; the Musgrave node of older files is a Noise node from 4.1
on); :func:`coordinate_node` a Texture Coordinate node's Generated, Object and Normal outputs
and the Geometry node's Position. A texture's unlinked Vector is the Generated coordinates, as
in Cycles. :func:`color_node` reads Hue/Saturation/Value and RGB Curves (the curves baked as
Cycles bakes them). None for what is not evaluated (the caller notes it).
"""

from __future__ import annotations

import numpy as np

from ..core import rtcore
from .nodes import input_link

#: Blender node types :func:`texture_node` reads
TEXTURE_TYPES = ("TEX_NOISE", "TEX_VORONOI", "TEX_GRADIENT", "TEX_WHITE_NOISE", "TEX_MAGIC", "TEX_WAVE", "TEX_BRICK")
#: Blender node types :func:`color_node` reads
COLOR_TYPES = ("HUE_SAT", "CURVE_RGB")
#: Entries of a baked curve (Cycles' RAMP_TABLE_SIZE)
CURVE_TABLE_SIZE = 256

_DIMENSIONS = {"1D": 1, "2D": 2, "3D": 3, "4D": 4}


def cell_hash() -> str:
    """How the running Blender's Cycles hashes Voronoi cells (:data:`rtcore.procedural.CELL_HASHES`):
    from their integer index from Blender 5.0 on (``hash_int3_to_float3``), their float position before."""
    import bpy

    return "PCG_INT" if bpy.app.version >= (5, 0, 0) else "JENKINS_FLOAT"


def texture_vector(node, read):
    """The node's Vector input: linked, or the Generated coordinates (Cycles' default of textures)."""
    if input_link(node, "Vector") is None:
        return rtcore.procedural.TextureCoordinate("Generated")
    return read("Vector")


def _optional(node, name, read, default: float):
    """An input that some Blender versions lack (the Noise node's Offset and Gain before 4.1)."""
    if name in node.inputs:
        return read(name)
    return rtcore.materials.Constant(default)


def texture_node(node, output, read):
    """The :mod:`rtcore.procedural` node of ``node``'s ``output`` (``read(identifier)``: an input's
    graph value, linked or its own), or None when it is a feature rtcore does not compute."""
    p = rtcore.procedural
    kind = node.type
    if kind == "TEX_NOISE":
        noise_type = getattr(node, "noise_type", "FBM")
        if noise_type not in p.NOISE_TYPES:
            return None
        return p.NoiseTexture(texture_vector(node, read), read("W"), read("Scale"), read("Detail"), read("Roughness"),
                              read("Lacunarity"), _optional(node, "Offset", read, 0.0),
                              _optional(node, "Gain", read, 1.0), read("Distortion"),
                              _DIMENSIONS[node.noise_dimensions], noise_type, bool(getattr(node, "normalize", True)),
                              "Color" if output.identifier == "Color" else "Fac")
    if kind == "TEX_VORONOI":
        if node.feature not in p.VORONOI_FEATURES or output.identifier not in ("Distance", "Color", "Position", "W"):
            return None
        d = _DIMENSIONS[node.voronoi_dimensions]
        metric = node.distance if d > 1 else "EUCLIDEAN"  # 1D: the distance is |b − a| whatever the metric
        return p.VoronoiTexture(texture_vector(node, read), read("W"), read("Scale"), read("Detail"), read("Roughness"),
                                read("Lacunarity"), read("Smoothness"), read("Exponent"), read("Randomness"), d,
                                node.feature, metric, bool(getattr(node, "normalize", False)), cell_hash(),
                                output.identifier)
    if kind == "TEX_GRADIENT":
        return p.GradientTexture(texture_vector(node, read), node.gradient_type,
                                 "Color" if output.identifier == "Color" else "Fac")
    if kind == "TEX_MAGIC":
        import bpy

        # Cycles of 5.3 scales the point before wrapping it (5.0 and 4.x: after; 5.1 and 5.2 not measured)
        return p.MagicTexture(texture_vector(node, read), read("Scale"), read("Distortion"), int(node.turbulence_depth),
                              bpy.app.version >= (5, 3, 0), "Fac" if output.identifier == "Fac" else "Color")
    if kind == "TEX_WAVE":
        rings = node.wave_type == "RINGS"
        return p.WaveTexture(texture_vector(node, read), read("Scale"), read("Distortion"), read("Detail"),
                             read("Detail Scale"), read("Detail Roughness"), read("Phase Offset"), node.wave_type,
                             node.rings_direction if rings else node.bands_direction, node.wave_profile,
                             "Fac" if output.identifier == "Fac" else "Color")
    if kind == "TEX_BRICK":
        return p.BrickTexture(texture_vector(node, read), read("Color1"), read("Color2"), read("Mortar"), read("Scale"),
                              read("Mortar Size"), read("Mortar Smooth"), read("Bias"), read("Brick Width"),
                              read("Row Height"), (float(node.offset), int(node.offset_frequency)),
                              (float(node.squash), int(node.squash_frequency)),
                              "Fac" if output.identifier == "Fac" else "Color")
    if kind == "TEX_WHITE_NOISE":
        return p.WhiteNoiseTexture(texture_vector(node, read), read("W"), _DIMENSIONS[node.noise_dimensions],
                                   "Color" if output.identifier == "Color" else "Value")
    return None


def coordinate_node(node, output, notes: list[str], camera=None):
    """A Texture Coordinate node's Generated, Object (of the node's object, if it names one), Normal,
    Reflection, Camera or Window (of the render's ``camera``, an rtcore camera: :func:`rtcore.procedural.camera_view`),
    or the Geometry node's Position and Tangent, as a :class:`rtcore.procedural.TextureCoordinate`; an Object Info
    output (:func:`object_info_node`); None otherwise."""
    p = rtcore.procedural
    if node.type == "OBJECT_INFO":
        return object_info_node(node, output, notes)
    if node.type == "NEW_GEOMETRY":
        return p.TextureCoordinate(output.name) if output.name in ("Position", "Tangent") else None
    if node.type != "TEX_COORD" or output.name not in ("Generated", "Object", "Normal", "Reflection", "Camera",
                                                       "Window"):
        return None
    if output.name in ("Camera", "Window"):
        view = p.camera_view(camera)
        if view is None:
            notes.append(f"{node.name}: its {output.name} output is not evaluated without a pinhole or "
                         "orthographic render camera (0 used)")
            return rtcore.materials.Constant((0.0, 0.0, 0.0))
        return p.TextureCoordinate(output.name, view[0], view[1] if output.name == "Window" else None)
    if output.name == "Object" and getattr(node, "object", None) is not None:
        import bpy

        target = node.object
        depsgraph = bpy.context.evaluated_depsgraph_get()
        world = np.array(target.evaluated_get(depsgraph).matrix_world, dtype=np.float64)
        inverse = np.linalg.inv(world) if abs(np.linalg.det(world)) > 1e-30 else np.eye(4)
        return p.TextureCoordinate("Object", tuple(tuple(float(x) for x in row) for row in inverse))
    if getattr(node, "from_instancer", False):
        notes.append(f"{node.name}: From Instancer is not read (the instance's own coordinates used)")
    return p.TextureCoordinate(output.name)


def object_info_node(node, output, notes: list[str]):
    """An Object Info output: the hit object's (:class:`rtcore.procedural.ObjectInfo`), or for the
    Material Index the pass index of the material whose tree holds the node (a constant)."""
    if output.name in rtcore.procedural.OBJECT_INFO:
        return rtcore.procedural.ObjectInfo(output.name)
    if output.name == "Material Index":
        import bpy

        tree = getattr(node.id_data, "original", node.id_data)  # (an evaluated material's tree: its original)
        owner = next((m for m in bpy.data.materials if m.node_tree is not None and m.node_tree == tree), None)
        if owner is not None:
            return rtcore.materials.Constant(float(owner.pass_index))
        notes.append(f"{node.name}: Material Index inside a node group is not read (0 used)")
        return rtcore.materials.Constant(0.0)
    return None


def object_values(inst) -> tuple:
    """``(color (4,), random)`` of a depsgraph instance as Cycles' Object Info reads them: the object's
    colour, and the instance's ``random_id`` (an object that is no instance: its name hashed,
    :func:`rtcore.procedural.object_random`)."""
    obj = inst.object
    color = tuple(float(c) for c in getattr(obj, "color", (1.0, 1.0, 1.0, 1.0)))
    if getattr(inst, "is_instance", False) and hasattr(inst, "random_id"):
        return color, rtcore.procedural.object_random(int(inst.random_id))
    return color, rtcore.procedural.object_random(name=obj.name)


#: Modifiers that move vertices without changing the mesh's topology: under them Cycles' Generated
#: coordinates (its ``CD_ORCO`` layer) are the undeformed mesh's positions, vertex for vertex
DEFORM_MODIFIERS = frozenset(("ARMATURE", "CAST", "CURVE", "DISPLACE", "HOOK", "LAPLACIANDEFORM", "LATTICE",
                              "MESH_DEFORM", "SHRINKWRAP", "SIMPLE_DEFORM", "SMOOTH", "CORRECTIVE_SMOOTH",
                              "LAPLACIANSMOOTH", "SURFACE_DEFORM", "WARP", "WAVE", "MESH_CACHE"))


def undeformed_positions(obj, count: int):
    """(V, 3) the positions of ``obj``'s original mesh, which Generated coordinates follow (Cycles reads
    the undeformed coordinates), when its evaluated mesh of ``count`` vertices is only deformed (shape
    keys, :data:`DEFORM_MODIFIERS`); None when nothing deforms it or a modifier changes its topology
    (then the evaluated positions are used)."""
    original = getattr(obj, "original", obj)
    data = getattr(original, "data", None)
    if obj.type != "MESH" or getattr(original, "type", None) != "MESH" or not hasattr(data, "vertices") \
            or len(data.vertices) != count:
        return None
    modifiers = [m for m in original.modifiers if m.show_render]
    if not modifiers and data.shape_keys is None:
        return None
    if any(m.type not in DEFORM_MODIFIERS for m in modifiers):
        return None
    co = np.zeros(count * 3, dtype=np.float32)
    data.vertices.foreach_get("co", co)
    return co.reshape(count, 3).astype(np.float64)


def with_undeformed(obj, arrays: dict) -> dict:
    """``arrays`` (:func:`..meshes.mesh_arrays` of ``obj``) with ``orco``: :func:`undeformed_positions`."""
    return dict(arrays, orco=undeformed_positions(obj, len(arrays["vertices"])))


def color_node(node, read):
    """Hue/Saturation/Value or RGB Curves as a :mod:`rtcore.material_nodes` node."""
    n = rtcore.material_nodes
    if node.type == "HUE_SAT":
        return n.HueSaturation(read("Hue"), read("Saturation"), read("Value"), read("Fac"), read("Color"))
    if node.type == "CURVE_RGB":
        table, lo, hi = curve_table(node.mapping)
        return n.RGBCurves(read("Fac"), read("Color"), table, lo, hi, node.mapping.extend == "EXTRAPOLATED")
    return None


def curve_table(mapping):
    """``(table, min_x, max_x)`` of an RGB curve mapping as Cycles' ``curvemapping_color_to_array``
    bakes it: :data:`CURVE_TABLE_SIZE` points over the range of every curve's end points (0 to 1 at
    least), each channel's curve of the combined (fourth) curve."""
    curves = list(mapping.curves)
    lo = min([0.0] + [c.points[0].location[0] for c in curves[:4]])
    hi = max([1.0] + [c.points[len(c.points) - 1].location[0] for c in curves[:4]])
    mapping.initialize()
    mapping.update()
    table = []
    for i in range(CURVE_TABLE_SIZE):
        t = lo + i / (CURVE_TABLE_SIZE - 1) * (hi - lo)
        combined = mapping.evaluate(curves[3], t)
        table.append(tuple(float(mapping.evaluate(curves[k], combined)) for k in range(3)))
    return tuple(table), float(lo), float(hi)
