"""The Sheen BSDF node's Velvet (Ashikhmin) lobe in path mode (rtcore.bsdf.sampling.velvet): Cycles'
``bsdf_ashikhmin_velvet_eval``, reciprocal, below 1 in albedo, and drawn by :func:`sampling.sample`
with weights whose mean is its albedo (tests/blender/test_path_cycles.py renders it against Cycles)."""

import numpy as np
import pytest

from rtcore.bsdf import closures, sampling


def _hemisphere(rng, n):
    z, phi = rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 2.0 * np.pi, n)
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def test_the_velvet_lobe_is_reciprocal_and_keeps_at_most_the_energy_it_gets():
    rng = np.random.default_rng(3)
    wi, wo = _hemisphere(rng, 20000), _hemisphere(rng, 20000)
    for sigma in (0.05, 0.3, 1.0):
        s = np.full(len(wi), sigma)
        forward, backward = sampling.velvet(s, wi, wo), sampling.velvet(s, wo, wi)
        # value = BSDF · cos(wo): BSDF(wi, wo) = BSDF(wo, wi)
        np.testing.assert_allclose(forward / wo[:, 2], backward / wi[:, 2], rtol=1e-9, atol=1e-12)
        albedo = sampling.velvet(s, np.repeat(wi[:1], len(wo), 0), wo).mean() * 2.0 * np.pi
        assert 0.0 <= albedo <= 1.0, (sigma, albedo)
    assert (sampling.velvet(np.full(3, 0.5), np.array([[0, 0, 1.0]] * 3), -_hemisphere(rng, 3)) == 0).all()


@pytest.mark.parametrize("sigma", [0.3, 1.0])
def test_sampling_the_velvet_lobe_gives_its_albedo(sigma):
    n = 200000
    found = closures.sheen(np.ones((1, 3)), np.array([sigma]), np.array([0.4]), "ASHIKHMIN")
    assert [lobe.kind for lobe in found.lobes] == ["velvet"]
    table = sampling.LobeTable.of(n, [(np.arange(n), closures.sheen(np.ones((n, 3)), np.full(n, sigma),
                                                                     np.full(n, 0.4), "ASHIKHMIN"))])
    wi = np.repeat([[np.sqrt(1 - 0.4 ** 2), 0.0, 0.4]], n, axis=0)
    u = np.random.default_rng(5).uniform(size=(n, 4))
    wo, weight, pdf, lobe = sampling.sample(table, wi, np.ones(n, bool), u)
    assert (lobe == np.arange(n)).all() and np.allclose(pdf[wo[:, 2] > 0], 0.5 / np.pi)
    quadrature = sampling.velvet(np.full(n, sigma), wi, _hemisphere(np.random.default_rng(6), n)).mean() * 2 * np.pi
    assert abs(weight[:, 0].mean() - quadrature) < 0.02 * quadrature + 0.002
