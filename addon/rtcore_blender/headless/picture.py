"""The comparison picture: rtcore | Cycles | differences, side by side in one PNG (no bpy)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from . import BlendError
from .metrics import Rendered, classify


def _palette(index: NDArray) -> NDArray:
    """(H, W, 3) float colours of pass indices (a fixed hash; black background)."""
    k = index.astype(np.uint64)
    h = (k * np.uint64(2654435761)) & np.uint64(0xFFFFFFFF)
    rgb = np.stack([(h >> np.uint64(s)) & np.uint64(0xFF) for s in (0, 8, 16)], axis=-1).astype(np.float64) / 255.0
    rgb = 0.25 + 0.75 * rgb
    return np.where((index > 0)[..., None], rgb, 0.0)


def _shaded(r: Rendered) -> NDArray:
    """Object colours shaded by the normal's facing (a headlight-like look)."""
    n = np.linalg.norm(r.normal, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        facing = np.where(n > 0, np.abs(r.normal).max(axis=-1, keepdims=True) / n, 1.0)
    return _palette(r.index) * (0.4 + 0.6 * facing)


def heat_map(rt: Rendered, cy: Rendered) -> NDArray:
    """(H, W, 3) float: red where rtcore sees a nearer object, blue where farther,
    magenta where coplanar, yellow for ties (:func:`.metrics.classify`); where both
    see the same object, the relative depth error on a log scale from black (1e-7
    or less) to white (1e-2 or more)."""
    kinds = classify(rt, cy)
    out = np.zeros(rt.index.shape + (3,))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(rt.depth - cy.depth) / np.minimum(rt.depth, cy.depth)
        level = np.clip((np.log10(np.maximum(rel, 1e-12)) + 7.0) / 5.0, 0.0, 1.0)
    out[kinds.same] = level[kinds.same][:, None] * 0.8
    out[kinds.farther] = (0.1, 0.3, 1.0)
    out[kinds.nearer] = (1.0, 0.1, 0.1)
    out[kinds.coplanar] = (1.0, 0.2, 1.0)
    out[kinds.ties] = (1.0, 0.9, 0.1)
    return out


def picture(rt: Rendered, cy: Rendered, path) -> Path:
    """Write ``rtcore | Cycles | heat map`` side by side to the PNG ``path`` (atomically)."""
    from rtcore.io.images import write_uint8

    gap = np.ones(rt.index.shape[:1] + (4, 3))
    image = np.concatenate((_shaded(rt), gap, _shaded(cy), gap, heat_map(rt, cy)), axis=1)
    pixels = np.ascontiguousarray(np.clip(image * 255.0 + 0.5, 0, 255).astype(np.uint8))
    try:
        return write_uint8(path, pixels)
    except OSError as exc:
        raise BlendError(f"{path}: cannot write the picture: {exc}") from None
