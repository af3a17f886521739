"""rtcore compare --combined end to end on a small goal scene (blend/goal_spheres.blend at a
quarter of its size): the library call and the command line, a right export passing on every
object and a wrong one (the glossy ball exported with a plain material, through compare's test
hook) failing by name (the worst of the objects: the floor and the metal ball see its light too). Path mode against Cycles at few samples, so the blurred-pixel criterion is
noise-limited here and only said so; the objects' means are what is held."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy")

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "blend" / "goal_spheres.blend"
HOOK = "RTCORE_TEST_COMPARE_WRONG"


def test_combined_as_a_library_passes_on_every_object(monkeypatch):
    from rtcore_blender.headless.combined_render import compare_combined

    monkeypatch.delenv(HOOK, raising=False)
    verdict = compare_combined(SCENE, samples=64, cycles_samples=256, percentage=38)
    for line in verdict.lines():
        print(line)
    assert [o.name for o in verdict.objects] == ["Floor", "GlossyBall", "MetalBall"]
    assert all(o.passed for o in verdict.objects), verdict.lines()
    assert all(0 < o.confidence < 0.1 for o in verdict.objects)
    assert verdict.result["resolution"] == [24, 18] and verdict.result["samples"] == 64
    times = verdict.result["times"]  # CPU seconds beside the wall's (one thread: all in the child)
    assert times["rtcore_cpu_s"] > 0
    assert not [f for f in verdict.failures() if f != "pixels"]
    json.dumps(verdict.to_json())


def test_combined_on_the_command_line_names_a_wrong_object(tmp_path):
    env = {**os.environ, HOOK: "opaque:GlossyBall"}
    done = subprocess.run([sys.executable, "-m", "rtcore", "compare", str(SCENE), "--combined", "--samples", "32",
                           "--cycles-samples", "128", "--percentage", "38", "--json", "--out", str(tmp_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 1, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert "GlossyBall" in result["verdict"]["failures"]
    # The floor and the metal ball see the wrong ball's light too: the ball itself is the worst
    errors = {o["name"]: abs(o["error"]) for o in result["verdict"]["objects"] if o["passed"] is not None}
    assert max(errors, key=errors.get) == "GlossyBall", errors
    verdict_line = next(line for line in done.stderr.splitlines() if "differs from Cycles' on" in line)
    assert "GlossyBall" in verdict_line
    assert (tmp_path / "goal_spheres_combined.png").is_file()


def test_an_odd_sample_count_is_one_line():
    done = subprocess.run([sys.executable, "-m", "rtcore", "compare", str(SCENE), "--combined", "--samples", "3"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode != 0 and "Traceback" not in done.stderr
    assert "--samples=3" in done.stderr and "even" in done.stderr
