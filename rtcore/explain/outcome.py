"""The outcome of one ray's test against one shape, in the lecture's words.

Every explained test ends in one of :data:`OUTCOMES`; :func:`classify` picks
it from the test's candidate roots, the ray's ``(tmin, tmax)`` and the ``t``
the shape's own query returned (which is always the deciding number: an
explanation never overrules the renderer).
"""

from __future__ import annotations

import math

#: Outcome code -> how the text report says it.
OUTCOMES = {
    "hit": "hit at t = {t}",
    "behind": "behind the ray (every root t <= 0)",
    "under_threshold": "under the threshold (a root in (0, tmin])",
    "beyond_tmax": "beyond tmax (clipped, or farther than a nearer hit)",
    "passes_by": "passes by (no real root)",
    "parallel": "parallel (|N·D| < Threshold)",
    "outside_rectangle": "outside the rectangle",
    "outside_triangle": "outside the triangle",
    "missed_box": "missed the box",
    "not_tested": "not tested (the top-level structure did not hand it the ray)",
    "missed": "missed",
}


def classify(roots, t_hit: float, tmin: float, tmax: float) -> str:
    """The outcome code of a test with candidate ``roots`` (NaN: no root).

    Parameters
    ----------
    roots : sequence of float
        Every ``t`` at which the ray meets the surface (or its bounding
        planes), NaN or infinite where there is none.
    t_hit : float
        The ``t`` the shape's query returned (``inf``: no hit).
    tmin, tmax : float
        The ray's interval.
    """
    if math.isfinite(t_hit):
        return "hit"
    real = [float(r) for r in roots if math.isfinite(r)]
    if not real:
        return "passes_by"
    if all(r <= 0 for r in real):
        return "behind"
    if all(r <= tmin for r in real):
        return "under_threshold"
    if any(tmin < r and r >= tmax for r in real):
        return "beyond_tmax"
    return "missed"


def describe(code: str, t: float | None = None) -> str:
    """The text of outcome ``code`` (``t`` filled in for a hit)."""
    return OUTCOMES[code].format(t=f"{t:.9g}" if t is not None else "?")
