"""The BVH build's tree invariants (rtcore/accel/bvh.py, _bvh_steps.py, _bvh_top.py).

Every item in exactly one leaf, leaves of at most ``leaf_size`` items, every node
reached once from the root, child boxes inside their parent's box, and every
stored float32 box conservative: it holds, in exact arithmetic, the widened
float64 boxes of the items below it (what the traversal's float32 test needs).
On random, clustered and degenerate inputs, with the sampled binning and the
sampled top levels forced on small inputs (``sample``, ``BVH_TOP_RATE``).
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import tolerances
from rtcore.accel import bvh
from rtcore.accel import margin, widen

try:
    from hypothesis import given, settings, strategies as st
except ImportError:  # pragma: no cover
    given = None


def tree_boxes(tree):
    """Per child reference (parent column, side): its id and float32 box (3,), (3,)."""
    nodes = tree.nodes
    ids = nodes[12:14].view(np.int32)  # (2, n_inner)
    lo = np.stack([nodes[4 * a : 4 * a + 2] for a in range(3)])  # (3, 2, n)
    hi = np.stack([nodes[4 * a + 2 : 4 * a + 4] for a in range(3)])
    return ids, lo, hi


def check_tree(lo, hi, leaf_size, **params):
    """Build and check every invariant; returns the tree."""
    tree = bvh.build_tree(lo, hi, leaf_size, params.pop("bins", 16), **params)
    P = len(lo)
    items = tree.leaf_items
    # Every item in exactly one leaf; leaves small, sorted within, contiguous
    assert np.array_equal(np.sort(items), np.arange(P))
    assert tree.leaf_count.sum() == P
    assert np.array_equal(tree.leaf_start, np.cumsum(tree.leaf_count) - tree.leaf_count)
    assert (tree.leaf_count >= 1).all() and (tree.leaf_count <= max(1, leaf_size)).all()
    seg = np.repeat(np.arange(len(tree.leaf_count)), tree.leaf_count)
    assert (np.diff(items)[np.diff(seg) == 0] > 0).all()
    if tree.root == -1:
        assert len(tree.leaf_count) == 1 and P <= leaf_size
        return tree
    ids, clo, chi = tree_boxes(tree)
    n_inner = ids.shape[1]
    flat = ids.ravel()
    # Every inner node but the root, and every leaf, referenced exactly once
    inner_refs = np.sort(flat[flat >= 0])
    assert np.array_equal(inner_refs, np.arange(1, n_inner))
    leaf_refs = np.sort(-1 - flat[flat < 0])
    assert np.array_equal(leaf_refs, np.arange(len(tree.leaf_count)))
    # Children's ids are beyond their parent's (level by level): the tree has no cycle
    parent = np.repeat(np.arange(n_inner)[None], 2, axis=0)
    assert (ids[ids >= 0] > parent[ids >= 0]).all()
    # Child boxes inside their parent's box (as the parent stores it)
    side, col = np.nonzero(ids >= 0)
    child = ids[side, col]
    box_lo, box_hi = clo[:, side, col], chi[:, side, col]  # (3, n_inner - 1) stored box of child
    for s in range(2):
        assert (clo[:, s, child] >= box_lo).all() and (chi[:, s, child] <= box_hi).all()
    # Leaf boxes conservative: hold the items' widened float64 boxes, exactly
    wlo, whi = widen(lo, hi, margin(lo, hi))
    side, col = np.nonzero(ids < 0)
    by_leaf = np.argsort(-1 - ids[side, col])  # references in leaf order
    leaf_lo = clo[:, side, col][:, by_leaf].astype(np.float64)  # (3, n_leaves)
    leaf_hi = chi[:, side, col][:, by_leaf].astype(np.float64)
    item_leaf = np.repeat(np.arange(len(tree.leaf_count)), tree.leaf_count)
    assert (leaf_lo[:, item_leaf].T <= wlo[items] - tree.center).all()
    assert (leaf_hi[:, item_leaf].T >= whi[items] - tree.center).all()
    return tree


def random_boxes(rng, P, spread=1.0, size=0.01):
    c = rng.normal(size=(P, 3)) * spread
    s = rng.random((P, 3)) * size
    return c - s, c + s


@pytest.mark.parametrize("P", [1, 8, 9, 100, 5000])
@pytest.mark.parametrize("leaf_size", [1, 4, 8])
def test_random_boxes(P, leaf_size):
    lo, hi = random_boxes(np.random.default_rng(P * 10 + leaf_size), P)
    check_tree(lo, hi, leaf_size)


@pytest.mark.parametrize("sample", [32, 64, 200])
def test_sampled_binning_keeps_the_invariants(sample):
    rng = np.random.default_rng(sample)
    lo, hi = random_boxes(rng, 20000)
    check_tree(lo, hi, 8, sample=sample)


def test_sampled_top_levels_keep_the_invariants(monkeypatch):
    """Small BVH_SAMPLE so that the top levels are built on a sample of 3,000 items."""
    monkeypatch.setattr(tolerances, "BVH_SAMPLE", 64)
    rng = np.random.default_rng(7)
    # Clustered: a dense blob, a sparse cloud, a thin sheet
    lo1, hi1 = random_boxes(rng, 12000, spread=0.01, size=0.0001)
    lo2, hi2 = random_boxes(rng, 8000, spread=3.0, size=0.1)
    lo3, hi3 = random_boxes(rng, 4000, spread=1.0, size=0.001)
    lo3[:, 2] = hi3[:, 2] = 0.5
    lo, hi = np.concatenate((lo1, lo2, lo3)), np.concatenate((hi1, hi2, hi3))
    tree = check_tree(lo, hi, 8)
    assert tree.depth > 8


def test_top_levels_are_used_and_match_the_quality():
    """At 100k random boxes the sampled top levels run; the tree is about as good as
    the one built without them (SAH cost within 5%)."""
    rng = np.random.default_rng(3)
    lo, hi = random_boxes(rng, 100_000, size=0.02)
    with_top = check_tree(lo, hi, 8)
    assert getattr(with_top, "top_levels", 0) > 0
    without = check_tree(lo, hi, 8, top=False)
    assert sah_cost(with_top) <= 1.05 * sah_cost(without)


def sah_cost(tree) -> float:
    """Sum over inner nodes' children of area x (1 for an inner child, items for a leaf)."""
    ids, lo, hi = tree_boxes(tree)
    d = np.maximum(hi.astype(np.float64) - lo, 0)
    area = 2 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0])
    weight = np.where(ids >= 0, 1.0, tree.leaf_count[np.where(ids < 0, -1 - ids, 0)])
    return float((area * weight).sum())


@pytest.mark.parametrize("case", ["same box", "same centre", "a line", "a plane", "zero size", "two points"])
def test_degenerate_inputs(case):
    rng = np.random.default_rng(11)
    P = 3000
    if case == "same box":
        lo, hi = np.zeros((P, 3)), np.ones((P, 3))
    elif case == "same centre":
        s = rng.random((P, 1)) + 0.1
        lo, hi = -s * np.ones(3), s * np.ones(3)
    elif case == "a line":
        c = np.zeros((P, 3))
        c[:, 0] = rng.random(P)
        lo, hi = c - 1e-3, c + 1e-3
    elif case == "a plane":
        lo, hi = random_boxes(rng, P)
        lo[:, 1] = hi[:, 1] = 2.0
    elif case == "zero size":
        lo = rng.normal(size=(P, 3))
        hi = lo.copy()
    else:
        lo = np.where(rng.random((P, 1)) < 0.5, 0.0, 1.0) * np.ones(3)
        hi = lo.copy()
    check_tree(lo, hi, 8, sample=64)
    check_tree(lo, hi, 2)


def test_unbounded_and_far_items():
    rng = np.random.default_rng(5)
    lo, hi = random_boxes(rng, 4000)
    lo[:3] = -np.inf
    hi[3:5, 0] = np.inf
    check_tree(lo, hi, 8, sample=64)
    far_lo, far_hi = random_boxes(rng, 4000, spread=1e-3, size=1e-6)
    check_tree(far_lo + 1e7, far_hi + 1e7, 8, sample=64)


def test_the_same_tree_every_build():
    lo, hi = random_boxes(np.random.default_rng(9), 30000)
    a, b = bvh.build_tree(lo, hi, 8, 16), bvh.build_tree(lo, hi, 8, 16)
    assert np.array_equal(a.nodes.view(np.int32), b.nodes.view(np.int32))
    assert np.array_equal(a.leaf_items, b.leaf_items)


if given is not None:

    @settings(max_examples=40, deadline=None, derandomize=True)
    @given(st.integers(1, 400), st.integers(1, 9), st.integers(0, 3), st.integers(0, 2**31 - 1))
    def test_hypothesis_invariants(P, leaf_size, kind, seed):
        rng = np.random.default_rng(seed)
        if kind == 0:
            lo, hi = random_boxes(rng, P)
        elif kind == 1:  # few distinct positions
            lo = rng.integers(0, 3, size=(P, 3)).astype(float)
            hi = lo + rng.integers(0, 2, size=(P, 3))
        elif kind == 2:  # wild scales
            lo, hi = random_boxes(rng, P, spread=10.0 ** rng.integers(-6, 6), size=1e-3)
        else:
            lo, hi = random_boxes(rng, P, size=2.0)
        check_tree(lo, hi, leaf_size, sample=16)
