"""Write the module table of docs/architecture.md from each module's first docstring line.

    .venv/bin/python docs/make_map.py          # rewrite the table in place
    .venv/bin/python docs/make_map.py --check  # exit 1 if the table is out of date

``tests/test_layout.py`` runs the check: every module of ``rtcore`` and of the add-on is in the
map, with the job its docstring states.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.layout import MAP_BEGIN, MAP_END, Layout, map_section, module_map  # noqa: E402

MAP = ROOT / "docs" / "architecture.md"
ROOTS = {"rtcore": ROOT / "rtcore", "rtcore_blender": ROOT / "addon" / "rtcore_blender"}


def main(argv: list[str]) -> int:
    text = MAP.read_text(encoding="utf-8")
    table = module_map(Layout.read(ROOTS))
    if "--check" in argv:
        if map_section(text) != table:
            print(f"{MAP}: the module table is out of date: run docs/make_map.py", file=sys.stderr)
            return 1
        return 0
    head, rest = text.split(MAP_BEGIN, 1)
    tail = rest.split(MAP_END, 1)[1]
    MAP.write_text(f"{head}{MAP_BEGIN}\n{table}{MAP_END}{tail}", encoding="utf-8")
    print(f"wrote {MAP}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
