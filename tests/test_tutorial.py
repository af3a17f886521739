"""docs/tutorial.ipynb runs from top to bottom (issue 15, must show 4), in a kernel of this Python."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]


def test_the_tutorial_notebook_runs(tmp_path, monkeypatch):
    notebook = nbformat.read(ROOT / "docs" / "tutorial.ipynb", as_version=4)
    # A kernel of this very interpreter (the venv's, with rtcore), found before any user's kernels
    spec = tmp_path / "jupyter" / "kernels" / "rtcore-tests"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "rtcore tests", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    client = NotebookClient(notebook, timeout=300, kernel_name="rtcore-tests",
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = "".join(o.get("text", "") for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs)
    assert "same pixels hit: True True" in outputs
    assert "'through_pinhole': 0" in outputs
    assert "camera (§3):" in outputs
    images = sum(1 for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs
                 if "image/png" in o.get("data", {}))
    assert images == 2
