"""rtcore.sampling_pattern: Cycles' Sobol-Burley pattern against its slow twin, its nets, its uniformity.

What a stratified pattern must give, and how each is checked:
- the same numbers as the obvious construction (direction numbers from the primitive
  polynomials, one sample at a time in Python integers): per sample, exactly;
- a pixel's ``2^m`` samples are a net: in dimensions 0 and 1 every elementary box of area
  ``2^-m`` holds exactly one sample (a (0, m, 2)-net), in all four every box of volume ``2^(3-m)``
  exactly 8 (a (3, m, 4)-net, the Sobol sequence's first four dimensions' t = 3);
- still each sample, over pixels, is uniform in the unit hypercube (what keeps the renders
  unbiased), and different dimension sets are uncorrelated.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtcore import sampling_pattern as sp


def _cells(u: np.ndarray, bits) -> np.ndarray:
    """(n,) the elementary box of each point of ``u`` (n, d), ``bits[k]`` bits along axis ``k``."""
    cells = np.zeros(len(u), np.int64)
    for k, b in enumerate(bits):
        cells = cells * 2**b + np.floor(u[:, k] * 2**b).astype(np.int64)
    return cells


def test_the_direction_table_is_the_sobol_sequences_from_their_polynomials():
    for d in range(sp.DIMENSIONS):
        built = [int(format(v, "032b")[::-1], 2) for v in sp.direction_numbers(d)]
        assert built == [int(v) for v in sp.SOBOL_DIRECTIONS[d]], d


@settings(max_examples=60, deadline=None)
@given(sample=st.integers(0, 4095), dimension_set=st.integers(0, 2**20), seed=st.integers(0, 2**32 - 1),
       samples=st.integers(1, 4096))
def test_the_fast_pattern_is_its_slow_twin_per_sample(sample, dimension_set, seed, samples):
    fast = sp.sobol_burley(np.array([sample]), dimension_set, np.array([seed], np.uint32), samples)[0]
    assert tuple(fast) == sp.sobol_burley_slow(sample, dimension_set, seed, samples)


def test_many_samples_at_once_are_the_twin_s_one_by_one():
    rng = np.random.default_rng(4)
    sample, seed = rng.integers(0, 1000, 300), rng.integers(0, 2**32, 300).astype(np.uint32)
    fast = sp.sobol_burley(sample, 77, seed, 1000)
    slow = [sp.sobol_burley_slow(int(s), 77, int(z), 1000) for s, z in zip(sample, seed)]
    np.testing.assert_array_equal(fast, np.array(slow))


@pytest.mark.parametrize("m", [4, 7, 10])
def test_a_pixels_samples_are_a_net_in_every_dimension_set(m):
    n = 2**m
    for dimension_set, seed in ((0, 1), (3, 99), ((5 << sp.BOUNCE_SHIFT) | 2, 2**31 + 7)):
        u = sp.sobol_burley(np.arange(n), dimension_set, np.full(n, seed, np.uint32), n)
        for a in range(m + 1):  # dimensions 0 and 1: one sample in every box 2^-a by 2^-(m-a)
            assert len(np.unique(_cells(u[:, :2], (a, m - a)))) == n, (dimension_set, a)
        for k in range(4):  # each dimension alone: one sample in each of 2^m intervals
            assert len(np.unique(np.floor(u[:, k] * n))) == n
        if m >= 3:  # all four: eight in every box of volume 2^(3 - m)
            for bits in itertools.product(range(m - 2), repeat=4):
                if sum(bits) == m - 3:
                    assert np.bincount(_cells(u, bits), minlength=2 ** (m - 3)).min() == 8, bits


def test_independent_numbers_are_not_a_net():
    """The property above can fail: 256 independent points leave boxes of 1/256 empty."""
    u = np.random.default_rng(0).random((256, 2))
    assert len(np.unique(_cells(u, (4, 4)))) < 256


def test_fewer_samples_than_a_power_of_two_are_a_part_of_its_net():
    """A render of 100 samples shuffles within the first 128 points: its samples are distinct
    points of that net (no sample repeats another)."""
    u = sp.sobol_burley(np.arange(100), 1, np.full(100, 5, np.uint32), 100)
    assert len(np.unique(_cells(u[:, :2], (3, 4)))) == 100


def test_each_sample_is_uniform_over_pixels_and_sets_are_uncorrelated():
    pattern = sp.Pattern(16, seed=2)
    x, y = np.meshgrid(np.arange(160), np.arange(125))
    seeds = pattern.pixel_seeds(x.ravel(), y.ravel())  # 20,000 pixels
    n = len(seeds)
    for sample in (0, 5, 15):
        u = pattern.bounce(seeds, np.full(n, sample), depth=1).random((n, 4))
        # Every coordinate uniform: ten bins within five standard errors of n / 10
        counts = np.array([np.bincount(np.floor(u[:, k] * 10).astype(int), minlength=10) for k in range(4)])
        assert np.all(np.abs(counts - n / 10) < 5 * np.sqrt(n * 0.09)), counts
        # No correlation between coordinates of one sample
        assert np.all(np.abs(np.corrcoef(u.T) - np.eye(4)) < 0.04)
    # Two draws of one bounce (two sets) over a pixel's samples: uncorrelated
    sample = np.repeat(np.arange(16), 500)
    draws = pattern.bounce(np.tile(seeds[:500], 16), sample, depth=2)
    a, b = draws.random((len(sample), 2)), draws.random(len(sample))
    assert abs(np.corrcoef(a[:, 0], b)[0, 1]) < 0.05 and abs(np.corrcoef(a[:, 1], b)[0, 1]) < 0.05


def test_pixels_and_seeds_get_their_own_patterns():
    seeds = sp.Pattern(64, seed=0).pixel_seeds(np.array([0, 1, 0, 200]), np.array([0, 0, 1, 300]))
    assert len(set(seeds.tolist())) == 4
    other = sp.Pattern(64, seed=1).pixel_seeds(np.array([0]), np.array([0]))
    assert other[0] != seeds[0]


def test_draws_hand_out_sets_in_order_and_check_their_size():
    pattern = sp.Pattern(8)
    seeds, sample = pattern.pixel_seeds(np.arange(4), np.zeros(4)), np.arange(4)
    draws = pattern.bounce(seeds, sample, depth=0)
    first, second, wide = draws.random((4, 2)), draws.random(4), draws.random((4, 6))
    start = 1 << sp.BOUNCE_SHIFT
    np.testing.assert_array_equal(first, sp.sobol_burley(sample, start, seeds, 8, dims=2))
    np.testing.assert_array_equal(second, sp.sobol_burley(sample, start + 1, seeds, 8, dims=1)[:, 0])
    np.testing.assert_array_equal(wide[:, 4:], sp.sobol_burley(sample, start + 3, seeds, 8, dims=2))
    with pytest.raises(ValueError, match="3 numbers asked of a bounce of 4 paths"):
        draws.random((3, 2))


def test_neighbouring_pixels_errors_are_uncorrelated():
    """Each pixel's error integrating a disc over 16 samples is independent of its neighbours'
    (a 5x5 blur of the picture assumes it): correlation within 0.035 (4 standard errors over
    16,384 pixels) to the next pixel along x and y and the one after. Seeding the scramble by
    the pixel hash alone gave -0.077 between rows."""
    pattern = sp.Pattern(16, seed=1)
    x, y = np.meshgrid(np.arange(128), np.arange(128))
    seeds = pattern.pixel_seeds(x.ravel(), y.ravel())
    for dimension_set in (sp.FILTER_SET, 1 << sp.BOUNCE_SHIFT, (2 << sp.BOUNCE_SHIFT) | 1):
        u = np.stack([sp.sobol_burley(np.full(len(seeds), s), dimension_set, seeds, 16) for s in range(16)])
        error = (((u[..., 0] - 0.5) ** 2 + (u[..., 1] - 0.5) ** 2 < 0.16).mean(axis=0) - np.pi * 0.16).reshape(128, 128)
        for a, b in ((error[:, :-1], error[:, 1:]), (error[:-1], error[1:]), (error[:, :-2], error[:, 2:])):
            assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 0.035, dimension_set
