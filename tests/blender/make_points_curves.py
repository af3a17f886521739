"""Build a .blend with point clouds or strands: ``python make_points_curves.py KIND OUT.blend [N]``.

``python make_points_curves.py KIND OUT.blend N SHAPE`` also sets Cycles' curve
shape (``THICK``: 3D curves, ``RIBBONS``; default: the factory setting).
``python make_points_curves.py --each FOLDER KIND:SHAPE ...`` builds several, N = 0, into
``FOLDER/KIND_SHAPE_0.blend`` in one process (one Blender start-up for all).

Run in its own process. Every scene is a camera looking down at a floor plane
(pass index 1) with the object under test (pass index 2), 160x120:

``m2p``        an icosphere (3 subdivisions, radius 1.5) whose geometry nodes turn its
               vertices into points of radius 0.12 (Mesh to Points).
``gn_points``  a plane whose geometry nodes distribute points on its faces (seeded)
               and give them random radii from 0.03 to 0.15 (Set Point Radius).
``hair``       a UV sphere (radius 1, hidden emitter) with 300 particle hair strands
               of length 0.8, root diameter 0.06 (radius 0.03), pointed tips.
``hair_children``  the same head with 60 parent strands and 6 interpolated children each
               (Cycles traces the children only), shape -0.5, tip radius 0.01, no close tip.
``hair_instanced``  the hair head in a collection of its own (not in the scene), placed twice by
               collection-instance empties, rotated and scaled.
``curves``     a Curves object: 40 Catmull-Rom curves of 6 points in a ring, radius
               attribute 0.04 at the root to 0.01 at the tip.
``strand_end``  one straight Curves strand (radius 0.3, 2 long) seen nearly along its axis by
               an orthographic camera tilted 5° (Cycles' open ends: only the wall shows).
``million``    a plane with N (default 1,000,000) distributed points of radius
               0.004 (the benchmark's scene).
"""

import math
import os
import sys


def base_scene(shape=None):
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 160, 120, 100
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location, cam.rotation_euler = (0, -6, 4.5), (math.radians(53), 0, 0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    bpy.ops.mesh.primitive_plane_add(size=12, location=(0, 0, -0.01))
    floor = bpy.context.active_object
    floor.name, floor.pass_index = "Floor", 1
    if shape is not None:
        scene.cycles_curves.shape = shape
    return scene


def node_group(name, build):
    """A geometry-nodes group Geometry -> ... -> Geometry; ``build(nodes, links, input, output)``."""
    import bpy

    group = bpy.data.node_groups.new(name, "GeometryNodeTree")
    group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = group.nodes, group.links
    build(nodes, links, nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput"))
    return group


def with_nodes(obj, group):
    obj.modifiers.new("Nodes", "NODES").node_group = group
    return obj


def mesh_to_points():
    import bpy

    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=3, radius=1.5, location=(0, 0, 1.5))
    obj = bpy.context.active_object
    obj.name, obj.pass_index = "Dots", 2

    def build(nodes, links, gi, go):
        m2p = nodes.new("GeometryNodeMeshToPoints")
        m2p.inputs["Radius"].default_value = 0.12
        links.new(gi.outputs[0], m2p.inputs["Mesh"])
        links.new(m2p.outputs[0], go.inputs[0])

    with_nodes(obj, node_group("MeshToPoints", build))


def distributed_points(name, count, radius_range, size=3.0, density=None):
    import bpy

    bpy.ops.mesh.primitive_plane_add(size=size, location=(0, 0, 0.3))
    obj = bpy.context.active_object
    obj.name, obj.pass_index = name, 2

    def build(nodes, links, gi, go):
        dist = nodes.new("GeometryNodeDistributePointsOnFaces")
        dist.inputs["Density"].default_value = density if density is not None else count / (size * size)
        dist.inputs["Seed"].default_value = 7
        rand = nodes.new("FunctionNodeRandomValue")
        rand.data_type = "FLOAT"
        # The float Min and Max (socket order differs between Blender versions)
        low, high = (next(i for i in rand.inputs if i.name == n and i.type == "VALUE") for n in ("Min", "Max"))
        low.default_value, high.default_value = radius_range
        setr = nodes.new("GeometryNodeSetPointRadius")
        links.new(gi.outputs[0], dist.inputs["Mesh"])
        links.new(dist.outputs["Points"], setr.inputs["Points"])
        links.new(next(o for o in rand.outputs if o.type == "VALUE"), setr.inputs["Radius"])
        links.new(setr.outputs[0], go.inputs[0])

    with_nodes(obj, node_group("Scatter", build))


def hair(location=(0, 0, 1.2)):
    import bpy

    bpy.ops.mesh.primitive_uv_sphere_add(radius=1.0, location=location)
    head = bpy.context.active_object
    head.name, head.pass_index = "Head", 2
    head.modifiers.new("Fur", "PARTICLE_SYSTEM")
    settings = head.particle_systems[0].settings
    settings.type, settings.count, settings.hair_length = "HAIR", 300, 0.8
    settings.root_radius, settings.tip_radius, settings.radius_scale = 1.0, 0.0, 0.06
    settings.use_emit_random = True
    settings.render_step, settings.display_step = 3, 2
    settings.use_close_tip = True
    settings.use_hair_bspline = False
    settings.display_percentage = 40
    head.show_instancer_for_render = False  # the emitter is hidden: only the strands render
    head.show_instancer_for_viewport = False
    return head


def hair_children():
    head = hair()
    settings = head.particle_systems[0].settings
    settings.count, settings.child_type = 60, "INTERPOLATED"
    settings.child_percent = settings.rendered_child_count = 6
    settings.shape, settings.tip_radius, settings.use_close_tip = -0.5, 0.01 / 0.06 * 2, False


def hair_instanced():
    import bpy

    head = hair(location=(0, 0, 0))
    group = bpy.data.collections.new("Heads")
    for c in list(head.users_collection):
        c.objects.unlink(head)
    group.objects.link(head)
    for k, (x, angle, scale) in enumerate(((-1.4, 0.0, 0.8), (1.4, 0.7, 1.1))):
        empty = bpy.data.objects.new(f"Place{k}", None)
        empty.instance_type, empty.instance_collection = "COLLECTION", group
        empty.location, empty.rotation_euler, empty.scale = (x, 0, 1.0), (angle, 0, angle), (scale,) * 3
        empty.pass_index = 2
        bpy.context.scene.collection.objects.link(empty)


def curves_object():
    import bpy
    import numpy as np

    data = bpy.data.hair_curves.new("Ring")
    n_curves, n_points = 40, 6
    data.add_curves([n_points] * n_curves)
    angle = np.repeat(np.linspace(0, 2 * np.pi, n_curves, endpoint=False), n_points)
    step = np.tile(np.arange(n_points), n_curves) / (n_points - 1)
    radius_xy = 1.2 + 0.6 * step
    positions = np.stack((radius_xy * np.cos(angle), radius_xy * np.sin(angle), 0.2 + 1.2 * np.sin(step * 2.5)), axis=1)
    data.position_data.foreach_set("vector", positions.astype(np.float32).ravel())
    if data.attributes.get("radius") is None:
        data.attributes.new("radius", "FLOAT", "POINT")
    data.attributes["radius"].data.foreach_set("value", (0.04 - 0.03 * step).astype(np.float32))
    obj = bpy.data.objects.new("Ring", data)
    obj.pass_index = 2
    bpy.context.scene.collection.objects.link(obj)


def strand_end():
    import bpy
    import numpy as np

    scene = bpy.context.scene
    for obj in list(scene.collection.objects):
        if obj.name == "Floor":
            bpy.data.objects.remove(obj)
    cam = scene.camera
    cam.data.type, cam.data.ortho_scale = "ORTHO", 1.5
    tilt = math.radians(5)
    cam.location, cam.rotation_euler = (0, -6 * math.cos(tilt), 6 * math.sin(tilt)), (math.radians(90) - tilt, 0, 0)
    data = bpy.data.hair_curves.new("Strand")
    data.add_curves([2])
    data.position_data.foreach_set("vector", np.array([0, 0, 0, 0, 2, 0], dtype=np.float32))
    data.attributes.new("radius", "FLOAT", "POINT")
    data.attributes["radius"].data.foreach_set("value", np.full(2, 0.3, dtype=np.float32))
    obj = bpy.data.objects.new("Strand", data)
    obj.pass_index = 2
    scene.collection.objects.link(obj)


def main(kind: str, out: str, count: int, shape=None) -> None:
    import bpy

    base_scene(shape)
    if kind == "m2p":
        mesh_to_points()
    elif kind == "gn_points":
        distributed_points("Scatter", 150, (0.03, 0.15))
    elif kind == "hair":
        hair()
    elif kind == "hair_children":
        hair_children()
    elif kind == "hair_instanced":
        hair_instanced()
    elif kind == "curves":
        curves_object()
    elif kind == "strand_end":
        strand_end()
    elif kind == "million":
        distributed_points("Million", count, (0.004, 0.004))
    else:
        raise SystemExit(f"make_points_curves: unknown kind {kind!r}")
    bpy.ops.wm.save_as_mainfile(filepath=out)


def main_each(folder: str, jobs) -> None:
    """Each ``KIND:SHAPE`` of ``jobs`` built into ``folder/KIND_SHAPE_0.blend``, in this one process."""
    for job in jobs:
        kind, shape = job.split(":")
        main(kind, os.path.join(folder, f"{kind}_{shape}_0.blend"), 0, shape)


if __name__ == "__main__":
    if sys.argv[1] == "--each":  # make_points_curves.py --each FOLDER KIND:SHAPE ...
        main_each(sys.argv[2], sys.argv[3:])
    else:
        main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 1_000_000,
             sys.argv[4] if len(sys.argv) > 4 else None)
