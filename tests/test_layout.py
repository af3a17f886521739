"""The layout rules of docs/architecture.md, checked on the source (ast only, nothing imported)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from tests.layout import MAX_CLASS_LINES, MAX_FUNCTION_LINES, Layout, check_tree, map_section, module_map, unmapped_modules

ROOT = Path(__file__).resolve().parents[1]
ROOTS = {"rtcore": ROOT / "rtcore", "rtcore_blender": ROOT / "addon" / "rtcore_blender"}


def test_the_code_follows_the_layout_rules():
    problems = check_tree(ROOTS)
    assert not problems, "layout violations:\n" + "\n".join(problems)


def test_every_module_is_in_the_architecture_map():
    """docs/architecture.md's module table is generated from each module's first docstring line
    (docs/make_map.py): every module has one, is in the map, and the table is up to date."""
    layout = Layout.read(ROOTS)
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    problems = unmapped_modules(layout, text)
    assert not problems, "\n".join(problems)
    assert map_section(text) == module_map(layout), "the module table is out of date: run docs/make_map.py"


def test_the_map_check_finds_a_missing_module(tmp_path):
    layout = Layout.read(_tree(tmp_path, {**CLEAN, "core/new.py": '"""A new module."""\n'}))
    problems = unmapped_modules(layout, module_map(layout).replace("`core.new`", "`core.old`"))
    assert any("core.new is not in the architecture map" in p for p in problems), problems
    assert any("core.a has no docstring" in p for p in problems), problems


# -- the checker itself, on small trees that break one rule each -----------------------------


def _tree(tmp_path: Path, files: dict[str, str]) -> dict[str, Path]:
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return {"core": tmp_path / "core", "plug": tmp_path / "plug"}


CLEAN = {
    "plug/material/__init__.py": "def graph(material):\n    return material.node_tree.nodes[0].inputs[0].is_linked\n",
    "core/__init__.py": "from .a import f\n",
    "core/a.py": "from .sub import helper\ndef f():\n    return helper\n",
    "core/sub/__init__.py": "from ._impl import _helper_in_same_package_is_fine\nhelper = _helper_in_same_package_is_fine\n",
    "core/sub/_impl.py": "def _helper_in_same_package_is_fine():\n    '''Names rtcore_blender in prose only.'''\n",
    "plug/__init__.py": "import core\nfrom core.a import f\nfrom . import vendored_at_build_time\n",
}


def test_a_clean_tree_has_no_violation(tmp_path):
    assert check_tree(_tree(tmp_path, CLEAN), core="core") == []


@pytest.mark.parametrize("files, expected", [
    ({"core/b.py": "def g():\n    from .c import h\n", "core/c.py": "from .b import g\n"},
     "import cycle: core.b <-> core.c"),
    ({"core/sub/x.py": "from .. import a\n", "core/a.py": "from .sub import x\n"},
     "import cycle: core.a <-> core.sub.x"),
    ({"core/b.py": "import plug\n"}, "core.b imports plug"),
    ({"core/b.py": "from . import VALUE\n", "core/c.py": "from .b import x\n", "core/__init__.py": "from . import c\nVALUE = 1\n"},
     "import cycle: core <-> core.b <-> core.c"),
    ({"core/b.py": "import importlib\nm = importlib.import_module('plug.cli')\n"},
     "names the add-on in the string"),
    ({"core/b.py": "import sys\nsys.path.append('x')\n"}, "core.b touches sys.path"),
    ({"core/b.py": "from .sub._impl import f\n"}, "imports the private module core.sub._impl"),
    ({"core/b.py": "from .sub import _impl\n"}, "imports the private module core.sub._impl"),
    ({"core/b.py": "from .sub import _helper_in_same_package_is_fine\n"}, "imports the private name"),
    ({"core/b.py": "from . import sub\nx = sub._helper_in_same_package_is_fine\n"}, "reads the private core.sub"),
    ({"core/b.py": "def long():\n" + "    x = 1\n" * MAX_FUNCTION_LINES}, "core.b.long has 101 lines"),
    ({"core/b.py": "class Big:\n" + "    x = 1\n" * MAX_CLASS_LINES}, "class core.b.Big has 251 lines"),
    ({"core/b.py": "def f(p):\n    p.add_argument('--x')\n", "core/c.py": "def g(p):\n    p.add_argument('-x', '--x')\n"},
     "option --x is declared 2 times"),
    ({"plug/export.py": "def colour(material):\n    return material.node_tree.nodes\n"},
     "plug.export reads a node tree (.node_tree): only plug.material does"),
])
def test_each_rule_catches_its_violation(tmp_path, files, expected):
    problems = check_tree(_tree(tmp_path, {**CLEAN, **files}), core="core")
    assert any(expected in p for p in problems), problems
