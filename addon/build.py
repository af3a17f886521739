"""Build the installable extension zip: ``python addon/build.py`` -> ``dist/rtcore_blender-<version>.zip``.

The zip holds ``addon/rtcore_blender/`` at its root (``blender_manifest.toml``
first) and the core package ``rtcore/`` vendored unchanged as the subpackage
``rtcore_blender/rtcore/`` (the add-on imports it relatively, see
``rtcore_blender/core.py``). rtcore must therefore import itself only
relatively: the build refuses an absolute ``import rtcore`` inside it.
Nothing is written into the source tree; the zip is reproducible (fixed
timestamps, sorted entries).
"""

from __future__ import annotations

import argparse
import re
import sys
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "addon" / "rtcore_blender"
CORE = ROOT / "rtcore"
SKIP_DIRS = {"__pycache__", ".pytest_cache", ".mypy_cache"}
SKIP_SUFFIXES = {".pyc", ".pyo", ".so", ".orig", ".rej"}
#: Module-level absolute self-imports (run on import, so they would break the
#: vendored copy); imports inside functions run only when those are called.
ABSOLUTE_IMPORT = re.compile(r"^(from\s+rtcore[\s.]|import\s+rtcore\b)", re.MULTILINE)
FIXED_TIME = (2024, 1, 1, 0, 0, 0)


def _files(root: Path, skip_top=()):
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root)
        if not path.is_file() or SKIP_DIRS & set(rel.parts) or path.suffix in SKIP_SUFFIXES:
            continue
        if rel.parts[0] in skip_top:
            continue
        yield path, rel


def manifest_version() -> str:
    with open(PACKAGE / "blender_manifest.toml", "rb") as f:
        return tomllib.load(f)["version"]


def check_core() -> None:
    """Refuse to vendor an rtcore that imports itself absolutely (it would not be found in Blender)."""
    bad = []
    for path, rel in _files(CORE):
        if path.suffix == ".py":
            text = path.read_text(encoding="utf-8")
            for match in ABSOLUTE_IMPORT.finditer(text):
                bad.append(f"rtcore/{rel}:{text[: match.start()].count(chr(10)) + 1}")
    if bad:
        raise SystemExit("build: rtcore must import itself relatively to be vendored; absolute imports at " + ", ".join(bad))


def build(out_dir: Path) -> Path:
    check_core()
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"rtcore_blender-{manifest_version()}.zip"
    entries = [(p, rel.as_posix()) for p, rel in _files(PACKAGE, skip_top=("rtcore",))]
    entries += [(p, "rtcore/" + rel.as_posix()) for p, rel in _files(CORE)]
    entries.sort(key=lambda e: (e[1] != "blender_manifest.toml", e[1]))
    tmp = target.with_suffix(".zip.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path, name in entries:
            info = zipfile.ZipInfo(name, date_time=FIXED_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())
    tmp.replace(target)
    return target


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "dist", help="output folder (default: dist/)")
    args = parser.parse_args(argv)
    target = build(args.out)
    print(target)
    return 0


if __name__ == "__main__":
    sys.exit(main())
