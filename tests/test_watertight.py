"""Watertightness (issue 6, must show 1): no ray from inside a closed mesh escapes.

A closed, radially jittered UV sphere of 64 segments x 64 rings (8,064
triangles, no two neighbours coplanar) is centred at the origin and at
(148376, 1234, -223423), where one float64 ulp of a coordinate is 2.9e-11.
Rays start at random points inside it and go (a) in random directions,
(b) exactly at vertices, (c) exactly at edge midpoints; every one must hit the
mesh (nearest and any-hit query) with the watertight test, through every
registered acceleration structure. The lecture's test (§11) on the same rays
is counted and printed: its misses are rays slipping between triangles that
share the edge or vertex they aim at (see docs/robustness.md).

The full counts of the issue (100,000 / 10,000 / 10,000 rays) run in the
``slow`` tests; the always-run tests use a tenth of them.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import accel
from rtcore.rays import Rays, TraceOptions, normalize
from rtcore.shapes.mesh import Mesh

CENTRES = {"origin": (0.0, 0.0, 0.0), "far": (148376.0, 1234.0, -223423.0)}
SEGMENTS = RINGS = 64
JITTER = 0.02  # radial, relative: vertices at radius 0.98 .. 1.02
INNER = 0.95  # start points lie within this radius (inside the jittered mesh)


def jittered_sphere(centre, seed: int = 6) -> Mesh:
    """A closed UV sphere of radius ~1 around ``centre``, each vertex moved radially."""
    rng = np.random.default_rng(seed)
    base = Mesh.uv_sphere(SEGMENTS, RINGS)
    radial = 1.0 + rng.uniform(-JITTER, JITTER, len(base.vertices))
    return Mesh(base.vertices * radial[:, None] + np.asarray(centre), base.faces)


def inside_points(rng, n: int, centre) -> np.ndarray:
    """(n, 3) points uniformly distributed in the ball of radius ``INNER`` around ``centre``."""
    d = normalize(rng.normal(size=(n, 3)))
    r = INNER * rng.uniform(0.0, 1.0, n) ** (1.0 / 3.0)
    return np.asarray(centre) + d * r[:, None]


def family_rays(mesh: Mesh, centre, n_random: int, n_vertex: int, n_edge: int, seed: int = 1) -> dict[str, Rays]:
    """The three families of rays, from points inside ``mesh``."""
    rng = np.random.default_rng(seed)
    # (a) random directions
    O = inside_points(rng, n_random, centre)
    random = Rays(O, normalize(rng.normal(size=(n_random, 3))))
    # (b) aimed exactly at vertices
    O = inside_points(rng, n_vertex, centre)
    V = mesh.vertices[rng.integers(0, len(mesh.vertices), n_vertex)]
    vertex = Rays(O, normalize(V - O))
    # (c) aimed exactly at edge midpoints
    O = inside_points(rng, n_edge, centre)
    faces = mesh.faces[rng.integers(0, len(mesh.faces), n_edge)]
    k = rng.integers(0, 3, n_edge)
    a = faces[np.arange(n_edge), k]
    b = faces[np.arange(n_edge), (k + 1) % 3]
    M = 0.5 * (mesh.vertices[a] + mesh.vertices[b])
    edge = Rays(O, normalize(M - O))
    return {"random": random, "vertex": vertex, "edge": edge}


def misses(mesh: Mesh, rays: Rays, triangle: str, accel_kind: str) -> tuple[int, int]:
    """(misses of the nearest-hit query, misses of the any-hit query)."""
    options = TraceOptions(triangle=triangle, accel=accel_kind)
    hits = mesh.intersect(rays, options)
    blocked = mesh.occluded(rays, options)
    return int((~hits.hit).sum()), int((~blocked).sum())


_MESHES: dict[str, Mesh] = {}


def mesh_at(name: str) -> Mesh:
    if name not in _MESHES:
        _MESHES[name] = jittered_sphere(CENTRES[name])
    return _MESHES[name]


def test_mesh_is_closed_and_jittered():
    mesh = mesh_at("origin")
    assert len(mesh.faces) >= 2 * 64 * 63
    # Every edge is shared by exactly two triangles, once in each direction (closed, oriented)
    e = mesh.faces[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2)
    directed = {tuple(x) for x in e.tolist()}
    assert len(directed) == len(e)
    assert all((b, a) in directed for a, b in directed)
    # Radii really vary (no coplanar neighbour patterns)
    r = np.linalg.norm(mesh.vertices, axis=1)
    assert r.max() - r.min() > JITTER


def _run(name: str, accel_kind: str, n_random: int, n_vertex: int, n_edge: int, lecture: bool = True):
    """Misses per family of the watertight test (must be 0) and, if ``lecture``, of the lecture's (counted)."""
    mesh = mesh_at(name)
    families = family_rays(mesh, CENTRES[name], n_random, n_vertex, n_edge)
    tests = ("watertight", "lecture") if lecture else ("watertight",)
    report = {}
    for family, rays in families.items():
        report[family] = {tri: misses(mesh, rays, tri, accel_kind) for tri in tests}
    print(f"\n{name} accel={accel_kind}: misses (nearest, any) per family:", report)
    for family, counts in report.items():
        assert counts["watertight"] == (0, 0), (family, counts)
    return report


#: Structures that test (nearly) every triangle per ray get fewer rays in the always-run tests.
BRUTE = {"none", "bounds"}


@pytest.mark.parametrize("name", list(CENTRES))
@pytest.mark.parametrize("accel_kind", accel.available())
def test_watertight_small(name, accel_kind):
    counts = (300, 300, 300) if accel_kind in BRUTE else (10_000, 1_000, 1_000)
    report = _run(name, accel_kind, *counts)
    # The rays at vertices and edges are hard: the lecture's test lets some through
    assert report["vertex"]["lecture"][0] + report["edge"]["lecture"][0] > 0


@pytest.mark.parametrize("name", list(CENTRES))
def test_inside_rays_cross_an_odd_number_of_times(name):
    """all_hits from inside a closed mesh: an odd count of crossings, the first one leaving."""
    mesh = mesh_at(name)
    options = TraceOptions(triangle="watertight")
    for family, rays in family_rays(mesh, CENTRES[name], 2000, 1000, 1000, seed=3).items():
        events = mesh.all_hits(rays, options)
        assert (events.count % 2 == 1).all(), family
        assert events.inside0.all(), family
        assert not events.entering[:, 0].any(), family


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CENTRES))
@pytest.mark.parametrize("accel_kind", sorted(set(accel.available()) - BRUTE))
def test_watertight_full(name, accel_kind):
    """The issue's counts: 100,000 random, 10,000 vertex and 10,000 edge rays."""
    _run(name, accel_kind, 100_000, 10_000, 10_000)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CENTRES))
@pytest.mark.parametrize("accel_kind", sorted(BRUTE))
def test_watertight_brute_force(name, accel_kind):
    """3,000 random, 1,000 vertex and 1,000 edge rays for the structures that test
    every triangle for rays from inside (``bounds`` is one box around the mesh,
    which they all meet): the issue's full counts take about five minutes each
    there, and the kernels' results are the same whatever structure calls them
    (tests/test_accel.py). The lecture's test is not counted here (half the time, printed only:
    docs/robustness.md's lecture figures are the full counts through the trees)."""
    _run(name, accel_kind, 3_000, 1_000, 1_000, lecture=False)
