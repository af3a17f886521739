"""The public face of rtcore.accel: build/available/Accelerator, and nobody else reads its insides."""

import argparse
import ast
from pathlib import Path

import numpy as np
import pytest

from rtcore import accel, options
from rtcore.rays import Rays

REPO = Path(__file__).resolve().parent.parent
PRIVATE = {"_BUILDERS", "_slab", "_tree", "_memory", "_Output", "QueryOutput"}


def _boxes(n=300, seed=5):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-3, 3, (n, 3))
    return lo, lo + rng.uniform(0.05, 0.5, (n, 3))


def test_every_available_structure_is_an_accelerator_under_its_name():
    assert set(accel.available()) == {"none", "bounds", "grid", "octree", "bvh"}
    lo, hi = _boxes()
    for name in accel.available():
        structure = accel.build(name, lo, hi)
        assert isinstance(structure, accel.Accelerator)
        assert structure.name == name and structure.count == len(lo)


def test_build_passes_parameters_and_names_the_choices_on_a_bad_name():
    lo, hi = _boxes()
    small = accel.build("bvh", lo, hi, leaf_size=2).tree.leaf_count.max()
    big = accel.build("bvh", lo, hi, leaf_size=100).tree.leaf_count.max()
    assert small <= 2 < big
    with pytest.raises(ValueError, match="available are none, bounds, grid, octree, bvh"):
        accel.build("kd", lo, hi)


def test_boxes_met_is_the_candidates_test():
    lo, hi = _boxes(12)
    rng = np.random.default_rng(2)
    rays = Rays(rng.normal(size=(4000, 3)) * 4, rng.normal(size=(4000, 3)))
    wlo, whi = accel.widened_boxes(lo, hi)
    met = accel.boxes_met(rays, wlo, whi)  # (B, N)
    box, ray = np.nonzero(met)
    order = np.lexsort((box, ray))
    want_ray, want_item = accel.build("bvh", lo, hi).candidates(rays)
    np.testing.assert_array_equal(ray[order], want_ray)
    np.testing.assert_array_equal(box[order], want_item)
    assert 0 < len(want_ray) < met.size


def _imports(path: Path):
    """(module, names) of every import in a file, relative ones resolved to dotted names."""
    package = ".".join(path.relative_to(REPO).with_suffix("").parts[:-1])
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[: len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            yield module, tuple(a.name for a in node.names)


def test_no_module_of_accel_imports_the_package_itself():
    """The accel/__init__ -> bvh -> _tree -> accel cycle stays gone."""
    for path in sorted((REPO / "rtcore" / "accel").glob("*.py")):
        if path.name != "__init__.py":
            for module, _ in _imports(path):
                assert module != "rtcore.accel", f"{path.name} imports rtcore.accel"


def test_nothing_outside_accel_reads_its_private_names():
    offenders = []
    for folder in ("rtcore", "addon", "bench", "tests"):
        for path in sorted((REPO / folder).rglob("*.py")):
            if "accel" in path.relative_to(REPO).parts[:2] or path.name == Path(__file__).name:
                continue
            for module, names in _imports(path):
                if module.startswith("rtcore.accel.") and module.split(".")[2] in PRIVATE:
                    offenders.append(f"{path.name}: {module}")
                if module == "rtcore.accel" and PRIVATE & set(names):
                    offenders.append(f"{path.name}: {names}")
            for node in ast.walk(ast.parse(path.read_text())):  # accel._X in code (not in text)
                if (isinstance(node, ast.Attribute) and node.attr in PRIVATE
                        and isinstance(node.value, ast.Name) and node.value.id in ("accel", "accel_module")):
                    offenders.append(f"{path.name}:{node.lineno}: accel.{node.attr}")
    assert offenders == []


# (here, not in test_options.py: it swaps the registry, a private name of accel's)
def test_a_structure_registered_later_is_offered_and_an_unknown_one_named(monkeypatch):
    registry = dict(accel._BUILDERS)
    monkeypatch.setattr(accel, "_BUILDERS", registry)
    accel.register("kdtree", accel.BVH)
    parser = argparse.ArgumentParser()
    options.add_options(parser, "accel")
    assert options.trace_options(options.merge(parser.parse_args(["--accel", "kdtree"]))).accel == "kdtree"
    with pytest.raises(ValueError, match="accel='nope': available are none, bounds, grid, octree, bvh, kdtree"):
        options.trace_options({"accel": "nope"})
