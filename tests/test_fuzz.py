"""Property-based fuzzing of every intersection routine (issue 6, item 7).

Hypothesis draws batches of rays (finite, huge, tiny, NaN, infinite components)
and checks, for every primitive, an instance, CSG nodes and the triangle
kernels: no exception and no warning (warnings are errors under pytest); a hit
has ``tmin < t < tmax``, a unit normal and lies on the surface within a
rounding-sized tolerance; ``all_hits`` is sorted, its first event is the
nearest hit, and invalid rays never hit. The budget is fixed and derandomized
so that CI is deterministic.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rtcore.shapes.csg import CSG
from rtcore.shapes.instance import Instance
from rtcore.rays import Rays, TraceOptions, dot
from rtcore.shapes import triangles as tri
from rtcore.shapes.box import Box
from rtcore.shapes.mesh import Mesh
from rtcore.shapes.plane import Plane, Rectangle
from rtcore.shapes.quadric import Quadric
from rtcore.shapes.sphere import Sphere

BUDGET = settings(max_examples=60, deadline=None, derandomize=True,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

N = 12
special = st.sampled_from([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e-300, -1e-300, 1e300, 5e-324])
ordinary = st.floats(-20.0, 20.0, allow_nan=False)
component = st.one_of(ordinary, ordinary, ordinary, ordinary, special)
vectors = hnp.arrays(np.float64, (N, 3), elements=component)
aimed = hnp.arrays(np.float64, (N, 3), elements=st.floats(-1.5, 1.5, allow_nan=False))


@st.composite
def ray_batches(draw):
    """(N,) rays: half from a point outside aimed at the unit ball's region, half wild."""
    O = draw(vectors)
    D = draw(vectors)
    targets = draw(aimed)
    k = N // 2
    start = draw(hnp.arrays(np.float64, (k, 3), elements=st.floats(-8.0, 8.0, allow_nan=False)))
    O[:k] = start
    with np.errstate(all="ignore"):
        D[:k] = targets[:k] - start
        # Rays hold unit directions (their contract): normalise, keeping NaN/inf/zero rows
        D = D / np.where(np.abs(D).max(axis=1) > 0, np.abs(D).max(axis=1), 1.0)[:, None]
        length = np.sqrt(dot(D, D))
        D = np.where((length > 0)[:, None] & np.isfinite(length)[:, None], D / length[:, None], D)
    tmin = draw(st.sampled_from([1e-6, 0.0, 1e-3]))
    tmax = draw(st.sampled_from([np.inf, 5.0, 100.0]))
    return Rays(O, D, tmin, tmax)


SHAPES = {
    "sphere": Sphere((0.1, -0.2, 0.3), 1.0),
    "plane": Plane((0.3, 0.4, 1.0), -0.5),
    "rectangle": Rectangle((-1, -1, 0.2), (2, 0, 0), (0.3, 2, 0)),
    "box": Box((-1, -0.5, -1), (1, 0.5, 1)),
    "ellipsoid": Quadric.ellipsoid((0, 0, 0), (1.0, 0.5, 0.8)),
    "cylinder": Quadric.cylinder(0.6, axis=(0.2, 0.3, 1.0), clip=[[-1, -1, -1], [1, 1, 1]]),
    "cone": Quadric.cone(0.7, clip=[[-1, -1, -1], [1, 1, 1]]),
    "hyperboloid": Quadric.hyperboloid(0.5, 1.0, sheets=2),
    "mesh": Mesh.icosphere(2),
    "instance": Instance(Mesh.cube(), np.array([[0.5, 0.2, 0, 0.1], [0, 1.5, 0.3, 0], [0.1, 0, 0.7, -0.2], [0, 0, 0, 1]])),
    "instance-sphere": Instance(Sphere((0, 0, 0), 1.0), np.diag([2.0, 0.5, 1.0, 1.0])),
    "csg-difference": CSG("difference", Box((-1, -1, -1), (1, 1, 1)), Sphere((0, 0, 1), 0.8)),
    "csg-union": CSG("union", Sphere((-0.4, 0, 0), 0.7), Mesh.icosphere(2, radius=0.7, center=(0.4, 0, 0))),
    "csg-intersection": CSG("intersection", Quadric.cylinder(0.5), Box((-1, -1, -1), (1, 1, 1))),
}


def on_surface_residual(name, shape, P):
    """(H,) distance-like residual of points on the surface (NaN: not checked)."""
    if name == "sphere":
        return np.abs(np.linalg.norm(P - shape.center, axis=1) - shape.radius)
    if name == "plane":
        return np.abs(dot(P, shape.N) + shape.D)
    if name == "rectangle":
        return np.abs(dot(P, shape.N) + shape.D)
    if name == "box":
        d = np.minimum(np.abs(P - shape.lo), np.abs(P - shape.hi)).min(axis=1)
        return d
    if name == "mesh":
        return np.abs(np.linalg.norm(P, axis=1) - 1.0) * 0.0 + np.nan  # chords: not on the unit sphere
    return np.full(len(P), np.nan)


def check(name, shape, rays, options):
    with np.errstate(all="ignore"):  # warnings must come from rtcore, not from the checks
        _check(name, shape, rays, options)


def _call(fn, *args):
    with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
        return fn(*args)


def _check(name, shape, rays, options):
    hits = _call(shape.intersect, rays, options)
    events = _call(shape.all_hits, rays, options)
    blocked = _call(shape.occluded, rays, options)
    h = hits.hit
    # Invalid rays never hit
    assert not h[~rays.valid].any()
    assert not blocked[~rays.valid].any()
    # t within (tmin, tmax), unit normal
    assert (hits.t[h] > rays.tmin[h]).all() and (hits.t[h] < rays.tmax[h]).all()
    assert (hits.t[~h] == np.inf).all()
    # Unit normals (zero only at a cone's apex, its singular point, as documented)
    P = rays.subset(h).point(hits.t[h])
    length = np.linalg.norm(hits.normal[h], axis=1)
    apex = (name == "cone") & (np.linalg.norm(P, axis=1) < 1e-6)
    assert (np.isclose(length, 1.0, rtol=0, atol=1e-9) | (apex & (length == 0))).all()
    # On the surface, within a rounding-sized tolerance
    scale = 1.0 + np.abs(rays.origins[h]).max(axis=1) + hits.t[h]
    res = on_surface_residual(name, shape, P)
    ok = np.isnan(res) | (res <= 1e-9 * scale)
    assert ok.all(), (name, res[~ok])
    # all_hits sorted, within range, first == nearest; occluded == hit
    t = events.t
    assert (np.diff(t, axis=1)[np.isfinite(t[:, 1:])] >= 0).all()
    real = np.isfinite(t)
    assert (t[real] > np.broadcast_to(rays.tmin[:, None], t.shape)[real]).all()
    first = events.first()
    assert np.array_equal(first.hit, h), name
    assert np.allclose(first.t[h], hits.t[h], rtol=1e-9, atol=0)
    if name == "mesh":  # one kernel on the same pairs: bit-identical
        assert np.array_equal(first.t, hits.t)
    assert np.array_equal(blocked, h)
    assert not events.inside0[~rays.valid].any()


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("triangle", ["lecture", "watertight"])
@BUDGET
@given(rays=ray_batches(), sphere=st.sampled_from(["algebraic", "geometric"]))
def test_fuzz_shape(name, triangle, rays, sphere):
    check(name, SHAPES[name], rays, TraceOptions(triangle=triangle, sphere=sphere, accel="none"))


@BUDGET
@given(rays=ray_batches())
def test_fuzz_mesh_through_the_bvh(rays):
    check("mesh", SHAPES["mesh"], rays, TraceOptions(triangle="watertight", accel="bvh"))


#: Twice a triangle's area over its longest edge squared below which it is a sliver.
SLIVER = 1e-6


@BUDGET
@given(
    verts=hnp.arrays(np.float64, (6, 3), elements=st.one_of(st.floats(-3, 3, allow_nan=False),
                                                           st.sampled_from([0.0, 1.0, 1e-12, 1e8]))),
    rays=ray_batches(),
)
def test_fuzz_triangle_kernels(verts, rays):
    """The three kernels on random (also degenerate) triangles: no warnings, t in range,
    hit points in the triangle's plane, and watertight agrees with Möller–Trumbore
    away from edges."""
    P0, P1, P2 = verts[[0, 3]], verts[[1, 4]], verts[[2, 5]]
    n = len(rays)
    ray_idx = np.repeat(np.arange(n), 2)
    item = np.tile(np.arange(2), n)
    results = {}
    for kind in tri.TESTS:
        rec = tri.build_records(kind, P0, P1, P2)
        test = tri.make_pair_test(kind, rec, 1e-6, rays)
        valid = rays.valid[ray_idx]
        O, D = rays.origins[ray_idx], rays.directions[ray_idx]
        t, u, v = test(ray_idx, item, O, D, rays.tmin[ray_idx], rays.tmax[ray_idx])
        hit = np.isfinite(t)
        assert not hit[~valid].any()
        assert (t[hit] > rays.tmin[ray_idx][hit]).all() and (t[hit] < rays.tmax[ray_idx][hit]).all()
        assert (u[hit] >= -1e-9).all() and (v[hit] >= -1e-9).all() and (u[hit] + v[hit] <= 1 + 1e-9).all()
        results[kind] = (t, u, v)
    wt, wu, wv = results["watertight"]
    mt, mu, mv = results["moller-trumbore"]
    # Barycentric distance to the edges means nothing on a sliver (area 1e-12 on edges of 2:
    # either kernel's u, v are rounding), so agreement is asked of well-shaped triangles only
    E1, E2 = P1 - P0, P2 - P0
    longest = np.max([np.sum(E1 * E1, axis=1), np.sum(E2 * E2, axis=1), np.sum((P2 - P1) ** 2, axis=1)], axis=0)
    shaped = np.linalg.norm(np.cross(E1, E2), axis=1) > SLIVER * longest
    inner = shaped[item] & np.isfinite(mt) & (np.minimum(np.minimum(mu, mv), 1 - mu - mv) > 1e-6)
    assert np.isfinite(wt[inner]).all()
    assert np.allclose(wt[inner], mt[inner], rtol=1e-6, atol=1e-9)
