"""blend/side_by_side.py's page without renders: rows of an earlier run at the same settings are kept
whatever commit made them (the page names it), and the hand-written notes below the table survive."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def sbs(monkeypatch):
    spec = importlib.util.spec_from_file_location("side_by_side", ROOT / "blend" / "side_by_side.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "_COMMIT", "aaaaaaa")
    return module


def args(md, samples=32):
    return argparse.Namespace(mode="path", samples=samples, cycles_samples=128, width=128, md=md)


def test_rows_of_an_earlier_commit_are_kept_and_notes_survive(sbs, tmp_path):
    md = tmp_path / "side-by-side.md"
    sbs.write_page(md, args(md), {"demo": "| demo | ![demo](pictures/demo.png) | 1.0 s | 2.0 s |"})
    md.write_text(md.read_text() + f"\n{sbs.NOTES}\n\n## What differs\n\n| a | b |\n|---|---|\n")
    sbs._COMMIT = "bbbbbbb"  # a later run, from another commit
    rows = sbs.earlier_rows(md, args(md))
    assert list(rows) == ["demo"]
    rows["bp_callab"] = "| bp_callab (made from bbbbbbb) | x | 3.0 s | 4.0 s |"
    sbs.write_page(md, args(md), rows)
    text = md.read_text()
    assert "Made from commit aaaaaaa." in text  # the page's first rows' commit
    assert text.index("| demo |") < text.index("| bp_callab (made from bbbbbbb) |") < text.index(sbs.NOTES)
    assert "## What differs" in text and text.count(sbs.NOTES) == 1
    assert list(sbs.earlier_rows(md, args(md))) == ["demo", "bp_callab"]  # the notes' table is no row


def test_other_settings_start_a_new_page(sbs, tmp_path):
    md = tmp_path / "side-by-side.md"
    sbs.write_page(md, args(md), {"demo": "| demo | x | 1.0 s | 2.0 s |"})
    assert sbs.earlier_rows(md, args(md, samples=64)) == {}
