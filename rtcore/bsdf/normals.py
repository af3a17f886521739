"""Cycles' average closure normal at hits: its Normal pass where BSDFs have their own normals.

Cycles' Normal pass is ``surface_shader_average_normal``: every BSDF closure's normal times the
mean of its weight, summed and normalised (the shading normal where there is no closure). A BSDF
node's diffuse closures carry its normal (its Normal input, :mod:`rtcore.normal_map`), its
specular ones the valid reflection normal of it (:func:`rtcore.normal_map.valid_reflection`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import materials, normal_map
from ..rays import dot, normalize
from .graph import closures

#: The closures that shade with the BSDF's own normal (the others, reflection and glass lobes, with
#: its :func:`rtcore.normal_map.valid_reflection`)
_OWN_NORMAL_LOBES = ("diffuse", "translucent", "sheen")


def average_normal(graph, ctx, directions: NDArray) -> NDArray:
    """(n, 3) Cycles' average closure normal (its Normal pass, ``surface_shader_average_normal``) at
    ``ctx.n`` hits seen along ``directions``: every BSDF's closures, the diffuse ones at its normal
    and the specular ones at its valid reflection normal, weighted by their weights' means (Mix
    Shader factors included); the shading normal where there is no closure."""
    Ns = ctx.geometry("Normal")
    total = _closure_normal_sum(graph, ctx, np.ones(ctx.n), np.clip(-dot(Ns, directions), 1e-6, 1.0))
    found = normalize(total)
    return np.where((np.abs(found) > 0).any(axis=1)[:, None], found, Ns)


def _closure_normal_sum(shader, ctx, share: NDArray, mu: NDArray) -> NDArray:
    """(n, 3) the sum of the closures' normals of ``shader`` times their weights and ``share`` (n,)."""
    if isinstance(shader, materials.Mix):
        f = np.clip(materials.value(shader.factor, ctx, 1)[:, 0], 0.0, 1.0)
        return _closure_normal_sum(shader.a, ctx, share * (1 - f), mu) + _closure_normal_sum(shader.b, ctx, share * f, mu)
    if isinstance(shader, materials.Add):
        return _closure_normal_sum(shader.a, ctx, share, mu) + _closure_normal_sum(shader.b, ctx, share, mu)
    if not isinstance(shader, materials.NORMAL_SHADERS):
        return np.zeros((ctx.n, 3))
    Ns = ctx.geometry("Normal")
    N = normal_map.bsdf_normal(None if shader.normal is None else materials.value(shader.normal, ctx, 3), Ns)
    valid = normal_map.valid_reflection(ctx.true_normal, ctx.incoming, N)
    lobes = closures(shader, ctx, mu, ctx.backfacing).lobes
    own = sum((np.abs(lobe.weight.mean(axis=1)) for lobe in lobes if lobe.kind in _OWN_NORMAL_LOBES), np.zeros(ctx.n))
    other = sum((np.abs(lobe.weight.mean(axis=1)) for lobe in lobes if lobe.kind not in _OWN_NORMAL_LOBES),
                np.zeros(ctx.n))
    return share[:, None] * (own[:, None] * N + other[:, None] * valid)
