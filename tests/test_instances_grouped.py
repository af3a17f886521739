"""Instances of a shared shape traced a group at a time (rtcore.shapes.instances) equal the
per-object path (one call per object), per ray, to the last bit."""

import functools

import numpy as np
import pytest

from rtcore.scene import walk
from rtcore import CSG, Box, Camera, Hits, Instance, Mesh, Plane, Rays, Scene, Sphere, TraceOptions, render, stats, tolerances
from rtcore.shapes import instances


def _affine(rng, kind: str) -> np.ndarray:
    """A random world_from_object matrix of one kind."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if kind == "uniform":
        L = q * rng.uniform(0.2, 0.6)
    elif kind == "nonuniform":
        L = q @ np.diag(rng.uniform(0.1, 0.8, 3))
    elif kind == "negative":
        L = q @ np.diag(rng.uniform(0.2, 0.6, 3) * np.array([-1, 1, 1]))
    elif kind == "shear":
        L = q @ (np.diag(rng.uniform(0.2, 0.6, 3)) + np.triu(rng.uniform(-0.3, 0.3, (3, 3)), 1))
    elif kind == "singular":
        L = q @ np.diag([0.5, 0.0, 0.5])
    else:
        raise AssertionError(kind)
    M = np.eye(4)
    M[:3, :3] = L
    M[:3, 3] = rng.uniform(-2.5, 2.5, 3)
    return M


def _leaves():
    """Shared leaf shapes: a flat mesh, a smooth mesh with UVs, a sphere, a box, a CSG node."""
    ico = Mesh.icosphere(1)
    smooth = Mesh.uv_sphere(12, 6, smooth=True)
    csg = CSG("difference", Box((-1, -1, -1), (1, 1, 1)), Sphere((0.6, 0, 0), 0.7))
    return [ico, smooth, Sphere((0, 0, 0), 1.0), Box((-1, -1, -1), (1, 1, 1)), csg]


def random_instance_scene(seed: int, n_instances: int, ordinary: bool = True) -> Scene:
    """Many instances of a few shared shapes, with every kind of matrix, instances of
    instances (a shared inner instance and distinct ones), exact duplicates (ties), and
    ordinary objects (a bare mesh, a sphere, an unbounded plane) mixed in."""
    rng = np.random.default_rng(seed)
    leaves = _leaves()
    kinds = ["uniform", "nonuniform", "negative", "shear"]
    inner = Instance(leaves[0], _affine(rng, "nonuniform"))
    scene = Scene()
    for k in range(n_instances):
        # Every kind of matrix and chain in turn, random placements
        M = _affine(rng, "singular" if k % 7 == 6 else kinds[k % 4])
        if k % 8 in (0, 1):
            shape = Instance(inner, M)  # depth 2, a shared inner instance
        elif k % 8 == 2:
            shape = Instance(Instance(leaves[1], _affine(rng, "negative")), M)  # depth 2, its own inner
        else:
            shape = Instance(leaves[k % len(leaves)], M)
        scene.add(shape, name=f"inst{k}", index=k + 1)
        if k % 11 == 3:
            scene.add(Instance(shape.shape, shape.matrix), name=f"dup{k}", index=1000 + k)  # same t: a tie
        if ordinary and k % 17 == 5:
            scene.add([leaves[0], Sphere(rng.uniform(-2, 2, 3), 0.4), Box((-3, -3, -3.2), (3, 3, -3))][k % 3],
                      name=f"plain{k}", index=500 + k)
    if ordinary:
        scene.add(Plane((0, 0, 1), 3.5), name="floor", index=999)
    return scene


def random_rays(seed: int, n: int) -> Rays:
    """Rays from all around (some inside objects, some invalid, some with a finite tmax)."""
    rng = np.random.default_rng(seed)
    origins = rng.uniform(-5, 5, (n, 3))
    targets = rng.uniform(-2.5, 2.5, (n, 3))
    directions = targets - origins
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    directions[:5] = 0.0
    directions[5:8] = np.nan
    directions[8:40] = np.eye(3)[np.arange(32) % 3]  # axis-aligned: zero components
    tmax = np.where(rng.uniform(size=n) < 0.3, rng.uniform(0.5, 8.0, n), np.inf)
    return Rays(origins, directions, tmax=tmax, ids=np.arange(n))


def assert_same_hits(a, b, scene=None):
    """Every field equal to the last bit; but a sphere's ``u`` (``np.arctan2`` of its normal)
    can differ by an ulp between two calls of the *same* path, as NumPy's SIMD and scalar
    loops of ``arctan2`` round differently and which one runs depends on the arrays' memory
    layout: ``uv`` of hits on objects with a sphere in them is compared to 4e-16."""
    for name in ("obj", "t", "prim", "normal", "shading_normal"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    spherical = np.zeros(len(a), dtype=bool)
    if scene is not None:
        has_sphere = np.array([any(isinstance(s, Sphere) for s in walk(o.shape)) for o in scene.objects] + [False])
        spherical = has_sphere[a.obj]
    np.testing.assert_array_equal(a.uv[~spherical], b.uv[~spherical], err_msg="uv")
    np.testing.assert_allclose(a.uv[spherical], b.uv[spherical], rtol=0, atol=4e-16, err_msg="uv on spheres")


@pytest.mark.parametrize("seed, n_instances, accel", [
    (1, 12, "bvh"),  # few objects: the top level tests each box directly
    (2, 150, "bvh"),
    (3, 150, "grid"),
    (4, 80, "octree"),
    (5, 60, "bounds"),
])
def test_grouped_equals_per_object_per_ray(seed, n_instances, accel):
    scene = random_instance_scene(seed, n_instances)
    plan = scene._groups()
    assert len(plan.groups) >= 3 and (plan.group_of < 0).any()
    assert any(g.object_from_world.shape[0] == 2 for g in plan.groups)  # instances of instances
    assert any(g.singular.any() for g in plan.groups)
    rays = random_rays(seed + 100, 20000)
    options = TraceOptions(accel=accel)
    grouped = scene.intersect(rays, options)
    alone = scene.intersect(rays, options, per_object=True)
    assert_same_hits(grouped, alone, scene)
    kinds = {scene.objects[k].name[:4] for k in np.unique(grouped.obj[grouped.hit])}
    assert {"inst", "plai", "floo"} <= kinds
    assert (plan.group_of[grouped.obj[grouped.hit]] >= 0).sum() > 1000  # hits on grouped instances
    # Any-hit (shadow) rays
    np.testing.assert_array_equal(scene.occluded(rays, options), scene.occluded(rays, options, per_object=True))


def test_ties_go_to_the_object_added_first():
    """Two instances with the same shape and matrix (and a third in between, elsewhere):
    every hit goes to the first of the twins, in both paths."""
    mesh = Mesh.icosphere(2)
    M = np.diag([0.8, 1.1, 0.6, 1.0])
    scene = Scene()
    scene.add(Instance(mesh, _placed(0.1, (4, 0, 0))), name="far")
    scene.add(Instance(mesh, M), name="first")
    scene.add(Instance(mesh, M), name="second")
    rays = random_rays(7, 5000)
    for per_object in (False, True):
        hits = scene.intersect(rays, per_object=per_object)
        assert (hits.obj == 1).sum() > 300
        assert not (hits.obj == 2).any()


def _placed(scale, offset) -> np.ndarray:
    """world_from_object: a uniform ``scale``, then moved by ``offset``."""
    M = np.diag([scale, scale, scale, 1.0])
    M[:3, 3] = offset
    return M


class CountingSphere(Sphere):
    """A unit sphere that counts the queries asked of it (not its own inner calls)."""

    calls = 0
    busy = False

    def _counted(self, query, rays, options):
        if CountingSphere.busy:
            return getattr(super(), query)(rays, options)
        CountingSphere.calls += 1
        CountingSphere.busy = True
        try:
            return getattr(super(), query)(rays, options)
        finally:
            CountingSphere.busy = False

    def intersect(self, rays, options=TraceOptions()):
        return self._counted("intersect", rays, options)

    def occluded(self, rays, options=TraceOptions()):
        return self._counted("occluded", rays, options)


def _grid_of_instances(shape, n_side: int) -> Scene:
    scene = Scene()
    for i in range(n_side):
        for j in range(n_side):
            M = _placed(0.3, (i - n_side / 2, j - n_side / 2, 0))
            scene.add(Instance(shape, M), name=f"s{i}_{j}", index=1 + i * n_side + j)
    return scene


def test_one_call_of_the_shared_shape_per_round():
    """At most ENTRY_ROUNDS + 1 calls of the shared shape per query (each ray's first box
    entered, second, .., the rest), whatever the number of instances; one call per object
    in the slow twin."""
    scene = _grid_of_instances(CountingSphere((0, 0, 0), 1.0), 15)  # 225 instances
    camera = Camera.look_at((0, -12, 6), (0, 0, 0), width=96, height=72)
    rays = camera.rays()
    CountingSphere.calls = 0
    rounds = tolerances.ENTRY_ROUNDS + 1
    grouped = scene.intersect(rays)
    assert 2 <= CountingSphere.calls <= rounds
    CountingSphere.calls = 0
    scene.occluded(rays)
    assert 1 <= CountingSphere.calls <= rounds
    CountingSphere.calls = 0
    alone = scene.intersect(rays, per_object=True)
    assert CountingSphere.calls > 100
    assert_same_hits(grouped, alone, scene)
    assert len(np.unique(grouped.obj[grouped.hit])) > 100


@pytest.mark.parametrize("chunk, rounds", [(97, 3), (1 << 17, 0), (1 << 17, 1), (500, 6)])
def test_chunks_and_rounds_fold_the_same(monkeypatch, chunk, rounds):
    scene = random_instance_scene(11, 120)
    rays = random_rays(12, 8000)
    alone = scene.intersect(rays, per_object=True)
    monkeypatch.setattr(tolerances, "GROUP_CHUNK", chunk)
    monkeypatch.setattr(tolerances, "ENTRY_ROUNDS", rounds)
    assert_same_hits(scene.intersect(rays), alone, scene)
    np.testing.assert_array_equal(scene.occluded(rays), scene.occluded(rays, per_object=True))


def test_statistics_count_the_same_top_level_work():
    """Spheres count no work of their own: both paths count one visit and one test per
    (ray, object) pair the top level hands out."""
    scene = _grid_of_instances(Sphere((0, 0, 0), 1.0), 8)
    camera = Camera.look_at((0, -12, 6), (0, 0, 0), width=64, height=48)
    rays = camera.rays()
    rays.ids = np.arange(len(rays))
    counted = []
    for per_object in (False, True):
        with stats.collect(len(rays)) as counters:
            scene.intersect(rays, per_object=per_object)
        counted.append((counters.visits.copy(), counters.tests.copy()))
    assert counted[0][0].sum() > len(rays) // 4
    np.testing.assert_array_equal(counted[0][0], counted[1][0])
    np.testing.assert_array_equal(counted[0][1], counted[1][1])


def test_render_passes_equal_per_object(monkeypatch):
    """Index, object id, depth, normal, position and colour of a render of instances of a
    smooth textured-UV mesh, grouped and object by object."""
    scene = _grid_of_instances(Mesh.uv_sphere(16, 8, smooth=True), 7)
    scene.add(Instance(Mesh.icosphere(1), _placed(0.5, (0.5, 0, 0))), name="lone", index=77)
    camera = Camera.look_at((0, -9, 5), (0, 0, 0), width=80, height=60)
    passes = ("combined", "depth", "index", "object", "normal", "position", "diffcol")
    grouped = render(scene, camera, passes, workers=1)
    monkeypatch.setattr(Scene, "intersect", functools.partialmethod(Scene.intersect, per_object=True))
    monkeypatch.setattr(Scene, "occluded", functools.partialmethod(Scene.occluded, per_object=True))
    alone = render(scene, camera, passes, workers=1)
    assert (grouped["index"] > 0).mean() > 0.2
    for name in passes:
        np.testing.assert_array_equal(grouped[name], alone[name], err_msg=name)


def test_plan_groups_by_leaf_and_depth():
    mesh, other = Mesh.icosphere(1), Sphere((0, 0, 0), 1.0)
    inner = Instance(mesh, np.diag([2.0, 1.0, 1.0, 1.0]))
    shapes = [Instance(mesh, np.eye(4)), mesh, Instance(mesh, _placed(2, (1, 0, 0))),
              Instance(inner, np.eye(4)), Instance(Instance(mesh, np.eye(4)), np.eye(4)), Instance(other, np.eye(4))]
    plan = instances.plan(shapes)
    np.testing.assert_array_equal(plan.group_of, [0, -1, 0, 1, 1, -1])
    np.testing.assert_array_equal(plan.slot, [0, -1, 1, 0, 1, -1])
    assert plan.groups[0].shape is mesh and plan.groups[1].shape is mesh
    assert plan.groups[1].object_from_world.shape == (2, 2, 3, 4)
    np.testing.assert_allclose(plan.groups[1].object_from_world[1, 0], np.linalg.inv(inner.matrix)[:3])


# -- instances as arrays: one InstanceArray object against one Instance object per row --------


def array_twins(seed: int, per_leaf: int, leaves=None):
    """The same placements twice: ``(arrays, alone, owner)``: in ``arrays`` one
    :class:`InstanceArray` per leaf (every kind of matrix, singular rows, a repeated row: a
    tie, and an inner instance as a leaf), in ``alone`` one Instance object per row, both
    with the same ordinary objects; ``owner`` (objects of ``alone`` + 1,) maps each object
    of ``alone`` (and -1, a miss) to its object in ``arrays``."""
    rng = np.random.default_rng(seed)
    kinds = ["uniform", "nonuniform", "negative", "shear"]
    leaves = leaves or _leaves()[:4] + [Instance(Mesh.icosphere(1), _affine(rng, "nonuniform"))]
    arrays, alone, owner = Scene(), Scene(), []
    arrays.add(Plane((0, 0, 1), 3.5), name="floor", index=1)
    alone.add(Plane((0, 0, 1), 3.5), name="floor", index=1)
    owner.append(0)
    for j, leaf in enumerate(leaves):
        M = [_affine(rng, "singular" if k % 7 == 6 else kinds[k % 4]) for k in range(per_leaf)]
        M.insert(3, M[1])  # the same matrix twice: every hit goes to the first
        arrays.add(instances.InstanceArray(leaf, np.array(M)), name=f"array{j}", index=2 + j)
        for k, m in enumerate(M):
            alone.add(Instance(leaf, m), name=f"array{j}/{k}", index=2 + j)
            owner.append(len(arrays.objects) - 1)
    return arrays, alone, np.array(owner + [-1])


def assert_same_array_hits(arrays_hits, alone_hits, owner, scene):
    """Every field of the hits equal, the object ids through ``owner``."""
    mapped = Hits(alone_hits.t, alone_hits.prim, alone_hits.uv, alone_hits.normal, alone_hits.shading_normal,
                  owner[alone_hits.obj])
    assert_same_hits(arrays_hits, mapped, scene)


@pytest.mark.parametrize("seed, accel", [(21, "bvh"), (22, "grid"), (23, "none")])
def test_instance_array_equals_one_object_per_row(seed, accel):
    arrays, alone, owner = array_twins(seed, 40 if accel != "none" else 12)
    rays = random_rays(seed + 100, 20000)
    options = TraceOptions(accel=accel)
    hits = arrays.intersect(rays, options)
    assert_same_array_hits(hits, alone.intersect(rays, options), owner, arrays)
    assert len(np.unique(hits.obj[hits.hit])) == len(arrays.objects)  # every array and the floor seen
    np.testing.assert_array_equal(arrays.occluded(rays, options), alone.occluded(rays, options))
    np.testing.assert_array_equal(arrays.pass_index(hits.obj), alone.pass_index(alone.intersect(rays, options).obj))


def test_instance_array_rows_hold_an_instances_bits():
    rng = np.random.default_rng(5)
    M = np.array([_affine(rng, kind) for kind in ("uniform", "shear", "singular", "negative")])
    array = instances.InstanceArray(Mesh.icosphere(1), M)
    for row, inst in enumerate(array.instances()):
        np.testing.assert_array_equal(array.object_from_world[row], inst.object_from_world)
        assert array.singular[row] == inst.singular
        if not inst.singular:  # each row's box holds its instance's
            lo, hi = array.member_boxes()
            assert (lo[row] <= inst.bounds()[0]).all() and (hi[row] >= inst.bounds()[1]).all()
    np.testing.assert_array_equal(instances.InstanceArray(Mesh.icosphere(1), M[:, :3]).world_from_object, M)


@pytest.mark.parametrize("matrices, message", [
    (np.zeros((2, 4, 3)), "expected shape"),
    (np.full((1, 4, 4), np.nan), "row 0 holds NaN"),
    (np.ones((1, 4, 4)), "row 0: the last row must be"),
    ("many", "expected a"),
])
def test_instance_array_refuses_bad_matrices(matrices, message):
    with pytest.raises(ValueError, match=message):
        instances.InstanceArray(Mesh.icosphere(1), matrices)


@pytest.mark.parametrize("camera_rays", ["item-buffer", "traverse"])
def test_instance_array_renders_as_one_object_per_row(camera_rays):
    """Every cast pass of a render of instance arrays (meshes, an instance of a mesh, a sphere)
    equals the one of the same rows as objects, through the item buffer and the traversal."""
    arrays, alone, _ = array_twins(31, 60)
    camera = Camera.look_at((0, -9, 6), (0, 0, 0), width=96, height=72)
    passes = ("depth", "index", "normal", "position", "diffcol")
    a = render(arrays, camera, passes, workers=1, camera_rays=camera_rays)
    b = render(alone, camera, passes, workers=1, camera_rays=camera_rays)
    assert len(np.unique(a["index"])) == len(arrays.objects)  # the floor and every array seen
    for name in passes:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    if camera_rays == "item-buffer":  # and the item buffer equals the traversal
        c = render(arrays, camera, passes, workers=1, camera_rays="traverse")
        for name in passes:
            np.testing.assert_array_equal(a[name], c[name], err_msg=name)


def test_instance_array_scene_file_round_trip(tmp_path):
    """An instance array is one entry whose matrices are one .npz array; the file is version 3,
    a file without one stays version 2; the loaded scene renders the same."""
    import json

    from rtcore import scenefile

    arrays, alone, _ = array_twins(41, 30)
    camera = Camera.look_at((0, -9, 6), (0, 0, 0), width=48, height=36)
    path = scenefile.save(arrays, tmp_path / "arrays.json", camera=camera)
    text = json.loads(path.read_text())
    assert text["version"] == scenefile.VERSION_INSTANCES
    assert sum(e["kind"] == "instances" for e in text["shapes"]) == 5
    assert sum(e["kind"] == "instance" for e in text["shapes"]) == 1  # the inner instance, a leaf
    loaded, cam, _ = scenefile.load(path)
    for a, b in zip(arrays.objects, loaded.objects):
        if a.shape.kind == "instances":
            np.testing.assert_array_equal(a.shape.world_from_object, b.shape.world_from_object)
    passes = ("depth", "index", "normal")
    for name, image in render(loaded, cam, passes, workers=1).items():
        np.testing.assert_array_equal(image, render(arrays, camera, passes, workers=1)[name], err_msg=name)
    assert json.loads(scenefile.save(alone, tmp_path / "alone.json").read_text())["version"] == 2


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(version=2), "version 2 files have no instance arrays"),
    (lambda d: d["shapes"][-1].update(matrices=[[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 2, 1]]]),
     "row 0: the last row must be"),
    (lambda d: d["shapes"][-1].update(matrices=[[1, 0, 0]]), "expected shape"),
])
def test_instance_array_scene_file_errors(tmp_path, edit, message):
    import json

    from rtcore import scenefile

    scene = Scene()
    scene.add(instances.InstanceArray(Mesh.icosphere(1), np.array([np.eye(4), _placed(0.5, (2, 0, 0))])), index=1)
    path = scenefile.save(scene, tmp_path / "scene.json")
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    with pytest.raises(scenefile.SceneFileError, match=message) as error:
        scenefile.load(path)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("eye, target", [((0, -9, 6), (0, 0, 0)), ((0.3, -1.0, 0.4), (0, 3, 0.2))])
def test_eye_pairs_equal_the_structures_pairs(eye, target):
    """Rays from one eye are paired with an array's rows through their directions: the very pairs
    the structure over the rows' boxes hands out, boxes behind the eye and across its plane too."""
    arrays, _, _ = array_twins(51, 80)
    rays = Camera.look_at(eye, target, width=64, height=48).rays()
    rays.tmax[::3] = 2.5
    valid = np.flatnonzero(rays.valid)
    frame = instances.eye_frame(rays, valid)
    assert frame is not None
    for obj in arrays.objects[1:]:
        structure, bounded, _ = obj.shape.structure("bvh")
        ray, item = structure.candidates(rays.subset(valid))
        expected = set(zip(valid[ray].tolist(), bounded[item].tolist()))
        got = set(zip(*(a.tolist() for a in instances.eye_pairs(obj.shape.group(), rays, valid, *frame))))
        assert got == expected and len(got) > 100


def scatter_with_a_wall(seed: int, side: int = 14):
    """A field of ``side``² instance-array rows (two meshes, every kind of matrix), a wall in front
    hiding part of it, rows behind the eye and off the screen, and a grazing camera: the item
    buffer's instance waves have rows to cull behind nearer ones, and rows no window holds."""
    rng = np.random.default_rng(seed)
    kinds = ["uniform", "nonuniform", "negative", "shear"]
    scene = Scene()
    scene.add(Mesh.grid_plane(2, 2, size=40.0), name="ground", index=1)
    wall = Mesh.grid_plane(1, 1, size=6.0)
    scene.add(Instance(wall, np.array([[1, 0, 0, -2.0], [0, 0, -1, -2.0], [0, 1, 0, 1.0], [0, 0, 0, 1]])),
              name="wall", index=2)
    for j, leaf in enumerate((Mesh.icosphere(2), Mesh.uv_sphere(10, 5, smooth=True))):
        xy = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2) * 1.1 - side * 0.55
        M = np.array([_affine(rng, kinds[k % 4]) for k in range(len(xy))])
        M[:, :2, 3] = xy + rng.uniform(-0.2, 0.2, xy.shape) + (0.3 * j, 0.3 * j)
        M[:, 2, 3] = rng.uniform(0.0, 0.6, len(xy))
        M[: side // 2, :3, 3] = (0.0, -40.0, 2.0)  # behind the eye
        M[side // 2 : side, :3, 3] += (60.0, 0, 0)  # off the screen
        scene.add(instances.InstanceArray(leaf, M), name=f"field{j}", index=3 + j)
    camera = Camera.look_at((0.5, -13.0, 2.2), (0.0, 0.0, 0.3), fov_deg=55.0, width=72, height=48)
    return scene, camera


@pytest.mark.parametrize("triangle", ["lecture", "watertight"])
def test_item_buffer_waves_cull_instances_and_keep_the_traversals_hits(monkeypatch, triangle):
    """Instances in depth waves: those off the screen or behind the eye are gone, those wholly
    behind the sure depths of the nearer waves are culled, and every pixel's hit is still the
    traversal's (the same in one wave)."""
    from rtcore import itembuffer
    from tests.test_item_buffer import assert_same_hits

    scene, camera = scatter_with_a_wall(7)
    options = TraceOptions(triangle=triangle)
    one = assert_same_hits(scene, camera, options).counts
    assert one["members_culled"] == 0  # one wave: nothing before it to cull by
    monkeypatch.setattr(tolerances, "ITEM_BUFFER_WAVE_TRIANGLES", 1)  # as many waves as allowed
    counts = assert_same_hits(scene, camera, options).counts
    assert counts["members"] == 2 * 14 * 14 + 2
    assert counts["members_seen"] <= counts["members"] - 2 * 14  # behind the eye, off the screen
    assert counts["members_culled"] > 20, counts
    assert counts["candidates"] <= one["candidates"]
    images = [render(scene, camera, ("index", "depth", "normal"), camera_rays=way) for way in ("item-buffer", "traverse")]
    for name in images[0]:
        np.testing.assert_array_equal(images[0][name], images[1][name], err_msg=name)
    assert itembuffer.choose(scene, camera, ("index",), "item-buffer") == "item-buffer"


def test_item_buffer_waves_of_one_big_mesh_and_a_few_instances(monkeypatch):
    """A mesh of more triangles than a wave's share leaves waves empty (the next one goes on)."""
    from tests.test_item_buffer import assert_same_hits

    monkeypatch.setattr(tolerances, "ITEM_BUFFER_WAVE_TRIANGLES", 64)
    scene = Scene()
    scene.add(Mesh.icosphere(3), name="big", index=1)
    M = np.array([np.eye(4)] * 3)
    M[:, 0, 3] = (-2.5, 2.5, 0.0)
    M[2, 1, 3] = 3.0
    scene.add(instances.InstanceArray(Mesh.icosphere(1), M), name="small", index=2)
    camera = Camera.look_at((0, -8, 1), (0, 0, 0), width=40, height=30)
    counts = assert_same_hits(scene, camera, TraceOptions()).counts
    assert counts["members"] == 4 and counts["members_seen"] == 4


def test_item_buffer_without_meshes():
    """A frame of only other objects (a box, a sphere) has no member waves."""
    from tests.test_item_buffer import assert_same_hits

    scene = Scene()
    scene.add(Box((-1, -1, -1), (1, 1, 1)), name="box", index=1)
    scene.add(Sphere((2, 0, 0), 0.7), name="ball", index=2)
    camera = Camera.look_at((0, -8, 2), (0, 0, 0), width=32, height=24)
    counts = assert_same_hits(scene, camera, TraceOptions()).counts
    assert counts["members"] == counts["members_seen"] == 0
