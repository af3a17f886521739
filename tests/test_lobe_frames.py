"""Lobes with their own normals (rtcore.bsdf.sampling: Cycles' ``sc->N``) and Cycles' bump shadowing term
(``bump_shadowing``) against their twins: a lobe of normal ``n`` evaluated and sampled in a hit's frame is
the same lobe in a frame whose z is ``n``; the term against a one-direction transcription of
``kernel/closure/bsdf.h``'s ``bump_shadowing_term`` (evaluation)."""

import math

import numpy as np

from rtcore.bsdf import sampling


def term_twin(Ns, wo, diffuse, is_eval=True):
    """One lobe's term: the normal is the frame's z, ``Ns`` the smoothed normal, ``wo`` the direction;
    ``is_eval``: evaluated (light sampling), else the sampled lobe's own."""
    if Ns == (0.0, 0.0, 1.0):
        return 1.0
    cos_nsi = sum(a * b for a, b in zip(Ns, wo))
    cos_nsn, cos_ni = Ns[2], wo[2]
    if cos_nsi * cos_nsn * cos_ni < 0.0 and (is_eval or diffuse):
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


def table(kinds, smooth=None, normal=None, model=0):
    L = len(kinds)
    zeros3, ones3 = np.zeros((L, 3)), np.ones((L, 3))
    return sampling.LobeTable(L, np.arange(L), np.array(kinds), np.full(L, model, np.int64), np.full((L, 3), 0.7),
                              np.full((L, 3), 0.04), zeros3, ones3, ones3, np.full(L, 0.3), np.full(L, 1.5),
                              np.ones(L), np.ones(L), smooth=smooth, normal=normal)


def unit(rng, k, up=False):
    v = rng.normal(size=(k, 3))
    if up:
        v[:, 2] = np.abs(v[:, 2]) + 0.2
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_a_lobe_of_its_own_normal_is_the_lobe_in_that_normal_s_frame():
    rng = np.random.default_rng(11)
    k = 300
    kinds = rng.choice([sampling.KINDS.index(name) for name in ("diffuse", "translucent", "reflection", "velvet")], k)
    n = unit(rng, k, up=True)
    wi, wo = unit(rng, k, up=True), unit(rng, k)
    own, plain = table(kinds, normal=n, model=2), table(kinds, model=2)
    v, p = sampling.lobe_values(own, wi, wo)
    v_twin, p_twin = sampling.lobe_values(plain, sampling.to_lobe(wi, n), sampling.to_lobe(wo, n))
    np.testing.assert_allclose(v, v_twin, atol=1e-12)
    np.testing.assert_allclose(p, p_twin, atol=1e-12)
    u = rng.random((k, 4))
    found = sampling.sample(own, wi, np.ones(k, bool), u)
    twin = sampling.sample(plain, sampling.to_lobe(wi, n), np.ones(k, bool), u)
    np.testing.assert_allclose(sampling.to_lobe(found[0], n), twin[0], atol=1e-9)
    np.testing.assert_allclose(found[1], twin[1], atol=1e-9)
    t1, t2 = sampling.lobe_basis(n)
    frames = np.stack([t1, t2, n], axis=1)
    np.testing.assert_allclose(frames @ frames.transpose(0, 2, 1), np.broadcast_to(np.eye(3), (k, 3, 3)), atol=1e-12)
    assert (np.linalg.det(frames) > 0).all()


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
    drawn = sampling.bump_shadowing(table(kinds, Ns), wo, np.ones(L, bool))
    slow = [term_twin(tuple(n), tuple(w), k in sampling.DIFFUSE_KINDS, False) for n, w, k in zip(Ns, wo, kinds)]
    np.testing.assert_allclose(drawn, slow, atol=1e-12)
    assert (drawn > found).any()
