"""rtcore's data passes against Cycles': by object, then depth and normals (no bpy).

Pixels are compared by object (the pass index), then, where both engines see
the same object, by planar depth and by the angle between the normals. A
differing pixel is either *nearer* (rtcore sees a nearer surface than Cycles
there: an analytic surface covering more than Cycles' inscribed mesh) or
*farther*; a *tie* is a differing pixel where both see an object at the same
depth (within :data:`TIE_RELATIVE_DEPTH`): a ray through an edge two objects share.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import BlendError

#: Two objects seen at relative depths closer than this in a differing pixel are
#: a tie on a shared edge, not a wrong object.
TIE_RELATIVE_DEPTH = 1e-4

#: Normals on flat faces must agree with Cycles' within this angle (degrees).
NORMAL_LIMIT_DEG = 0.1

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


def compare_passes(rt: Rendered, cy: Rendered, objects: dict[int, dict] | None = None) -> dict:
    """Compare rtcore's passes with Cycles', overall and per pass index.

    Every pixel whose object differs is a *tie* (both see an object, at relative
    depths within :data:`TIE_RELATIVE_DEPTH`), or is blamed on the object seen
    nearer: ``nearer`` when that is rtcore's object (rtcore's surface covers
    more than Cycles' there), ``farther`` when it is Cycles' (rtcore's surface
    covers less: it lets Cycles' object through, or misses it).

    Parameters
    ----------
    rt, cy : Rendered
        The passes (row 0 at the top) of rtcore and Cycles, same shape.
    objects : dict, optional
        Pass index -> facts about the object (``names``, ``kind``, ``flat``),
        copied into the per-object results.

    Returns
    -------
    dict
        ``overall`` and ``objects`` (pass index as a string -> metrics): IoU,
        pixel counts (``differing``: the object's pixels in one engine only;
        ``nearer``, ``farther``: pixels blamed on it; ``ties``), depth errors
        (absolute and relative: median, p99, max) and normal errors in degrees
        where both see the object.
    """
    if rt.index.shape != cy.index.shape:
        raise BlendError(f"rtcore rendered {rt.index.shape[::-1]} pixels, Cycles {cy.index.shape[::-1]}")
    objects = objects or {}
    a, b = rt.index, cy.index
    total = a.size
    # Kinds of pixels: same object, tie, rtcore nearer, rtcore farther
    same = (a == b) & (a > 0)
    differ = a != b
    with np.errstate(invalid="ignore"):
        rt_nearer = differ & (rt.depth < cy.depth)
        rel_gap = np.abs(rt.depth - cy.depth) / np.minimum(rt.depth, cy.depth)
    ties = differ & (a > 0) & (b > 0) & (rel_gap <= TIE_RELATIVE_DEPTH)
    nearer = rt_nearer & ~ties
    farther = differ & ~rt_nearer & ~ties

    interior = face_interior(cy)

    def metrics(mask_rt, mask_cy, same_mask):
        union = mask_rt | mask_cy
        inter = mask_rt & mask_cy
        abs_err = np.abs(rt.depth[same_mask] - cy.depth[same_mask])
        rel_err = abs_err / cy.depth[same_mask]
        angles = _angles_deg(rt.normal[same_mask], cy.normal[same_mask])
        inside = same_mask & interior
        return {
            "pixels_rtcore": int(mask_rt.sum()),
            "pixels_cycles": int(mask_cy.sum()),
            "iou": float(inter.sum() / union.sum()) if union.any() else None,
            "differing": int((mask_rt ^ mask_cy).sum()),
            # Blame: the nearer object of the two
            "nearer": int((nearer & mask_rt).sum()),
            "farther": int((farther & mask_cy).sum()),
            "ties": int((ties & (mask_rt | mask_cy)).sum()),
            "depth_abs": _stats(abs_err),
            "depth_rel": _stats(rel_err),
            "normal_deg": _stats(angles),
            "normal_deg_faces": _stats(_angles_deg(rt.normal[inside], cy.normal[inside])),
            "normal_over_limit": int((angles > NORMAL_LIMIT_DEG).sum()),
        }

    overall = metrics(a > 0, b > 0, same)
    overall.update(
        pixels=total,
        differing=int(differ.sum()),
        nearer=int(nearer.sum()),
        farther=int(farther.sum()),
        ties=int(ties.sum()),
        ties_fraction=float(ties.sum() / total),
    )
    per_object = {}
    for k in sorted((set(np.unique(a)) | set(np.unique(b))) - {0}):
        k = int(k)
        entry = dict(objects.get(k, {}))
        entry.update(metrics(a == k, b == k, same & (a == k)))
        per_object[str(k)] = entry
    return {"overall": overall, "objects": per_object}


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
