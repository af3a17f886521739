"""rtcore's data passes against Cycles': by object, then depth and normals (no bpy).

Pixels are compared by object (the pass index), then, where both engines see
the same object, by planar depth and by the angle between the normals. Each
pixel whose object differs is one of four kinds (:func:`classify`):

*tie*       a ray through an edge two objects share: both engines see an object
            at the same depth (within :data:`TIE_RELATIVE_DEPTH`) AND the two
            objects meet there in both images (each engine shows the other
            engine's object in the pixel's 3×3 neighbourhood). Nobody's fault.
*coplanar*  the same depth, but not on an edge: one engine sees a surface where
            the other sees through it to a coplanar one (a decal traced opaque
            over a floor). Blamed on both objects, except where one of the two
            is exact (:data:`EXACT_SHAPES`) and the other approximated (an
            analytic sphere against Cycles' faceted mesh): there the pixel is
            blamed on the approximated one only, the exact surface being where
            Cycles has it (measured: an instanced box through an analytic
            sphere, blenderseed "duplis/03" at 400 px, 2 such pixels, 13 ties).
*nearer*    rtcore sees a nearer surface than Cycles (an analytic surface
            covering more than Cycles' inscribed mesh): blamed on rtcore's object.
*farther*   rtcore sees a farther surface (it lets Cycles' object through, or
            misses it): blamed on Cycles' object.

An object's *judged IoU* leaves out the pixels blamed on other objects and the
ties: ``both / (both + blamed on it)``; the verdict (:mod:`.verdict`) reads it,
with ``both`` (the pixels both engines see it on), ``blamed_on_edges`` (those
of its blamed pixels on an edge of it in both images: their 8 neighbours hold
both a hit and a miss in rtcore's mask of it and in Cycles': its outline and
the edges of its holes, where the two engines put an edge a pixel apart) and
``blamed_stipple`` (those where only Cycles sees it, none of their 8 neighbours
showing it in Cycles' image: a dot of the stipple Cycles' one sample leaves on
an opacity below the alpha threshold) and ``blamed_in_fringe`` (the others whose ray
meets an alpha cut-out where the texels Cycles' lookup weighs straddle the threshold
or one has an opacity in (0, threshold): ``texel_fringe``, :mod:`.cutout_fringe`);
``blamed_in_band`` counts every blamed pixel in ``texel_fringe`` (a cut-out's band,
on its edges or not) and ``band_layers`` the pixels left out of the depth and normal
figures there (both engines see the cut-out, on two of its layers).

A fifth kind is nobody's fault either: *scattered*, a pixel behind a volume
(``behind_volume``: its camera ray crosses a volume before the surface rtcore
sees, :func:`.volumes.behind_volumes`) where Cycles shows the background. Cycles'
one sample scattered in the volume there and wrote nothing; rtcore draws what
is behind every volume (docs/addon.md). It is left out of the blame and counted
per object (``behind_volume``) for the verdict to name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import BlendError

#: Two objects seen at relative depths closer than this in a differing pixel are
#: a tie on a shared edge, not a wrong object.
TIE_RELATIVE_DEPTH = 1e-4

#: Two objects are *coincident* (the same surface twice: duplicates at one place, a cylinder
#: capped by a cube's faces) where the engines see one and the other at the same depth, away from
#: a shared edge, on this many pixels or more (one: the boxes are the evidence, and at 160 px wide
#: bv_testing's coincident cylinder shows on 9), and they are solids whose world boxes overlap with
#: a face plane in common (the export's ``boxes``, :func:`coincident_solids`; a flat decal on a floor
#: is judged alone). Which of coincident surfaces a ray reports is each engine's tie-break (measured
#: on bv_testing.blend: three cubes on [-1, 1]^3 and two cylinders capped by their faces; Cycles
#: shows the cube Cube on 5 % of their union, rtcore on 34 %): judged as one object, their union
#: (:func:`coincident_groups`).
COINCIDENT_MIN_PIXELS = 1
COINCIDENT_BOUNDS = 1e-4
#: Two flat cards lie in one plane when their levels differ by less than this, relative to their
#: size and distance from the origin (float32 vertices: 1e-7), :func:`coincident_cards`.
SAME_PLANE = 1e-6

#: Normals on flat faces must agree with Cycles' within this angle (degrees).
NORMAL_LIMIT_DEG = 0.1

#: Shapes traced exactly like Cycles' mesh of the same object (no tessellation gap).
EXACT_SHAPES = frozenset({"mesh", "triangles", "box", "plane", "rectangle"})

#: The passes compared (rtcore names, rows of :data:`rtcore.passes.PASSES`).
DATA_PASSES = ("depth", "index", "normal")


@dataclass
class Rendered:
    """The data passes of one engine, in rtcore's conventions.

    ``depth`` (H, W) float64 planar depth, inf for the background; ``index``
    (H, W) int64 pass index, 0 for the background; ``normal`` (H, W, 3)
    float64; ``seconds`` the wall time; ``detail`` more times by name.
    """

    depth: NDArray
    index: NDArray
    normal: NDArray
    seconds: float
    detail: dict = field(default_factory=dict)


def _stats(values: NDArray) -> dict:
    if not len(values):
        return {"median": None, "p99": None, "max": None}
    return {
        "median": float(np.median(values)),
        "p99": float(np.percentile(values, 99)),
        "max": float(values.max()),
    }


def _angles_deg(a: NDArray, b: NDArray) -> NDArray:
    """(N,) angle in degrees between the rows of ``a`` and ``b`` (N, 3)."""
    na = np.sqrt((a * a).sum(axis=1))
    nb = np.sqrt((b * b).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = (a * b).sum(axis=1) / (na * nb)
        # atan2 of |a x b| and a.b is accurate at small angles, where arccos is not
        cross = np.cross(a, b)
        sine = np.sqrt((cross * cross).sum(axis=1)) / (na * nb)
    good = (na > 0) & (nb > 0)
    return np.degrees(np.arctan2(sine[good], cosine[good]))


@dataclass
class PixelKinds:
    """(H, W) bool masks of :func:`classify`: ``same`` (both see the same object),
    and the four kinds of a differing pixel (disjoint): ``ties``, ``coplanar``,
    ``nearer``, ``farther``; ``coplanar_rt`` and ``coplanar_cy``: the coplanar
    pixels blamed on rtcore's and on Cycles' object (both, but for an exact
    object against an approximated one); ``scattered``: the differing pixels behind a
    volume where Cycles shows the background (none of the four, nobody's fault)."""

    same: NDArray
    ties: NDArray
    coplanar: NDArray
    nearer: NDArray
    farther: NDArray
    coplanar_rt: NDArray = None
    coplanar_cy: NDArray = None
    scattered: NDArray = None

    def __post_init__(self):
        if self.scattered is None:
            self.scattered = np.zeros_like(self.same)
        if self.coplanar_rt is None:
            self.coplanar_rt = self.coplanar
        if self.coplanar_cy is None:
            self.coplanar_cy = self.coplanar


def _meets(own: NDArray, other: NDArray) -> NDArray:
    """(H, W) bool: ``own`` (H, W) shows the object ``other`` (H, W) names, per
    pixel, somewhere in that pixel's 3×3 neighbourhood."""
    H, W = own.shape
    padded = np.pad(own, 1, constant_values=-1)
    found = np.zeros(own.shape, dtype=bool)
    # The nine shifted copies of own, each against other
    for dy in range(3):
        for dx in range(3):
            found |= padded[dy:dy + H, dx:dx + W] == other
    return found


def classify(rt: Rendered, cy: Rendered, approximated=(), grazes=None, behind_volume=None, volumes=()) -> PixelKinds:
    """Sort the pixels by what the two engines see there (the module's four kinds).

    ``approximated``: the pass indices of objects rtcore traces other than as
    Cycles' mesh (analytic shapes); a coplanar pixel between one of them and
    an exact object is blamed on the approximated one only. ``grazes`` (H, W) bool:
    differing pixels where a ray within the cameras' agreement of the sample point sees
    what Cycles sees (:func:`.bridge.grazing_pixels`): ties, nobody's fault. ``behind_volume``
    (H, W) bool: pixels whose camera ray crosses a volume before rtcore's surface; where Cycles
    shows the background there, or a volume itself (``volumes``: their pass indices; a volume inside a
    Transparent BSDF, which Cycles writes where its sample scatters inside), the pixel is *scattered*
    (the module's fifth kind)."""
    a, b = rt.index, cy.index
    same = (a == b) & (a > 0)
    differ = a != b
    with np.errstate(invalid="ignore"):
        rt_nearer = differ & (rt.depth < cy.depth)
        rel_gap = np.abs(rt.depth - cy.depth) / np.minimum(rt.depth, cy.depth)
    same_depth = differ & (a > 0) & (b > 0) & (rel_gap <= TIE_RELATIVE_DEPTH)
    # A tie only where the two objects meet in both images: an edge they share
    on_edge = _meets(a, b) & _meets(b, a)
    ties = same_depth & on_edge
    coplanar = same_depth & ~on_edge
    # Exact against approximated: the approximated object is the one off
    approx = np.asarray(sorted(approximated), dtype=np.int64)
    approx_a, approx_b = np.isin(a, approx), np.isin(b, approx)
    one_side = approx_a ^ approx_b
    kept = ~(differ & grazes) if grazes is not None else np.ones_like(differ)
    # Behind a volume, Cycles' background is its sample scattering there
    scattered = differ & ((b == 0) | np.isin(b, np.asarray(list(volumes), dtype=np.int64))) & behind_volume \
        if behind_volume is not None else np.zeros_like(differ)
    kept &= ~scattered
    return PixelKinds(same=same, ties=ties | (differ & ~kept & ~scattered), coplanar=coplanar & kept,
                      nearer=rt_nearer & ~same_depth & kept, farther=differ & ~rt_nearer & ~same_depth & kept,
                      coplanar_rt=coplanar & (~one_side | approx_a) & kept,
                      coplanar_cy=coplanar & (~one_side | approx_b) & kept, scattered=scattered)


def _mask_metrics(rt: Rendered, cy: Rendered, kinds: PixelKinds, interior: NDArray,
                  mask_rt: NDArray, mask_cy: NDArray, same_mask: NDArray, fringe: NDArray | None = None) -> dict:
    """The figures of one object (or of all) seen at ``mask_rt`` by rtcore and ``mask_cy`` by Cycles."""
    union = mask_rt | mask_cy
    inter = int((mask_rt & mask_cy).sum())
    # A cut-out's band where the engines see two of its layers: Cycles' random stop, not a depth error
    layers = same_mask & fringe if fringe is not None else np.zeros_like(same_mask)
    same_mask = same_mask & ~layers
    abs_err = np.abs(rt.depth[same_mask] - cy.depth[same_mask])
    rel_err = abs_err / cy.depth[same_mask]
    angles = _angles_deg(rt.normal[same_mask], cy.normal[same_mask])
    inside = same_mask & interior
    # Blame: the nearer object of the two; both objects of a coplanar pixel (but an exact one's)
    blamed_at = (kinds.nearer & mask_rt) | (kinds.farther & mask_cy) | (kinds.coplanar_rt & mask_rt) | \
        (kinds.coplanar_cy & mask_cy)
    nearer = int((kinds.nearer & mask_rt).sum())
    farther = int((kinds.farther & mask_cy).sum())
    coplanar = int((((kinds.coplanar_rt & mask_rt) | (kinds.coplanar_cy & mask_cy))).sum())
    blamed = nearer + farther + coplanar
    edges = _blamed_on_edges(mask_rt, mask_cy, blamed_at)
    stipple = blamed_at & mask_cy & ~mask_rt & _alone(mask_cy)
    in_band = blamed_at & (fringe if fringe is not None else False)
    in_fringe = in_band & ~edges & ~stipple
    return {
        "pixels_rtcore": int(mask_rt.sum()),
        "pixels_cycles": int(mask_cy.sum()),
        "both": inter,
        "iou": float(inter / union.sum()) if union.any() else None,
        "judged_iou": float(inter / (inter + blamed)) if inter + blamed else None,
        "differing": int((mask_rt ^ mask_cy).sum()),
        "nearer": nearer,
        "farther": farther,
        "coplanar": coplanar,
        "blamed": blamed,
        "blamed_on_edges": int(edges.sum()),
        "blamed_stipple": int(stipple.sum()),
        "blamed_in_fringe": int(in_fringe.sum()),
        "blamed_in_band": int(in_band.sum()),
        "band_layers": int(layers.sum()),
        "ties": int((kinds.ties & union).sum()),
        "behind_volume": int((kinds.scattered & mask_rt).sum()),
        "scattered_in_it": int((kinds.scattered & mask_cy).sum()),
        "depth_abs": _stats(abs_err),
        "depth_rel": _stats(rel_err),
        "normal_deg": _stats(angles),
        "normal_deg_faces": _stats(_angles_deg(rt.normal[inside], cy.normal[inside])),
        "normal_over_limit": int((angles > NORMAL_LIMIT_DEG).sum()),
    }


def _alone(mask: NDArray) -> NDArray:
    """(H, W) bool: the pixels none of whose eight neighbours is in ``mask`` (H, W)."""
    H, W = mask.shape
    padded = np.pad(mask, 1, constant_values=False)
    near = np.zeros((H, W), dtype=bool)
    for dy in range(3):
        for dx in range(3):
            if dy != 1 or dx != 1:
                near |= padded[dy:dy + H, dx:dx + W]
    return ~near


def _blamed_on_edges(mask_rt: NDArray, mask_cy: NDArray, blamed_at: NDArray) -> NDArray:
    """(H, W) bool: the pixels of ``blamed_at`` (H, W) on an edge of the object seen at ``mask_rt`` by
    rtcore and ``mask_cy`` by Cycles (H, W) in both images: their 8 neighbours hold both a
    hit and a miss in each mask (so a pixel wrong on its own, or a chunk wrong in one image
    only, is no edge). Computed in the bounding box of the three, grown by one."""
    out = np.zeros(blamed_at.shape, dtype=bool)
    rows, cols = np.nonzero(mask_rt | mask_cy | blamed_at)
    if not len(rows):
        return out
    y0, y1, x0, x1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    h, w = y1 - y0, x1 - x0
    on_edges = blamed_at[y0:y1, x0:x1].copy()
    for mask in (mask_rt, mask_cy):
        padded = np.pad(mask, 1, constant_values=False)[y0:y1 + 2, x0:x1 + 2]
        any_hit = np.zeros((h, w), dtype=bool)
        any_miss = np.zeros((h, w), dtype=bool)
        # The eight neighbours of each pixel of the box
        for dy in range(3):
            for dx in range(3):
                if dy == dx == 1:
                    continue
                shifted = padded[dy:dy + h, dx:dx + w]
                any_hit |= shifted
                any_miss |= ~shifted
        on_edges &= any_hit & any_miss
    out[y0:y1, x0:x1] = on_edges
    return out


def compare_passes(rt: Rendered, cy: Rendered, objects: dict[int, dict] | None = None, grazes=None,
                   behind_volume=None, face_ties=None, texel_fringe=None, volumes=(), see_through=None) -> dict:
    """Compare rtcore's passes with Cycles', overall and per pass index.

    Every pixel whose object differs is a tie, coplanar, nearer or farther
    (:func:`classify`); ``nearer`` is blamed on rtcore's object, ``farther`` on
    Cycles', ``coplanar`` on both.

    Parameters
    ----------
    rt, cy : Rendered
        The passes (row 0 at the top) of rtcore and Cycles, same shape.
    objects : dict, optional
        Pass index -> facts about the object (``names``, ``kind``, ``flat``,
        ``shapes``: which are exact, :data:`EXACT_SHAPES`, and which
        approximated), copied into the per-object results.
    grazes : (H, W) bool, optional
        Differing pixels that are ties all the same (:func:`classify`).
    behind_volume : (H, W) bool, optional
        Pixels whose camera ray crosses a volume before rtcore's surface (:func:`classify`).
    volumes : iterable of int
        Pass indices of the volumes (Cycles' scattered pixels may show them, :func:`classify`).
    face_ties : (H, W) bool, optional
        Pixels where the ray meets two coincident faces of one object and Cycles shows the
        other's normal (:func:`.face_ties.coincident_faces`): left out of ``normal_deg_faces``
        and counted (``face_ties``).
    texel_fringe : (H, W) bool, optional
        Pixels whose ray meets an alpha cut-out in its texel fringe or band
        (:func:`.cutout_fringe.fringe_pixels`): its blamed pixels there are counted
        (``blamed_in_band``; off its edges and stipple ``blamed_in_fringe``), and where both
        engines see it there (two of its layers) left out of its depth and normal figures.
    see_through : (H, W) bool, optional
        Pixels where rtcore's surface coincides with one the data passes see through and Cycles
        sees farther (:func:`.see_through_ties.see_through_ties`): ties where the objects differ,
        left out of the depth and normal figures where they are the same; counted per object
        (``see_through_ties``).

    Returns
    -------
    dict
        ``overall`` and ``objects`` (pass index as a string -> metrics): IoU and
        judged IoU, pixel counts (``differing``: the object's pixels in one
        engine only; ``nearer``, ``farther``, ``coplanar``: pixels blamed on
        it, ``blamed`` their sum, ``blamed_on_edges`` those on an edge of it in
        both images; ``both``; ``ties``; ``behind_volume``: its pixels where Cycles
        shows the background behind a volume, not blamed), depth errors (absolute and
        relative: median, p99, max) and normal errors in degrees where both
        see the object.
    """
    if rt.index.shape != cy.index.shape:
        raise BlendError(f"rtcore rendered {rt.index.shape[::-1]} pixels, Cycles {cy.index.shape[::-1]}")
    objects = objects or {}
    a, b = rt.index, cy.index
    # Analytic shapes, and cut-outs of interpolated textures (their fringe is Cycles' random sample)
    approximated = {k for k, f in objects.items()
                    if (f.get("shapes") and not set(f["shapes"]) <= EXACT_SHAPES) or f.get("cutout_fringe")}
    see_through = np.zeros(a.shape, dtype=bool) if see_through is None else see_through
    # A coincident see-through surface is a tie, as a graze is
    kinds = classify(rt, cy, approximated, see_through if grazes is None else grazes | see_through, behind_volume, volumes)
    ties = np.zeros(a.shape, dtype=bool) if face_ties is None else face_ties
    interior = face_interior(cy) & ~ties
    same = kinds.same & ~see_through  # depth and normals where both see one surface
    overall = _mask_metrics(rt, cy, kinds, interior, a > 0, b > 0, same)
    overall["face_ties"] = int(ties.sum())
    differ = a != b
    overall.update(
        pixels=a.size,
        differing=int(differ.sum()),
        nearer=int(kinds.nearer.sum()),
        farther=int(kinds.farther.sum()),
        coplanar=int(kinds.coplanar.sum()),
        ties=int(kinds.ties.sum()),
        ties_fraction=float(kinds.ties.sum() / a.size),
        grazes=int((grazes & (a != b)).sum()) if grazes is not None else 0,
        behind_volume=int(kinds.scattered.sum()),
        see_through_ties=int(see_through.sum()),
    )
    overall["blamed"] = overall["nearer"] + overall["farther"] + overall["coplanar"]
    per_object = {}
    for k in sorted((set(np.unique(a)) | set(np.unique(b))) - {0}):
        k = int(k)
        entry = dict(objects.get(k, {}))
        entry.update(_mask_metrics(rt, cy, kinds, interior, a == k, b == k, same & (a == k), texel_fringe))
        entry["clustered"] = clustered(b == k)
        entry["face_ties"] = int((ties & (a == k)).sum())
        entry["see_through_ties"] = int((see_through & (a == k)).sum())
        per_object[str(k)] = entry
    coincident = []
    for group in coincident_groups(a, b, kinds, objects):
        entry = _group_metrics(rt, cy, kinds, interior, group, see_through)
        entry["shapes"] = sorted({s for k in group for s in objects.get(k, {}).get("shapes") or ()})
        entry["names"] = [n for k in group for n in objects.get(k, {}).get("names") or ()]
        for k in group:
            per_object[str(k)]["coincident"] = len(coincident)
        coincident.append(entry)
    return {"overall": overall, "objects": per_object, "coincident": coincident}


def coincident_solids(one: dict, other: dict) -> bool:
    """Whether an object of each of two pass indices fills a solid world box (no flat side) and
    the two boxes overlap in a solid (not only on a face) with a face plane in common (their facts'
    ``boxes``, within :data:`COINCIDENT_BOUNDS` of the larger's size): duplicates, a cylinder capped
    by a cube's faces, a panel whose sides lie in a box's side planes and that pokes out of it (the
    godot-blender-exporter's ``invisible_objects``: a rig's mesh in its physics box); a decal (flat)
    on a floor never, nor two boxes side by side (touching on a face)."""
    a = np.asarray(one.get("boxes") or np.zeros((0, 2, 3)), dtype=np.float64).reshape(-1, 1, 2, 3)
    b = np.asarray(other.get("boxes") or np.zeros((0, 2, 3)), dtype=np.float64).reshape(1, -1, 2, 3)
    if not a.size or not b.size:
        return False
    with np.errstate(invalid="ignore"):
        ext_a, ext_b = a[..., 1, :] - a[..., 0, :], b[..., 1, :] - b[..., 0, :]
        tol = COINCIDENT_BOUNDS * np.maximum(ext_a.max(-1), ext_b.max(-1))[..., None]
        solid = (ext_a > tol).all(-1) & (ext_b > tol).all(-1)
        overlap = (np.minimum(a[..., 1, :], b[..., 1, :]) - np.maximum(a[..., 0, :], b[..., 0, :]) > tol).all(-1)
        face = (np.abs(a - b) <= tol[..., None, :]).any(axis=(-1, -2))
    return bool((solid & overlap & face & np.isfinite(tol[..., 0])).any())


def coincident_cards(one: dict, other: dict) -> bool:
    """Whether an object of each of two pass indices is a flat card (a world box flat along one
    axis) and the two lie in one plane (within :data:`SAME_PLANE` of the larger's size) and overlap
    in it: the same surface twice (the Bevy workflow's ``level2``: a level-transition collider plane
    and the plane it was copied from, 339 px where Cycles reports one and rtcore the other). A decal
    lifted off its floor (make_compare_blend's 1e-4 of a 20-unit floor) is not in its plane."""
    a = np.asarray(one.get("boxes") or np.zeros((0, 2, 3)), dtype=np.float64).reshape(-1, 1, 2, 3)
    b = np.asarray(other.get("boxes") or np.zeros((0, 2, 3)), dtype=np.float64).reshape(1, -1, 2, 3)
    if not a.size or not b.size:
        return False
    with np.errstate(invalid="ignore"):
        ext_a, ext_b = a[..., 1, :] - a[..., 0, :], b[..., 1, :] - b[..., 0, :]
        size = np.maximum(ext_a.max(-1), ext_b.max(-1))[..., None]
        reach = np.maximum(np.abs(a).max(axis=(-1, -2)), np.abs(b).max(axis=(-1, -2)))[..., None]
        tol = SAME_PLANE * np.maximum(size, reach)
        flat = (ext_a <= tol) & (ext_b <= tol)  # (.., 3): the axes both are flat along
        level = np.abs(a[..., 0, :] - b[..., 0, :]) <= tol
        overlap = np.minimum(a[..., 1, :], b[..., 1, :]) - np.maximum(a[..., 0, :], b[..., 0, :]) > COINCIDENT_BOUNDS * size
        # One flat axis in common, at one level, and an overlap of area along the two others
        card = flat & level & (overlap | flat).all(-1, keepdims=True) & (flat.sum(-1, keepdims=True) == 1)
    return bool((card.any(-1) & np.isfinite(tol[..., 0])).any())


def clustered(mask: NDArray) -> float | None:
    """The share of the pixels of ``mask`` (H, W) that have one of their four neighbours in it too:
    about 1 for a surface, ``1 − (1 − p)^4`` for a stipple of density ``p`` (Cycles' one sample
    stopping at random on an opacity below the alpha threshold: 0.25 at p = 0.07). None if empty."""
    if not mask.any():
        return None
    padded = np.pad(mask, 1, constant_values=False)
    H, W = mask.shape
    near = padded[:H, 1:W + 1] | padded[2:, 1:W + 1] | padded[1:H + 1, :W] | padded[1:H + 1, 2:]
    return float((near & mask).sum() / mask.sum())


def coincident_groups(a: NDArray, b: NDArray, kinds: PixelKinds, objects: dict) -> list[list[int]]:
    """Pass indices whose surfaces coincide (the rule of :data:`COINCIDENT_MIN_PIXELS`), grouped:
    each group's objects are linked by coplanar pixels, pairwise, through the group.

    Parameters
    ----------
    a, b : (H, W) int
        rtcore's and Cycles' pass indices.
    kinds : PixelKinds
        :func:`classify`'s pixels.
    objects : dict
        Pass index -> facts (``boxes``: only overlapping solids coincide, :func:`coincident_solids`,
        or cards in one plane, :func:`coincident_cards`).
    """
    pa, pb = a[kinds.coplanar], b[kinds.coplanar]
    if not len(pa):
        return []
    pairs, counts = np.unique(np.stack((np.minimum(pa, pb), np.maximum(pa, pb)), axis=1), axis=0,
                              return_counts=True)
    parent: dict[int, int] = {}

    def root(k):
        while parent.setdefault(k, k) != k:
            k = parent[k]
        return k

    # Link the overlapping solids seen at one depth on enough pixels
    for (i, j), n in zip(pairs.tolist(), counts.tolist()):
        one, other = objects.get(i, {}), objects.get(j, {})
        if n >= COINCIDENT_MIN_PIXELS and (coincident_solids(one, other) or coincident_cards(one, other)):
            parent[root(i)] = root(j)
    groups: dict[int, list[int]] = {}
    for k in list(parent):
        groups.setdefault(root(k), []).append(k)
    return sorted(sorted(g) for g in groups.values() if len(g) > 1)


def _group_metrics(rt: Rendered, cy: Rendered, kinds: PixelKinds, interior: NDArray, group: list[int],
                   see_through: NDArray | None = None) -> dict:
    """:func:`_mask_metrics` of coincident objects taken as one (a pixel where the engines see two
    of them is a pixel both see the group on), with each member's share of the group's pixels;
    ``see_through`` (H, W) bool: pixels left out of its depth and normal figures."""
    mask_rt, mask_cy = np.isin(rt.index, group), np.isin(cy.index, group)
    inside = mask_rt & mask_cy
    merged = PixelKinds(same=kinds.same | inside, ties=kinds.ties & ~inside, coplanar=kinds.coplanar & ~inside,
                        nearer=kinds.nearer & ~inside, farther=kinds.farther & ~inside,
                        coplanar_rt=kinds.coplanar_rt & ~inside, coplanar_cy=kinds.coplanar_cy & ~inside,
                        scattered=kinds.scattered & ~inside)
    entry = _mask_metrics(rt, cy, merged, interior, mask_rt, mask_cy,
                          inside if see_through is None else inside & ~see_through)
    entry["indices"] = list(group)
    entry["shares"] = {str(k): {"rtcore": float((rt.index == k).sum() / max(mask_rt.sum(), 1)),
                                "cycles": float((cy.index == k).sum() / max(mask_cy.sum(), 1))} for k in group}
    return entry


def normal_outliers(rt: Rendered, cy: Rendered) -> NDArray:
    """(H, W) bool: the pixels inside a face (:func:`face_interior` of Cycles' image) where both
    see the same object with normals more than :data:`NORMAL_LIMIT_DEG` apart."""
    same = (rt.index == cy.index) & (rt.index > 0) & face_interior(cy)
    out = np.zeros(same.shape, dtype=bool)
    angles = np.full(int(same.sum()), np.inf)
    a, b = rt.normal[same], cy.normal[same]
    good = (np.abs(a).max(axis=1) > 0) & (np.abs(b).max(axis=1) > 0)
    angles[good] = _angles_deg(a[good], b[good])
    out[same] = angles > NORMAL_LIMIT_DEG
    return out


def face_interior(r: Rendered) -> NDArray:
    """(H, W) bool: pixels inside a face as ``r`` shows it: the four neighbours see
    the same object with a normal within :data:`NORMAL_LIMIT_DEG` (so a ray through
    an edge between two faces, where either face's normal is right, is left out)."""
    H, W = r.index.shape
    inside = np.zeros((H, W), dtype=bool)
    if H < 3 or W < 3:
        return inside
    n = r.normal
    norm = np.sqrt((n * n).sum(axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = n / norm[..., None]
    cos_limit = np.cos(np.radians(NORMAL_LIMIT_DEG))
    core = (r.index[1:-1, 1:-1] > 0) & (norm[1:-1, 1:-1] > 0)
    centre = unit[1:-1, 1:-1]
    # Same object and the same normal in the four neighbours
    for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        idx = r.index[1 + dy:H - 1 + dy, 1 + dx:W - 1 + dx]
        nb = unit[1 + dy:H - 1 + dy, 1 + dx:W - 1 + dx]
        with np.errstate(invalid="ignore"):
            core &= (idx == r.index[1:-1, 1:-1]) & ((centre * nb).sum(axis=-1) >= cos_limit)
    inside[1:-1, 1:-1] = core
    return inside
