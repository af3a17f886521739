"""Point clouds and strands for the exporter: what Cycles renders as spheres and as round curves.

* Point clouds (``POINTCLOUD`` objects, and geometry-nodes points such as
  Mesh to Points, which the depsgraph lists as point-cloud instances): each
  point a sphere of its ``radius`` attribute (Cycles' 0.01 where there is none),
  one :class:`rtcore.shapes.spheres.Spheres` per geometry.
* Curves objects (``CURVES``): ``position``, ``radius`` (Cycles' 0.005 where there
  is none) and the curve offsets, traced as Cycles' 3D curves: the Catmull-Rom
  curve through the points (:mod:`.strands`) as round segments
  (:class:`rtcore.shapes.curves.Curves`).
* Particle hair (``HAIR`` systems rendered as paths): the evaluated object's
  path keys (``ParticleSystem.co_hair``, children included, ``render_step`` or
  ``display_step`` by the depsgraph's mode as Cycles), radii from the particle
  settings (:func:`.strands.hair_radii`).

Strands are traced with the scene's Cycles curve shape (``cycles_curves.shape``):
round for "3D Curves", ray-facing ribbons for "Rounded Ribbons" (Blender 4.5's
factory setting), both cut square at their end points as Cycles cuts them (round
strands open there, as Cycles' are: seen along the axis, a strand shows its wall).

Every attribute is read defensively (absent, another domain or type, a length
that does not match): a broken optional attribute becomes a note, a missing
``position`` an :class:`ExportSkip`. Curve types whose handles or weights Cycles
and rtcore ignore (Bezier, NURBS: their control points are the keys) are noted
in the report with the reason.

The exporter calls :func:`add_instance` for instances of ``KINDS`` and
:func:`add_hair` for every instance that shows particles; their shapes are cached
and placed (a zero scale included) by :mod:`.placement`, their visibility and
pass index come from :mod:`.visibility`.
"""

from __future__ import annotations

import numpy as np

from . import strands
from .core import rtcore
from .errors import ExportSkip

#: Object types exported here.
KINDS = ("POINTCLOUD", "CURVES")
#: Cycles' radius of a point cloud's point without a ``radius`` attribute.
DEFAULT_POINT_RADIUS = 0.01
#: Cycles' radius of a curve point without a ``radius`` attribute.
DEFAULT_CURVE_RADIUS = 0.005
#: ``curve_type`` values of a Curves geometry (Blender's ``CurveType``).
CURVE_TYPES = {0: "Catmull-Rom", 1: "poly", 2: "Bezier", 3: "NURBS"}


# -- reading attributes --------------------------------------------------------------------


def read_attribute(data, name: str, count: int, width: int, notes: list[str], domain: str = "POINT"):
    """Attribute ``name`` of ``data`` as float64 ``(count,)`` or ``(count, width)``, or None.

    None, with a note saying why, when it is on another domain, of another type
    or length, or holds values that are not numbers; None without a note when
    it does not exist.
    """
    attributes = getattr(data, "attributes", None)
    attr = attributes.get(name) if attributes is not None else None
    if attr is None:
        return None
    want = "FLOAT_VECTOR" if width == 3 else "FLOAT"
    if attr.domain != domain or attr.data_type != want:
        notes.append(f"attribute {name!r} is {attr.data_type} on {attr.domain}, not {want} on {domain}: not used")
        return None
    if len(attr.data) != count:
        notes.append(f"attribute {name!r} holds {len(attr.data)} values for {count}: not used")
        return None
    out = np.empty(count * width, dtype=np.float32)
    attr.data.foreach_get("vector" if width == 3 else "value", out)
    return out.astype(np.float64).reshape((count, width) if width > 1 else (count,))


def read_int_attribute(data, name: str, count: int, domain: str):
    """Integer attribute ``name`` on ``domain`` as int64 ``(count,)``, or None if absent or unreadable."""
    attr = data.attributes.get(name) if getattr(data, "attributes", None) is not None else None
    if attr is None or attr.domain != domain or attr.data_type not in ("INT8", "INT") or len(attr.data) != count:
        return None
    out = np.empty(count, dtype=np.int32)
    attr.data.foreach_get("value", out)
    return out.astype(np.int64)


def radii_or_default(data, count: int, default: float, notes: list[str]):
    """The ``radius`` attribute, or ``default`` everywhere (Cycles' fallback) if it is absent or broken."""
    radii = read_attribute(data, "radius", count, 1, notes)
    if radii is None:
        return np.full(count, default)
    if not np.isfinite(radii).all():
        notes.append("radius attribute holds values that are not numbers: those points left out")
    return radii


# -- point clouds ----------------------------------------------------------------------------


def point_cloud_shape(data, notes: list[str]):
    """``("spheres", Spheres)`` of a point cloud's points, or ``(reason, None)`` when none is left."""
    count = len(data.points)
    if count == 0:
        return "the point cloud has no points", None
    centers = read_attribute(data, "position", count, 3, notes)
    if centers is None:
        raise ExportSkip("the point cloud has no readable position attribute")
    radii = radii_or_default(data, count, DEFAULT_POINT_RADIUS, notes)
    # Points Cycles cannot show (radius 0) or that are not numbers
    keep = np.isfinite(centers).all(axis=1) & np.isfinite(radii) & (radii > 0)
    if not keep.all():
        notes.append(f"{count - int(keep.sum())} of {count} points with radius 0 or no number left out")
    if not keep.any():
        return "no point of the point cloud has a radius above 0", None
    return "spheres", rtcore.Spheres(centers[keep], radii[keep])


# -- Curves objects --------------------------------------------------------------------------


def curve_offsets(data, n_points: int):
    """(C + 1,) int64 point offsets of a Curves geometry (``curve_offset_data``, else the curves' own)."""
    n_curves = len(data.curves)
    source = getattr(data, "curve_offset_data", None)
    if source is not None and len(source) == n_curves + 1:
        out = np.empty(n_curves + 1, dtype=np.int32)
        source.foreach_get("value", out)
    else:
        first = np.empty(n_curves, dtype=np.int32)
        data.curves.foreach_get("first_point_index", first)
        out = np.append(first, n_points)
    return out.astype(np.int64)


def curves_shape(data, notes: list[str], style=("round", strands.ROUND_PIECES)):
    """``("curves", Curves)`` of a Curves geometry's strands, or ``(reason, None)`` when it has none."""
    n_points, n_curves = len(data.points), len(data.curves)
    if n_points == 0 or n_curves == 0:
        return "the curves object has no points", None
    positions = read_attribute(data, "position", n_points, 3, notes)
    if positions is None:
        raise ExportSkip("the curves object has no readable position attribute")
    offsets = curve_offsets(data, n_points)
    if offsets[0] != 0 or offsets[-1] != n_points or (np.diff(offsets) <= 0).any():
        raise ExportSkip(f"the curve offsets do not cover the {n_points} points")
    radii = radii_or_default(data, n_points, DEFAULT_CURVE_RADIUS, notes)
    note_curve_types(data, n_curves, notes)
    return strand_shape(positions, radii, offsets, notes, style)


def note_curve_types(data, n_curves: int, notes: list[str]) -> None:
    """A note for curve types whose points Cycles (and rtcore) read as Catmull-Rom keys."""
    types = read_int_attribute(data, "curve_type", n_curves, "CURVE")
    if types is None:
        return
    for value in np.unique(types):
        if int(value) > 1:
            kind = CURVE_TYPES.get(int(value), f"type {int(value)}")
            notes.append(f"{int((types == value).sum())} {kind} curves: traced through their control points "
                         f"as Catmull-Rom keys (handles and weights ignored)")


def curve_style(scene) -> tuple[str, int]:
    """``(profile, pieces)`` of the scene's strands as Cycles draws them (``cycles_curves``): 3D
    curves (``"round"``, :data:`.strands.ROUND_PIECES` pieces per span) or
    rounded ribbons (``"ribbon"``, ``2^subdivisions`` pieces per span, as Cycles subdivides them)."""
    settings = getattr(scene, "cycles_curves", None)
    if settings is not None and getattr(settings, "shape", "THICK") == "RIBBONS":
        return "ribbon", 1 << max(int(getattr(settings, "subdivisions", 2)), 0)
    return "round", strands.ROUND_PIECES


def strand_shape(points, radii, offsets, notes: list[str], style=("round", strands.ROUND_PIECES)):
    """``("curves", Curves)`` of strands given by their keys, subdivided on Cycles' Catmull-Rom curve
    and traced with the profile of ``style`` (:func:`curve_style`)."""
    finite = np.isfinite(points).all(axis=1) & np.isfinite(radii)
    counts = np.diff(offsets)
    curve = np.repeat(np.arange(len(counts)), counts)
    good = np.bincount(curve, weights=~finite, minlength=len(counts)) == 0
    if not good.all():
        notes.append(f"{int((~good).sum())} strands with positions or radii that are not numbers left out")
        keep = good[curve]
        points, radii = points[keep], radii[keep]
        offsets = np.concatenate(([0], np.cumsum(counts[good])))
    if len(points) == 0 or not (radii > 0).any():
        return "no strand with a radius above 0", None
    profile, pieces = style
    points, radii, offsets, tangents = strands.subdivide(points, np.maximum(radii, 0.0), offsets, pieces,
                                                         with_tangents=True)
    return "curves", rtcore.Curves(points, radii, offsets, profile=profile, tangents=tangents)


# -- particle hair ---------------------------------------------------------------------------


def hair_systems(obj, mode: str):
    """The object's particle systems Cycles renders as hair: ``(system, enabled)`` pairs of
    every system drawn as paths (``enabled`` False for emitters, which Cycles does not draw)."""
    out = []
    for modifier in obj.modifiers:
        if modifier.type != "PARTICLE_SYSTEM":
            continue
        if not (modifier.show_render if mode == "RENDER" else modifier.show_viewport):
            continue
        system = modifier.particle_system
        if system.settings.render_type == "PATH":
            out.append((system, system.settings.type == "HAIR"))
    return out


def hair_keys(obj, system, mode: str):
    """``(points (P, 3) in object space, offsets (C + 1,))`` of the strands Cycles draws.

    As Cycles: children only when there are children (else the parents), all of
    them for renders and ``display_percentage`` of them in the viewport, and
    ``2^steps + 1`` keys each. One ``co_hair`` call per key: bpy has no bulk read
    of the path cache.
    """
    settings = system.settings
    parents, children = len(system.particles), len(system.child_particles)
    if mode != "RENDER":
        children = int(children * settings.display_percentage / 100.0)
    first = parents if (settings.child_type != "NONE" and children) else 0
    total = parents + children
    steps = (1 << (settings.render_step if mode == "RENDER" else settings.display_step)) + 1
    if getattr(settings, "kink", "NO") == "SPIRAL":
        steps += int(getattr(settings, "kink_extra_steps", 0))
    n = total - first
    world = np.empty((n * steps, 3))
    co_hair = system.co_hair
    for k, number in enumerate(range(first, total)):  # per strand and key: bpy's only access
        for step in range(steps):
            world[k * steps + step] = co_hair(obj, particle_no=number, step=step)
    object_from_world = np.linalg.inv(np.array(obj.matrix_world, dtype=np.float64))
    points = world @ object_from_world[:3, :3].T + object_from_world[:3, 3]
    return points, np.arange(n + 1, dtype=np.int64) * steps


def hair_shape(obj, system, mode: str, notes: list[str], style=("round", strands.ROUND_PIECES)):
    """``("curves", Curves)`` of one particle hair system, in the object's space, or ``(reason, None)``."""
    points, offsets = hair_keys(obj, system, mode)
    if len(points) == 0:
        return "the hair system has no strands", None
    settings = system.settings
    scale = float(settings.radius_scale) * 0.5
    radii = strands.hair_radii(points, offsets, scale * float(settings.root_radius), scale * float(settings.tip_radius),
                               float(settings.shape), bool(settings.use_close_tip))
    return strand_shape(points, radii, offsets, notes, style)


# -- into the scene ----------------------------------------------------------------------------


def add_instance(placement, seen, material_name, inst, obj, name: str, matrix) -> None:
    """Export one point-cloud or Curves instance through ``placement`` (a :class:`.placement.Placement`:
    shapes cached by geometry), with ``seen``'s pass index (a :class:`.visibility.Visibility`) and
    ``material_name(material)``, the name the scene gives a Blender material."""
    data = obj.data
    kind = "points" if obj.type == "POINTCLOUD" else "curves"
    style = curve_style(seen.depsgraph.scene)
    key = (kind, data.as_pointer(), data.name, len(data.points)) + ((style,) if kind == "curves" else ())
    if kind == "points":
        placed = cached_shape(placement, key, obj.name, lambda notes: point_cloud_shape(data, notes), name)
    else:
        placed = cached_shape(placement, key, obj.name, lambda notes: curves_shape(data, notes, style), name)
    if placed is not None:
        material = data.materials[0] if len(data.materials) and data.materials[0] is not None else None
        index = seen.pass_index(inst)  # (before the material: the report's order)
        placement.place(name, matrix, key, [(placed, material_name(material), index)], key, lambda: [None])


def add_hair(placement, seen, material_name, inst) -> None:
    """Export the particle hair of one instance that shows particles (one scene object per system,
    named ``object/system``); emitter paths, which Cycles does not draw, are reported."""
    obj = inst.object
    name = obj.name if not inst.is_instance else f"{inst.parent.name}/{obj.name}"
    systems = hair_systems(obj, seen.mode)
    if not systems or seen.hidden(inst):
        return
    report = placement.report
    view_layer = getattr(seen.depsgraph, "view_layer_eval", None)
    for system, is_hair in systems:
        label = f"{name}/{system.name}"
        if not is_hair:
            report.add(label, "skipped", "particle paths of an emitter: Cycles does not render them either")
            continue
        if not getattr(view_layer, "use_strand", True):
            report.add(label, "skipped", "the view layer does not render hair (Strands off)")
            continue
        style = curve_style(seen.depsgraph.scene)
        key = ("hair", obj.original.name, system.name, seen.mode, inst.is_instance, style)
        placed = cached_shape(placement, key, obj.name,
                              lambda notes: hair_shape(obj, system, seen.mode, notes, style), label)
        if placed is None:
            continue
        slot = int(system.settings.material) - 1
        slots = obj.material_slots
        material = slots[slot].material if 0 <= slot < len(slots) else None
        index = seen.pass_index(inst)
        placement.place(label, np.array(inst.matrix_world, dtype=np.float64), key,
                        [(placed, material_name(material), index)], key, lambda: [None])


def cached_shape(placement, key, owner: str, make, name: str):
    """The shape of ``key`` from the placement's cache (made by ``make(notes)`` the first time), or None
    when it has nothing to trace (then ``name`` is reported with the reason, at the end of the export
    unless ``name`` instances something: ``placement.faceless``)."""
    def build(notes):
        made = make(notes)
        placement.cache.built += 1
        return made

    kind, shape = placement.cached(key, [owner], build)
    if shape is None:
        # Reported at the end unless the object instances something (a node tree's mesh), as
        # the exporter reports faceless meshes
        placement.faceless[name] = kind
        return None
    placement.report.count(kind)
    return shape
