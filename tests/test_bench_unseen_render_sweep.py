"""bench/unseen_render_sweep.py without renders: a run's outcome from its exit status and stderr,
the summary per mode, and an absent folder skipped with a line."""

from __future__ import annotations

import json

from bench import unseen_render_sweep as sweep


def test_the_outcome_of_a_run():
    assert sweep.outcome(0, "", written=True) == "ok"
    assert sweep.outcome(0, "", written=False) == "crash"  # status 0 and no picture
    assert sweep.outcome(1, "rtcore: error: x.blend: cannot read the .blend: truncated\n", written=False) == "error"
    internal = "rtcore: error: internal error: KeyError: 'x' (run with --debug for the traceback)\n"
    assert sweep.outcome(1, internal, written=False) == "internal"
    assert sweep.outcome(1, "Traceback (most recent call last):\n  File ...\nKeyError: 'x'\n", written=False) == "crash"
    assert sweep.outcome(-11, "", written=False) == "crash"  # a signal


def test_the_summary_counts_each_mode(tmp_path, capsys):
    rows = [{"file": "a.blend", "mode": "cast", "outcome": "ok"}, {"file": "a.blend", "mode": "path", "outcome": "crash"},
            {"file": "b.blend", "mode": "cast", "outcome": "error"}, {"file": "b.blend", "mode": "path", "outcome": "ok"}]
    assert sweep.summary(rows) == [
        "cast: 2 runs, 1 ok, 1 one-line errors, 0 internal errors, 0 crashes, 0 timeouts",
        "path: 2 runs, 1 ok, 0 one-line errors, 0 internal errors, 1 crashes, 0 timeouts"]
    (tmp_path / "rows.json").write_text(json.dumps(rows))
    assert sweep.main(["--table", str(tmp_path / "rows.json")]) == 0
    assert "path: 2 runs, 1 ok" in capsys.readouterr().out
    assert sweep.main([str(tmp_path / "absent")]) == 0
    assert "skipped:" in capsys.readouterr().out
