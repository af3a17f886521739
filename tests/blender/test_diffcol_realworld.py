"""DiffCol on the real files of ../shared/realworld against Cycles (issue 20's goal: >= 95% of
same-object pixels within 0.01 on every file with Principled materials). Each file is measured
by bench/diffcol_realworld.py in its own process; skipped when the files are absent (never
committed). The extra set (../shared/realworld-extra) stays out of the default run: its figures
are in docs/bsdf.md."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
REALWORLD = Path(os.environ.get("RTCORE_REALWORLD", ROOT.parent / "shared" / "realworld"))
FILES = sorted(REALWORLD.glob("*.blend")) if REALWORLD.is_dir() else []
#: Files still below the goal, with the diagnosis (docs/bsdf.md): none since bp_callab's cut-out cards
#: keep their UVs (0.890 -> 0.996)
KNOWN: dict[str, str] = {}


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_diffcol_matches_cycles_on_the_real_file(path):
    if path.name in KNOWN:
        pytest.xfail(KNOWN[path.name])
    done = subprocess.run([sys.executable, "-m", "bench.diffcol_realworld", "--one", str(path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=900)
    line = next((s for s in done.stdout.splitlines() if s.startswith("RESULT ")), None)
    assert line, done.stderr[-2000:]
    row = json.loads(line[7:])
    print(row)
    if row["within_0.01"] is None:
        pytest.skip(f"{path.name}: no pixel where both see the same object")
    assert row["within_0.01"] >= 0.95, row
