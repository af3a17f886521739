"""The exporter (addon/rtcore_blender/exporter.py) on scenes built in bpy:
recognition, instancing, Booleans as CSG, lights, materials, world, the report,
the user's data untouched, and the viewport's incremental re-export."""

import importlib
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive, basic_scene, data_fingerprint, principled  # noqa: E402


def export(addon, **kwargs):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return addon.exporter.export_scene(depsgraph, visibility="RENDER", **kwargs)


def by_name(scene):
    return {o.name: o for o in scene.objects}


def unwrap(shape):
    """(matrix, inner shape) of a possibly instanced shape."""
    if shape.kind == "instance":
        return shape.matrix, shape.shape
    return np.eye(4), shape


def test_blender_primitives_become_analytic(fresh_scene, addon):
    add_camera(fresh_scene)
    add_primitive("primitive_uv_sphere_add", "UV", 1, (1, 2, 3), radius=1.5)
    bpy.ops.object.shade_smooth()
    add_primitive("primitive_uv_sphere_add", "FlatUV", 7, (4, 2, 3), radius=1.5)  # flat: Cycles shades the facets
    add_primitive("primitive_ico_sphere_add", "Ico", 2, (-3, 0, 1), radius=0.5)
    bpy.ops.object.shade_smooth()  # a smooth icosphere of 2 subdivisions is a sphere
    add_primitive("primitive_ico_sphere_add", "Rock", 6, (-3, 3, 1), radius=0.5)  # flat: a faceted mesh
    add_primitive("primitive_cube_add", "Cube", 3, (0, 0, 0), size=2.0)
    add_primitive("primitive_plane_add", "Plane", 4, (0, 0, -1), size=6.0)
    add_primitive("primitive_monkey_add", "Suzanne", 5, (0, 4, 0))
    bpy.data.objects["Cube"].rotation_euler = (0.3, 0.2, 0.1)
    scene, camera, report = export(addon)
    objs = by_name(scene)
    kinds = {name: unwrap(o.shape)[1].kind for name, o in objs.items()}
    assert kinds == {"UV": "sphere", "FlatUV": "mesh", "Ico": "sphere", "Rock": "mesh", "Cube": "box",
                     "Plane": "rectangle", "Suzanne": "mesh"}
    M, sphere = unwrap(objs["UV"].shape)
    np.testing.assert_allclose(M[:3, 3], (1, 2, 3), atol=1e-6)
    assert sphere.radius == pytest.approx(1.5, rel=1e-6)
    M, box = unwrap(objs["Cube"].shape)
    np.testing.assert_allclose(M, np.array(bpy.data.objects["Cube"].matrix_world), atol=1e-7)
    np.testing.assert_allclose(box.bounds(), [[-1] * 3, [1] * 3], atol=1e-6)
    assert {o.index for o in scene.objects} == {1, 2, 3, 4, 5, 6, 7}
    assert report.skipped == [] and camera.width == 64
    # At 1920 px the spheres' facets project to half a pixel or more: Cycles draws them, so do we
    fresh_scene.render.resolution_x, fresh_scene.render.resolution_y = 1920, 1440
    scene, camera, report = export(addon)
    kinds = {name: unwrap(o.shape)[1].kind for name, o in by_name(scene).items()}
    assert kinds["Ico"] == "mesh" and kinds["UV"] == "mesh" and kinds["Cube"] == "box"
    assert report.counts["mesh"] == 5 and "sphere" not in report.counts


def test_primitive_setting_overrides_auto(fresh_scene, addon):
    add_camera(fresh_scene)
    ball = add_primitive("primitive_uv_sphere_add", "Ball", 1, (0, 0, 0))
    crate = add_primitive("primitive_cube_add", "Crate", 2, (3, 0, 0))
    ground = add_primitive("primitive_cube_add", "Ground", 3, (0, 0, -3))
    vase = add_primitive("primitive_cube_add", "Vase", 4, (0, 3, 0))
    ball.rtcore.primitive = "MESH"
    crate.rtcore.primitive = "SPHERE"
    ground.rtcore.primitive = "PLANE"
    vase.rtcore.primitive = "QUADRIC"
    vase.rtcore.quadric = (1, 0, 0, 0, 1, 0, 0, -1, 0, 0)  # a cone x² + y² = z²
    objs = by_name(export(addon)[0])
    assert unwrap(objs["Ball"].shape)[1].kind == "mesh"
    assert unwrap(objs["Crate"].shape)[1].radius == pytest.approx(1.0)
    assert unwrap(objs["Ground"].shape)[1].kind == "plane"
    quadric = unwrap(objs["Vase"].shape)[1]
    assert quadric.kind == "quadric" and quadric.H == -1


def test_instances_share_one_shape(fresh_scene, addon):
    add_camera(fresh_scene)
    monkey = add_primitive("primitive_monkey_add", "Monkey", 1, (0, 0, 0))
    twin = monkey.copy()  # a linked duplicate: same mesh datablock
    twin.name = "Twin"
    twin.location = (3, 0, 0)
    fresh_scene.collection.objects.link(twin)
    # A collection instanced twice by empties
    group = bpy.data.collections.new("Group")
    piece = bpy.data.objects.new("Piece", bpy.data.meshes["Suzanne"] if "Suzanne" in bpy.data.meshes else monkey.data)
    group.objects.link(piece)
    for k in range(2):
        empty = bpy.data.objects.new(f"Holder{k}", None)
        empty.instance_type = "COLLECTION"
        empty.instance_collection = group
        empty.location = (0, 5 + 3 * k, 0)
        fresh_scene.collection.objects.link(empty)
    # Geometry-nodes instances: the monkey on the three points of a line
    carrier = add_primitive("primitive_plane_add", "Carrier", 7, (0, -5, 0))
    tree = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    out = tree.nodes.new("NodeGroupOutput")
    line = tree.nodes.new("GeometryNodeMeshLine")
    line.inputs["Count"].default_value = 3
    info = tree.nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = monkey
    on_points = tree.nodes.new("GeometryNodeInstanceOnPoints")
    tree.links.new(line.outputs["Mesh"], on_points.inputs["Points"])
    tree.links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
    tree.links.new(on_points.outputs["Instances"], out.inputs[0])
    carrier.modifiers.new("Scatter", "NODES").node_group = tree

    scene, _, report = export(addon)
    monkeys = [o for o in scene.objects if unwrap(o.shape)[1].kind == "mesh"]
    assert len(monkeys) == 2 + 2, [o.name for o in scene.objects]
    # One mesh read once for the object, its duplicate and the collection instances, one
    # for the geometry-nodes instances (Object Info hands them an evaluated copy): the three
    # of those one InstanceArray object (issue 18)
    scattered = [o for o in scene.objects if o.name.startswith("Carrier/")]
    assert len(scattered) == 1 and scattered[0].shape.kind == "instances" and len(scattered[0].shape) == 3
    assert len({id(unwrap(o.shape)[1]) for o in monkeys}) == 1
    # Each instance at its place: the instance matrices of the depsgraph
    expected = sorted(tuple(np.round(np.array(i.matrix_world)[:3, 3], 6))
                      for i in bpy.context.evaluated_depsgraph_get().object_instances
                      if i.object.type == "MESH" and len(i.object.data.polygons) == 500)
    got = sorted([tuple(np.round(unwrap(o.shape)[0][:3, 3], 6)) for o in monkeys]
                 + [tuple(np.round(m[:3, 3], 6)) for m in scattered[0].shape.world_from_object])
    assert got == expected
    assert "Carrier" not in report.reasons() and "Holder0" not in report.reasons()


def test_boolean_with_analytic_operands_is_csg(fresh_scene, addon):
    add_camera(fresh_scene, location=(0, -6, 0), rotation=(math.radians(90), 0, 0))
    base = add_primitive("primitive_uv_sphere_add", "Base", 1, (0, 0, 0), radius=1.0, segments=64, ring_count=32)
    bpy.ops.object.shade_smooth()
    cutter = add_primitive("primitive_cube_add", "Cutter", 2, (0.8, -0.8, 0.0), size=1.2)
    cutter.hide_render = True
    cutter.display_type = "BOUNDS"
    mod = base.modifiers.new("Cut", "BOOLEAN")
    mod.object, mod.operation = cutter, "DIFFERENCE"
    scene, camera, report = export(addon)
    assert [o.name for o in scene.objects] == ["Base"]  # the hidden cutter is not rendered
    csg = unwrap(scene.objects[0].shape)[1]
    assert csg.kind == "csg" and csg.op == "difference"
    assert csg.a.kind == "sphere" and csg.b.kind == "instance" and csg.b.shape.kind == "box"
    # Same picture as the evaluated Boolean mesh, but for the tessellation
    rtcore = addon.core.rtcore
    analytic = rtcore.render(scene, camera, passes=("index", "depth"))
    base.rtcore.primitive = "MESH"
    mesh_scene, _, _ = export(addon)
    assert unwrap(mesh_scene.objects[0].shape)[1].kind == "mesh"
    meshed = rtcore.render(mesh_scene, camera, passes=("index", "depth"))
    a, m = analytic["index"] > 0, meshed["index"] > 0
    iou = (a & m).sum() / (a | m).sum()
    print(f"Boolean CSG vs evaluated mesh: IoU {iou:.4f}, {(a ^ m).sum()} of {a.size} pixels differ")
    assert iou > 0.97
    both = a & m
    assert np.median(np.abs(analytic["depth"][both] - meshed["depth"][both])) < 2e-3


def test_boolean_with_mesh_operand_falls_back(fresh_scene, addon):
    add_camera(fresh_scene)
    base = add_primitive("primitive_cube_add", "Base", 1, (0, 0, 0))
    cutter = add_primitive("primitive_monkey_add", "Monkey", 2, (0.5, 0, 0))
    cutter.hide_render = True
    base.modifiers.new("Cut", "BOOLEAN").object = cutter
    scene, _, report = export(addon)
    assert unwrap(by_name(scene)["Base"].shape)[1].kind == "mesh"
    assert any(e.name == "Base" and "not an analytic solid" in e.reason for e in report.entries)
    # A flat plane is no solid either
    sheet = add_primitive("primitive_plane_add", "Sheet", 3, (0, 0, 0.5))
    sheet.hide_render = True
    base.modifiers["Cut"].object = sheet
    scene, _, report = export(addon)
    assert unwrap(by_name(scene)["Base"].shape)[1].kind == "mesh"
    assert any(e.name == "Base" and "Sheet is not an analytic solid" in e.reason for e in report.entries)


def test_report_lists_every_skipped_object(fresh_scene, addon, capsys):
    basic_scene(fresh_scene)
    fresh_scene.collection.objects.link(bpy.data.objects.new("Marker", None))
    fresh_scene.collection.objects.link(bpy.data.objects.new("Smoke", bpy.data.volumes.new("Smoke")))
    fresh_scene.collection.objects.link(bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig")))
    text = bpy.data.objects.new("Title", bpy.data.curves.new("Title", "FONT"))
    text.data.body = "rt"
    fresh_scene.collection.objects.link(text)
    meshes_before = len(bpy.data.meshes)
    scene, _, report = export(addon)
    assert report.reasons() == {
        "Marker": "an empty with no instances has no surface",
        "Smoke": importlib.import_module(f"{addon.__name__}.material.volume").NOT_DRAWN,
        "Rig": "an armature has no surface",
    }
    # Text is traced once, as the mesh Blender presents as its instance (as Cycles traces it)
    assert [o.name for o in scene.objects if o.name.startswith("Title")] == ["Title/Title"]
    assert len(bpy.data.meshes) == meshes_before
    # Printed in headless runs, one line per object
    addon.engine.publish_report("Scene", report)
    printed = capsys.readouterr().out
    assert "Smoke: skipped: a volume: not drawn" in printed
    assert addon.engine.LAST_REPORTS["Scene"][0].startswith("rtcore export:")


def test_lights_materials_world_camera(fresh_scene, addon):
    basic_scene(fresh_scene)
    for kind in ("SUN", "SPOT", "AREA"):
        data = bpy.data.lights.new(kind, kind)
        data.energy = 7.0
        if kind == "AREA":
            data.shape, data.size, data.size_y = "RECTANGLE", 2.0, 0.5
        if kind == "SPOT":
            data.spot_size = 0.5
        obj = bpy.data.objects.new(kind, data)
        fresh_scene.collection.objects.link(obj)
    world = bpy.data.worlds.new("Sky")
    fresh_scene.world = world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    bg.inputs["Color"].default_value = (0.1, 0.2, 0.3, 1.0)
    bg.inputs["Strength"].default_value = 2.0
    cam = fresh_scene.camera.data
    cam.type, cam.ortho_scale, cam.sensor_fit, cam.shift_x = "ORTHO", 8.0, "VERTICAL", 0.1
    fresh_scene.render.resolution_percentage = 50
    scene, camera, report = export(addon)
    lights = {l.name: l for l in scene.lights}
    assert sorted(lights) == ["AREA", "Lamp", "SPOT", "SUN"]
    assert lights["AREA"].size_y == pytest.approx(0.5) and lights["SPOT"].spot_size == pytest.approx(0.5)
    assert lights["SUN"].kind == "sun" and lights["SUN"].energy == pytest.approx(7.0)
    red = scene.materials["Red"]
    assert red.metallic.value == pytest.approx(0.25) and red.roughness.value == pytest.approx(0.3)
    assert red.base_color.value == pytest.approx((0.8, 0.2, 0.1))
    assert by_name(scene)["Ball"].material == "Red"
    assert scene.world.color == pytest.approx((0.1, 0.2, 0.3)) and scene.world.strength == 2.0
    assert camera.orthographic and (camera.width, camera.height) == (32, 24)
    assert camera.Hp == pytest.approx(8.0)  # vertical fit: the ortho scale spans the height


def test_export_leaves_user_data_unchanged(fresh_scene, addon):
    basic_scene(fresh_scene)
    cutter = add_primitive("primitive_cube_add", "Cutter", 9, (-1.5, -0.5, 1.5), size=1.0)
    cutter.hide_render = True
    bpy.data.objects["Ball"].modifiers.new("Cut", "BOOLEAN").object = cutter
    before = data_fingerprint()
    export(addon)
    export(addon)
    assert data_fingerprint() == before


def test_viewport_reexports_only_what_changed(fresh_scene, addon):
    basic_scene(fresh_scene)
    monkey = add_primitive("primitive_monkey_add", "Monkey", 4, (0, 2, 1))
    session = addon.viewport.ViewportSession()
    seen = []

    def handler(scene, depsgraph):
        seen.append(session.update(depsgraph))

    session.update(bpy.context.evaluated_depsgraph_get())
    assert session.rebuilt == 4  # every shape the first time
    bpy.app.handlers.depsgraph_update_post.append(handler)
    try:
        monkey.location.x += 1.0  # a move: no shape rebuilt, the instance moves
        bpy.context.view_layer.update()
        assert seen[-1].transforms == {"Monkey"} and session.rebuilt == 0
        moved = [o for o in session.scene.objects if o.name == "Monkey"][0]
        assert unwrap(moved.shape)[0][0, 3] == pytest.approx(1.0)
        monkey.modifiers.new("Smooth", "SUBSURF")  # a geometry change: that object only
        bpy.context.view_layer.update()
        assert "Monkey" in seen[-1].geometry and session.rebuilt == 1
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(handler)


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_viewport_camera_from_view_matrices(fresh_scene, addon, kind):
    """The viewport looking through the scene camera casts the camera's own rays."""
    from types import SimpleNamespace

    basic_scene(fresh_scene)
    cam = fresh_scene.camera
    cam.data.type, cam.data.shift_x, cam.data.shift_y = kind, 0.1, -0.05
    depsgraph = bpy.context.evaluated_depsgraph_get()
    window = cam.calc_matrix_camera(depsgraph, x=64, y=48)
    region = SimpleNamespace(view_matrix=cam.matrix_world.inverted(), window_matrix=window,
                             is_perspective=kind == "PERSP")
    viewport_cam = addon.viewport.view_camera(region, 64, 48)
    scene_cam = addon.camera.export_camera(cam.evaluated_get(depsgraph), fresh_scene.render)
    viewport_cam.sample_offset = scene_cam.sample_offset
    a, b = viewport_cam.rays(), scene_cam.rays()
    np.testing.assert_allclose(a.directions, b.directions, atol=1e-6)
    if kind == "ORTHO":
        # Same ray lines (the origins may differ along the view axis)
        offset = a.origins - b.origins
        along = (offset * b.directions).sum(axis=1, keepdims=True) * b.directions
        np.testing.assert_allclose(offset - along, 0.0, atol=1e-5)


def test_duplicates_with_equal_modifiers_share_a_shape(fresh_scene, addon):
    add_camera(fresh_scene)
    a = add_primitive("primitive_monkey_add", "A", 1, (0, 0, 0))
    a.modifiers.new("Smooth", "SUBSURF").levels = 1
    for name, x, levels in (("B", 3, 1), ("C", 6, 2)):
        dup = a.copy()
        dup.name, dup.location.x = name, x
        dup.modifiers["Smooth"].levels = levels
        fresh_scene.collection.objects.link(dup)
    cache = addon.exporter.ShapeCache()
    scene, _, _ = export(addon, cache=cache)
    shapes = {o.name: unwrap(o.shape)[1] for o in scene.objects}
    assert shapes["A"] is shapes["B"] and shapes["C"] is not shapes["A"]
    assert len(shapes["C"].faces) == 4 * len(shapes["A"].faces)
    assert cache.built == 2


def test_nested_booleans_and_collection_operands(fresh_scene, addon):
    add_camera(fresh_scene)
    base = add_primitive("primitive_cube_add", "Base", 1, (0, 0, 0), size=2.0)
    lens = add_primitive("primitive_uv_sphere_add", "Lens", 2, (1, 0, 0), radius=0.8)
    bpy.ops.object.shade_smooth()
    clip = add_primitive("primitive_cube_add", "Clip", 3, (1.5, 0, 0), size=1.0)
    lens.modifiers.new("Clip", "BOOLEAN").object = clip
    lens.modifiers["Clip"].operation = "INTERSECT"
    cutters = bpy.data.collections.new("Cutters")
    for k, z in enumerate((1.0, -1.0)):
        ball = add_primitive("primitive_ico_sphere_add", f"Hole{k}", 4 + k, (0, 0, z), radius=0.4, subdivisions=3)
        bpy.ops.object.shade_smooth()  # flat, an icosphere this coarse is a faceted mesh, no sphere
        cutters.objects.link(ball)
    for obj in (lens, clip, *cutters.objects):
        obj.hide_render = True
    first = base.modifiers.new("Lens", "BOOLEAN")
    first.object, first.operation = lens, "UNION"
    second = base.modifiers.new("Holes", "BOOLEAN")
    second.operand_type, second.collection, second.operation = "COLLECTION", cutters, "DIFFERENCE"
    scene, _, report = export(addon)
    assert [o.name for o in scene.objects] == ["Base"]
    tree = unwrap(scene.objects[0].shape)[1]

    def describe(shape):
        if shape.kind == "csg":
            return (shape.op, describe(shape.a), describe(shape.b))
        if shape.kind == "instance":
            return describe(shape.shape)
        return shape.kind

    assert describe(tree) == ("difference", ("difference", ("union", "box", ("intersection", "sphere", "box")),
                                             "sphere"), "sphere")
    # The nested operand sits where Blender has it, in Base's space
    lens_node = tree.a.a.b
    np.testing.assert_allclose(lens_node.matrix[:3, 3], (1, 0, 0), atol=1e-6)


# -- real meshes: optional data broken, edit mode, loose edges (issue 10) ----------------------


def test_mesh_in_edit_mode_exports_every_face(fresh_scene, addon):
    """A file saved in edit mode opens in edit mode: the evaluated mesh's arrays are empty and
    its UV map reports no data. Every face still goes out, with its UVs, as in object mode."""
    add_camera(fresh_scene)
    monkey = add_primitive("primitive_monkey_add", "Monkey", 1, (0, 0, 0))
    smooth = add_primitive("primitive_monkey_add", "Smooth", 2, (3, 0, 0))
    smooth.modifiers.new("Subdivide", "SUBSURF").levels = 1
    want = {o.name: unwrap(o.shape)[1] for o in export(addon)[0].objects}
    bpy.context.view_layer.objects.active = monkey
    for obj in (monkey, smooth):
        obj.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    assert monkey.data.is_editmode and len(monkey.data.uv_layers.active.uv) == 0 < len(monkey.data.loops)
    scene, _, report = export(addon)
    got = {o.name: unwrap(o.shape)[1] for o in scene.objects}
    assert report.entries == [] and sorted(got) == ["Monkey", "Smooth"]
    for name in got:
        assert len(got[name].faces) == len(want[name].faces) > 0
        np.testing.assert_array_equal(got[name].vertices, want[name].vertices)
        np.testing.assert_array_equal(got[name].uvs, want[name].uvs)
    assert len(got["Smooth"].faces) > len(got["Monkey"].faces)  # the modifier applied
    bpy.ops.object.mode_set(mode="OBJECT")


def test_uv_map_without_data_keeps_the_faces(fresh_scene, addon):
    """Reading a mesh whose UV map holds no data (the original mesh in edit mode) keeps every
    triangle and leaves out the UVs with a note: no foreach_get length mismatch."""
    monkey = add_primitive("primitive_monkey_add", "Monkey", 1, (0, 0, 0))
    bpy.ops.object.mode_set(mode="EDIT")
    notes = []
    arrays = addon.meshes.mesh_arrays(monkey.data, notes)
    bpy.ops.object.mode_set(mode="OBJECT")
    assert len(arrays["faces"]) == len(monkey.data.loop_triangles) > 0 and arrays["uvs"] is None
    assert notes == [f"UV map UVMap holds 0 values for {len(monkey.data.loops)} corners: traced without UVs"]
    # In object mode the same mesh reads whole, without a note
    notes = []
    assert addon.meshes.mesh_arrays(monkey.data, notes)["uvs"].shape == (len(arrays["faces"]), 3, 2) and notes == []


def test_loose_edges_and_float2_attributes_on_other_domains(fresh_scene, addon):
    add_camera(fresh_scene)
    mesh = bpy.data.meshes.new("Scrap")
    verts = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0.5), (2, 2, 0), (3, 3, 1), (5, 5, 5)]
    mesh.from_pydata(verts, [(4, 5), (5, 6)], [(0, 1, 2), (1, 3, 2), (0, 2, 3)])
    mesh.attributes.new("OnPoints", "FLOAT2", "POINT")  # not a UV map: another domain
    mesh.attributes.new("OnFaces", "FLOAT2", "FACE")
    obj = bpy.data.objects.new("Scrap", mesh)
    obj.pass_index = 1
    fresh_scene.collection.objects.link(obj)
    scene, _, report = export(addon)
    shape = unwrap(by_name(scene)["Scrap"].shape)[1]
    assert report.entries == [] and shape.kind == "mesh" and len(shape.faces) == 3 and shape.uvs is None
    # A corner UV map is read as one
    uv = mesh.uv_layers.new(name="UVMap")
    uv.uv.foreach_set("vector", np.arange(len(mesh.loops) * 2, dtype=np.float32) / 100)
    mesh.update()
    shape = unwrap(by_name(export(addon)[0])["Scrap"].shape)[1]
    loops = np.array([tuple(t.loops) for t in mesh.loop_triangles])
    np.testing.assert_allclose(shape.uvs, np.stack((loops * 2, loops * 2 + 1), axis=-1) / 100, rtol=1e-6)


def test_bad_user_data_is_skipped_with_its_reason_but_bugs_raise(fresh_scene, addon, monkeypatch):
    add_camera(fresh_scene)
    broken = add_primitive("primitive_monkey_add", "Broken", 1, (0, 0, 0))
    co = np.zeros(len(broken.data.vertices) * 3, np.float32)
    broken.data.vertices.foreach_get("co", co)
    co[1::3] = np.nan  # every vertex (one NaN vertex only drops its triangles: test_robustness)
    broken.data.vertices.foreach_set("co", co)
    broken.data.update()
    flat = add_primitive("primitive_plane_add", "Flat", 2, (3, 0, 0))
    flat.rtcore.primitive = "BOX"
    scene, _, report = export(addon)
    assert report.reasons() == {"Broken": "the evaluated mesh has vertex positions that are NaN or infinite",
                                "Flat": "box from a flat mesh (zero extent along an axis)"}
    # An error that is not a named ExportSkip (a bug, here a NumPy one) is not "skipped": it propagates
    def buggy(mesh, notes=None, uv_layer=None, attributes=frozenset(), tangents=()):
        return np.ones(3) + np.ones(4)  # ValueError: operands could not be broadcast

    monkeypatch.setattr(addon.exporter, "mesh_arrays", buggy)
    with pytest.raises(ValueError, match="broadcast"):
        export(addon)


def test_every_material_slot_and_geometry_nodes_materials(fresh_scene, addon):
    """Each face keeps its slot's material: one part per material, object- and data-linked slots,
    and materials set by geometry nodes (the evaluated object's slots)."""
    add_camera(fresh_scene)
    red, blue, green = principled("Red"), principled("Blue", (0.1, 0.2, 0.9)), principled("Green", (0.1, 0.8, 0.1))
    box = add_primitive("primitive_cube_add", "Box", 1, (0, 0, 0))
    box.data.materials.append(red)
    box.data.materials.append(blue)
    box.material_slots[1].link = "OBJECT"  # slot 1 linked to the object, holding Blue
    box.material_slots[1].material = blue
    box.data.materials[1] = red  # the data's own slot 1 says Red: the object's link wins
    for k, polygon in enumerate(box.data.polygons):
        polygon.material_index = 1 if k < 2 else 0
    scene, _, report = export(addon)
    parts = sorted((o.material, len(unwrap(o.shape)[1].faces)) for o in scene.objects if o.name == "Box")
    assert parts == [("Blue", 4), ("Red", 8)]
    assert {o.index for o in scene.objects} == {1} and "several materials" not in str(report)
    assert scene.materials["Blue"].base_color.value == pytest.approx((0.1, 0.2, 0.9))
    # Geometry nodes: Set Material on the faces of index < 3
    tree = bpy.data.node_groups.new("Paint", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    inp, out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    paint = tree.nodes.new("GeometryNodeSetMaterial")
    paint.inputs["Material"].default_value = green
    index, less = tree.nodes.new("GeometryNodeInputIndex"), tree.nodes.new("FunctionNodeCompare")
    less.data_type, less.operation = "INT", "LESS_THAN"
    a, b = [socket for socket in less.inputs if socket.enabled][:2]  # 4.x keeps every type's sockets, 5.x not
    b.default_value = 3
    tree.links.new(index.outputs[0], a)
    tree.links.new(less.outputs[0], paint.inputs["Selection"])
    tree.links.new(inp.outputs[0], paint.inputs["Geometry"])
    tree.links.new(paint.outputs[0], out.inputs[0])
    ball = add_primitive("primitive_cube_add", "Painted", 2, (3, 0, 0))
    ball.data.materials.append(red)
    ball.modifiers.new("Paint", "NODES").node_group = tree
    scene, _, _ = export(addon)
    parts = sorted((o.material, len(unwrap(o.shape)[1].faces)) for o in scene.objects if o.name == "Painted")
    assert parts == [("Green", 6), ("Red", 6)]
    # Together the parts are the mesh: the same triangles, whatever their order
    def triangles(shape):
        V, F = shape.vertices, shape.faces
        return sorted(tuple(sorted(map(tuple, np.round(V[f], 6)))) for f in F)

    whole = triangles(addon.exporter.primitive_from_arrays(
        addon.meshes.mesh_arrays(ball.evaluated_get(bpy.context.evaluated_depsgraph_get()).data), "MESH", None)[1])
    assert sorted(sum((triangles(unwrap(o.shape)[1]) for o in scene.objects if o.name == "Painted"), [])) == whole


def test_light_emission_node_tints_the_light(fresh_scene, addon):
    """A light's node tree Emission colour and strength multiply its colour and power (Cycles does)."""
    add_camera(fresh_scene)
    lamp = bpy.data.lights.new("Lamp", "POINT")
    lamp.color, lamp.energy = (0.5, 1.0, 0.25), 100.0
    if lamp.node_tree is None:  # (a light's use_nodes is off by default up to 5.0; deprecated, always on, in 5.3)
        lamp.use_nodes = True
    tree = lamp.node_tree
    emission = next(n for n in tree.nodes if n.type == "EMISSION")
    emission.inputs["Color"].default_value = (1.0, 0.5, 0.0, 1.0)
    emission.inputs["Strength"].default_value = 2.0
    fresh_scene.collection.objects.link(bpy.data.objects.new("Lamp", lamp))
    light = export(addon)[0].lights[0]
    assert light.color == pytest.approx((0.5, 0.5, 0.0)) and light.energy == pytest.approx(200.0)
    # Strength from a Light Falloff's Quadratic output: that node's strength
    falloff = tree.nodes.new("ShaderNodeLightFalloff")
    falloff.inputs["Strength"].default_value = 3.0
    tree.links.new(falloff.outputs["Quadratic"], emission.inputs["Strength"])
    scene, _, report = export(addon)
    assert scene.lights[0].energy == pytest.approx(300.0) and not report.entries
    tree.links.new(falloff.outputs["Linear"], emission.inputs["Strength"])
    scene, _, report = export(addon)
    assert scene.lights[0].energy == pytest.approx(200.0)
    assert [e.reason for e in report.entries] == ["emission strength is driven by Light Falloff: its own value used"]


def test_curves_text_surfaces_metaballs_are_traced_once(fresh_scene, addon):
    """Blender presents the evaluated mesh of a curve, text, surface or metaball as an instance of
    its own; that mesh is traced, once, and the object itself is not converted again. Were the
    instance missing, the object's to_mesh() would stand in."""
    add_camera(fresh_scene)
    bpy.ops.object.text_add(location=(0, 0, 0))
    bpy.ops.object.metaball_add(location=(3, 0, 0))
    bpy.ops.curve.primitive_bezier_circle_add(location=(6, 0, 0))
    bpy.context.active_object.data.bevel_depth = 0.1
    bpy.ops.surface.primitive_nurbs_surface_sphere_add(location=(9, 0, 0))
    for k, obj in enumerate(o for o in fresh_scene.objects if o.type != "CAMERA"):
        obj.pass_index = k + 1
    scene, _, report = export(addon)
    counts = {}
    for o in scene.objects:
        counts[o.index] = counts.get(o.index, 0) + 1
    assert counts == {1: 1, 2: 1, 3: 1, 4: 1} and not report.entries
    faces = sorted(len(unwrap(o.shape)[1].faces) for o in scene.objects)
    # The stand-in: the same surfaces through to_mesh() when no instance presents them
    exporter = addon.exporter.Exporter(bpy.context.evaluated_depsgraph_get(), visibility="RENDER")
    exporter.instanced_by = set()
    exporter.convertibles = {o.name: (o.evaluated_get(exporter.depsgraph), np.array(o.matrix_world))
                             for o in fresh_scene.objects if o.type in addon.exporter.CONVERTIBLE}
    exporter.add_unpresented()
    assert sorted(len(unwrap(o.shape)[1].faces) for o in exporter.scene.objects) == faces


def test_untraced_material_parts_are_noted(fresh_scene, addon):
    """A volume behind a surface and true displacement are listed, not dropped silently."""
    add_camera(fresh_scene)
    box = add_primitive("primitive_cube_add", "Box", 1, (0, 0, 0))
    mat = principled("Fog")
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    tree.links.new(tree.nodes.new("ShaderNodeVolumePrincipled").outputs[0], out.inputs["Volume"])
    tree.links.new(tree.nodes.new("ShaderNodeDisplacement").outputs[0], out.inputs["Displacement"])
    mat.displacement_method = "DISPLACEMENT"
    box.data.materials.append(mat)
    _, _, report = export(addon)
    assert {e.reason for e in report.entries if e.name == "material Fog"} == {
        "its volume shader is not drawn (the surface is: Cycles' data passes stop on it)",
        "true displacement is not traced: the undisplaced surface is"}
    mat.displacement_method = "BUMP"  # bump only: the normals, which rtcore does not shade either way
    _, _, report = export(addon)
    assert "true displacement is not traced: the undisplaced surface is" not in {e.reason for e in report.entries}
