"""bench/unseen_compare.py without renders: an absent folder is skipped with a line (the probe
sets are never in the repository), a compare result becomes a row with its worst IoU and depth,
and the table goes between a page's marker lines."""

from __future__ import annotations

import json

import pytest

from bench import unseen_compare


def result(passed=True):
    objects = [{"index": 1, "names": ["Cube"], "kind": "exact", "judged": True, "iou": 0.99, "judged_iou": 1.0,
                "depth_rel_p99": 2e-7, "stochastic": ""},
               {"index": 2, "names": ["Card"], "kind": "exact", "judged": True, "iou": 0.8,
                "judged_iou": 0.9 if passed else 0.5, "depth_rel_p99": 3e-7, "stochastic": "",
                "problems": [] if passed else ["judged IoU 0.5 below 0.98"]},
               {"index": 3, "names": ["Dot"], "kind": "exact", "judged": False, "iou": 0.1, "judged_iou": 0.1,
                "depth_rel_p99": None, "stochastic": ""},
               {"index": 4, "names": ["Ball"], "kind": "analytic", "judged": True, "iou": 0.99, "judged_iou": 0.99,
                "depth_rel_p99": 5e-3, "stochastic": ""}]
    return {"verdict": {"passed": passed, "objects": objects, "failures": [] if passed else ["Card (index 2)"]},
            "times": {"rtcore_export_s": 0.5, "rtcore_render_s": 0.25, "cycles_s": 1.0},
            "camera": "rtcore framing camera", "resolution": [160, 90], "triangles": 12, "blender": "4.5.18",
            "report": ["rtcore export: 2 mesh; 1 skipped", "Lamp: skipped: no surface"]}


def test_an_absent_folder_is_skipped_with_a_line(tmp_path, capsys):
    out = tmp_path / "rows.json"
    assert unseen_compare.main([str(tmp_path / "absent"), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "skipped:" in text and "absent" in text and "no .blend files compared" in text
    assert not out.exists()


def test_a_result_is_a_row_and_rows_are_a_table(tmp_path):
    row = unseen_compare.row_of(result(passed=False))
    assert row["status"] == "fail" and row["failures"] == ["Card (index 2)"] and row["framed"]
    assert row["worst_iou"] == 0.8 and row["worst_object"] == "Card" and row["worst_judged_iou"] == 0.5
    assert row["depth_rel_p99"] == 3e-7 and row["export_s"] == 0.5
    assert row["problems"] == {"Card": ["judged IoU 0.5 below 0.98"]}  # why it failed, per object
    rows = [{**unseen_compare.row_of(result()), "file": "a.blend"}, {**row, "file": "b.blend"},
            {"file": "c.blend", "status": "error", "error": "c.blend: cannot read the .blend | truncated"}]
    sources = tmp_path / "SOURCES.tsv"
    sources.write_text("a.blend\towner/repo\ttests/a.blend\n")
    table = unseen_compare.markdown(rows, unseen_compare.sources(sources))
    assert table.startswith("1 of 3 files pass (1 fail, 1 errors).")
    assert "| a | owner/repo: tests/a.blend | pass | 0.8000 (Card) | 0.9000 |" in table
    assert "failed: Card (index 2)" in table and "truncated" in table and "\\|" in table
    doc = tmp_path / "page.md"
    doc.write_text(f"# Page\n\nbefore\n{unseen_compare.BEGIN}\nold table\n{unseen_compare.END}\nafter\n")
    (tmp_path / "rows.json").write_text(json.dumps(rows))
    assert unseen_compare.main(["--table", str(tmp_path / "rows.json"), "--doc", str(doc),
                                "--sources", str(sources)]) == 0
    text = doc.read_text()
    assert "old table" not in text and table in text and text.endswith(f"{unseen_compare.END}\nafter\n")
    doc.write_text("# no markers\n")
    with pytest.raises(SystemExit, match="no lines"):
        unseen_compare.put_in_doc(doc, table)


def test_a_named_table_goes_between_its_own_markers(tmp_path):
    """Two probe sets' tables on one page: --doc-table NAME writes only between NAME's lines."""
    begin, end = unseen_compare.markers("second")
    assert (begin, end) != (unseen_compare.BEGIN, unseen_compare.END) and "second" in begin
    doc = tmp_path / "page.md"
    doc.write_text(f"{unseen_compare.BEGIN}\nfirst\n{unseen_compare.END}\n{begin}\nold\n{end}\n")
    rows = [{**unseen_compare.row_of(result()), "file": "a.blend"}]
    (tmp_path / "rows.json").write_text(json.dumps(rows))
    assert unseen_compare.main(["--table", str(tmp_path / "rows.json"), "--doc", str(doc),
                                "--doc-table", "second"]) == 0
    text = doc.read_text()
    assert "\nfirst\n" in text and "\nold\n" not in text and "1 of 1 files pass" in text.split(begin)[1]
    with pytest.raises(SystemExit, match="no lines"):
        unseen_compare.put_in_doc(doc, "t", "third")
