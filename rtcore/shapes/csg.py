"""Constructive solid geometry (lecture §14): union, intersection, difference.

CSG needs every crossing of each operand, in order (the all-hits query). Along
each ray the two operands' events are merged by ``t``; at each event we know
whether the ray is inside A and inside B, hence inside the result. An event
is kept where the result's inside-ness changes. That is the lecture's rule
("keep the hits of A that lie inside B and the hits of B that lie inside A"
for ∩, "outside" for ∪), written for every ray at once. In a difference
``A − B`` the kept hits of B have their normals flipped.

Events at exactly the same ``t`` (a shape combined with itself, touching
faces) are decided together, so that ``A − A`` is empty and ``A ∪ A = A``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..rays import DEFAULT_OPTIONS, Events, Rays, TraceOptions
from .base import Shape

OPERATIONS = {
    "union": np.logical_or,
    "intersection": np.logical_and,
    "difference": lambda a, b: a & ~b,
}


class CSG(Shape):
    """A CSG node ``op(a, b)`` over shapes, instances or other nodes.

    Parameters
    ----------
    op : {"union", "intersection", "difference"}
    a, b : Shape
        Closed solids (their ``all_hits`` report entries and exits).
    """

    kind = "csg"
    FIELDS = (("op", "a", "b"), ())

    def __init__(self, op: str, a: Shape, b: Shape):
        if op not in OPERATIONS:
            raise ValueError(f"CSG op {op!r}: expected one of {', '.join(OPERATIONS)}")
        for name, operand in (("a", a), ("b", b)):
            if not isinstance(operand, Shape):
                raise TypeError(f"CSG operand {name}: expected a Shape, got {type(operand).__name__}")
        self.op = op
        self.a = a
        self.b = b

    def children(self):
        return (self.a, self.b)

    def to_entry(self, out) -> dict:
        return {"op": self.op, "a": out.ref(self.a), "b": out.ref(self.b)}

    @classmethod
    def from_entry(cls, f: dict, read) -> "CSG":
        op = f["op"].string(tuple(OPERATIONS))
        return cls(op, read.shape(f["a"]), read.shape(f["b"]))

    def explain(self, rays: Rays, options: TraceOptions, ex) -> dict:
        """§14: every crossing of both operands, merged; the kept ones change the result's inside-ness."""
        a_events = self.a.all_hits(rays, options)
        b_events = self.b.all_hits(rays, options)
        out = {"kind": "csg", "op": self.op,
               "a_events": _events(a_events), "a_inside_at_start": bool(a_events.inside0[0]),
               "b_events": _events(b_events), "b_inside_at_start": bool(b_events.inside0[0]),
               "kept_events": _events(self.all_hits(rays, options)),
               "operand_a": ex.shape(self.a, rays), "operand_b": ex.shape(self.b, rays)}
        out["t"] = ex.number(self.intersect(rays, options).t)
        out["outcome"] = "hit" if math.isfinite(out["t"]) else "missed"
        return out

    def bounds(self) -> NDArray:
        a, b = self.a.bounds(), self.b.bounds()
        if self.op == "union":
            return np.stack((np.minimum(a[0], b[0]), np.maximum(a[1], b[1])))
        if self.op == "intersection":
            return np.stack((np.maximum(a[0], b[0]), np.minimum(a[1], b[1])))
        return a

    def contains(self, points: NDArray) -> NDArray:
        return OPERATIONS[self.op](self.a.contains(points), self.b.contains(points))

    def all_hits(self, rays: Rays, options: TraceOptions = DEFAULT_OPTIONS) -> Events:
        return combine(self.op, self.a.all_hits(rays, options), self.b.all_hits(rays, options))


def combine(op: str, A: Events, B: Events) -> Events:
    """Merge the events of two solids by the CSG operation ``op``.

    Parameters
    ----------
    op : {"union", "intersection", "difference"}
    A, B : Events
        ``(N, Ka)`` and ``(N, Kb)`` events of the operands along the same rays.

    Returns
    -------
    Events
        The result's events ``(N, K)`` with ``K <= Ka + Kb``.
    """
    inside = OPERATIONS[op]
    n, ka = A.t.shape
    kb = B.t.shape[1]
    inside0 = inside(A.inside0, B.inside0)
    if ka + kb == 0:
        return Events.none(n, inside0)

    # Merge both operands' events by t (stable: A before B at equal t)
    t = np.concatenate((A.t, B.t), axis=1)
    from_b = np.concatenate((np.zeros((n, ka), bool), np.ones((n, kb), bool)), axis=1)
    order = np.argsort(t, axis=1, kind="stable")
    t = np.take_along_axis(t, order, axis=1)
    from_b = np.take_along_axis(from_b, order, axis=1)
    entering = np.take_along_axis(np.concatenate((A.entering, B.entering), axis=1), order, axis=1)
    real = np.isfinite(t)
    k = t.shape[1]
    columns = np.arange(k)

    # Inside A and inside B just after each event: carry each operand's last state forward
    def state_after(mine: NDArray, initial: NDArray) -> NDArray:
        last = np.maximum.accumulate(np.where(mine & real, columns, -1), axis=1)
        carried = np.take_along_axis(entering, np.maximum(last, 0), axis=1)
        return np.where(last >= 0, carried, initial[:, None])

    in_result = inside(state_after(~from_b, A.inside0), state_after(from_b, B.inside0))

    # Decide events at equal t together: compare the state before and after each group
    starts = np.ones((n, k), bool)
    starts[:, 1:] = t[:, 1:] != t[:, :-1]
    ends = np.ones((n, k), bool)
    ends[:, :-1] = starts[:, 1:]
    group_end = np.minimum.accumulate(np.where(ends, columns, k)[:, ::-1], axis=1)[:, ::-1]
    after_group = np.take_along_axis(in_result, group_end, axis=1)
    before_group = np.concatenate((inside0[:, None], in_result[:, :-1]), axis=1)
    keep = starts & real & (after_group != before_group)

    # Gather the kept events' records; B's normals flip in a difference
    normal = np.take_along_axis(np.concatenate((A.normal, B.normal), axis=1), order[..., None], axis=1)
    if op == "difference":
        normal = np.where(from_b[..., None], -normal, normal)
    prim = np.take_along_axis(np.concatenate((A.prim, B.prim), axis=1), order, axis=1)
    uv = np.take_along_axis(np.concatenate((A.uv, B.uv), axis=1), order[..., None], axis=1)
    obj = np.take_along_axis(np.concatenate((A.obj, B.obj), axis=1), order, axis=1)
    return Events.from_candidates(
        t=np.where(keep, t, np.inf),
        entering=after_group,
        normal=normal,
        prim=prim,
        uv=uv,
        inside0=inside0,
        obj=obj,
    )


def _events(events) -> list[dict]:
    """One ray's crossings as ``{"t", "entering"}`` dicts (explain)."""
    return [{"t": float(t), "entering": bool(e)} for t, e in zip(events.t[0], events.entering[0]) if np.isfinite(t)]
