"""The scene file's arrays: an ``.npz`` read without ever unpickling.

Every member's ``.npy`` header is read first, straight from the zip member
(:func:`numpy.lib.format.read_magic` and ``read_array_header_1_0/2_0``), and
the file is refused before any data is loaded if a member holds Python objects
(``dtype.hasobject``: pickled data), is not an ``.npy`` array, or has more
elements than :data:`rtcore.tolerances.MAX_ARRAY_ELEMENTS`. The same number
is the budget of the whole file: every reference to a member counts its
elements (each referring shape builds its own structures from it), so six
shapes naming one large member cannot multiply the memory; a member is loaded
and checked once, and shared by the fields that name it. Arrays are then
loaded with ``np.load(..., allow_pickle=False)`` as a second lock on the door.
An array field in the JSON is either an inline list or ``{"npz": "<member>"}``.
"""

from __future__ import annotations

import hashlib
import math
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np

from .. import tolerances
from ..limits import MAX_MAGNITUDE
from .checker import Node, SceneFileError, describe, one_line

#: Read errors of a damaged zip or npy member.
READ_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, ValueError, OSError, KeyError, NotImplementedError,
               RuntimeError, struct.error, OverflowError)


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_npz(path: Path) -> None:
    """Raise :class:`~rtcore.io.atomic.ShortWriteError` unless the ``.npz`` at
    ``path`` reads back whole (every member's CRC checked)."""
    from ..io.atomic import ShortWriteError

    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
    except READ_ERRORS as exc:
        raise ShortWriteError(one_line(f"{path}: the written arrays do not read back ({exc})")) from None
    if bad is not None:
        raise ShortWriteError(f"{path}: the written arrays are damaged (member {bad!r})")


def read_header(fileobj) -> tuple[tuple[int, ...], bool, np.dtype]:
    """(shape, fortran_order, dtype) from an ``.npy`` stream, reading only its header."""
    version = np.lib.format.read_magic(fileobj)
    if version == (1, 0):
        return np.lib.format.read_array_header_1_0(fileobj)
    if version == (2, 0):
        return np.lib.format.read_array_header_2_0(fileobj)
    raise ValueError(f"unsupported .npy format version {version[0]}.{version[1]}")


class NpzArrays:
    """The arrays of a scene's ``.npz``, checked member by member before loading.

    Parameters
    ----------
    path : Path
        The ``.npz`` file.
    label : str
        Its name in messages.
    expected_sha256 : str, optional
        Refuse the file unless its bytes hash to this (the JSON records it, so a
        JSON and an ``.npz`` from different saves are never mixed).
    """

    def __init__(self, path: Path, label: str, expected_sha256: str | None = None):
        self.path = Path(path)
        self.label = label
        self.headers: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
        self.referenced = 0  # elements named so far, against the budget
        self._checked: dict[tuple[str, str], np.ndarray] = {}  # (member, kind) -> the checked array
        if not self.path.is_file():
            raise SceneFileError(f"{label}: no such file (the scene's arrays)")
        if expected_sha256 is not None and sha256(self.path) != expected_sha256:
            raise SceneFileError(f"{label}: content does not match the scene file (sha256 differs: truncated, "
                                 "damaged or from another save)")
        try:
            self._npz = np.load(self.path, allow_pickle=False)
        except READ_ERRORS as exc:
            raise SceneFileError(one_line(f"{label}: not a readable .npz archive ({exc})")) from None
        if not isinstance(self._npz, np.lib.npyio.NpzFile):
            raise SceneFileError(f"{label}: not an .npz archive")
        # Check every member's header before anything is loaded
        for info in self._npz.zip.infolist():
            member = info.filename
            if not member.endswith(".npy"):
                raise SceneFileError(f"{label}: member {member!r}: not an .npy array")
            try:
                with self._npz.zip.open(info) as f:
                    shape, _, dtype = read_header(f)
            except READ_ERRORS as exc:
                raise SceneFileError(one_line(f"{label}: member {member!r}: unreadable array header ({exc})")) from None
            key = member[: -len(".npy")]
            if dtype.hasobject:
                raise SceneFileError(f"{label}: array {key!r}: holds Python objects (dtype {dtype}); "
                                     "pickled data is refused")
            size = math.prod(shape)
            if size > tolerances.MAX_ARRAY_ELEMENTS:
                raise SceneFileError(f"{label}: array {key!r}: {size} elements in shape {shape} exceed the limit "
                                     f"of {tolerances.MAX_ARRAY_ELEMENTS}")
            self.headers[key] = (tuple(shape), dtype)

    def close(self) -> None:
        self._npz.close()
        self._checked.clear()

    def reserve(self, key: str, node: Node) -> None:
        """Count a reference to ``key`` against the file's element budget (before loading)."""
        self.referenced += math.prod(self.headers[key][0])
        if self.referenced > tolerances.MAX_ARRAY_ELEMENTS:
            node.fail(f"array {key!r}: the arrays referenced so far hold {self.referenced:,} elements, over the "
                      f"budget of {tolerances.MAX_ARRAY_ELEMENTS:,} per scene file (every reference counts)")

    def load(self, key: str, node: Node) -> np.ndarray:
        """The array ``key``, referenced by the JSON field ``node``."""
        if key not in self.headers:
            node.fail(f"array {key!r} is not in {self.label}")
        try:
            return self._npz[key]
        except READ_ERRORS as exc:
            node.fail(f"{self.label}: array {key!r}: corrupt data ({exc})")


def read_array(node: Node, arrays: NpzArrays | None, kind: str, shapes) -> np.ndarray:
    """Check and return the array of a JSON array field.

    Parameters
    ----------
    node : Node
        The field: an inline list, or ``{"npz": "<member>"}``.
    arrays : NpzArrays or None
        The scene's ``.npz`` (None when the JSON names none).
    kind : {"float", "int"}
        Floating arrays must be finite; integer arrays may be any int width.
    shapes : sequence of tuple
        Allowed shapes, ``None`` for a free dimension (``((None, 3),)``).

    Returns
    -------
    ndarray
        float64 or int64.
    """
    value = node.value
    if isinstance(value, dict):
        ref = node.fields(required=("npz",))["npz"].string()
        if arrays is None:
            node.fail(f"refers to array {ref!r} but the scene file names no .npz (field 'arrays')")
        shape, dtype = arrays.headers.get(ref, (None, None))
        if shape is None:
            node.fail(f"array {ref!r} is not in {arrays.path.name}")
        _check_dtype_shape(node, dtype, shape, kind, shapes, f"{arrays.path.name} array {ref!r}")
        arrays.reserve(ref, node)
        if (ref, kind) in arrays._checked:  # loaded and checked once, shared
            return arrays._checked[(ref, kind)]
        array = arrays.load(ref, node)
    elif isinstance(value, list):
        try:
            array = np.array(value)
        except (ValueError, TypeError):
            node.fail("expected a rectangular list of numbers")
        if array.dtype.kind not in "iuf" and array.size:
            node.fail(f"expected numbers, got a list of {'booleans' if array.dtype.kind == 'b' else array.dtype}")
        if not array.size:
            array = array.astype(np.float64 if kind == "float" else np.int64)
        _check_dtype_shape(node, array.dtype, array.shape, kind, shapes, "inline array", empty_ok=True)
    else:
        node.fail(f"expected a list or {{\"npz\": name}}, got {describe(value)}")
    if kind == "float":
        array = array.astype(np.float64, copy=False)
        if not np.isfinite(array).all():
            bad = np.argwhere(~np.isfinite(array))[0]
            node.fail(f"holds NaN or infinite values (first at {tuple(int(i) for i in bad)})")
        if array.size and np.abs(array).max() > MAX_MAGNITUDE:
            bad = np.argwhere(np.abs(array) > MAX_MAGNITUDE)[0]
            node.fail(f"holds values beyond +-{MAX_MAGNITUDE:g} (first at {tuple(int(i) for i in bad)}: "
                      f"{array[tuple(bad)]!r})")
    else:
        array = array.astype(np.int64, copy=False)
    if isinstance(value, dict):
        arrays._checked[(ref, kind)] = array
    return array


def _check_dtype_shape(node: Node, dtype, shape, kind, shapes, what, empty_ok=False) -> None:
    if kind == "float" and dtype.kind != "f" and not (empty_ok and math.prod(shape) == 0):
        if not (what == "inline array" and dtype.kind in "iu"):
            node.fail(f"{what}: expected floating-point numbers, got dtype {dtype}")
    if kind == "int" and dtype.kind not in "iu":
        node.fail(f"{what}: expected integers, got dtype {dtype}")
    for allowed in shapes:
        if len(allowed) == len(shape) and all(a is None or a == s for a, s in zip(allowed, shape)):
            return
    expected = " or ".join("(" + ", ".join("N" if a is None else str(a) for a in s) + ")" for s in shapes)
    node.fail(f"{what}: expected shape {expected}, got {tuple(shape)}")
