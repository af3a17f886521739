"""Strands (hair, curves) as round segments: Cycles' "3D curves", a sphere swept along each segment
(or its "rounded ribbons").

A curve is a polyline of points with a radius at each point. Segment ``A -> B``
with radii ``ra, rb`` is the solid a sphere sweeps when it moves from ``A`` to
``B`` while its radius goes linearly from ``ra`` to ``rb``: the convex hull of
the two end spheres, i.e. sphere ``A`` ∪ sphere ``B`` ∪ the frustum of the cone
tangent to both (a capsule when ``ra = rb``: the lecture's cylinder with two
spheres). Consecutive segments share their end spheres, so a strand is smooth
where it bends. Its two ends are open by default, as Cycles' 3D curves end (the
strand is cut by the plane through the end point square to its end segment, no
end sphere, and the cut is not a surface: a ray may look into the tube), or
closed flat (``ends="flat"``), or round (``ends="round"``).

Per (ray, segment) pair the span ``[near, far]`` of the hull on the ray is the
union of three spans, each from the lecture:

* sphere ``A`` and sphere ``B``: the roots of :mod:`rtcore.shapes.sphere`
  (§7 or §8, by ``TraceOptions.sphere``);
* the frustum: the cone's quadric (§9) restricted to the slab between the
  planes of the two tangent circles. With ``L = |B - A|``, unit axis ``a``,
  ``sin α = (ra - rb) / L`` (the cone's half angle), ``cos² α = 1 - sin² α``,
  a point at height ``y = (P - A)·a`` and distance ``x`` from the axis lies in
  the cone when ``x·cos α <= ra - y·sin α``; squared along the ray this is
  ``q(t) = cos²α·x(t)² - (ra - sin α·y(t))² <= 0``, a quadratic in ``t``. The
  tangent circles lie at ``y = ra·sin α`` and ``y = L + rb·sin α``; between
  them the cone's other nappe never appears, so the frustum's span is
  ``{q <= 0}`` ∩ the slab's span (§10 along one axis).

The hull is convex and is the union of the three, so its span runs from the
smallest ``near`` to the largest ``far``. When one end sphere holds the other
(``L <= |ra - rb|``) the hull is the larger sphere and the frustum is empty.

The normal at a surface point ``P``: with ``y`` and ``x`` as above, the point's
spine foot ``y - x·tan α`` says which part it is on: before ``A`` the sphere
``A``'s normal, past ``B`` sphere ``B``'s, else ``sin α·a + cos α·(radial unit)``.
``uv`` of a hit is ``(s, 0)`` with ``s`` in ``[0, 1]`` the foot's place along the
segment.

``profile="ribbon"`` traces Cycles' other curve shape, "rounded ribbons": each
segment is a flat strip facing the ray, as wide as the strand
(:func:`ribbon_spans`), with rounded normals (:func:`ribbon_normals`). ``Hits.prim`` is the segment's index (:attr:`Curves.segment_curve`
gives its curve).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..rays import DEFAULT_OPTIONS, Hits, Rays, TraceOptions, cross, dot, normalize
from .convex_set import ConvexSet, PairRays
from .sphere import sphere_roots_algebraic, sphere_roots_geometric
from .spheres import point_array

#: Columns of a segment's record (one row per segment, gathered with one ``np.take``).
A_, B_, AXIS, LENGTH, RA, RB, SIN, COS, CAP_A, CAP_B = (
    slice(0, 3), slice(3, 6), slice(6, 9), 9, 10, 11, 12, 13, 14, 15)
#: The curve's end planes every segment is cut by (:func:`end_cut_records`): a point and normal each.
START, START_N, END, END_N = slice(16, 19), slice(19, 22), slice(22, 25), slice(25, 28)
#: The curve's tangents at the segment's ends (a ribbon's width is square to them).
TAN_A, TAN_B = slice(28, 31), slice(31, 34)
#: A surface point within this distance (relative to the strand's size) of an end plane lies on its disc.
END_PLANE_REL = 1e-9
#: How a strand ends: ``"open"`` (cut square at its end points and open there, as Cycles' 3D
#: curves), ``"flat"`` (cut square and closed by the end disc) or ``"round"`` (the end spheres).
ENDS = ("open", "flat", "round")
#: A strand's cross-section: swept spheres (Cycles' "3D curves") or flat ribbons facing the ray.
PROFILES = ("round", "ribbon")


def segment_records(A: NDArray, B: NDArray, ra: NDArray, rb: NDArray, cap_a=None, cap_b=None) -> NDArray:
    """(S, 16) float64: per segment ``A, B, a, L, ra, rb, sin α, cos α, cap A, cap B``
    (see the module docstring).

    A segment whose end spheres nest (``L <= |ra - rb|``, a lone point included)
    gets ``cos α = 0``: no frustum, the hull is the larger sphere. ``cap_a``,
    ``cap_b`` (S,) bool (default all True): the end sphere is part of the segment;
    where False the segment ends flat, cut by the plane through that end point
    square to the axis (a strand's first and last points, as Cycles cuts them).
    """
    AB = B - A
    L = np.sqrt(dot(AB, AB))
    has_frustum = L > np.abs(ra - rb)
    with np.errstate(divide="ignore", invalid="ignore"):
        axis = np.where((L > 0)[:, None], AB / np.where(L > 0, L, 1.0)[:, None], 0.0)
        sin = np.where(has_frustum, (ra - rb) / np.where(has_frustum, L, 1.0), 0.0)
    cos = np.where(has_frustum, np.sqrt(np.maximum(1.0 - sin * sin, 0.0)), 0.0)
    n = len(L)
    cap_a = np.ones(n, bool) if cap_a is None else np.asarray(cap_a, bool) | ~has_frustum
    cap_b = np.ones(n, bool) if cap_b is None else np.asarray(cap_b, bool) | ~has_frustum
    planes = np.zeros((n, 12))  # no end cuts (zero normals) until end_cut_records adds them
    return np.ascontiguousarray(np.column_stack((A, B, axis, L, ra, rb, sin, cos, cap_a, cap_b, planes,
                                                 axis, axis)))


def end_cut_records(rec: NDArray, segment_curve: NDArray, offsets: NDArray, points: NDArray) -> None:
    """Write into segment records ``rec`` (S, 28) their curve's two end planes, in place.

    A flat or open strand is cut square at its end points: the segments near an
    end (an end sphere within its radius of the end point) keep only
    ``(P - S)·nS >= 0`` and ``(P - E)·nE <= 0``, with ``S``, ``E`` the curve's first
    and last points and ``nS``, ``nE`` its first and last segments' axes. So a
    joint sphere near an end (the strand's radius longer than its end segment)
    does not bulge past the cut, as Cycles' swept curves do not; segments
    farther away are not cut (a bent strand may cross its end planes elsewhere).
    """
    curves = len(offsets) - 1
    first_segment = np.searchsorted(segment_curve, np.arange(curves), side="left")
    last_segment = np.searchsorted(segment_curve, np.arange(curves), side="right") - 1
    has = (first_segment <= last_segment) & (np.diff(offsets) > 1)
    c = segment_curve
    rec[:, START] = points[offsets[:-1]][c]
    rec[:, END] = points[offsets[1:] - 1][c]
    # Only the segments whose end spheres reach the end point
    reach = np.maximum(rec[:, RA], rec[:, RB])
    for plane, normal, segment in ((START, START_N, first_segment), (END, END_N, last_segment)):
        near_end = np.minimum(np.linalg.norm(rec[:, A_] - rec[:, plane], axis=1),
                              np.linalg.norm(rec[:, B_] - rec[:, plane], axis=1)) <= reach
        axis = rec[np.clip(segment, 0, len(rec) - 1)][c][:, AXIS]
        rec[:, normal] = np.where((has[c] & near_end)[:, None], axis, 0.0)


def _half_space_cut(O, D, point, normal, near, far, keep_positive: bool):
    """The span ``[near, far]`` cut to ``(P - point)·normal >= 0`` (``keep_positive``) or ``<= 0``."""
    sign = 1.0 if keep_positive else -1.0
    g0 = sign * dot(O - point, normal)
    gd = sign * dot(D, normal)
    t0 = -g0 / np.where(gd != 0, gd, 1.0)
    near = np.where(gd > 0, np.maximum(near, t0), near)
    far = np.where(gd < 0, np.minimum(far, t0), far)
    outside = (gd == 0) & (g0 < 0)
    return np.where(outside, np.inf, near), np.where(outside, -np.inf, far)


def _sphere_span(O, D, C, R, options: TraceOptions, present):
    """(near, far) of a sphere with the lecture's kernel; ``(inf, -inf)`` where it misses
    or is not ``present`` (M,) bool."""
    if options.sphere == "geometric":
        _, _, near, far = sphere_roots_geometric(O, D, C, R)
    else:
        near, far = sphere_roots_algebraic(O, D, C, R)
    missed = ~(near <= far) | ~present
    return np.where(missed, np.inf, near), np.where(missed, -np.inf, far)


def _cone_sets(a_q, b_h, c_q):
    """``{t : a_q·t² + 2·b_h·t + c_q <= 0}`` as two intervals ``(l1, h1), (l2, h2)`` (empty: ``l > h``)."""
    disc = b_h * b_h - a_q * c_q
    sq = np.sqrt(np.maximum(disc, 0.0))
    # Cancellation-free roots (as the quadric's): q = -(b + sign(b)·sqrt(disc)), t = q/a and c/q
    qq = -(b_h + np.copysign(sq, b_h))
    r1 = qq / np.where(a_q == 0, 1.0, a_q)
    r2 = np.where(qq == 0, 0.0, c_q / np.where(qq == 0, 1.0, qq))
    lo, hi = np.minimum(r1, r2), np.maximum(r1, r2)
    inf = np.full(a_q.shape, np.inf)
    # a > 0: between the roots (none if disc < 0); a < 0: outside them (everywhere if disc < 0)
    l1 = np.where(a_q > 0, np.where(disc >= 0, lo, inf), -inf)
    h1 = np.where(a_q > 0, np.where(disc >= 0, hi, -inf), np.where(disc >= 0, lo, inf))
    l2 = np.where(a_q < 0, np.where(disc >= 0, hi, inf), inf)
    h2 = np.where(a_q < 0, inf, -inf)
    # a = 0: the linear case 2·b·t + c <= 0 (a half-line, everything or nothing)
    root = -c_q / np.where(b_h == 0, 1.0, 2 * b_h)
    flat = a_q == 0
    l1 = np.where(flat, np.where(b_h > 0, -inf, np.where(b_h < 0, root, np.where(c_q <= 0, -inf, inf))), l1)
    h1 = np.where(flat, np.where(b_h > 0, root, np.where(b_h < 0, inf, np.where(c_q <= 0, inf, -inf))), h1)
    l2 = np.where(flat, inf, l2)
    h2 = np.where(flat, -inf, h2)
    return (l1, h1), (l2, h2)


def _frustum_span(O, D, rec):
    """(near, far) of the cone frustum between the tangent circles; ``near > far`` where it misses."""
    A, axis, L = rec[:, A_], rec[:, AXIS], rec[:, LENGTH]
    ra, rb, sin, cos = rec[:, RA], rec[:, RB], rec[:, SIN], rec[:, COS]
    # Heights along the axis and the parts across it: y(t) = y0 + yd·t, x(t) = |w + Dp·t|
    OA = O - A
    y0, yd = dot(OA, axis), dot(D, axis)
    w = OA - y0[:, None] * axis
    Dp = D - yd[:, None] * axis
    # q(t) = cos²α·x(t)² - (ra - sinα·y(t))² = a_q·t² + 2·b_h·t + c_q
    cos2 = cos * cos
    e0 = ra - sin * y0
    a_q = cos2 * dot(Dp, Dp) - sin * sin * yd * yd
    b_h = cos2 * dot(w, Dp) + sin * yd * e0
    c_q = cos2 * dot(w, w) - e0 * e0
    (l1, h1), (l2, h2) = _cone_sets(a_q, b_h, c_q)
    # The slab between the tangent circles, y in [ra·sinα, L + rb·sinα] (§10 on one axis),
    # or from the end point itself where that end is flat
    y_lo, y_hi = slab_heights(rec)
    moving = yd != 0
    ydm = np.where(moving, yd, 1.0)
    t_a, t_b = (y_lo - y0) / ydm, (y_hi - y0) / ydm
    between = (y0 >= y_lo) & (y0 <= y_hi)
    s_lo = np.where(moving, np.minimum(t_a, t_b), np.where(between, -np.inf, np.inf))
    s_hi = np.where(moving, np.maximum(t_a, t_b), np.where(between, np.inf, -np.inf))
    # Each cone interval cut to the slab; the frustum is their hull (one is empty but for rounding)
    n1, f1 = np.maximum(l1, s_lo), np.minimum(h1, s_hi)
    n2, f2 = np.maximum(l2, s_lo), np.minimum(h2, s_hi)
    ok1, ok2 = n1 <= f1, n2 <= f2
    near = np.minimum(np.where(ok1, n1, np.inf), np.where(ok2, n2, np.inf))
    far = np.maximum(np.where(ok1, f1, -np.inf), np.where(ok2, f2, -np.inf))
    has = cos > 0
    return np.where(has, near, np.inf), np.where(has, far, -np.inf)


def slab_heights(rec: NDArray):
    """(y_lo, y_hi), each (M,): the frustum's extent along the axis, ``[ra·sinα, L + rb·sinα]``
    between the tangent circles, ``0`` or ``L`` at a flat end."""
    sin = rec[:, SIN]
    y_lo = np.where(rec[:, CAP_A] > 0, rec[:, RA] * sin, 0.0)
    y_hi = np.where(rec[:, CAP_B] > 0, rec[:, LENGTH] + rec[:, RB] * sin, rec[:, LENGTH])
    return y_lo, y_hi


def round_segment_spans(O: NDArray, D: NDArray, rec: NDArray, options: TraceOptions):
    """Span ``[near, far]`` of each segment's hull on its ray.

    Parameters
    ----------
    O, D : (M, 3) float64
        Ray origins and unit directions, one per pair.
    rec : (M, 28) float64
        The pairs' segment records (:func:`segment_records`).

    Returns
    -------
    near, far : (M,) float64
        ``near > far`` (``inf, -inf``) where the ray misses the segment (cut by its
        curve's end planes, :func:`end_cut_records`).
    """
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        nA, fA = _sphere_span(O, D, rec[:, A_], rec[:, RA], options, rec[:, CAP_A] > 0)
        nB, fB = _sphere_span(O, D, rec[:, B_], rec[:, RB], options, rec[:, CAP_B] > 0)
        nF, fF = _frustum_span(O, D, rec)
        near = np.minimum(np.minimum(nA, nB), nF)
        far = np.maximum(np.maximum(fA, fB), fF)
        # Cut by the curve's end planes (zero normals: no cut)
        near, far = _half_space_cut(O, D, rec[:, START], rec[:, START_N], near, far, True)
        near, far = _half_space_cut(O, D, rec[:, END], rec[:, END_N], near, far, False)
    bad = ~(near <= far)
    return np.where(bad, np.inf, near), np.where(bad, -np.inf, far)


def ribbon_spans(O: NDArray, D: NDArray, rec: NDArray):
    """Where each ray crosses its segment's ribbon: ``(t, t)``, or ``(inf, -inf)`` where it misses.

    As Cycles' "rounded ribbons": the ribbon of segment ``A -> B`` for a ray of
    direction ``D`` is the quad ``A ± ra·wA``, ``B ± rb·wB`` with ``w`` the unit
    vector across both the ray and the curve's tangent at that end
    (``normalize(D × T)``), so it faces the ray and consecutive quads share their
    edges; the quad is two triangles (``A + ra·wA, B + rb·wB, A - ra·wA`` and
    ``B - rb·wB, A - ra·wA, B + rb·wB``, Cycles' order). A point-like segment
    (``L = 0``) has no ribbon.

    Parameters
    ----------
    O, D : (M, 3) float64
    rec : (M, 34) float64
        The pairs' segment records (:func:`segment_records`, tangents from
        :class:`Curves`' ``tangents``).
    """
    wa = normalize(cross(D, rec[:, TAN_A])) * rec[:, RA, None]
    wb = normalize(cross(D, rec[:, TAN_B])) * rec[:, RB, None]
    A, B = rec[:, A_], rec[:, B_]
    t = np.minimum(_ray_triangle(O, D, A + wa, B + wb, A - wa), _ray_triangle(O, D, B - wb, A - wa, B + wb))
    hit = np.isfinite(t) & (rec[:, LENGTH] > 0)
    return np.where(hit, t, np.inf), np.where(hit, t, -np.inf)


def _ray_triangle(O: NDArray, D: NDArray, v0: NDArray, v1: NDArray, v2: NDArray) -> NDArray:
    """(M,) ``t`` of each ray's crossing of its triangle (Möller-Trumbore, edges included), ``inf`` off it."""
    e1, e2 = v1 - v0, v2 - v0
    p = cross(D, e2)
    det = dot(e1, p)
    inv = 1.0 / np.where(det != 0, det, 1.0)
    s = O - v0
    u = dot(s, p) * inv
    q = cross(s, e1)
    v = dot(D, q) * inv
    t = dot(e2, q) * inv
    inside = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1)
    return np.where(inside, t, np.inf)


def ribbon_normals(P: NDArray, D: NDArray, rec: NDArray) -> NDArray:
    """(H, 3) Cycles' rounded normals of ribbons at points ``P`` seen along ``D``: the normal of the
    round strand the ribbon stands for, ``w / r + f·sqrt(1 - (|w| / r)²)`` normalised, with ``w``
    the offset across the axis and ``f`` the ribbon's side facing the ray."""
    axis = rec[:, AXIS]
    PA = P - rec[:, A_]
    y = dot(PA, axis)
    w = PA - y[:, None] * axis
    L = rec[:, LENGTH]
    r = np.where(L > 0, rec[:, RA] + (rec[:, RB] - rec[:, RA]) * y / np.where(L > 0, L, 1.0), 1.0)
    r = np.where(r > 0, r, 1.0)
    facing = -normalize(D - dot(D, axis)[:, None] * axis)
    across = np.minimum(np.sqrt(dot(w, w)) / r, 1.0)
    return normalize(w / r[:, None] + facing * np.sqrt(1.0 - across * across)[:, None])


def round_segment_parts(P: NDArray, rec: NDArray):
    """Where points ``P`` (H, 3) lie against their segments (records ``rec`` (H, 14)).

    Returns
    -------
    foot : (H,) float64
        The spine foot's height ``y - x·tan α`` (``< 0``: sphere ``A``'s side, ``> L``: ``B``'s).
    y, x : (H,)
        The height along the axis and the distance from it.
    radial : (H, 3)
        The unit vector away from the axis (zero on the axis).
    """
    axis, sin, cos = rec[:, AXIS], rec[:, SIN], rec[:, COS]
    PA = P - rec[:, A_]
    y = dot(PA, axis)
    w = PA - y[:, None] * axis
    x = np.sqrt(dot(w, w))
    with np.errstate(divide="ignore", invalid="ignore"):
        foot = np.where(cos > 0, y - x * sin / np.where(cos > 0, cos, 1.0), -np.inf)
    return foot, y, x, normalize(w)


def surface_parts(points: NDArray, rec: NDArray):
    """Which part of its segment's hull each surface point (H, 3) lies on (records ``rec`` (H, 16)).

    Returns
    -------
    foot : (H,) float64
        As :func:`round_segment_parts`.
    on_a, on_b, disc_a, disc_b : (H,) bool
        On end sphere A or B (where capped), or on the disc of a flat end at A or B
        (nearer that end's plane than the side); none of them: on the frustum.
    radial : (H, 3) float64
        The unit vector away from the axis.
    """
    foot, y, x, radial = round_segment_parts(points, rec)
    L, sin, cos = rec[:, LENGTH], rec[:, SIN], rec[:, COS]
    cap_a, cap_b = rec[:, CAP_A] > 0, rec[:, CAP_B] > 0
    with np.errstate(invalid="ignore", over="ignore"):
        side_gap = np.abs(x * cos + y * sin - rec[:, RA])
        on_a = cap_a & (foot <= 0)
        on_b = cap_b & ~on_a & (foot >= L)
        disc_a = ~cap_a & (np.abs(y) < side_gap)
        disc_b = ~cap_b & ~disc_a & (np.abs(y - L) < side_gap)
        # On a curve's end plane (a joint sphere cut there): that end's disc
        scale = END_PLANE_REL * (np.abs(points).max(axis=1) + rec[:, RA] + rec[:, RB] + L)
        at_start = (np.abs(dot(points - rec[:, START], rec[:, START_N])) <= scale) & (dot(rec[:, START_N], rec[:, START_N]) > 0)
        at_end = (np.abs(dot(points - rec[:, END], rec[:, END_N])) <= scale) & (dot(rec[:, END_N], rec[:, END_N]) > 0)
        disc_a = disc_a | (at_start & ~on_b)
        disc_b = disc_b | (at_end & ~disc_a)
    return foot, on_a, on_b, disc_a, disc_b, radial


class Curves(ConvexSet):
    """Curves made of round segments (see the module docstring); the solid is their union.

    Parameters
    ----------
    points : (P, 3) array_like
        Every curve's points, curve after curve.
    radii : (P,) array_like or float
        Radius at each point, >= 0 (one number: everywhere); a strand's tip may be 0.
    offsets : (C + 1,) array_like of int, optional
        Curve ``k`` is ``points[offsets[k]:offsets[k + 1]]``; increasing from 0 to
        ``P``. Default: one curve through all the points. A curve of one point is
        a sphere.
    ends : {"open", "flat", "round"}
        ``"open"`` (Cycles' 3D curves, measured: a straight strand ends square at
        its end points, and seen along its axis it is an open tube: nothing at 0°,
        only the wall at 5°) cuts each curve at its first and last point, square
        to its end segments, and leaves the cut open: the nearest hit is the first
        crossing of the union that is not on such an end disc (a ray in through
        one end may leave through the other); ``all_hits`` and ``contains`` see
        the ends closed. ``"flat"`` closes the cut with the disc; ``"round"``
        with the end spheres.
    profile : {"round", "ribbon"}
        ``"round"``: the swept spheres (Cycles' "3D curves"); ``"ribbon"``: flat
        strips as wide as the strand that face each ray (Cycles' "rounded
        ribbons", :func:`ribbon_spans`), with the rounded normals of
        :func:`ribbon_normals`; a ribbon is a surface with no inside.
    tangents : (P, 3) array_like, optional
        The curve's tangent at each point, across which a ribbon spreads
        (default: each segment's own direction).

    Attributes
    ----------
    segment_curve : (S,) int64
        The curve of each segment.
    """

    kind = "curves"
    FIELDS = (("points", "radii", "offsets"), ("ends", "profile"))

    def __init__(self, points, radii, offsets=None, ends: str = "open", profile: str = "round", tangents=None):
        super().__init__()
        self.points = point_array(points, "Curves points", (3,))
        n = len(self.points)
        r = np.asarray(radii, dtype=np.float64) if np.ndim(radii) else np.full(n, float(radii))
        self.radii = point_array(r, "Curves radii", (), positive=True, zero=True)
        if len(self.radii) != n:
            raise ValueError(f"Curves radii: {len(self.radii)} radii for {n} points")
        self.offsets = _offsets(offsets, n)
        # Segments: consecutive points of one curve; a one-point curve is one point-segment
        counts = np.diff(self.offsets)
        curve_of_point = np.repeat(np.arange(len(counts)), counts)
        starts = np.flatnonzero(curve_of_point[1:] == curve_of_point[:-1])
        lone = self.offsets[:-1][counts == 1]
        first = np.sort(np.concatenate((starts, lone))).astype(np.int64)
        second = np.where(np.isin(first, lone), first, first + 1)
        self.segment_curve = curve_of_point[first] if n else np.zeros(0, np.int64)
        for name, value, allowed in (("ends", ends, ENDS), ("profile", profile, PROFILES)):
            if value not in allowed:
                raise ValueError(f"Curves {name}: expected one of {', '.join(allowed)}, got {value!r}")
        self.ends, self.profile = ends, profile
        # Flat ends: no end sphere at a curve's first and last points
        round_ends = ends == "round"
        cap_a = round_ends | ~np.isin(first, self.offsets[:-1])
        cap_b = round_ends | ~np.isin(second, self.offsets[1:] - 1)
        self.records = segment_records(self.points[first], self.points[second], self.radii[first],
                                       self.radii[second], cap_a, cap_b)
        if not round_ends:
            end_cut_records(self.records, self.segment_curve, self.offsets, self.points)
        if tangents is not None:
            # The curve's own tangents at the points (a ribbon's width is square to them)
            self.tangents = point_array(tangents, "Curves tangents", (3,))
            if len(self.tangents) != n:
                raise ValueError(f"Curves tangents: {len(self.tangents)} tangents for {n} points")
            self.records[:, TAN_A] = self.tangents[first]
            self.records[:, TAN_B] = self.tangents[second]
        self.records.setflags(write=False)

    def to_entry(self, out) -> dict:
        """The strands' points, radii and offsets (in the ``.npz``), ends and profile (the tangents
        are not saved: a loaded ribbon faces the ray)."""
        return {"ends": self.ends, "profile": self.profile, **{
            name: out.array(name, getattr(self, name)) for name in ("points", "radii", "offsets")}}

    @classmethod
    def from_entry(cls, f: dict, read) -> "Curves":
        points = read.array(f["points"], "float", ((None, 3),))
        radii = read.array(f["radii"], "float", ((len(points),),))
        offsets = read.array(f["offsets"], "int", ((None,),))
        ends = f["ends"].string(ENDS) if "ends" in f else "open"
        profile = f["profile"].string(PROFILES) if "profile" in f else "round"
        return cls(points, radii, offsets, ends=ends, profile=profile)

    def __len__(self) -> int:
        return len(self.records)

    def __repr__(self) -> str:
        return f"Curves({len(self.offsets) - 1} curves, {len(self)} segments)"

    def primitive_bounds(self):
        rec = self.records
        ra, rb = rec[:, RA:RA + 1], rec[:, RB:RB + 1]
        lo = np.minimum(rec[:, A_] - ra, rec[:, B_] - rb)
        hi = np.maximum(rec[:, A_] + ra, rec[:, B_] + rb)
        return lo, hi

    def pair_spans(self, item: NDArray, rays: PairRays, options: TraceOptions):
        rec = np.take(self.records, item, axis=0)
        if self.profile == "ribbon":
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                return ribbon_spans(rays.origins, rays.directions, rec)
        return round_segment_spans(rays.origins, rays.directions, rec, options)

    # -- open ends: the first crossing that is not on an end's disc ---------------------------------

    def open_ends(self) -> bool:
        """Whether the nearest hit must skip the end discs (open round strands)."""
        return self.ends == "open" and self.profile == "round"

    def open_hits(self, rays: Rays, options: TraceOptions):
        """``(ray, t, prim)``: per ray, the first crossing of the union past ``tmin`` and before
        ``tmax`` that is not on an open end's disc (from :meth:`union_events`)."""
        ray, t, _, prim, _ = self.union_events(rays, options)
        keep = t < rays.tmax[ray]
        ray, t, prim = ray[keep], t[keep], prim[keep]
        with np.errstate(invalid="ignore", over="ignore"):
            points = rays.origins[ray] + rays.directions[ray] * t[:, None]
        _, _, _, disc_a, disc_b, _ = surface_parts(points, np.take(self.records, prim, axis=0))
        wall = ~(disc_a | disc_b)
        ray, t, prim = ray[wall], t[wall], prim[wall]
        first = np.ones(len(ray), dtype=bool)
        first[1:] = ray[1:] != ray[:-1]
        return ray[first], t[first], prim[first]

    def intersect(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Hits:
        """Nearest hit; with open ends the first crossing not on an end disc (:meth:`open_hits`).

        Open ends take the nearest-hit query first: its answer is the open one (same
        ``t``, same segment) unless it lies on an end disc, leaves a segment, or the
        ray starts inside one; only those rays go through :meth:`open_hits`.
        """
        hits = super().intersect(rays, options)
        if not self.open_ends():
            return hits
        rows = np.flatnonzero(hits.hit)
        O, D = rays.origins[rows], rays.directions[rows]
        with np.errstate(invalid="ignore", over="ignore"):
            points = O + D * hits.t[rows, None]
            starts = O + D * rays.tmin[rows, None]
        _, _, _, disc_a, disc_b, _ = surface_parts(points, np.take(self.records, hits.prim[rows], axis=0))
        leaving = dot(D, hits.normal[rows]) > 0
        redo = rows[disc_a | disc_b | leaving | self.contains(starts)]
        if not len(redo):
            return hits
        # Those rays: the first crossing of the union that is not on an end disc
        hits.assign(redo, Hits.miss(len(redo)))
        ray, t, prim = self.open_hits(rays.subset(redo), options)
        ray = redo[ray]
        with np.errstate(invalid="ignore", over="ignore"):
            points = rays.origins[ray] + rays.directions[ray] * t[:, None]
        normal, uv = self.surface(points, prim, rays.directions[ray])
        hits.t[ray], hits.prim[ray], hits.normal[ray], hits.uv[ray], hits.obj[ray] = t, prim, normal, uv, 0
        hits.shading_normal[ray] = normal
        return hits

    def occluded(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS):
        if not self.open_ends():
            return super().occluded(rays, options)
        return self.intersect(rays, options).hit

    def surface(self, points: NDArray, prim: NDArray, directions: NDArray):
        """Outward unit normals ``(H, 3)`` and ``uv = (s, 0)`` ``(H, 2)`` at ``points`` on segments ``prim``
        hit along ``directions`` (H, 3) (ribbons face them)."""
        rec = np.take(self.records, prim, axis=0)
        if self.profile == "ribbon":
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                L = rec[:, LENGTH]
                s = np.clip(dot(points - rec[:, A_], rec[:, AXIS]) / np.where(L > 0, L, 1.0), 0.0, 1.0)
                return ribbon_normals(points, directions, rec), np.stack((s, np.zeros(len(s))), axis=-1)
        L, sin, cos = rec[:, LENGTH], rec[:, SIN], rec[:, COS]
        foot, on_a, on_b, disc_a, disc_b, radial = surface_parts(points, rec)
        with np.errstate(invalid="ignore", over="ignore"):
            normal = sin[:, None] * rec[:, AXIS] + cos[:, None] * radial
            normal = np.where(on_a[:, None], normalize(points - rec[:, A_]), normal)
            normal = np.where(on_b[:, None], normalize(points - rec[:, B_]), normal)
            # A nested segment (no frustum) is its larger sphere
            larger = np.where((rec[:, RA] >= rec[:, RB])[:, None], rec[:, A_], rec[:, B_])
            normal = np.where((cos > 0)[:, None], normal, normalize(points - larger))
            # A disc faces out of the strand along the end plane's normal (the end segment's axis)
            start_n = np.where((dot(rec[:, START_N], rec[:, START_N]) > 0)[:, None], rec[:, START_N], rec[:, AXIS])
            end_n = np.where((dot(rec[:, END_N], rec[:, END_N]) > 0)[:, None], rec[:, END_N], rec[:, AXIS])
            normal = np.where(disc_a[:, None], -start_n, np.where(disc_b[:, None], end_n, normal))
            s = np.where(L > 0, np.clip(foot / np.where(L > 0, L, 1.0), 0.0, 1.0), 0.0)
        return normal, np.stack((s, np.zeros(len(s))), axis=-1)

    def inside(self, points: NDArray, prim: NDArray) -> NDArray:
        if self.profile == "ribbon":
            return np.zeros(len(prim), dtype=bool)
        rec = np.take(self.records, prim, axis=0)
        with np.errstate(invalid="ignore", over="ignore"):
            PA, PB = points - rec[:, A_], points - rec[:, B_]
            in_a = (rec[:, CAP_A] > 0) & (dot(PA, PA) < rec[:, RA] ** 2)
            in_b = (rec[:, CAP_B] > 0) & (dot(PB, PB) < rec[:, RB] ** 2)
            _, y, x, _ = round_segment_parts(points, rec)
            y_lo, y_hi = slab_heights(rec)
            sin, cos = rec[:, SIN], rec[:, COS]
            in_f = (cos > 0) & (y >= y_lo) & (y <= y_hi) & (x * cos + y * sin < rec[:, RA])
            # Within the curve's end planes
            kept = (dot(points - rec[:, START], rec[:, START_N]) >= 0) & (dot(points - rec[:, END], rec[:, END_N]) <= 0)
        return (in_a | in_b | in_f) & kept


def _offsets(offsets, n: int) -> NDArray:
    """Curve offsets as int64 ``(C + 1,)``, checked: 0 first, ``n`` last, strictly increasing."""
    if offsets is None:
        return np.array([0, n] if n else [0], dtype=np.int64)
    off = np.asarray(offsets)
    if off.ndim != 1 or off.size == 0 or (off.size and off.dtype.kind not in "iu"):
        raise ValueError(f"Curves offsets: expected a list of integers, got shape {off.shape} {off.dtype}")
    off = off.astype(np.int64)
    if off[0] != 0 or off[-1] != n or (np.diff(off) <= 0).any():
        raise ValueError(f"Curves offsets: expected 0 first, {n} last and increasing, got "
                         f"{off[:3].tolist()}...{off[-2:].tolist()}")
    return off
