"""Every shape kind of the package, registered: imports each shape module so that its classes register themselves.

A module added to ``rtcore/shapes/`` is found here without a line of its own; a shape class
defined elsewhere (a plug-in, a test) registers itself when it is defined
(:meth:`rtcore.shapes.base.Shape.__init_subclass__`).
"""

from __future__ import annotations

import importlib
import pkgutil

from . import base

_PACKAGE = __name__.rpartition(".")[0]
_imported: list[str] = []  # the package's modules, once imported


def kinds() -> dict[str, type[base.Shape]]:
    """:data:`rtcore.shapes.base.KINDS` with every module of :mod:`rtcore.shapes` imported: kind -> class."""
    if not _imported:
        names = [info.name for info in pkgutil.iter_modules(importlib.import_module(_PACKAGE).__path__)]
        for name in names:
            importlib.import_module(f"{_PACKAGE}.{name}")
        _imported.extend(names)
    return base.KINDS
