"""The lecture's named quadrics (§9) as constructors of :class:`~rtcore.shapes.quadric.Quadric`: from a matrix, ellipsoid, cylinder, cone, paraboloid, hyperboloid.

Each function takes the class first (they are its class methods) and returns ``cls(A, ..., J, clip=clip)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..validate import number, vector

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def from_matrix(cls, Q, clip=None) -> "Quadric":
    """The quadric of a symmetric ``(4, 4)`` matrix ``Q``."""
    Q = np.asarray(Q, dtype=np.float64)
    if Q.shape != (4, 4):
        raise ValueError(f"Quadric matrix: expected shape (4, 4), got {Q.shape}")
    if not np.isfinite(Q).all():
        raise ValueError("Quadric matrix: holds NaN or infinite values")
    if np.abs(Q - Q.T).max() > 1e-12 * np.abs(Q).max():
        raise ValueError("Quadric matrix: must be symmetric")
    Q = 0.5 * (Q + Q.T)
    return cls(Q[0, 0], Q[0, 1], Q[0, 2], Q[0, 3], Q[1, 1], Q[1, 2], Q[1, 3], Q[2, 2], Q[2, 3], Q[3, 3], clip=clip)


def centred(cls, M: NDArray, beta: NDArray, gamma: float, center: NDArray, clip) -> "Quadric":
    """``F(p) = qᵀMq + 2βᵀq + γ`` with ``q = p - center``, expanded to ``A..J``."""
    b = beta - M @ center
    J = center @ M @ center - 2 * beta @ center + gamma
    return cls(M[0, 0], M[0, 1], M[0, 2], b[0], M[1, 1], M[1, 2], b[1], M[2, 2], b[2], J, clip=clip)


def ellipsoid(cls, center=(0.0, 0.0, 0.0), radii=(1.0, 1.0, 1.0), clip=None) -> "Quadric":
    """``Σ ((x - cx) / rx)² - 1 < 0``: the axis-aligned ellipsoid with semi-axes ``radii``."""
    center = vector(center, "Quadric.ellipsoid center")
    radii = vector(radii, "Quadric.ellipsoid radii", positive=True)
    return centred(cls, np.diag(1.0 / radii**2), np.zeros(3), -1.0, center, clip)


def cylinder(cls, radius=1.0, center=(0.0, 0.0, 0.0), axis="z", clip=None) -> "Quadric":
    """Infinite circular cylinder of ``radius`` around the line through
    ``center`` along ``axis`` ("x", "y", "z" or a vector): ``r⊥² - radius² < 0``."""
    name = "Quadric.cylinder"
    radius = number(radius, f"{name} radius", positive=True)
    a = unit_axis(axis, name)
    M = np.eye(3) - np.outer(a, a)
    return centred(cls, M, np.zeros(3), -radius * radius, vector(center, f"{name} center"), clip)


def cone(cls, slope=1.0, apex=(0.0, 0.0, 0.0), axis="z", half_angle=None, clip=None) -> "Quadric":
    """Infinite double cone ``r⊥² - slope²·h² < 0`` (``h`` along ``axis`` from
    ``apex``, ``r⊥`` the distance to the axis); ``half_angle`` in radians
    gives ``slope = tan(half_angle)`` instead."""
    name = "Quadric.cone"
    if half_angle is not None:
        half_angle = float(half_angle)
        if not 0 < half_angle < np.pi / 2:
            raise ValueError(f"{name} half_angle: expected radians in (0, π/2), got {half_angle!r}")
        slope = np.tan(half_angle)
    k = number(slope, f"{name} slope", positive=True)
    a = unit_axis(axis, name)
    M = np.eye(3) - (1.0 + k * k) * np.outer(a, a)
    return centred(cls, M, np.zeros(3), 0.0, vector(apex, f"{name} apex"), clip)


def paraboloid(cls, curvature=1.0, apex=(0.0, 0.0, 0.0), axis="z", clip=None) -> "Quadric":
    """Paraboloid of revolution ``h = curvature·r⊥²`` opening along ``axis``
    from ``apex``; the solid is inside the bowl, ``curvature·r⊥² - h < 0``."""
    name = "Quadric.paraboloid"
    k = number(curvature, f"{name} curvature", positive=True)
    a = unit_axis(axis, name)
    M = k * (np.eye(3) - np.outer(a, a))
    return centred(cls, M, -0.5 * a, 0.0, vector(apex, f"{name} apex"), clip)


def hyperboloid(cls, radius=1.0, slope=1.0, center=(0.0, 0.0, 0.0), axis="z", sheets=1, clip=None) -> "Quadric":
    """Hyperboloid of revolution about ``axis`` through ``center``.

    ``sheets=1``: ``r⊥² - slope²·h² - radius² < 0``, the inside of the
    hourglass whose waist has ``radius``. ``sheets=2``:
    ``radius² + r⊥² - slope²·h² < 0``, the inside of two bowls with vertices
    at ``h = ±radius / slope``. Both have the asymptotic cone of ``slope``.
    """
    name = "Quadric.hyperboloid"
    if sheets not in (1, 2):
        raise ValueError(f"{name} sheets: expected 1 or 2, got {sheets!r}")
    R = number(radius, f"{name} radius", positive=True)
    k = number(slope, f"{name} slope", positive=True)
    a = unit_axis(axis, name)
    M = np.eye(3) - (1.0 + k * k) * np.outer(a, a)
    gamma = R * R if sheets == 2 else -R * R
    return centred(cls, M, np.zeros(3), gamma, vector(center, f"{name} center"), clip)


def unit_axis(axis, owner: str) -> NDArray:
    """A unit (3,) axis from "x", "y", "z" or a non-zero vector."""
    if isinstance(axis, str):
        if axis.lower() not in AXES:
            raise ValueError(f"{owner} axis: expected 'x', 'y', 'z' or a vector, got {axis!r}")
        return np.array(AXES[axis.lower()])
    a = vector(axis, f"{owner} axis")
    length = np.sqrt(a @ a)
    if not length > 0:
        raise ValueError(f"{owner} axis: must not be the zero vector")
    return a / length
