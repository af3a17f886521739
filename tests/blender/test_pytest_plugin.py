"""The pytest plugin as a pipeline uses it: examples/pytest/ (no conftest, no configuration),
copied out of the repository and run by ``python -m pytest`` in a subprocess. Its stage
passes; the deliberately wrong one (a procedural cut-out rtcore traces opaque) fails,
naming the object; the pictures land in --rtcore-compare-dir, one folder per test,
and in the junit report."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.blender

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "pytest"
SHOW_FAILURE = "RTCORE_EXAMPLE_SHOW_FAILURE"


def run_example(tmp_path: Path, *args, show_failure: bool = False) -> subprocess.CompletedProcess:
    """pytest on a copy of examples/pytest in ``tmp_path`` (nothing of this repository's test set-up)."""
    folder = tmp_path / "pipeline"
    if not folder.exists():
        shutil.copytree(EXAMPLE, folder / "tests", ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if not k.startswith("RTCORE_TEST_") and k != SHOW_FAILURE}
    if show_failure:
        env[SHOW_FAILURE] = "1"
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests", "--basetemp",
           str(tmp_path / "base"), *map(str, args)]
    return subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True, timeout=600)


def test_the_example_passes_on_a_good_scene(tmp_path):
    pictures = tmp_path / "pictures"
    done = run_example(tmp_path, "--rtcore-compare-dir", pictures, "--junitxml", tmp_path / "report.xml")
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert re.search(r"\b2 passed, 1 skipped\b", done.stdout), done.stdout[-2000:]
    drawn = sorted(p.parent.name for p in pictures.glob("*/stage_compare.png"))
    assert len(drawn) == 2 and all("test_the_stage" in name for name in drawn), drawn
    properties = [p.get("value") for p in ET.parse(tmp_path / "report.xml").iter("property")
                  if p.get("name") == "rtcore_compare_picture"]
    assert len(properties) == 2 and all(Path(v).is_file() for v in properties)


def test_the_example_fails_naming_the_object_on_a_wrong_scene(tmp_path):
    done = run_example(tmp_path, "-k", "procedural", show_failure=True)
    assert done.returncode == 1, done.stdout[-3000:] + done.stderr[-2000:]
    out = done.stdout
    assert "1 failed" in out and "rtcore does not match Cycles" in out
    assert re.search(r"FAIL Stencil \(index \d+\), exact", out), out[-3000:]
    assert "Crate" not in out and "Ball" not in out  # they match: not named
    picture = re.search(r"picture \(rtcore \| Cycles \| differences\): (\S+\.png)", out)
    assert picture and Path(picture.group(1)).is_file() and Path(picture.group(1)).is_relative_to(tmp_path / "base")
