"""The scene file's validator: JSON values that know where they are in the file.

Every check names the file and the field path in ONE line, for example
``scene.json: objects[3].shape: unknown shape index 12``. A :class:`Node` wraps
one JSON value with its path; its methods check a type and return the plain
value, or raise :class:`SceneFileError`.

Why hand-written rather than JSON Schema: the checks that matter most here
(shape indices that must refer to earlier shapes, face indices within the
vertex count, array headers in the ``.npz``) are not expressible in a schema
anyway, jsonschema is not installed in the project's environment, and its
messages span several lines while ours must be one.
"""

from __future__ import annotations

import math
from typing import Any, Iterator

import numpy as np

from ..limits import MAX_MAGNITUDE, MIN_POSITIVE


class SceneFileError(ValueError):
    """A scene file that cannot be read; the message is one line naming the
    file and the field (``scene.json: camera.width: expected ...``)."""


def one_line(text: str) -> str:
    """``text`` with line breaks folded, for a one-line message."""
    return " ".join(str(text).split())


def describe(value: Any) -> str:
    """A short description of a JSON value for messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return repr(value if len(value) <= 40 else value[:37] + "...")
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


class Node:
    """A JSON value at ``path`` in ``file``.

    Parameters
    ----------
    value : Any
        The decoded JSON value.
    path : str
        Field path from the root (``"objects[3].shape"``; ``""`` for the root).
    file : str
        File name for messages.
    """

    __slots__ = ("value", "path", "file")

    def __init__(self, value: Any, path: str, file: str):
        self.value = value
        self.path = path
        self.file = file

    # -- errors -------------------------------------------------------------------------

    def fail(self, message: str):
        """Raise :class:`SceneFileError` for this field."""
        where = f"{self.file}: {self.path}: " if self.path else f"{self.file}: "
        raise SceneFileError(one_line(where + message))

    def child(self, key: str | int, value: Any) -> "Node":
        if isinstance(key, int):
            return Node(value, f"{self.path}[{key}]", self.file)
        return Node(value, f"{self.path}.{key}" if self.path else key, self.file)

    # -- containers -----------------------------------------------------------------------

    def fields(self, required=(), optional=()) -> dict[str, "Node"]:
        """Check an object with these keys (no others); return key -> Node."""
        if not isinstance(self.value, dict):
            self.fail(f"expected an object, got {describe(self.value)}")
        allowed = tuple(required) + tuple(optional)
        for key in self.value:
            if key not in allowed:
                self.fail(f"unknown field {key!r} (expected {', '.join(allowed) or 'none'})")
        for key in required:
            if key not in self.value:
                self.child(key, None).fail("missing required field")
        return {key: self.child(key, value) for key, value in self.value.items()}

    def items(self) -> Iterator[tuple[str, "Node"]]:
        """Entries of an object with string keys."""
        if not isinstance(self.value, dict):
            self.fail(f"expected an object, got {describe(self.value)}")
        for key, value in self.value.items():
            yield key, self.child(key, value)

    def list(self, length: int | None = None) -> list["Node"]:
        """Elements of a list (of ``length`` elements, if given)."""
        if not isinstance(self.value, list):
            self.fail(f"expected a list, got {describe(self.value)}")
        if length is not None and len(self.value) != length:
            self.fail(f"expected {length} elements, got {len(self.value)}")
        return [self.child(k, v) for k, v in enumerate(self.value)]

    # -- scalars --------------------------------------------------------------------------

    def number(self, *, positive: bool = False, nonnegative: bool = False, below: float | None = None) -> float:
        """A finite number (JSON true/false are not numbers) within the scene
        file's range (:data:`rtcore.limits.MAX_MAGNITUDE`); ``positive``: at least
        :data:`rtcore.limits.MIN_POSITIVE`; ``below``: less than that bound."""
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(f"expected a number, got {describe(v)}")
        try:
            v = float(v)
        except OverflowError:  # an integer beyond any float
            self.fail(f"expected a number from -{MAX_MAGNITUDE:g} to {MAX_MAGNITUDE:g}, got {describe(self.value)}")
        if not math.isfinite(v):
            self.fail(f"expected a finite number, got {v!r}")
        if abs(v) > MAX_MAGNITUDE:
            self.fail(f"expected a number from -{MAX_MAGNITUDE:g} to {MAX_MAGNITUDE:g}, got {v!r}")
        if positive and not v >= MIN_POSITIVE:
            self.fail(f"expected a positive number (at least {MIN_POSITIVE:g}), got {v!r}")
        if nonnegative and not v >= 0:
            self.fail(f"expected a non-negative number, got {v!r}")
        if below is not None and not v < below:
            self.fail(f"expected a number below {below:g}, got {v!r}")
        return v

    def integer(self, *, minimum: int | None = None, maximum: int | None = None) -> int:
        """A whole number (``3`` or ``3.0``) within ``[minimum, maximum]``."""
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (isinstance(v, float) and not v.is_integer()):
            self.fail(f"expected an integer, got {describe(v)}")
        if isinstance(v, int) and v.bit_length() > 63:
            self.fail(f"expected an integer of at most 63 bits, got {describe(v)}")
        v = int(v)
        if minimum is not None and v < minimum:
            self.fail(f"expected an integer >= {minimum}, got {v}")
        if maximum is not None and v > maximum:
            self.fail(f"expected an integer <= {maximum}, got {v}")
        return v

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            self.fail(f"expected true or false, got {describe(self.value)}")
        return self.value

    def string(self, choices=None) -> str:
        if not isinstance(self.value, str):
            self.fail(f"expected a string, got {describe(self.value)}")
        if choices is not None and self.value not in choices:
            self.fail(f"{self.value!r} is not one of {', '.join(choices)}")
        return self.value

    def optional(self) -> bool:
        """Whether the value is JSON null."""
        return self.value is None

    # -- small fixed-size arrays (kept in JSON) ---------------------------------------------

    def vector(self, n: int) -> np.ndarray:
        """(n,) float64 of finite numbers."""
        return np.array([e.number() for e in self.list(n)], dtype=np.float64)

    def matrix(self, rows: int, cols: int) -> np.ndarray:
        """(rows, cols) float64 of finite numbers (NaN or inf are refused)."""
        return np.array([row.vector(cols) for row in self.list(rows)], dtype=np.float64).reshape(rows, cols)
