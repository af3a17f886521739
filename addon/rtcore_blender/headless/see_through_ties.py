"""Pixels where a surface the data passes see coincides with one they see through (no bpy).

Game-engine exports wrap a mesh in a collider of the same shape with a faint material (Bevy
blueprints: a pillar and its ``Collider_material`` box of opacity 0.16, face on face). The data
passes see through the collider (its opacity is below the alpha threshold) and stop on the mesh
behind, at the same distance: which of the two coincident faces a ray meets first is each
engine's tie-break. Cycles, having met the collider, goes on past it (``tmin`` just past the hit,
:func:`rtcore.see_through.beyond`) and so past the mesh's face at that very distance too: it sees
what lies behind both (measured on the Bevy workflow's ``basic.blend``: the pillar shown on 7 % of
its pixels by Cycles, the far wall or the pillar's own back faces elsewhere); rtcore's tie-break
reports the mesh. Such a pixel is nobody's fault: compare counts it as a tie (a differing object)
and leaves it out of the depth and normal figures (the same object, its back faces).
"""

from __future__ import annotations

import numpy as np

from .metrics import TIE_RELATIVE_DEPTH, normal_outliers

#: Relative distance within which the see-through face meets the ray at rtcore's hit (the same point).
SAME_POINT = 1e-6
#: The same, at Cycles' hit (read from its float32 Depth pass).
CYCLES_POINT = 1e-5
#: Pixels looked at at most (more: none is).
MAX_CHECKS = 8192
#: See-through objects whose footprints :func:`see_through_footprints` traces at most (more: none).
MAX_OBJECTS = 64


def see_through_ties(scene, camera, rt, cy, options) -> tuple[np.ndarray, dict[int, list[str]]]:
    """The pixels where Cycles sees farther than rtcore (another object, or the same one deeper
    than :data:`.metrics.TIE_RELATIVE_DEPTH` or with another normal: its side face past the corner
    of the front one, :func:`.metrics.normal_outliers`) and a face the data passes see through (an object's
    :attr:`~rtcore.scene.SceneObject.data_faces`) meets the ray at rtcore's hit; and those where
    Cycles shows such an object itself at rtcore's depth (where its one sample stopped on the
    see-through face: its stipple over the coincident surface). And the other way round: where
    rtcore sees farther and a see-through face meets the ray at Cycles' surface (rtcore's
    tie-break met the collider first, as Cycles' does on the Bevy workflow's pillar instances).

    Returns
    -------
    ties : (H, W) bool
    partners : dict
        The pass index of the nearer surface there -> the names of the see-through objects it
        coincides with.
    """
    from rtcore import see_through

    out = np.zeros(rt.index.shape, dtype=bool)
    hidden = [k for k, o in enumerate(scene.objects) if o.data_faces != "both"]
    with np.errstate(invalid="ignore"):
        farther = (rt.index > 0) & ((cy.depth > rt.depth * (1.0 + TIE_RELATIVE_DEPTH)) | normal_outliers(rt, cy))
        # The other way round: rtcore went past both, Cycles stopped on the surface
        nearer = ~farther & (cy.index > 0) & (rt.depth > cy.depth * (1.0 + TIE_RELATIVE_DEPTH))
    ys, xs = np.nonzero(farther | nearer)
    if not hidden or len(ys) > MAX_CHECKS:
        return out, {}
    partners: dict[int, set[str]] = {}
    # Cycles' stipple of a see-through object at rtcore's depth
    names = {scene.objects[k].index: scene.objects[k].name for k in hidden}
    with np.errstate(invalid="ignore"):
        level = np.abs(rt.depth - cy.depth) <= TIE_RELATIVE_DEPTH * rt.depth
    stipple = (rt.index > 0) & (rt.index != cy.index) & np.isin(cy.index, list(names)) & level
    out |= stipple
    for index, other in set(zip(rt.index[stipple].tolist(), cy.index[stipple].tolist())):
        partners.setdefault(int(index), set()).add(names[other])
    if not len(ys):
        return out, {k: sorted(v) for k, v in partners.items()}
    rays = camera.rays(xs, ys)
    hits = see_through.data_intersect(scene, rays, options)  # as the data passes see
    mine = farther[ys, xs]
    # The nearer surface's distance: rtcore's hit, or Cycles' (planar depth is linear in t)
    at0, at1 = camera.planar_depth(rays, np.zeros(len(ys))), camera.planar_depth(rays, np.ones(len(ys)))
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(mine, np.where(hits.hit, hits.t, np.nan), (cy.depth[ys, xs] - at0) / (at1 - at0))
    near = np.where(mine, SAME_POINT, CYCLES_POINT)
    seen = np.where(mine, rt.index[ys, xs], cy.index[ys, xs])
    found = np.zeros(len(ys), dtype=bool)
    window = rays.subset(np.arange(len(ys)))
    window.tmin = np.where(np.isfinite(t), t * (1.0 - near), np.inf)
    window.tmax = np.where(np.isfinite(t), t * (1.0 + near), -np.inf)
    # Each see-through object alone, around the nearer hit (the scene's own tie-break reports rtcore's)
    for k in hidden:  # a loop over objects
        met = scene.objects[k].shape.intersect(window, options)
        met.obj = np.full(len(met.t), k)
        on = see_through.unseen(scene, window, met) & (hits.obj != k)
        found |= on
        for index in np.unique(seen[on]).tolist():
            partners.setdefault(int(index), set()).add(scene.objects[k].name)
    out[ys[found], xs[found]] = True
    return out, {k: sorted(v) for k, v in partners.items()}


def see_through_footprints(scene, camera, rt, options) -> dict[int, int]:
    """Pass index -> the pixels where an object the data passes see through wholly (``data_faces``
    ``"none"``) is in front of what rtcore's data passes show: where Cycles' one sample may stop
    on it. Cycles shows such an object as a stipple there, denser as its opacity nears the alpha
    threshold (51 % of the footprint at opacity 0.49: the Bevy workflow's rocks), never the
    whole of it; the verdict reads the share (:data:`.verdict.STIPPLE_SHARE`)."""
    hidden = [k for k, o in enumerate(scene.objects) if o.data_faces == "none"]
    if not hidden or len(hidden) > MAX_OBJECTS:
        return {}
    H, W = rt.index.shape
    ys, xs = np.mgrid[0:H, 0:W]
    ys, xs = ys.ravel(), xs.ravel()
    rays = camera.rays(xs, ys)
    shown = rt.depth[ys, xs]
    seen: dict[int, np.ndarray] = {}
    # Each wholly see-through object alone, in front of rtcore's surface
    for k in hidden:  # a loop over objects
        met = scene.objects[k].shape.intersect(rays, options)
        depth = np.where(met.hit, camera.planar_depth(rays, np.where(met.hit, met.t, 0.0)), np.inf)
        index = scene.objects[k].index
        seen[index] = seen.get(index, np.zeros(len(ys), dtype=bool)) | (met.hit & (depth < shown))
    return {index: int(mask.sum()) for index, mask in seen.items()}
