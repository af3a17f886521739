"""bench/path_realworld.py without renders: absent files are skipped with a line, the table shows each
file's verdict figures and the objects that differ, and earlier rows at the same width are kept."""

from __future__ import annotations

import json

from bench import path_realworld


def row(scene, passed=True, error=0.01):
    obj = {"index": 1, "name": "Wall", "pixels": 40, "rtcore": [0.5, 0.5, 0.5], "cycles": [0.4, 0.4, 0.4],
           "error": error, "confidence": 0.005, "passed": passed}
    return {"scene": scene, "passed": passed, "failures": [] if passed else ["Wall"], "objects": [obj],
            "within": 0.97, "within_noise": 0.99, "samples": [256, 1024], "resolution": [32, 18],
            "times": {"rtcore_s": 40.0, "cycles_at_s": 4.0}, "speed_ratio": 10.0, "worst_mean": abs(error),
            "objects_within": "1 of 1" if passed else "0 of 1", "blender": "4.5.1"}


def test_an_absent_file_is_skipped_with_a_line(tmp_path, monkeypatch):
    monkeypatch.setattr(path_realworld, "REALWORLD", tmp_path)
    lines = []
    assert path_realworld.measure_one("bp_callab", 32, lines.append) is None
    assert lines and "bp_callab: skipped" in lines[0] and "absent" in lines[0]


def test_the_table_shows_each_verdict_and_the_objects_that_differ():
    report = {"width": 32, "date": "24 Dec 2026", "load": 3.0,
              "rows": [{**row("demo"), "cpu_ratio": 8.0, "commit": "abc1234"}, row("bp_callab", passed=False, error=0.25)]}
    text = path_realworld.markdown(report)
    assert "| demo | 32×18 | 256 / 1024 | 1 of 1 | 1.00% | 97.0% | 99.0% | pass | 40 | 4.0 | 10× | 8× | abc1234 |" in text
    assert "| bp_callab | 32×18 | 256 / 1024 | 0 of 1 |" in text and "| 10× | – |" in text  # no CPU figures
    assert "| bp_callab |" in text and "fails: Wall" in text
    assert "| bp_callab | Wall | 40 | +25.00% | 0.50% | 0.500 0.500 0.500 | 0.400 0.400 0.400 |" in text
    assert "| demo | Wall |" not in text  # only objects that differ are listed


def test_earlier_rows_are_kept_in_file_order_and_by_width(tmp_path):
    json_path = tmp_path / "r.json"
    json_path.write_text(json.dumps({"width": 32, "rows": [row("demo"), row("gltf_37_lamp_Cycles")]}))
    names = [r["scene"] for r in path_realworld.merged(json_path, [{**row("bp_callab"), "width": 32}])]
    assert names == ["gltf_37_lamp_Cycles", "bp_callab", "demo"]
    rows = path_realworld.merged(json_path, [{**row("demo"), "width": 64, "within": 0.5}])
    assert [(r["scene"], r.get("width", 32)) for r in rows] == [("gltf_37_lamp_Cycles", 32), ("demo", 32), ("demo", 64)]
    rows = path_realworld.merged(json_path, [{**row("demo"), "width": 32, "within": 0.5}])  # a rerun replaces
    assert [(r["scene"], r["within"]) for r in rows] == [("gltf_37_lamp_Cycles", 0.97), ("demo", 0.5)]


def test_markers_replace_the_table_in_place(tmp_path):
    md = tmp_path / "b.md"
    md.write_text("# Benchmarks\n")
    path_realworld.write_markdown(md, "first\n")
    path_realworld.write_markdown(md, "second\n")
    text = md.read_text()
    assert text.count(path_realworld.BEGIN) == 1 and "second" in text and "first" not in text
