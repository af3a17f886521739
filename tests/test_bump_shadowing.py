"""Cycles' bump shadowing term (rtcore.bsdf.sampling.bump_shadowing) against its one-direction twin,
written from ``kernel/closure/bsdf.h`` (``bump_shadowing_term``, evaluation) line by line."""

import math

import numpy as np

from rtcore.bsdf import sampling


def term_twin(Ns, wo, diffuse):
    """One lobe's term: the normal is the frame's z, ``Ns`` the smoothed normal, ``wo`` the direction."""
    if Ns == (0.0, 0.0, 1.0):
        return 1.0
    cos_nsi = sum(a * b for a, b in zip(Ns, wo))
    cos_nsn, cos_ni = Ns[2], wo[2]
    if cos_nsi * cos_nsn * cos_ni < 0.0:
        return 0.0
    if not diffuse:
        return 1.0
    cos_i, cos_d = abs(cos_nsi), abs(cos_nsn)
    if cos_d >= 1.0 or cos_i >= 1.0:
        return 1.0
    if cos_i < 1e-6:
        return 0.0
    alpha2 = min(max(0.125 * (1.0 / cos_d ** 2 - 1.0), 0.0), 1.0)
    lam = 0.5 * (math.sqrt(1.0 + alpha2 * max(1.0 / cos_i ** 2 - 1.0, 0.0)) - 1.0)
    return 1.0 / (1.0 + lam)


def table(kinds, smooth):
    L = len(kinds)
    zeros3 = np.zeros((L, 3))
    return sampling.LobeTable(L, np.arange(L), np.array(kinds), np.zeros(L, np.int64), np.ones((L, 3)), zeros3,
                              zeros3, zeros3, zeros3, np.full(L, 0.3), np.full(L, 1.5), np.ones(L), np.ones(L),
                              smooth=smooth)


def test_bump_shadowing_matches_its_twin():
    rng = np.random.default_rng(3)
    L = 400
    Ns = rng.normal(size=(L, 3))
    Ns[:, 2] = np.abs(Ns[:, 2]) + 0.3
    Ns /= np.linalg.norm(Ns, axis=1, keepdims=True)
    Ns[:20] = (0.0, 0.0, 1.0)  # (no Normal Map: the term is 1)
    wo = rng.normal(size=(L, 3))
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    kinds = rng.integers(0, len(sampling.KINDS), L)
    found = sampling.bump_shadowing(table(kinds, Ns), wo)
    slow = [term_twin(tuple(n), tuple(w), k in sampling.DIFFUSE_KINDS) for n, w, k in zip(Ns, wo, kinds)]
    np.testing.assert_allclose(found, slow, atol=1e-12)
    assert (found == 0).any() and ((found > 0) & (found < 1)).any()
    assert (sampling.bump_shadowing(table(kinds, None), wo) == 1).all()
