"""Where a Linear or Cubic alpha cut-out may differ from Cycles' lookup: its texel fringe.

rtcore traces an alpha cut-out as the texel squares whose opacity reaches the threshold
(:mod:`..cutout`); Cycles interpolates the texels at the hit point (Linear: the 2×2 texels around
it, Cubic: 4×4, with weights that are never negative) and tests that. Where all of those texels lie
on one side of the threshold, the interpolated value does too, and both engines agree; only where
they straddle it (the *fringe*: within a texel of an edge of the mask, in texture space) can
they differ. On the screen that fringe is the outline of the mask when a texel covers a pixel or
more, and a lone pixel inside or outside it when texels are smaller than pixels (bp_callab's logo
at 400 px wide: a one-texel gap of the logo that Cycles' lookup opens on one pixel, rtcore's
squares do not).

:func:`fringe_pixels` (bpy) traces the differing pixels of such objects against their uncut
surface and reads the texels around the hit's UV.
"""

from __future__ import annotations

import numpy as np

#: Texels around a lookup that its interpolation weighs, per side, by the Image Texture's interpolation.
SUPPORT = {"Linear": 2, "Cubic": 4, "Smart": 4}
#: Differing pixels looked at by :func:`fringe_pixels` at most (more: none is).
MAX_CHECKS = 4096


def fringe_pixels(camera, rt_index, cy_index, objects, depsgraph, threshold, options) -> np.ndarray:
    """(H, W) bool: the pixels seen as a cut-out object (``objects``: pass index -> names) by one
    engine only (``rt_index``, ``cy_index`` (H, W)) where the pixel's ray meets that object's
    uncut surface in its texel fringe (:func:`in_fringe`; ``threshold``: the view layer's)."""
    out = np.zeros(rt_index.shape, dtype=bool)
    for index, names in objects.items():
        differ = (rt_index == index) ^ (cy_index == index)
        ys, xs = np.nonzero(differ)
        if not len(ys) or len(ys) > MAX_CHECKS:
            continue
        rays = camera.rays(xs, ys)
        for surface, opaque, support in _uncut_surfaces(depsgraph, set(names), threshold):
            hits = surface.intersect(rays, options)
            rows = np.flatnonzero(hits.hit)
            uv = surface.shape.interpolate_uv(hits.prim[rows], hits.uv[rows])
            fringe = in_fringe(uv, opaque, support)
            out[ys[rows[fringe]], xs[rows[fringe]]] = True
    return out


def in_fringe(uv, opaque, support: int) -> np.ndarray:
    """(N,) bool: whether the ``support``×``support`` texels an interpolated lookup at ``uv`` (N, 2)
    weighs hold both opaque and transparent texels of ``opaque`` (H, W; row 0 at v = 0; repeated)."""
    H, W = opaque.shape
    x = np.asarray(uv[:, 0], dtype=np.float64) * W - 0.5
    y = np.asarray(uv[:, 1], dtype=np.float64) * H - 0.5
    first = 1 - support // 2
    i0, j0 = np.floor(x).astype(np.int64) + first, np.floor(y).astype(np.int64) + first
    seen_opaque = np.zeros(len(x), dtype=bool)
    seen_clear = np.zeros(len(x), dtype=bool)
    # The texels the lookup weighs
    for dj in range(support):
        for di in range(support):
            texel = opaque[(j0 + dj) % H, (i0 + di) % W]
            seen_opaque |= texel
            seen_clear |= ~texel
    return seen_opaque & seen_clear


def _uncut_surfaces(depsgraph, names: set, threshold: float):
    """``(rtcore.Instance of the uncut mesh with UVs, opaque texels, support)`` of each instance named in
    ``names`` (``parent/object`` or ``object``) whose first material is an interpolated image cut-out."""
    from rtcore import Instance, Mesh

    from ..material import Materials, first_material, uv_layer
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
        support = SUPPORT.get(getattr(mask, "interpolation", ""), 0)
        if not support or not hasattr(mask, "image"):
            continue
        arrays = mesh_arrays(obj.data, [], uv_layer=uv_layer(obj.data, mask.uv_map))
        if arrays["uvs"] is None or not len(arrays["faces"]):
            continue
        mesh = Mesh(arrays["vertices"], arrays["faces"], uvs=arrays["uvs"])
        yield Instance(mesh, np.array(inst.matrix_world, dtype=np.float64)), mask.opaque(), support
