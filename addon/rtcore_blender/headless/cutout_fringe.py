"""Where an alpha cut-out may differ from Cycles' lookup: its texel fringe and its stochastic band.

rtcore traces an alpha cut-out as the texel squares whose opacity reaches the threshold
(:mod:`..cutout`); Cycles interpolates the texels at the hit point (Linear: the 2×2 texels around
it, Cubic: 4×4, with weights that are never negative) and tests that. Where all of those texels lie
on one side of the threshold, the interpolated value does too, and both engines agree; only where
they straddle it (the *fringe*: within a texel of an edge of the mask, in texture space) can
they differ. On the screen that fringe is the outline of the mask when a texel covers a pixel or
more, and a lone pixel inside or outside it when texels are smaller than pixels (bp_callab's logo
at 400 px wide: a one-texel gap of the logo that Cycles' lookup opens on one pixel, rtcore's
squares do not).

Below the threshold but above 0 Cycles' one sample stops on the surface at random (it writes the
data passes at every surface until one reaches the threshold, and its path ends on the surface
when it samples the surface's BSDF rather than its transparency: ``film_write_data_passes``,
measured in tests/blender/test_vertex_alpha.py). That *band* is part of the fringe too: the texels
Cycles' lookup weighs include one of opacity in (0, threshold) (any interpolation, Closest
included), or, for a colour attribute's opacity (:func:`..cutout.vertex_cutout`), the opacity
interpolated at the hit is in (0, threshold) or on the threshold (the cut's own line). Where a
pixel's object or depth differs, the ray is followed through the uncut surface's layers (a card's
front, a closed mesh's back) and the pixel is in the fringe when a layer in it is where the engine
that sees the object sees it.

:func:`fringe_pixels` (bpy) traces the differing pixels of such objects against their uncut
surface and reads the texels around the hit's UV, or the colour attribute there.
"""

from __future__ import annotations

import numpy as np

#: Texels around a lookup that its interpolation weighs, per side, by the Image Texture's interpolation.
SUPPORT = {"Closest": 1, "Linear": 2, "Cubic": 4, "Smart": 4}
#: Differing pixels looked at by :func:`fringe_pixels` at most (more: none is).
MAX_CHECKS = 4096
#: Surfaces of the uncut object a pixel's ray is followed through (a card, a closed mesh's front and back).
LAYERS = 4
#: Relative planar depth within which a layer of the uncut surface is the surface an engine sees.
LAYER_DEPTH = 1e-3
#: An interpolated opacity this close to the threshold is on the cut's line (float32 in Cycles).
ON_THE_LINE = 1e-3
#: Two engines seeing one object at relative depths further apart than this see two of its layers.
OTHER_LAYER = 1e-4


def fringe_pixels(camera, rt, cy, objects, depsgraph, threshold, options) -> np.ndarray:
    """(H, W) bool: the pixels where a cut-out object (``objects``: pass index -> names) is seen by
    one engine only, or by both at depths of two of its layers (``rt``, ``cy``: the passes ``index``
    and ``depth`` (H, W)), whose ray meets that object's uncut surface in its fringe or band
    (:func:`in_fringe`, :func:`in_band`) where the engine that sees it sees it (Cycles' depth if
    it does, else rtcore's; ``threshold``: the view layer's)."""
    out = np.zeros(rt.index.shape, dtype=bool)
    for index, names in objects.items():
        seen_rt, seen_cy = rt.index == index, cy.index == index
        with np.errstate(invalid="ignore"):
            layers = seen_rt & seen_cy & (np.abs(rt.depth - cy.depth) > OTHER_LAYER * cy.depth)
        ys, xs = np.nonzero((seen_rt ^ seen_cy) | layers)
        if not len(ys) or len(ys) > MAX_CHECKS:
            continue
        rays = camera.rays(xs, ys)
        want = np.where(seen_cy[ys, xs], cy.depth[ys, xs], rt.depth[ys, xs])
        for surface, band in _uncut_surfaces(depsgraph, set(names), threshold):
            found = _layer_in_band(surface, band, camera, rays, want, options)
            out[ys[found], xs[found]] = True
    return out


def _layer_in_band(surface, band, camera, rays, want, options) -> np.ndarray:
    """(N,) bool: whether one of the first :data:`LAYERS` hits of ``rays`` on ``surface`` lies at the
    planar depth ``want`` (N,) (within :data:`LAYER_DEPTH`) where ``band(prim, uv)`` says so."""
    from rtcore.rays import Rays

    found = np.zeros(len(rays), dtype=bool)
    tmin = rays.tmin.copy()
    # Each layer: the next hit past the last one
    for _ in range(LAYERS):
        hits = surface.intersect(Rays(rays.origins, rays.directions, tmin=tmin, tmax=rays.tmax), options)
        rows = np.flatnonzero(hits.hit)
        if not len(rows):
            break
        depth = camera.planar_depth(rays, np.where(hits.hit, hits.t, np.inf))[rows]
        with np.errstate(invalid="ignore"):
            here = np.abs(depth - want[rows]) <= LAYER_DEPTH * want[rows]
        found[rows[here & band(hits.prim[rows], hits.uv[rows])]] = True
        tmin = np.where(hits.hit, hits.t * (1.0 + 1e-9) + 1e-9, np.inf)
    return found


def in_fringe(uv, opaque, support: int, partial=None) -> np.ndarray:
    """(N,) bool: whether the ``support``×``support`` texels an interpolated lookup at ``uv`` (N, 2)
    weighs hold both opaque and transparent texels of ``opaque`` (H, W; row 0 at v = 0; repeated),
    or one of ``partial`` (H, W, optional: the texels of opacity in (0, threshold), Cycles' band)."""
    H, W = opaque.shape
    x = np.asarray(uv[:, 0], dtype=np.float64) * W - 0.5
    y = np.asarray(uv[:, 1], dtype=np.float64) * H - 0.5
    first = 1 - support // 2
    i0, j0 = np.floor(x).astype(np.int64) + first, np.floor(y).astype(np.int64) + first
    if support == 1:  # Closest: the texel the point lies in
        i0, j0 = np.floor(x + 0.5).astype(np.int64), np.floor(y + 0.5).astype(np.int64)
    seen_opaque = np.zeros(len(x), dtype=bool)
    seen_clear = np.zeros(len(x), dtype=bool)
    seen_partial = np.zeros(len(x), dtype=bool)
    # The texels the lookup weighs
    for dj in range(support):
        for di in range(support):
            row, col = (j0 + dj) % H, (i0 + di) % W
            texel = opaque[row, col]
            seen_opaque |= texel
            seen_clear |= ~texel
            if partial is not None:
                seen_partial |= partial[row, col]
    return (seen_opaque & seen_clear) | seen_partial


def in_band(opacity, threshold: float) -> np.ndarray:
    """(N,) bool: an interpolated ``opacity`` (N,) where Cycles' one sample may stop or not: in
    (0, ``threshold``), or on the threshold (within :data:`ON_THE_LINE`)."""
    opacity = np.asarray(opacity, dtype=np.float64)
    return ((opacity > 0.0) & (opacity < threshold)) | (np.abs(opacity - threshold) <= ON_THE_LINE)


def _uncut_surfaces(depsgraph, names: set, threshold: float):
    """``(rtcore.Instance of the uncut mesh, band(prim, uv) -> (N,) bool)`` of each instance named in
    ``names`` (``parent/object`` or ``object``) whose first material is a cut-out: an image's
    (:func:`in_fringe` at the hit's UV) or a colour attribute's (:func:`in_band` of its opacity)."""
    from dataclasses import replace

    from rtcore import Instance, Mesh
    from rtcore.shapes.mesh_surface import interpolate_corners

    from ..cutout import corner_opacity
    from ..material import AlphaMask, Materials, VertexAlphaMask, default_color_name, first_material, uv_layer
    from ..meshes import mesh_arrays
    from ..report import ExportReport

    materials = Materials(ExportReport(), lambda: threshold)
    for inst in depsgraph.object_instances:
        obj = inst.object
        name = obj.name if not inst.is_instance or inst.parent is None else f"{inst.parent.name}/{obj.name}"
        if obj.type != "MESH" or not ({name, obj.name} & names):
            continue
        material = first_material(obj)
        mask = materials.read(material).mask if material is not None else None
        matrix = np.array(inst.matrix_world, dtype=np.float64)
        if isinstance(mask, VertexAlphaMask):
            arrays = mesh_arrays(obj.data, [])
            arrays["default_color"] = default_color_name(obj.data)
            opacity, _ = corner_opacity(arrays, mask)
            if opacity is None or not len(arrays["faces"]):
                continue
            corners = np.asarray(opacity, dtype=np.float64)[..., None]
            yield (Instance(Mesh(arrays["vertices"], arrays["faces"]), matrix),
                   lambda prim, uv, c=corners, m=mask: in_band(interpolate_corners(c, prim, uv)[:, 0], m.limit))
            continue
        support = SUPPORT.get(getattr(mask, "interpolation", ""), 0)
        if not support or not isinstance(mask, AlphaMask):
            continue
        arrays = mesh_arrays(obj.data, [], uv_layer=uv_layer(obj.data, mask.uv_map))
        if arrays["uvs"] is None or not len(arrays["faces"]):
            continue
        mesh = Mesh(arrays["vertices"], arrays["faces"], uvs=arrays["uvs"])
        opaque = mask.opaque()
        partial = replace(mask, threshold=1e-7).opaque() & ~opaque  # opacity in (0, threshold)
        yield (Instance(mesh, matrix),
               lambda prim, uv, s=mesh, o=opaque, p=partial, k=support: in_fringe(s.interpolate_uv(prim, uv), o, k, p))
