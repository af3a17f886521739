"""Checks of constructor arguments: numbers, positive numbers, vectors and small fixed-shape arrays.

Every shape, the instance and the camera check their parameters here, so that a
bad value always gives the same one-line :class:`ValueError`, naming the field
by its ``label`` (``"Sphere radius"``, ``"camera Loc"``):

* ``<label>: expected a number, got 'x'``
* ``<label>: expected a finite number, got nan``
* ``<label>: expected a positive finite number, got -1``
* ``<label>: expected positive finite values, got [1, 0, 1]``
* ``<label>: expected 3 numbers, got shape (2,)``
* ``<label>: holds NaN or infinite values``

(The scene file checks its fields before any constructor runs, with messages
naming the file: :mod:`rtcore.scenefile.checker`.)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def number(value, label: str, *, positive: bool = False) -> float:
    """``value`` as a finite float (a coordinate, a radius, a slope).

    Parameters
    ----------
    value : number
    label : str
        The field's name in the message (``"Plane d"``, ``"Sphere radius"``).
    positive : bool
        It must also be > 0.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        Not a number, NaN or infinite, or (``positive``) zero or negative.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{label}: expected a number, got {value!r}") from None
    if positive and not (np.isfinite(v) and v > 0):
        raise ValueError(f"{label}: expected a positive finite number, got {value!r}")
    if not np.isfinite(v):
        raise ValueError(f"{label}: expected a finite number, got {value!r}")
    return v


def finite_array(value, label: str, shape: tuple[int, ...], what: str) -> NDArray:
    """``value`` as a finite float64 array of exactly ``shape`` (a copy).

    Parameters
    ----------
    value : array_like
    label : str
        The field's name in the message (``"instance matrix"``).
    shape : tuple of int
        The one shape accepted, e.g. ``(4, 4)``.
    what : str
        How the message names that shape (``"a 4x4 matrix"``).

    Returns
    -------
    ndarray of ``shape``, float64

    Raises
    ------
    ValueError
        Not numbers, another shape, or NaN or infinite values.
    """
    try:
        v = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{label}: expected {what}, got {value!r}") from None
    if v.shape != tuple(shape):
        raise ValueError(f"{label}: expected {what}, got shape {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"{label}: holds NaN or infinite values")
    return v


def vector(value, label: str, size: int = 3, *, positive: bool = False) -> NDArray:
    """``value`` as a finite ``(size,)`` float64 vector (a copy).

    Parameters
    ----------
    value : array_like
    label : str
        The field's name in the message (``"Sphere center"``).
    size : int
    positive : bool
        Every component must also be > 0 (per-axis radii).

    Returns
    -------
    (size,) float64

    Raises
    ------
    ValueError
        As :func:`finite_array` (``<label>: expected 3 numbers, got shape (2,)``), or
        ``<label>: expected positive finite values, got [1, 0, 1]``.
    """
    v = finite_array(value, label, (size,), f"{size} numbers")
    if positive and not (v > 0).all():
        raise ValueError(f"{label}: expected positive finite values, got {value!r}")
    return v
