"""Issue 22, must show 2: every numeric field of the scene format x the hostile values.

Each case (tests/field_sweep.py) renders a small scene with one number replaced
(NaN, +-inf, +-1e308, 0, -1, 5e-324, 2^70, 1e-300) through ``rtcore render
--mode trace`` in this process, with every warning an error. Each must end in
exit 0 (rendered), 1 (one line naming the field) or 2 (usage), never an
internal error, never a warning, within :data:`SECONDS` and :data:`MEMORY`.

The default run takes one component of every field with two of the values
(every value is used); ``RTCORE_FULL_SWEEP=1`` runs the whole cross product too (thousands of
cases, about an hour on two cores: docs/robustness.md has its figures; it stays out of ``make test``).
"""

from __future__ import annotations

import os

import pytest

from . import field_sweep

#: Bound on one case: generous (a 3x slower, busy machine); the measured maximum is in docs/robustness.md.
SECONDS = 120
#: Peak memory of one case (tracemalloc, NumPy's arrays included).
MEMORY = 256 * 2**20

ALL = field_sweep.cases()


def sample(cases):
    """Two values for the first component of each field (``camera.Loc`` once, not per component),
    the values rotating so that every hostile value is used."""
    fields = {}
    for name, path, _ in cases:
        field = (name,) + tuple(p for p in path if not isinstance(p, int))
        fields.setdefault(field, (name, path))
    values = field_sweep.HOSTILE
    out = []
    for k, (name, path) in enumerate(fields.values()):
        out += [(name, path, values[k % len(values)]), (name, path, values[(k + 5) % len(values)])]
    return out


SAMPLE = sample(ALL)


def check(case, tmp_path) -> None:
    result = field_sweep.run_case(case, tmp_path)
    status, err = result["status"], result["stderr"]
    assert status in (0, 1, 2), (status, err)
    assert "internal error" not in err and "Warning" not in err and "Traceback" not in err, err
    if status == 0:
        assert err == "" and result["stdout"] == "", err
    else:
        assert err.count("\n") == 1 and err.startswith("rtcore: error: "), err
    assert result["seconds"] < SECONDS, result["seconds"]
    assert result["peak"] < MEMORY, result["peak"]


@pytest.mark.parametrize("case", SAMPLE, ids=field_sweep.case_id)
def test_field_sweep_sample(case, tmp_path):
    check(case, tmp_path)


FULL = os.environ.get("RTCORE_FULL_SWEEP") == "1"
#: The rest of the cross product, listed only when it runs (else one skipped test, not thousands:
#: 4,474 skipped cases cost about 20 s of a two-worker run to collect, hand out and report)
REST = [c for c in ALL if c not in SAMPLE] if FULL else [pytest.param(None, id="RTCORE_FULL_SWEEP-unset")]


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="the full cross product: RTCORE_FULL_SWEEP=1")
@pytest.mark.parametrize("case", REST, ids=field_sweep.case_id)
def test_field_sweep_full(case, tmp_path):
    check(case, tmp_path)


def test_the_sweep_covers_every_field_and_value():
    assert len(ALL) == len({field_sweep.case_id(c) for c in ALL})
    paths = {".".join(str(p) for p in path) for _, path, _ in ALL}
    for field in ("camera.Dir.0", "camera.fov_deg", "camera.lens", "shapes.2.radius", "objects.0.index",
                  "lights.2.matrix.0.0", "materials.m.ior", "world.strength", "render.threshold"):
        assert field in paths, field
    assert all(any(v is h for *_, v in SAMPLE) for h in field_sweep.HOSTILE)
