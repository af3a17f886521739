"""Point clouds (:class:`Spheres`) and strands (:class:`Curves`) against slow obvious twins, ray by ray.

* ``Spheres`` against a scene of one :class:`Sphere` object per point: the same
  kernels on the same numbers, so ``t``, normal and ``uv`` must agree to the last
  bit for every structure and both sphere methods (``uv`` to an ulp of arctan2's
  SIMD loop; ``prim`` must be the object's index); ``all_hits`` and ``contains`` against a CSG union of the spheres.
* ``Curves`` against each segment built from the library's other shapes, a CSG
  union of its two end :class:`Sphere` objects and the clipped §9 cone (or
  cylinder) :class:`Quadric` under an :class:`Instance`: independent arithmetic,
  so ``t`` agrees to 1e-9 (relative) and hit or miss exactly, rays whose hit is
  ambiguous at double precision aside (none occur at these seeds: counted).
"""

from __future__ import annotations

import gc

import numpy as np
import pytest

from rtcore import CSG, Instance, Quadric, Scene, Sphere, render
from rtcore.camera import Camera
from rtcore.accel import available
from rtcore.rays import SPHERE_METHODS, Rays, TraceOptions
from rtcore.shapes.curves import Curves
from rtcore.shapes.mesh import Mesh
from rtcore.shapes.plane import Plane
from rtcore.shapes.spheres import Spheres

OPTIONS = [TraceOptions(accel=a, sphere=s) for a in available() for s in SPHERE_METHODS]
IDS = [f"{o.accel}-{o.sphere}" for o in OPTIONS]


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def seeded_rays(rng, n, targets, spread=4.0):
    """Half the rays from anywhere in a cube (some start inside the primitives), half aimed
    from afar at random points near ``targets`` (P, 3); a few along the axes."""
    O = rng.uniform(-spread, spread, (n, 3))
    D = unit(rng.normal(size=(n, 3)))
    aimed = np.arange(n // 2, n)
    goal = targets[rng.integers(0, len(targets), len(aimed))] + rng.normal(scale=0.2, size=(len(aimed), 3))
    O[aimed] = goal - unit(rng.normal(size=(len(aimed), 3))) * rng.uniform(3, 8, (len(aimed), 1))
    D[aimed] = unit(goal - O[aimed])
    D[: n // 10] = np.eye(3)[rng.integers(0, 3, n // 10)] * rng.choice([-1.0, 1.0], (n // 10, 1))
    return Rays(O, D)


def union(shapes):
    out = shapes[0]
    for s in shapes[1:]:
        out = CSG("union", out, s)
    return out


def assert_events_equal(a, b, exact=True):
    """Same crossings (t, direction, normal where real) and inside0."""
    assert a.t.shape == b.t.shape
    real = np.isfinite(a.t)
    assert np.array_equal(real, np.isfinite(b.t))
    assert np.array_equal(a.entering[real], b.entering[real])
    assert np.array_equal(a.inside0, b.inside0)
    if exact:
        assert np.array_equal(a.t[real], b.t[real])
        assert np.array_equal(a.normal[real], b.normal[real])
    else:
        np.testing.assert_allclose(a.t[real], b.t[real], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(a.normal[real], b.normal[real], atol=1e-7)


# -- Spheres ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cloud():
    rng = np.random.default_rng(10)
    n = 60
    centers = rng.uniform(-2, 2, (n, 3))
    radii = rng.uniform(0.05, 0.7, n)
    scene = Scene()
    for c, r in zip(centers, radii):
        scene.add(Sphere(c, r))
    rays = seeded_rays(rng, 4000, centers)
    return Spheres(centers, radii), scene, rays, [Sphere(c, r) for c, r in zip(centers, radii)]


@pytest.mark.parametrize("options", OPTIONS, ids=IDS)
def test_spheres_equal_separate_sphere_objects(cloud, options):
    spheres, scene, rays, _ = cloud
    got = spheres.intersect(rays, options)
    want = scene.intersect(rays, options)
    assert 0.2 < got.hit.mean() < 0.9
    assert np.array_equal(got.t, want.t)
    assert np.array_equal(got.prim, want.obj)
    assert np.array_equal(got.normal, want.normal)
    assert np.array_equal(got.shading_normal, want.shading_normal)
    # uv goes through arctan2 and arccos, whose SIMD loops may round an element differently
    # by its place in the batch (one ulp): t and normals are exact, uv within 2 ulps of 1
    np.testing.assert_allclose(got.uv, want.uv, rtol=0, atol=4.5e-16)
    assert np.array_equal(spheres.occluded(rays, options), scene.occluded(rays, options))


@pytest.mark.parametrize("options", OPTIONS[::3], ids=IDS[::3])
def test_spheres_all_hits_are_the_union(cloud, options):
    spheres, _, rays, separate = cloud
    got = spheres.all_hits(rays, options)
    assert got.inside0.any() and (got.count >= 4).any()
    assert_events_equal(got, union(separate).all_hits(rays, options))
    # From outside the union its first crossing is the nearest hit (inside, a sphere's
    # surface within another is no crossing of the union)
    outside = ~got.inside0
    assert np.array_equal(got.first().t[outside], spheres.intersect(rays, options).t[outside])


def test_spheres_contains_is_the_union(cloud):
    spheres, _, _, separate = cloud
    points = np.random.default_rng(11).uniform(-3, 3, (5000, 3))
    inside = spheres.contains(points)
    assert 0.01 < inside.mean() < 0.5
    assert np.array_equal(inside, union(separate).contains(points))


def test_spheres_render_as_sphere_objects(cloud):
    spheres, _, _, separate = cloud
    camera = Camera.look_at(eye=(0, -9, 3), target=(0, 0, 0), up=(0, 0, 1), fov_deg=40, width=48, height=36)
    matrix = np.eye(4)
    matrix[:3, 3] = (0.5, 0, 0)
    one = Scene()
    one.add(Instance(spheres, matrix), name="cloud", index=3)
    many = Scene()
    for s in separate:
        many.add(Instance(s, matrix), index=3)
    a = render(one, camera, passes=("depth", "index", "normal"))
    b = render(many, camera, passes=("depth", "index", "normal"))
    assert (a["index"] == 3).mean() > 0.1
    for name in ("depth", "index", "normal"):
        assert np.array_equal(a[name], b[name]), name


def test_100k_spheres_make_no_object_per_point():
    rng = np.random.default_rng(12)
    n = 100_000
    gc.collect()
    before = len(gc.get_objects())
    spheres = Spheres(rng.uniform(-1, 1, (n, 3)), rng.uniform(0.001, 0.01, n))
    spheres.prepare(TraceOptions())
    hits = spheres.intersect(seeded_rays(rng, 2000, spheres.centers[:100]))
    gc.collect()
    assert len(gc.get_objects()) - before < 2000
    assert hits.hit.any() and spheres.bounds().shape == (2, 3)


def test_spheres_bad_input_is_one_line():
    with pytest.raises(ValueError, match=r"^Spheres radii: expected positive values"):
        Spheres([[0, 0, 0]], [0.0])
    with pytest.raises(ValueError, match=r"^Spheres centers: expected shape \(N, 3\), got \(2,\)"):
        Spheres([0, 0], 1.0)
    with pytest.raises(ValueError, match=r"^Spheres centers: holds NaN"):
        Spheres([[0, np.nan, 0]], 1.0)
    with pytest.raises(ValueError, match=r"^Spheres radii: 2 radii for 1 centers"):
        Spheres([[0, 0, 0]], [1.0, 2.0])


# -- Curves -----------------------------------------------------------------------------------


def _frame(axis):
    helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = unit(np.cross(axis, helper))
    return e1, np.cross(axis, e1)


def twin_segment(A, B, ra, rb, cap_a=True, cap_b=True):
    """The round segment from the library's own shapes: two spheres and a clipped §9 cone
    (cylinder when ``ra = rb``) along the axis, placed by an instance; a flat end
    (``cap_a``/``cap_b`` False) has no sphere and the clip box ends at that point."""
    L = np.linalg.norm(B - A)
    nested = not L > abs(ra - rb)
    parts = [Sphere(C, r) for C, r, cap in ((A, ra, cap_a), (B, rb, cap_b)) if r > 0 and (cap or nested)]
    if not nested:
        axis = (B - A) / L
        s = (ra - rb) / L
        c = np.sqrt(1 - s * s)
        R = max(ra, rb) / c * 1.01  # the cone at a flat end is ra / cos α wide
        clip = [[-R, -R, ra * s if cap_a else 0.0], [R, R, L + rb * s if cap_b else L]]
        if s == 0:
            body = Quadric.cylinder(ra, axis="z", clip=clip)
        else:
            body = Quadric.cone(slope=abs(s) / c, apex=(0, 0, ra / s), axis="z", clip=clip)
        M = np.eye(4)
        M[:3, 0], M[:3, 1] = _frame(axis)
        M[:3, 2], M[:3, 3] = axis, A
        parts.append(Instance(body, M))
    return union(parts)


@pytest.fixture(scope="module", params=["open", "flat", "round"])
def strands(request):
    ends = request.param
    rng = np.random.default_rng(20)
    points = np.cumsum(rng.normal(scale=0.6, size=(16, 3)), axis=0)
    points -= points.mean(axis=0)
    radii = rng.uniform(0.05, 0.4, 16)
    radii[3] = radii[4] = 0.25  # a capsule
    points[8] = points[7] + (0.05, 0, 0)  # nested end spheres: the larger sphere
    radii[7], radii[8] = 0.4, 0.1
    radii[15] = 0.0  # a pointed tip, as particle hair's
    offsets = [0, 6, 7, 12, 16]  # curve 1 is a lone point
    curves = Curves(points, radii, offsets, ends=ends)
    segments = []
    for k in range(len(offsets) - 1):
        a, b = offsets[k], offsets[k + 1]
        if b - a == 1:
            segments.append(Sphere(points[a], radii[a]))
        pieces = [twin_segment(points[i], points[i + 1], radii[i], radii[i + 1],
                               ends == "round" or i > a, ends == "round" or i + 1 < b - 1)
                  for i in range(a, b - 1)]
        if ends != "round" and b - a > 1:
            # Flat and open strands are cut square at their end points: two half-spaces (§6)
            n_start, n_end = unit(points[a + 1] - points[a]), unit(points[b - 1] - points[b - 2])
            cuts = (Plane(-n_start, n_start @ points[a]), Plane(n_end, -(n_end @ points[b - 1])))
            # ... of the segments whose end spheres reach that end point
            def reaches(i, end):
                return min(np.linalg.norm(points[i] - points[end]), np.linalg.norm(points[i + 1] - points[end])) \
                    <= max(radii[i], radii[i + 1])
            for j, i in enumerate(range(a, b - 1)):
                if reaches(i, a):
                    pieces[j] = CSG("intersection", pieces[j], cuts[0])
                if reaches(i, b - 1):
                    pieces[j] = CSG("intersection", pieces[j], cuts[1])
        segments += pieces
    scene = Scene()
    for s in segments:
        scene.add(s)
    return curves, scene, segments, seeded_rays(rng, 4000, points)


def test_curves_segments(strands):
    curves = strands[0]
    assert len(curves) == 13
    assert curves.segment_curve.tolist() == [0] * 5 + [1] + [2] * 4 + [3] * 3


def open_twin_hits(curves, segments, rays, options):
    """The twin's nearest hits with open ends: its first crossing (CSG union of the segments) that
    does not lie on the plane of a curve's end point within the end's radius."""
    events = union(segments).all_hits(rays, options)
    P = rays.origins[:, None, :] + rays.directions[:, None, :] * np.where(np.isfinite(events.t), events.t, 0)[..., None]
    on_disc = np.zeros(events.t.shape, dtype=bool)
    for k in range(len(curves.offsets) - 1):
        a, b = curves.offsets[k], curves.offsets[k + 1]
        if b - a < 2:
            continue
        for end, inner in ((a, a + 1), (b - 1, b - 2)):
            axis = unit(curves.points[end] - curves.points[inner])
            d = P - curves.points[end]
            along = d @ axis
            across = np.linalg.norm(d - along[..., None] * axis, axis=-1)
            on_disc |= (np.abs(along) < 1e-9) & (across <= curves.radii[end] * 1.5 + 1e-9)
    wall = np.isfinite(events.t) & ~on_disc
    first = np.argmax(wall, axis=1)
    rows = np.arange(len(rays))
    t = np.where(wall.any(axis=1), events.t[rows, first], np.inf)
    normal = np.where(wall.any(axis=1)[:, None], events.normal[rows, first], 0.0)
    return t, normal


@pytest.mark.parametrize("options", OPTIONS, ids=IDS)
def test_curves_equal_their_twin(strands, options):
    curves, scene, segments, rays = strands
    got = curves.intersect(rays, options)
    if curves.ends == "open":
        t, normal = open_twin_hits(curves, segments, rays, options)
        assert (got.hit != scene.intersect(rays, options).hit).any()  # some rays do pass through an end
        assert np.array_equal(got.hit, np.isfinite(t))
        np.testing.assert_allclose(got.t[got.hit], t[got.hit], rtol=1e-9)
        np.testing.assert_allclose(got.normal, normal, atol=1e-7)
        assert np.array_equal(curves.occluded(rays, options), got.hit)
        return
    want = scene.intersect(rays, options)
    assert 0.2 < got.hit.mean() < 0.9
    assert np.array_equal(got.hit, want.hit)
    np.testing.assert_allclose(got.t[got.hit], want.t[got.hit], rtol=1e-9)
    np.testing.assert_allclose(got.normal, want.normal, atol=1e-7)
    assert np.array_equal(curves.occluded(rays, options), got.hit)
    assert np.array_equal(curves.occluded(rays, options), scene.occluded(rays, options))


@pytest.mark.parametrize("accel", ["none", "bvh"])
def test_curves_all_hits_and_contains(strands, accel):
    curves, _, segments, rays = strands
    options = TraceOptions(accel=accel)
    got = curves.all_hits(rays, options)
    assert got.inside0.any() and (got.count >= 4).any()
    assert_events_equal(got, union(segments).all_hits(rays, options), exact=False)
    points = np.random.default_rng(21).uniform(-3, 3, (5000, 3))
    inside = curves.contains(points)
    assert 0.005 < inside.mean() < 0.5
    assert np.array_equal(inside, union(segments).contains(points))


def test_capsule_along_its_axis():
    """Rays along a capsule's axis (the cone's quadratic vanishes): enter the cap sphere."""
    curves = Curves([[0, 0, 0], [0, 0, 2]], 0.5, ends="round")
    rays = Rays([[0, 0, -3], [0.3, 0, 5], [0.6, 0, -3], [0, 0, 1]], [[0, 0, 1], [0, 0, -1], [0, 0, 1], [0, 0, 1]])
    hits = curves.intersect(rays)
    np.testing.assert_allclose(hits.t[:2], [2.5, 5 - 2 - np.sqrt(0.25 - 0.09)], rtol=1e-12)
    assert not hits.hit[2]
    np.testing.assert_allclose(hits.t[3], 1.5, rtol=1e-12)  # from inside: leaves through the far cap
    np.testing.assert_allclose(hits.normal[:2], [[0, 0, -1], [0.6, 0, 0.8]], atol=1e-12)
    side = curves.intersect(Rays([[3, 0, 1]], [[-1, 0, 0]]))
    np.testing.assert_allclose(side.t, [2.5], rtol=1e-12)
    np.testing.assert_allclose(side.normal, [[1, 0, 0]], atol=1e-12)


def test_flat_ends_are_cut_at_the_end_points():
    """A flat end is cut square at the end point: along the axis the ray meets the end disc, with
    the axis as normal; beside the end it misses."""
    curves = Curves([[0, 0, 0], [0, 0, 2]], 0.5, ends="flat")
    rays = Rays([[0, 0, -3], [0.3, 0, 5], [0.3, 0, -0.2], [3, 0, 1]], [[0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0]])
    hits = curves.intersect(rays)
    np.testing.assert_allclose(hits.t, [3, 3, np.inf, 2.5], rtol=1e-12)
    np.testing.assert_allclose(hits.normal[[0, 1, 3]], [[0, 0, -1], [0, 0, 1], [1, 0, 0]], atol=1e-12)
    with pytest.raises(ValueError, match=r"^Curves ends: expected one of open, flat, round, got 'closed'"):
        Curves([[0, 0, 0], [1, 0, 0]], 1.0, ends="closed")


def test_open_ends_let_rays_through():
    """Cycles' 3D curves are open tubes at their ends (measured: a straight strand seen along its
    axis shows nothing, tilted 5° only its wall): a ray in through one end meets the inside of the
    wall, or leaves through the other end."""
    curves = Curves([[0, 0, 0], [0, 0, 2]], 0.5)
    assert curves.ends == "open"
    tilt = np.radians(5.0)
    rays = Rays([[0, 0, -3], [0.3, 0, 5], [3, 0, 1], [0.2, 0, -3], [0, 0, 1]],
                [[0, 0, 1], [0, 0, -1], [-1, 0, 0], [np.sin(tilt), 0, np.cos(tilt)], [1, 0, 0]])
    hits = curves.intersect(rays)
    # Through both ends; the side; in through the bottom, out through the wall; from inside
    assert not hits.hit[:2].any()
    np.testing.assert_allclose(hits.t[2:], [2.5, (0.5 - 0.2) / np.sin(tilt), 0.5], rtol=1e-12)
    np.testing.assert_allclose(hits.normal[2:], [[1, 0, 0], [1, 0, 0], [1, 0, 0]], atol=1e-12)
    assert np.array_equal(curves.occluded(rays), hits.hit)


def test_curves_bad_input_is_one_line():
    with pytest.raises(ValueError, match=r"^Curves radii: expected non-negative values"):
        Curves([[0, 0, 0], [1, 0, 0]], [1.0, -1.0])
    with pytest.raises(ValueError, match=r"^Curves offsets: expected 0 first, 2 last and increasing"):
        Curves([[0, 0, 0], [1, 0, 0]], 1.0, [0, 1, 1, 2])
    with pytest.raises(ValueError, match=r"^Curves offsets: expected a list of integers"):
        Curves([[0, 0, 0], [1, 0, 0]], 1.0, [0.0, 2.0])


# -- ribbons -------------------------------------------------------------------------------------


def ribbon_twin_t(curves, origin, direction, tangents):
    """One ray against the segments' ribbons built as triangle meshes for that ray: the quad
    ``A ± ra·wA, B ± rb·wB`` with ``w`` the unit vector across the ray and the tangent at that end."""
    rec = curves.records
    A, B, ra, rb = rec[:, 0:3], rec[:, 3:6], rec[:, 10], rec[:, 11]
    start = np.concatenate([np.arange(a, b - 1) for a, b in zip(curves.offsets[:-1], curves.offsets[1:])])
    wa = unit(np.cross(direction, tangents[start]))
    wb = unit(np.cross(direction, tangents[start + 1]))
    corners = np.concatenate((A + ra[:, None] * wa, B + rb[:, None] * wb, B - rb[:, None] * wb, A - ra[:, None] * wa))
    s = len(A)
    k = np.arange(s)
    # Cycles' split of the quad: (A + wa, B + wb, A - wa) and (B - wb, A - wa, B + wb)
    faces = np.concatenate((np.stack((k, k + s, k + 3 * s), 1), np.stack((k + 2 * s, k + 3 * s, k + s), 1)))
    return Mesh(corners, faces).intersect(Rays([origin], [direction]), TraceOptions(accel="none")).t[0]


def test_ribbons_equal_ray_facing_trapezoids():
    rng = np.random.default_rng(30)
    points = np.cumsum(rng.normal(scale=0.6, size=(12, 3)), axis=0)
    points -= points.mean(axis=0)
    radii = rng.uniform(0.1, 0.4, 12)
    radii[-1] = 0.0
    # Tangents: the polyline's own directions, turned a little (as a curve's tangent is)
    tangents = np.gradient(points, axis=0) + rng.normal(scale=0.2, size=(12, 3))
    curves = Curves(points, radii, [0, 5, 12], profile="ribbon", tangents=tangents)
    rays = seeded_rays(rng, 300, points)
    for options in (TraceOptions(accel="none"), TraceOptions(accel="bvh")):
        got = curves.intersect(rays, options)
        assert 0.2 < got.hit.mean() < 0.9
        want = np.array([ribbon_twin_t(curves, o, d, tangents) for o, d in zip(rays.origins, rays.directions)])
        assert np.array_equal(got.hit, np.isfinite(want))
        np.testing.assert_allclose(got.t[got.hit], want[got.hit], rtol=1e-9)
        assert np.array_equal(curves.occluded(rays, options), got.hit)
    # Rounded normals face the ray, unit; a ribbon holds nothing
    assert (np.einsum("ij,ij->i", got.normal[got.hit], rays.directions[got.hit]) <= 1e-12).all()
    np.testing.assert_allclose(np.linalg.norm(got.normal[got.hit], axis=1), 1.0, rtol=1e-12)
    assert not curves.contains(points).any()
    assert np.array_equal(curves.all_hits(rays).first().t, got.t)


# -- scene files -----------------------------------------------------------------------------------


def test_scene_file_round_trip(tmp_path):
    """Spheres and Curves go to a scene file (arrays in its .npz, as a mesh's) and render the same."""
    import json

    from rtcore import scenefile

    rng = np.random.default_rng(40)
    scene = Scene()
    scene.add(Spheres(rng.uniform(-1, 1, (500, 3)), rng.uniform(0.02, 0.1, 500)), name="cloud", index=1)
    strand = Curves(np.cumsum(rng.normal(scale=0.3, size=(20, 3)), axis=0), rng.uniform(0.02, 0.08, 20),
                    [0, 8, 20], profile="ribbon")
    scene.add(Instance(strand, np.diag([1.0, 1.0, 1.0, 1.0])), name="hair", index=2)
    camera = Camera.look_at(eye=(0, -6, 2), target=(0, 0, 0), up=(0, 0, 1), fov_deg=40, width=40, height=30)
    path = scenefile.save(scene, tmp_path / "points.json", camera)
    entries = json.loads(path.read_text())["shapes"]
    assert entries[0] == {"kind": "spheres", "centers": {"npz": "shape0.centers"}, "radii": {"npz": "shape0.radii"}}
    assert entries[1]["kind"] == "curves" and entries[1]["profile"] == "ribbon" and entries[1]["ends"] == "open"
    loaded, loaded_camera, _ = scenefile.load(path)
    again = loaded.objects[1].shape.shape
    assert np.array_equal(again.offsets, strand.offsets) and np.array_equal(again.records, strand.records)
    a = render(scene, camera, passes=("depth", "index"))
    b = render(loaded, loaded_camera, passes=("depth", "index"))
    assert (a["index"] > 0).mean() > 0.05
    for name in ("depth", "index"):
        assert np.array_equal(a[name], b[name]), name
