"""The item buffer's camera-ray hits are the BVH traversal's, per pixel, to the last bit.

Every test compares :func:`rtcore.itembuffer.frame_hits` with :meth:`Scene.intersect` over
the same camera rays (every field of the hit records) on the accel tests' random scenes and
on traps built to break a projection: vertices and edges on pixel centres, slivers,
degenerate and overflowing triangles, items crossing the eye's plane, huge coordinates,
negative-scale and sheared instances, shifted and orthographic cameras, clipping planes,
cut-outs. ``fallback == 0`` says the margins held (no pixel needed the safety net).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rtcore import itembuffer
from rtcore.itembuffer import clusters
from rtcore.camera import Camera, PanoramicCamera
from rtcore.shapes.instance import Instance
from rtcore.rays import TraceOptions
from rtcore.scene import Scene
from rtcore.shapes.mesh import Mesh
from tests.scenes_random import random_scene

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "addon"))

from rtcore_blender.alpha_clip import clip_triangles  # noqa: E402

FIELDS = ("t", "prim", "uv", "normal", "shading_normal", "obj", "instance")
TESTS = ("lecture", "watertight")


def assert_same_hits(scene, camera, options, region=None):
    """The item buffer's frame equals the traversal's at every pixel of the region, every field."""
    frame = itembuffer.frame_hits(scene, camera, options, region)
    x0, y0, x1, y1 = region or (0, 0, camera.width, camera.height)
    ys, xs = np.mgrid[y0:y1, x0:x1]
    xs, ys = xs.ravel(), ys.ravel()
    got_hits, reference = frame.at(xs, ys), scene.intersect(camera.rays(xs, ys), options)
    for name in FIELDS:
        got, want = getattr(got_hits, name), getattr(reference, name)
        differ = np.flatnonzero(~((got == want) | (np.isnan(got) & np.isnan(want))).reshape(len(got), -1).all(1))
        assert not len(differ), f"{name}: {len(differ)} of {len(got)} pixels differ, first {differ[:5]}"
    assert frame.counts["fallback"] == 0, frame.counts
    frame.hits = got_hits  # the whole region's, for the callers' checks
    return frame


def blender_camera(eye, target, res=(64, 48), float32=False, **settings):
    """A Blender camera at ``eye`` looking at ``target`` (z up); ``float32``: its matrix rounded
    as Blender stores it (the frame then is orthogonal only to ~1e-8)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    back = (eye - target) / np.linalg.norm(eye - target)
    right = np.cross((0, 0, 1.0), back)
    right /= np.linalg.norm(right)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2], M[:3, 3] = right, np.cross(back, right), back, eye
    if float32:
        M = M.astype(np.float32).astype(np.float64)
    return Camera.blender(M, res_x=res[0], res_y=res[1], **settings)


# -- the random scenes of the accel tests ------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("triangle", TESTS)
def test_random_scenes(seed, triangle):
    scene, camera = random_scene(seed, 64, 48)
    frame = assert_same_hits(scene, camera, TraceOptions(triangle=triangle))
    assert frame.hits.hit.mean() > 0.2


@pytest.mark.parametrize("seed", range(3))
def test_random_scenes_through_blender_cameras(seed):
    scene, _ = random_scene(seed, 64, 48)
    rng = np.random.default_rng(seed)
    for settings in ({"shift_x": 0.2, "shift_y": -0.1, "sensor_fit": "VERTICAL"},
                     {"type": "ORTHO", "ortho_scale": 9.0, "shift_x": -0.15},
                     {"clip_start": 9.0, "clip_end": 13.0, "lens": 30.0}):
        eye = (rng.uniform(-4, 4), rng.uniform(-12, -9), rng.uniform(3, 7))
        assert_same_hits(scene, blender_camera(eye, (0, 1, 0.8), **settings), TraceOptions())


def test_a_region_of_the_image():
    scene, camera = random_scene(3, 64, 48)
    assert_same_hits(scene, camera, TraceOptions(), region=(10, 7, 50, 30))


# -- traps ----------------------------------------------------------------------------------------


def pixel_lattice_camera(width=32, height=24):
    """An orthographic camera whose pixel samples lie at integer (x, y) of the world's z = 0 plane."""
    M = np.eye(4)
    M[:3, 3] = (width / 2, height / 2, 10.0)  # looking down -z, Right +x, Up +y
    return Camera.blender(M, res_x=width, res_y=height, type="ORTHO", ortho_scale=float(width),
                          sample_offset=(0.5, 0.5), clip_start=0.1, clip_end=100.0)


@pytest.mark.parametrize("triangle", TESTS)
def test_vertices_and_edges_on_pixel_centres(triangle):
    camera = pixel_lattice_camera()
    # Pixel (x, y)'s sample is at world (x + 0.5, 23.5 - y): a grid with vertices on the samples
    grid = Mesh.grid_plane(16, 12, size=1.0)
    verts = grid.vertices * (16, 12, 1) + (8.5, 6.5, 0)
    verts = verts * (1, 1, 0) + (0, 0, 1.0)
    scene = Scene()
    scene.add(Mesh(verts, grid.faces), index=1)
    # A fan around a vertex on a sample, at the same depth
    fan = np.array([[10.5, 10.5, 1], [14.5, 10.5, 1], [10.5, 14.5, 1], [6.5, 10.5, 1], [10.5, 6.5, 1]])
    scene.add(Mesh(fan, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]]), index=2)
    assert_same_hits(scene, camera, TraceOptions(triangle=triangle))
    # The same through a perspective camera, vertices on its samples' lines
    persp = blender_camera((8.0, 6.0, 12.0), (8.0, 6.001, 0.0), res=(40, 30))
    assert_same_hits(scene, persp, TraceOptions(triangle=triangle))


def cull_cluster_by_cluster(monkeypatch, cluster: int):
    """Clusters of ``cluster`` triangles, each mesh in 40 depth batches, every batch after the
    first culled against the max-depth pyramid (built afresh)."""
    from rtcore import tolerances

    monkeypatch.setattr(tolerances, "ITEM_BUFFER_CLUSTER_SIZE", cluster)
    monkeypatch.setattr(tolerances, "ITEM_BUFFER_CULL_MIN", 1)
    monkeypatch.setattr(tolerances, "ITEM_BUFFER_DEPTH_BATCHES", 40)
    monkeypatch.setattr(clusters, "_CACHE", clusters.weakref.WeakKeyDictionary())


@pytest.mark.parametrize("cluster", [1, 4])
def test_clusters_culled_to_the_pixel(monkeypatch, cluster):
    """A grid peeking out from behind a nearer one by one column of pixel samples (its edge on
    them), on the left and on the right, culled cluster by cluster in many depth batches: the
    clusters' windows must hold that column (a window one pixel short on the right loses it)."""
    camera = pixel_lattice_camera()
    grid = Mesh.grid_plane(32, 24, size=1.0)  # cells of half a pixel: windows of one column at the edges
    scene = Scene()
    for dx, z, index in ((0.5, 1.0, 1), (0.0, 0.995, 2), (1.25, 0.99, 3)):  # front, behind left, behind right
        verts = grid.vertices * (16, 12, 0) + (8.5 + dx, 6.5, z)
        scene.add(Mesh(verts, grid.faces), index=index)
    cull_cluster_by_cluster(monkeypatch, cluster)
    for triangle in TESTS:
        frame = assert_same_hits(scene, camera, TraceOptions(triangle=triangle))
        assert {0, 1, 2} <= set(np.unique(frame.hits.obj).tolist())  # every grid seen


@pytest.mark.parametrize("cluster", [1, 4])
def test_clusters_culled_at_a_pyramid_cell_edge(monkeypatch, cluster):
    """A grid behind a quad peeking out by one pixel column or row on each of its four sides,
    each at a cell edge of the max-depth pyramid (columns 3 and 28, rows 3 and 20: cells of 4
    pixels begin at 4 and 28, 4 and 20), the quad's pixels sure (no sample on its edges): a
    cluster's window one pixel short on any side is culled against the quad's cells alone, and
    that side's pixels lose the grid (on the left and at the top the test above cannot see it:
    there the short window stays in the cell of the pixel it lost)."""
    camera = pixel_lattice_camera()  # pixel (x, y)'s sample at world (x + 0.5, 23.5 - y)
    scene = Scene()
    quad = [[4.0, 4.0, 1.0], [28.0, 4.0, 1.0], [28.0, 20.0, 1.0], [4.0, 20.0, 1.0]]
    scene.add(Mesh(quad, [[0, 1, 2], [0, 2, 3]]), index=1)  # samples of columns 4-27, rows 4-19
    grid = Mesh.grid_plane(51, 36, size=1.0)  # cells of half a pixel, samples inside them
    verts = grid.vertices * (25.5, 18.0, 0) + (16.0, 11.75, 0.99)  # columns 3-28, rows 3-20
    scene.add(Mesh(verts, grid.faces), index=2)
    cull_cluster_by_cluster(monkeypatch, cluster)
    for triangle in TESTS:
        frame = assert_same_hits(scene, camera, TraceOptions(triangle=triangle))
        obj = frame.hits.obj.reshape(24, 32)
        assert (obj[3, 3:29] == 1).all() and (obj[20, 3:29] == 1).all()  # the rows peeking out
        assert (obj[3:21, 3] == 1).all() and (obj[3:21, 28] == 1).all()  # the columns
        assert (obj[4:20, 4:28] == 0).all()


@pytest.mark.parametrize("triangle", TESTS)
def test_slivers_degenerate_and_overflowing_triangles(triangle):
    rng = np.random.default_rng(7)
    n = 300
    A = rng.uniform(-2, 2, (n, 3))
    B = A + rng.uniform(-2, 2, (n, 3))
    C = A + (B - A) * rng.uniform(0, 1, (n, 1)) + rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-14, -4, (n, 1))
    C[:20] = A[:20] + (B[:20] - A[:20]) * 0.5  # collinear: degenerate
    C[20:30] = A[20:30]  # repeated vertex
    verts = np.concatenate((A, B, C))
    faces = np.stack((np.arange(n), np.arange(n) + n, np.arange(n) + 2 * n), axis=1)
    scene = Scene()
    scene.add(Mesh(verts, faces), index=1)
    camera = Camera.look_at((0.3, -9, 1.1), (0, 0, 0), width=64, height=48)
    assert_same_hits(scene, camera, TraceOptions(triangle=triangle))
    # Coordinates so large that the triangles' squared sizes overflow (the BVH's float32 node
    # tests overflow there too: the reference is brute force)
    scene.add(Mesh([[1e150, 0, 0], [0, 1e150, 0], [0, 0, 1e150]], [[0, 1, 2]]), index=2)
    scene.add(Mesh([[-1e150, 1e150, 0], [1e150, 1e150, 0], [0, 1e150, 1e150]], [[0, 1, 2]]), index=3)
    assert_same_hits(scene, camera, TraceOptions(triangle=triangle, accel="none"))


@pytest.mark.parametrize("triangle", TESTS)
def test_items_crossing_the_eye_plane(triangle):
    scene = Scene()
    # A room around the camera, a floor running far behind it, a sphere through the eye's plane
    scene.add(Mesh.cube(8.0), index=1)
    scene.add(Mesh.grid_plane(6, 6, size=40.0, center=(0, 0, -1.0)), index=2)
    scene.add(Mesh.icosphere(3, radius=1.5, center=(0.5, 0.2, 0.3)), index=3)
    for camera in (Camera.look_at((0, 0, 0.2), (0, 5, 0.1), width=48, height=36, fov_deg=100),
                   blender_camera((0.1, 0.3, 0.4), (3, 5, 0), res=(48, 36), clip_start=0.05),
                   blender_camera((0.1, 0.3, 0.4), (3, 5, 0), res=(48, 36), clip_start=1.2, clip_end=3.0)):
        frame = assert_same_hits(scene, camera, TraceOptions(triangle=triangle))
        assert frame.hits.hit.all()


@pytest.mark.parametrize("triangle", TESTS)
def test_a_floor_triangle_reaching_behind_the_eye(triangle):
    # Its corner behind the eye projects above the horizon: unclipped, its screen bounds would
    # miss the floor at the bottom of the image
    scene = Scene()
    scene.add(Mesh([[-20, 30, -1], [20, 30, -1], [0, -5, -1]], [[0, 1, 2]]), index=1)
    scene.add(Mesh([[-3, 4, -1], [3, 4, 2], [0, -6, 0.2]], [[0, 1, 2]]), index=2)
    for camera in (Camera.look_at((0, 0, 0.5), (0, 10, 0.2), width=40, height=30),
                   blender_camera((0, 0, 0.5), (0, 10, 0.2), res=(40, 30), clip_start=0.01)):
        frame = assert_same_hits(scene, camera, TraceOptions(triangle=triangle))
        assert frame.hits.hit[-40:].all()  # the bottom row sees the floor


def test_huge_coordinates():
    offset = np.array([3e7, -2e7, 1e7])
    scene = Scene()
    scene.add(Mesh.icosphere(3, radius=1.0, center=offset), index=1)
    scene.add(Mesh.cube(0.7, center=offset + (1.0, 0.5, 0.2)), index=2)
    camera = Camera.look_at(offset + (0.2, -6, 1.0), offset, width=48, height=36)
    for triangle in TESTS:
        assert_same_hits(scene, camera, TraceOptions(triangle=triangle))


def test_negative_scale_and_sheared_instances():
    rng = np.random.default_rng(3)
    parts = [Mesh.icosphere(2, radius=0.5), Mesh.cube(0.8)]
    scene = Scene()
    for k in range(60):
        M = np.eye(4)
        M[:3, :3] = np.diag(rng.choice([-1, 1], 3) * rng.uniform(0.3, 1.2, 3))
        M[:3, :3] = M[:3, :3] @ (np.eye(3) + np.triu(rng.uniform(-0.8, 0.8, (3, 3)), 1))  # shear
        M[:3, 3] = rng.uniform(-4, 4, 3)
        inner = Instance(parts[k % 2], M)
        scene.add(inner if k % 3 else Instance(inner, np.diag([1.0, -1.0, 1.0, 1.0])), index=k + 1)
    scene.add(Mesh.cube(1.0, center=(0, 0, 6)), index=99)  # a plain mesh beside them
    camera = Camera.look_at((1, -14, 4), (0, 0, 0), width=64, height=48)
    for triangle in TESTS:
        assert_same_hits(scene, camera, TraceOptions(triangle=triangle))


def test_shifted_orthographic_and_clipped_cameras():
    scene = Scene()
    scene.add(Mesh.icosphere(3, radius=1.0), index=1)
    scene.add(Mesh.uv_sphere(24, 12, radius=0.6, center=(1.2, -0.4, 0.5), smooth=True), index=2)
    settings = [
        {"shift_x": 0.3, "shift_y": 0.2},
        {"sensor_fit": "VERTICAL", "lens": 35.0, "shift_y": -0.25},
        {"type": "ORTHO", "ortho_scale": 3.0, "shift_x": 0.1, "shift_y": -0.2},
        {"type": "ORTHO", "ortho_scale": 4.0, "clip_start": 4.6, "clip_end": 5.4},
        {"clip_start": 4.7, "clip_end": 5.3},
    ]
    for s in settings:
        for float32 in (False, True):
            camera = blender_camera((0.3, -5.2, 0.4), (0.1, 0.2, 0.05), res=(50, 40), float32=float32, **s)
            assert_same_hits(scene, camera, TraceOptions())


def test_cut_outs():
    # A grid's triangles clipped by the iso-line of a checker-like alpha (the exporter's cut-outs)
    grid = Mesh.grid_plane(12, 12, size=4.0)
    corners = np.take(grid.vertices, grid.faces, axis=0)
    alpha = np.sin(3 * corners[..., 0]) * np.cos(2 * corners[..., 1]) * 0.5 + 0.5
    source, bary = clip_triangles(alpha, 0.5)
    pieces = np.einsum("mcj,mjk->mck", bary, corners[source])
    scene = Scene()
    scene.add(Mesh(pieces.reshape(-1, 3), np.arange(3 * len(pieces)).reshape(-1, 3)), index=1)
    scene.add(Mesh.cube(3.0, center=(0, 0, -2)), index=2)
    camera = blender_camera((1.0, -4.0, 5.0), (0, 0, 0), res=(64, 48))
    for triangle in TESTS:
        assert_same_hits(scene, camera, TraceOptions(triangle=triangle))


def test_the_choice():
    scene, camera = random_scene(0, 40, 30)
    assert itembuffer.choose(scene, camera, ["depth"], "auto") == "item-buffer"
    assert itembuffer.choose(scene, camera, ["depth"], "traverse") == "traverse"
    assert itembuffer.choose(scene, camera, ["depth", "visits"], "item-buffer") == "traverse"  # counters
    dense = Scene()
    dense.add(Mesh.icosphere(6))  # 20,480 triangles on 40x30 pixels: 17 a pixel
    assert itembuffer.choose(dense, camera, ["depth"], "auto") == "traverse"
    # Panoramic cameras have no view plane: always the traversal
    pano = PanoramicCamera((0, 0, 0), (0, 1, 0), (1, 0, 0), (0, 0, 1), width=40, height=30)
    assert itembuffer.choose(scene, pano, ["depth"], "item-buffer") == "traverse"
    with pytest.raises(ValueError, match="camera_rays='fast'"):
        itembuffer.choose(scene, camera, ["depth"], "fast")


def test_the_safety_net_traces_a_pixel_whose_sure_bound_breaks(monkeypatch):
    """Records lost after the cut (as if a sure pair had missed) send their pixels to the traversal."""
    from rtcore.itembuffer import exact

    scene, camera = random_scene(1, 48, 36)
    nearest = exact.batch_nearest

    def losing_every_other(*args):
        rows, hits = nearest(*args)
        keep = np.arange(len(rows)) % 2 == 0
        return rows[keep], hits.subset(keep)

    monkeypatch.setattr(exact, "batch_nearest", losing_every_other)
    frame = itembuffer.frame_hits(scene, camera, TraceOptions())
    assert frame.counts["fallback"] > 0
    monkeypatch.setattr(exact, "batch_nearest", nearest)
    xs, ys = camera.pixel_grid()
    got, want = frame.at(xs, ys), scene.intersect(camera.rays(xs, ys), TraceOptions())
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)


def test_chunks_of_members_and_of_faces(monkeypatch):
    """Small chunks (a mesh in parts, instances a few at a time), one depth batch or many, each
    culled by the max-depth pyramid, clusters of 1 to 128 triangles: same hits."""
    from rtcore import tolerances

    scene = Scene()
    # A ground of two big triangles first: nearest first, it caps the pixels behind the cubes
    scene.add(Mesh.grid_plane(1, 1, size=40.0), index=1)
    cube = Mesh.cube(0.8)
    for k in range(24):
        M = np.eye(4)
        M[:3, 3] = (k % 6 - 2.5, 1 + k // 6 * 1.5, 0.35)
        scene.add(Instance(cube, M), index=2 + k)
    camera = Camera.look_at((0.5, -6, 2.5), (0, 3, 0), width=64, height=48)
    monkeypatch.setattr(tolerances, "ITEM_BUFFER_CULL_MIN", 1)  # the max-depth pyramid culls every batch
    for chunk, batches, cluster in ((7, 1, 128), (50, 5, 3), (1 << 17, 3, 1), (1 << 17, 3, 128)):
        monkeypatch.setattr(tolerances, "ITEM_BUFFER_TRIANGLES_CHUNK", chunk)
        monkeypatch.setattr(tolerances, "ITEM_BUFFER_CLUSTER_SIZE", cluster)
        monkeypatch.setattr(clusters, "_CACHE", clusters.weakref.WeakKeyDictionary())
        monkeypatch.setattr(tolerances, "ITEM_BUFFER_DEPTH_BATCHES", batches)
        frame = assert_same_hits(scene, camera, TraceOptions())
        assert len(np.unique(frame.hits.obj)) == 26  # every cube seen, and the ground


@pytest.mark.parametrize("triangle", TESTS)
@pytest.mark.parametrize("budget", (1 << 16, 64, 7))
def test_windows_larger_than_a_chunk_of_pairs(monkeypatch, triangle, budget):
    """A triangle whose screen window holds more pixels than a chunk of pairs is tested a few
    of its window's rows at a time: each row block's candidates are its own rows' (a wall
    filling the view; a chunk of 64 or 7 pairs: windows of 16x8 and more go in row blocks,
    the walls' of many; 1 << 16 at 640x480, as a frame renders)."""
    from rtcore import tolerances

    scene = Scene()
    wall = np.array([[-3, -1, -2], [3, -1, -2], [3, -1, 2], [-3, -1, 2.0]])
    scene.add(Mesh(wall, np.array([[0, 1, 2], [0, 2, 3]])), index=1)
    scene.add(Mesh.cube(0.5), index=2)
    size = (640, 480) if budget == 1 << 16 else (64, 48)
    camera = Camera.look_at((0.4, -3, 0.2), (0, 0, 0), fov_deg=54.2, width=size[0], height=size[1])
    monkeypatch.setattr(tolerances, "ITEM_BUFFER_PAIRS_CHUNK", budget)
    frame = assert_same_hits(scene, camera, TraceOptions(triangle=triangle))
    assert frame.counts["candidates"] >= size[0] * size[1]  # (the wall is everywhere)


def test_the_screen_rays_are_the_cameras():
    """The item buffer's rays, made per column and per row, are :meth:`Camera.rays`' to the last
    bit for every kind of camera (the re-test would differ from the traversal by their bits)."""
    from rtcore.itembuffer.screen import Screen

    cameras = [Camera.look_at((0.3, -9, 1.1), (0, 0, 0), width=37, height=23),
               Camera.look_at((0.3, -9, 1.1), (0, 0, 0), width=37, height=23, shift=(0.01, -0.02),
                              sample_offset=(0.25, 0.75)),
               Camera.look_at((0.3, -9, 1.1), (0, 0, 0), width=37, height=23, orthographic=True),
               # A view plane so wide that its vectors overflow: zero directions, as normalize() makes them
               Camera((0, 0, 0), (0, 1, 0), (1, 0, 0), (0, 0, 1), ProjDist=1.0, Wp=1e308, Hp=1.0, width=9, height=5)]
    for settings in ({"shift_x": 0.2, "shift_y": -0.1, "sensor_fit": "VERTICAL"}, {"clip_start": 0.3, "clip_end": 50.0},
                     {"type": "ORTHO", "ortho_scale": 9.0, "shift_x": -0.15},
                     {"type": "ORTHO", "ortho_scale": 4.0, "clip_start": 1.0, "clip_end": 20.0}):
        cameras.append(blender_camera((1.3, -7.1, 2.2), (0, 1, 0.8), res=(41, 29), float32=True, **settings))
    for camera in cameras:
        ys, xs = np.divmod(np.arange(camera.width * camera.height)[::3], camera.width)
        with np.errstate(over="ignore", invalid="ignore"):
            got, want = Screen.of(camera).rays(xs, ys), camera.rays(xs, ys)
        for name in ("origins", "directions", "tmin", "tmax"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)


def test_the_size_tables_are_their_arithmetic():
    """The window sizes' ranks and ``ceil(log2)`` read from tables are the arithmetic's, for every
    size the tables hold and beyond them (then the arithmetic itself)."""
    from rtcore.itembuffer import raster

    sizes = np.r_[np.arange(raster._TABLE_SIZES), raster._TABLE_SIZES, 40_000, 1 << 20]
    for table, twin in ((raster._CEIL_LOG2, raster.ceil_log2), (raster._SIZE_RANK, raster.size_rank)):
        np.testing.assert_array_equal(raster._looked_up(table, twin, sizes), twin(sizes))
        np.testing.assert_array_equal(raster._looked_up(table, twin, sizes[:-3]), twin(sizes[:-3]))
    wx, wy = np.arange(1, 300), np.arange(299, 0, -1)
    oriented = wx % 3 == 0
    want = ((oriented.astype(np.int64) * 64 + raster.size_rank(wx)) * 64 + raster.size_rank(wy)).astype(np.int16)
    np.testing.assert_array_equal(raster._size_key(wx, wy, oriented), want)
