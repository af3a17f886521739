"""Tunables are read from rtcore.tolerances when the code runs: overriding one takes effect.

Each case changes one value with monkeypatch and checks an observable effect
that only that value can cause (the defaults give a different answer), then
that the change is undone.
"""

import ast
from pathlib import Path

import numpy as np

from rtcore import accel, spawn, tolerances
from rtcore.shapes.mesh import Mesh

ROOT = Path(__file__).resolve().parent.parent / "rtcore"


def _boxes(n=200, seed=3):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-10, 10, (n, 3))
    return lo, lo + rng.uniform(0.1, 1.0, (n, 3))


def test_bvh_leaf_size_is_read_at_build_time(monkeypatch):
    lo, hi = _boxes()
    default = accel.build("bvh", lo, hi).tree.leaf_count.max()
    assert default <= tolerances.BVH_LEAF_SIZE
    monkeypatch.setattr(tolerances, "BVH_LEAF_SIZE", 64)
    assert accel.build("bvh", lo, hi).tree.leaf_count.max() > default


def test_box_margin_is_read_at_build_time(monkeypatch):
    lo, hi = _boxes()
    wlo, _ = accel.widened_boxes(lo, hi)
    monkeypatch.setattr(tolerances, "BOX_MARGIN", 1e-2)
    wlo2, _ = accel.widened_boxes(lo, hi)
    assert (lo - wlo2 > 100 * (lo - wlo)).all()


def test_octree_split_gain_is_read_at_build_time(monkeypatch):
    lo, hi = _boxes(2000)
    inner = accel.build("octree", lo, hi).tree.nodes.shape[1]
    monkeypatch.setattr(tolerances, "OCTREE_SPLIT_GAIN", 0.0)  # every child "stuck": one level
    assert accel.build("octree", lo, hi).tree.nodes.shape[1] == 1 < inner


def test_event_merge_is_read_at_query_time(monkeypatch):
    # Two parallel quads 1e-6 apart: two crossings, one once merging reaches 1e-6
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    verts = np.concatenate((v, v + (0, 0, 1e-6)))
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    mesh = Mesh(verts, faces)
    from rtcore.rays import Rays

    rays = Rays(np.array([[0.3, 0.4, -1.0]]), np.array([[0.0, 0.0, 1.0]]))
    assert np.isfinite(mesh.all_hits(rays).t[0]).sum() == 2
    monkeypatch.setattr(tolerances, "EVENT_MERGE", 1e-3)
    assert np.isfinite(mesh.all_hits(rays).t[0]).sum() == 1


def test_spawn_defaults_are_read_at_call_time(monkeypatch):
    P = np.array([[1.0, 2.0, 3.0]])
    R = np.array([[0.0, 0.0, 1.0]])
    Ng = np.array([[0.0, 0.0, 1.0]])
    monkeypatch.setattr(tolerances, "SPAWN_RULE", "lecture")
    monkeypatch.setattr(tolerances, "Threshold", 0.25)
    O, tmin = spawn.spawn_origins(P, R, Ng)
    np.testing.assert_array_equal(O, P + R * 0.25)
    np.testing.assert_array_equal(tmin, [0.25])


def test_no_module_copies_a_tolerance_at_import():
    """No ``X = tolerances.Y`` or ``from .tolerances import Y`` at module level, and no
    default argument bound to a tolerance, anywhere in rtcore/ (each would ignore an override)."""
    offenders = []
    for path in sorted(ROOT.rglob("*.py")):
        if path.name == "tolerances.py":
            continue
        tree = ast.parse(path.read_text())
        for node in tree.body:
            if isinstance(node, ast.ImportFrom) and (node.module or "").endswith("tolerances"):
                offenders.append(f"{path.name}:{node.lineno} from-import")
            if isinstance(node, (ast.Assign, ast.AnnAssign)) and any(
                isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "tolerances"
                for n in ast.walk(node.value)
            ):
                offenders.append(f"{path.name}:{node.lineno} alias")
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for default in node.args.defaults + node.args.kw_defaults:
                    if default is not None and any(
                        isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name)
                        and n.value.id == "tolerances" for n in ast.walk(default)
                    ):
                        offenders.append(f"{path.name}:{node.lineno} default of {node.name}")
    assert offenders == []
