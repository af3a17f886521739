"""Build the geometry-nodes scatters of blend/ with bpy, deterministically (issue 18).

Run from the repository root::

    .venv/bin/python blend/build_scatter.py              # scatter_100k.blend
    .venv/bin/python blend/build_scatter.py 1000000      # scatter_1m.blend (any count: scatter_<n>.blend)

The scatter is built the way Blender users build forests and crowds: a ground grid whose
geometry-nodes modifier runs Distribute Points on Faces, then Instance on Points with a
collection of ten small meshes (Collection Info, Separate Children, Reset Children), Pick
Instance with a random index, a random rotation about every axis and a random scale; Delete
Geometry keeps exactly the first ``n`` points, and Join Geometry keeps the ground itself. The
collection is excluded from the view layer (its objects are seen only through the instances),
and each of the ten meshes has its own pass index (2..11; the ground 1), so that the Object
Index pass tells the meshes apart.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import bpy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from build_scenes import add_camera, new_scene, node_group, save  # noqa: E402

#: Side (m) of the square ground the points are scattered on.
GROUND = 60.0
#: Points drawn per m² beyond the ``n`` kept (Distribute's count is random: Delete keeps ``n``).
SPARE = 1.04


def parts():
    """The collection ``Parts`` of the ten instanced meshes (pass indices 2..11), excluded from the view layer."""
    ops = bpy.ops.mesh
    makers = [
        ("Rock", lambda: ops.primitive_ico_sphere_add(subdivisions=1, radius=0.3)),
        ("Boulder", lambda: ops.primitive_ico_sphere_add(subdivisions=2, radius=0.35)),
        ("Crate", lambda: ops.primitive_cube_add(size=0.45)),
        ("Cone", lambda: ops.primitive_cone_add(vertices=12, radius1=0.25, depth=0.7)),
        ("Post", lambda: ops.primitive_cylinder_add(vertices=10, radius=0.12, depth=0.8)),
        ("Ball", lambda: ops.primitive_uv_sphere_add(segments=12, ring_count=6, radius=0.25)),
        ("Head", lambda: ops.primitive_monkey_add(size=0.5)),
        ("Ring", lambda: ops.primitive_torus_add(major_radius=0.3, minor_radius=0.08, major_segments=16,
                                                 minor_segments=6)),
        ("Spike", lambda: ops.primitive_cone_add(vertices=5, radius1=0.1, depth=0.9)),
        ("Slab", lambda: ops.primitive_cube_add(size=1.0, scale=(0.5, 0.3, 0.08))),
    ]
    collection = bpy.data.collections.new("Parts")
    bpy.context.scene.collection.children.link(collection)
    for k, (name, make) in enumerate(makers):
        make()
        obj = bpy.context.object
        obj.name = obj.data.name = name
        obj.pass_index = 2 + k
        obj.location = (0.0, 0.0, 0.0)
        bpy.ops.object.transform_apply(location=False, rotation=True, scale=True)
        for c in obj.users_collection:
            c.objects.unlink(obj)
        collection.objects.link(obj)
    bpy.context.view_layer.layer_collection.children["Parts"].exclude = True
    return collection


def _socket(sockets, name, kind):
    """The socket called ``name`` of type ``kind`` ('INT', 'VALUE', 'VECTOR', ...) (Random Value has one per type)."""
    return next(s for s in sockets if s.name == name and s.type == kind)


def _random(nodes, kind, lo, hi, seed):
    """A Random Value node of data type ``kind`` ('INT', 'FLOAT', 'FLOAT_VECTOR') between ``lo`` and ``hi``."""
    node = nodes.new("FunctionNodeRandomValue")
    node.data_type = kind
    socket_type = {"INT": "INT", "FLOAT": "VALUE", "FLOAT_VECTOR": "VECTOR"}[kind]
    _socket(node.inputs, "Min", socket_type).default_value = lo
    _socket(node.inputs, "Max", socket_type).default_value = hi
    node.inputs["Seed"].default_value = seed
    return _socket(node.outputs, "Value", socket_type)


def scatter_tree(collection, n: int):
    """The modifier's node tree: the ground, and ``n`` random instances of ``collection``'s meshes on it."""
    def build(nodes, links, group_in, group_out):
        distribute = nodes.new("GeometryNodeDistributePointsOnFaces")
        distribute.distribute_method = "RANDOM"
        distribute.inputs["Density"].default_value = SPARE * n / GROUND**2
        distribute.inputs["Seed"].default_value = 18
        # Exactly n points: those of index n and above go
        index = nodes.new("GeometryNodeInputIndex")
        beyond = nodes.new("FunctionNodeCompare")
        beyond.data_type, beyond.operation = "INT", "GREATER_EQUAL"
        _socket(beyond.inputs, "B", "INT").default_value = n
        links.new(index.outputs["Index"], _socket(beyond.inputs, "A", "INT"))
        trim = nodes.new("GeometryNodeDeleteGeometry")
        trim.domain = "POINT"
        info = nodes.new("GeometryNodeCollectionInfo")
        info.transform_space = "ORIGINAL"
        info.inputs["Collection"].default_value = collection
        info.inputs["Separate Children"].default_value = True
        info.inputs["Reset Children"].default_value = True
        place = nodes.new("GeometryNodeInstanceOnPoints")
        place.inputs["Pick Instance"].default_value = True
        join = nodes.new("GeometryNodeJoinGeometry")
        links.new(group_in.outputs[0], distribute.inputs["Mesh"])
        links.new(distribute.outputs["Points"], trim.inputs["Geometry"])
        links.new(_socket(beyond.outputs, "Result", "BOOLEAN"), trim.inputs["Selection"])
        links.new(trim.outputs["Geometry"], place.inputs["Points"])
        links.new(info.outputs[0], place.inputs["Instance"])
        links.new(_random(nodes, "INT", 0, 9, 1), place.inputs["Instance Index"])
        links.new(_random(nodes, "FLOAT_VECTOR", (0.0, 0.0, 0.0), (2 * math.pi,) * 3, 2), place.inputs["Rotation"])
        links.new(_random(nodes, "FLOAT", 0.5, 1.3, 3), place.inputs["Scale"])
        links.new(place.outputs["Instances"], join.inputs[0])
        links.new(group_in.outputs[0], join.inputs[0])
        links.new(join.outputs[0], group_out.inputs[0])

    return node_group("Scatter", build)


def scatter(n: int):
    """The ground (pass index 1) with ``n`` instances, seen at 320x240 from above at an angle."""
    _, index = new_scene(320, 240)
    add_camera((0.0, -0.62 * GROUND, 0.3 * GROUND), (0.0, -0.05 * GROUND, 0.0), lens=30)
    collection = parts()
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=30, y_subdivisions=30, size=GROUND)
    ground = bpy.context.object
    ground.name = ground.data.name = "Ground"
    index(ground)
    ground.modifiers.new("Scatter", "NODES").node_group = scatter_tree(collection, n)


def name_of(n: int) -> str:
    return "scatter_1m" if n == 1_000_000 else "scatter_100k" if n == 100_000 else f"scatter_{n}"


def main(argv: list[str]) -> int:
    for n in [int(a) for a in argv] or [100_000]:
        scatter(n)
        path = save(name_of(n))
        print(f"{path.relative_to(path.parent.parent)}: {n:,} geometry-nodes instances of 10 meshes on a ground")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
