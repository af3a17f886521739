"""Secondary rays (shadow, reflection, refraction): the one place they are made.

A secondary ray leaves a hit point ``P`` along a direction ``R``. ``P`` is
rounded, so the surface it lies on is, numerically, a little in front of or
behind it; started at ``P`` itself the ray may hit the surface it leaves (a
*self-hit*: shadow acne, speckles in reflections). Two rules move the start off
the surface:

``"lecture"`` (§5)
    ``O = P + R·Threshold`` with ``Threshold = 1e-6``, and, as for every ray,
    a root counts only when ``t > Threshold``. One absolute length for every
    scene: far too long for an object 1e-6 across (the ray jumps over thin walls
    and contacts), far too short where coordinates are around 1e6 (one float64
    ulp of 1e6 is 1.2e-10, but the rounding of ``P`` grows with the size of the
    numbers it was made from, and at a grazing ``R`` the step along ``R`` moves
    hardly at all away from the surface).
``"scaled"`` (the project's rule; Wächter and Binder, Ray Tracing Gems ch. 6; pbrt-v4's ``OffsetRayOrigin``)
    ``O = P ± Ng·delta``: along the geometric normal ``Ng``, on the side ``R``
    leaves to (``+`` when ``R·Ng >= 0``), by
    ``delta = max(SCALED_OFFSET_ULPS · ulp(m), SCALED_OFFSET_FLOOR)`` where ``m``
    is the magnitude of the numbers ``P`` was computed from (by default the
    largest ``|P|`` coordinate). Moving along the normal gets away from the
    surface whatever the angle of ``R``; measuring in ulps of ``m`` keeps the
    step a fixed number of roundings wide at any scale. The ray then starts at
    ``tmin = 0``. Where ``Ng`` is zero (a degenerate normal, a cone's apex) the
    step goes along ``R`` instead.

The measured self-hit rates of both rules and the choice of the constants are
in ``docs/robustness.md``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import tolerances
from .rays import SPAWN_RULES, Rays, dot, normalize

_ERRSTATE = dict(invalid="ignore", over="ignore", divide="ignore", under="ignore")


def spawn_offset(magnitude: NDArray, ulps: float | None = None, floor: float | None = None) -> NDArray:
    """(N,) length of the ``"scaled"`` rule's step off the surface.

    Parameters
    ----------
    magnitude : (N,) float64
        Magnitude of the numbers the hit point was computed from (at least the
        largest ``|P|`` coordinate).
    ulps : float, optional
        Step in float64 ulps of ``magnitude`` (default ``tolerances.SCALED_OFFSET_ULPS``).
    floor : float, optional
        Smallest step (default ``tolerances.SCALED_OFFSET_FLOOR``), for hit points
        near the origin.

    Returns
    -------
    (N,) float64
        ``max(ulps · spacing(magnitude), floor)``; NaN where ``magnitude`` is NaN.
    """
    ulps = tolerances.SCALED_OFFSET_ULPS if ulps is None else ulps
    floor = tolerances.SCALED_OFFSET_FLOOR if floor is None else floor
    with np.errstate(**_ERRSTATE):
        m = np.abs(np.asarray(magnitude, dtype=np.float64))
        return np.fmax(ulps * np.spacing(m), floor) + m * 0.0  # keeps NaN and inf


def spawn_origins(P: NDArray, R: NDArray, Ng: NDArray, rule: str | None = None,
                  threshold: float | None = None, magnitude: NDArray | None = None):
    """Start points and ``tmin`` of secondary rays by ``rule`` (see the module docstring).

    Parameters
    ----------
    P : (N, 3) float64
        Hit points.
    R : (N, 3) float64
        Unit directions of the new rays.
    Ng : (N, 3) float64
        Unit geometric normals at ``P`` (either orientation; zero rows allowed).
    rule : {"lecture", "scaled"}, optional
        Default ``tolerances.SPAWN_RULE``.
    threshold : float, optional
        The lecture's ``Threshold`` (default ``tolerances.Threshold``).
    magnitude : (N,) float64, optional
        For ``"scaled"``: magnitude of the numbers ``P`` was computed from
        (default: the largest ``|P|`` coordinate).

    Returns
    -------
    O : (N, 3) float64
    tmin : (N,) float64
    """
    rule = tolerances.SPAWN_RULE if rule is None else rule
    threshold = tolerances.Threshold if threshold is None else threshold
    if rule not in SPAWN_RULES:
        raise ValueError(f"spawn rule {rule!r}: expected one of {', '.join(SPAWN_RULES)}")
    P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
    R = np.asarray(R, dtype=np.float64).reshape(-1, 3)
    Ng = np.asarray(Ng, dtype=np.float64).reshape(-1, 3)
    n = len(P)
    if rule == "lecture":
        # §5: O = P + R·Threshold, roots counted past Threshold
        with np.errstate(**_ERRSTATE):
            return P + R * threshold, np.full(n, threshold)

    with np.errstate(**_ERRSTATE):
        # delta: a fixed number of ulps of the hit point's magnitude
        if magnitude is None:
            magnitude = np.max(np.abs(P), axis=1) if n else np.zeros(0)
        delta = spawn_offset(magnitude)
        # Along Ng on the side R leaves to; along R where there is no normal
        side = np.where(dot(R, Ng) < 0, -1.0, 1.0)
        has_normal = (dot(Ng, Ng) > 0)[:, None]
        step = np.where(has_normal, Ng * side[:, None], R)
        O = P + step * delta[:, None]
    return O, np.zeros(n)


def spawn_rays(P: NDArray, R: NDArray, Ng: NDArray, rule: str | None = None,
               threshold: float | None = None, tmax: NDArray | float = np.inf,
               magnitude: NDArray | None = None) -> Rays:
    """Secondary rays leaving the hit points ``P`` along ``R``.

    Parameters
    ----------
    P : (N, 3) float64
        Hit points.
    R : (N, 3) float64
        Directions (normalised here).
    Ng : (N, 3) float64
        Unit geometric normals at ``P`` (``Hits.normal``; either orientation).
    rule : {"lecture", "scaled"}, optional
        ``TraceOptions.spawn`` (default ``tolerances.SPAWN_RULE``).
    threshold : float, optional
        ``TraceOptions.threshold`` (default ``tolerances.Threshold``).
    tmax : float or (N,) float64
        End of the rays (``inf``: to infinity).
    magnitude : (N,) float64, optional
        See :func:`spawn_origins`.

    Returns
    -------
    Rays
        ``N`` rays; non-finite ``P``, ``R`` or ``Ng`` give invalid rays (misses).
    """
    R = normalize(np.asarray(R, dtype=np.float64).reshape(-1, 3))
    O, tmin = spawn_origins(P, R, Ng, rule, threshold, magnitude)
    return Rays(O, R, tmin, tmax)


def spawn_rays_to(P: NDArray, Ng: NDArray, targets: NDArray, rule: str | None = None,
                  threshold: float | None = None, magnitude: NDArray | None = None) -> Rays:
    """Shadow rays from hit points ``P`` to points ``targets`` (lights), ending there.

    Parameters
    ----------
    P, Ng : (N, 3) float64
        Hit points and their unit geometric normals.
    targets : (N, 3) or (3,) float64
        Points to reach (a point light's position, a sample on an area light).
    rule, threshold, magnitude
        As :func:`spawn_rays`.

    Returns
    -------
    Rays
        Unit directions towards the targets, ``tmax`` the distance to them
        (shortened by ``threshold`` for ``"lecture"``, by the target's own
        ``"scaled"`` step otherwise, so a light's surface does not occlude itself).
    """
    rule = tolerances.SPAWN_RULE if rule is None else rule
    threshold = tolerances.Threshold if threshold is None else threshold
    P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
    targets = np.broadcast_to(np.asarray(targets, dtype=np.float64), P.shape)
    with np.errstate(**_ERRSTATE):
        R = normalize(targets - P)
        O, tmin = spawn_origins(P, R, Ng, rule, threshold, magnitude)
        distance = np.sqrt(dot(targets - O, targets - O))
        if rule == "lecture":
            tmax = distance - threshold
        else:
            tmax = distance - spawn_offset(np.max(np.abs(targets), axis=1) if len(P) else np.zeros(0))
    return Rays(O, normalize(targets - O), tmin, tmax)


def reflect(D: NDArray, N: NDArray) -> NDArray:
    """(N, 3) mirror directions ``D - 2 (D·N) N`` of unit ``D`` about unit ``N``."""
    return D - 2.0 * dot(D, N)[:, None] * N
