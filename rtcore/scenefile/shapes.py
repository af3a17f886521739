"""The scene file's shape table, read and written through the shape registry (each kind's own entry).

The table lists every shape once, children before parents; an entry is ``{"kind": ..., fields}``
and the fields are the shape class's own (:attr:`rtcore.shapes.base.Shape.FIELDS`,
:meth:`~rtcore.shapes.base.Shape.to_entry`, :meth:`~rtcore.shapes.base.Shape.from_entry`):
this module knows no kind by name. :class:`EntryReader` and :class:`EntryWriter` are what a
shape's entry code is given: arrays inline or in the ``.npz``, references to earlier shapes.
"""

from __future__ import annotations

import numpy as np

from ..limits import LimitError, check_shape_tree, shape_tree
from ..scene import Scene, walk
from ..shapes.kinds import kinds
from .arrays import NpzArrays, read_array
from .checker import Node, SceneFileError


class EntryReader:
    """What a shape's :meth:`~rtcore.shapes.base.Shape.from_entry` reads with.

    Attributes
    ----------
    version : int
        The file's format version.
    """

    def __init__(self, shapes: list, total: int, arrays: NpzArrays | None, version: int):
        self._shapes, self._total, self._arrays, self.version = shapes, total, arrays, version

    def array(self, node: Node, kind: str, shapes: tuple[tuple, ...]) -> np.ndarray:
        """The array of a field, inline or ``{"npz": name}`` (see :func:`rtcore.scenefile.arrays.read_array`):
        ``kind`` ``"float"`` or ``"int"``, ``shapes`` the allowed shapes (``None``: any length)."""
        return read_array(node, self._arrays, kind, shapes)

    def shape(self, node: Node):
        """The shape a field refers to, by its index in the table (an earlier entry)."""
        return shape_ref(node, self._shapes, self._total)


class EntryWriter:
    """What a shape's :meth:`~rtcore.shapes.base.Shape.to_entry` writes with: the table's
    indices and the ``.npz`` members (``shape{k}.{name}``) of entry ``k``."""

    def __init__(self, index: dict, k: int, arrays: dict):
        self._index, self._k, self._arrays = index, k, arrays

    def array(self, name: str, array) -> dict:
        """Store ``array`` as the ``.npz`` member ``shape{k}.{name}``; returns the field's value."""
        key = f"shape{self._k}.{name}"
        self._arrays[key] = np.asarray(array)
        return {"npz": key}

    def ref(self, shape) -> int:
        """The table index of a child shape."""
        return self._index[id(shape)]

    @staticmethod
    def vector(a) -> list:
        """A vector or matrix as a list of floats."""
        return np.asarray(a, dtype=np.float64).tolist()


def shape_ref(node: Node, shapes: list, total: int):
    """The shape a field refers to, by index into a table of ``total`` shapes of
    which ``shapes`` are built (references must point to earlier entries)."""
    k = node.integer()
    if not 0 <= k < total:
        node.fail(f"unknown shape index {k} (the table has {total} shapes)")
    if k >= len(shapes):
        node.fail(f"shape index {k} must refer to an earlier shape (no cycles)")
    return shapes[k]


def load_shapes(node: Node, arrays: NpzArrays | None, version: int) -> list:
    """The shapes of the table ``node``, in order, each checked against the limits of a shape tree."""
    registry = kinds()
    names = tuple(sorted(registry))
    shapes = []
    trees: dict[int, tuple[int, int]] = {}  # id(shape) -> (depth, nodes), for the limits
    entries = node.list()
    read = EntryReader(shapes, len(entries), arrays, version)
    for entry in entries:
        if not isinstance(entry.value, dict):
            entry.fail("expected an object with a 'kind'")
        if "kind" not in entry.value:
            entry.child("kind", None).fail("missing required field")
        kind = entry.child("kind", entry.value["kind"])
        cls = registry[kind.string(names)]
        if version < cls.SINCE:
            kind.fail(f"version {version} files have no {cls.PLURAL or repr(cls.kind) + ' shapes'} (version "
                      f"{cls.SINCE} does)")
        required, optional = cls.entry_fields(version)
        f = entry.fields(("kind",) + required, optional)
        try:
            shapes.append(cls.from_entry(f, read))
        except SceneFileError:
            raise
        except (ValueError, TypeError) as exc:  # the constructor's own check
            entry.fail(str(exc))
        try:
            check_shape_tree(*shape_tree(shapes[-1], trees))
        except LimitError as exc:
            entry.fail(str(exc))
    return shapes


def shape_table(scene: Scene) -> tuple[list, dict]:
    """Every shape reachable from the objects, children before parents, once each, and
    ``id(shape)`` -> its index."""
    table = list(walk(*(o.shape for o in scene.objects), once=True, children_first=True))
    registry = kinds()
    for shape in table:
        kind = getattr(shape, "kind", None)
        if kind not in registry:
            raise SceneFileError(f"cannot save a shape of kind {kind!r} ({type(shape).__name__}): it has no "
                                 "scene-file form")
    return table, {id(shape): k for k, shape in enumerate(table)}


def shape_entries(table: list, index: dict, arrays: dict) -> list[dict]:
    """The table's entries, their arrays into ``arrays`` (the ``.npz``)."""
    return [{"kind": shape.kind, **shape.to_entry(EntryWriter(index, k, arrays))} for k, shape in enumerate(table)]
