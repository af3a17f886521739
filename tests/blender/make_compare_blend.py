"""Build a small .blend for compare's tests: ``python make_compare_blend.py KIND OUT.blend``.

Run in its own process (as make_blend.py). Every scene is a camera looking down
at a floor plane (pass index 1) with a cube (2) and a UV sphere (3) on it, 96x72:

``compositor``  the compositor on: Render Layers -> Glare -> Composite (bpy 5: the
                scene's compositing node group, Glare -> Group Output).
``layers``      two view layers: ``Cubes`` (the active one) shows the floor and
                the cube, ``Spheres`` the floor and the sphere (each excludes the
                other's collection).
``decal``       a 4x3 plane ``Decal`` (index 4) 1e-4 above the floor, well within
                compare's tie depth: a Principled BSDF whose Alpha is a packed 8x6
                checker image's alpha (Closest), so Cycles sees the floor through
                half of it.
``plain``       just the floor, cube and sphere.
``collider``    the floor, a tall box ``Pillar`` (index 2) in a ``Collider`` (4) of the same shape
                face on face (a Principled BSDF of Alpha 0.16: the data passes see through it),
                and two cards in one plane, ``Card`` (5) and its copy ``CardCopy`` (6) shifted
                along it (the Bevy workflow's blueprints: colliders made from their meshes);
                a ``Rock`` (7) of Alpha 0.49 in a collection in no view layer, instanced by
                the empty ``Pile``.
``noindex``     the floor, and five cubes whose pass index is 0 (the background's).
``untitled``    plain, saved with its Render Result image renamed "Untitled" (rendered once by
                Workbench at 4x3 px; Stunt Rally's bmw_m3_gt3.blend, saved by 2.70).
"""

import math


def base_scene():
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 96, 72, 100
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location, cam.rotation_euler = (0, -7, 6), (math.radians(48), 0, 0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    bpy.ops.mesh.primitive_plane_add(size=8, location=(0, 0, 0))
    floor = bpy.context.active_object
    floor.name, floor.pass_index = "Floor", 1
    return scene


def add(op, name, index, collection=None, **kwargs):
    import bpy

    getattr(bpy.ops.mesh, op)(**kwargs)
    obj = bpy.context.active_object
    obj.name, obj.pass_index = name, index
    if collection is not None:
        for c in list(obj.users_collection):
            c.objects.unlink(obj)
        collection.objects.link(obj)
    return obj


def compositor(scene) -> None:
    """Render Layers -> Glare -> the compositor's output."""
    import bpy

    if hasattr(scene, "compositing_node_group"):  # bpy 5: the compositor is a node group of its own
        tree = bpy.data.node_groups.new("Compositing", "CompositorNodeTree")
        scene.compositing_node_group = tree
        tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        layers = tree.nodes.new("CompositorNodeRLayers")
        out = tree.nodes.new("NodeGroupOutput")
        target = out.inputs[0]
    else:
        scene.use_nodes = True
        tree = scene.node_tree
        layers = next(n for n in tree.nodes if n.type == "R_LAYERS")
        out = next(n for n in tree.nodes if n.type == "COMPOSITE")
        target = out.inputs["Image"]
    glare = tree.nodes.new("CompositorNodeGlare")
    tree.links.new(layers.outputs["Image"], glare.inputs["Image"])
    tree.links.new(glare.outputs["Image"], target)
    scene.render.use_compositing = True


def colliders() -> None:
    """A box in a faint collider of its shape, and two cards in one plane (the ``collider`` kind)."""
    import bpy

    for name, index in (("Pillar", 2), ("Collider", 4)):
        box = add("primitive_cube_add", name, index, size=1.5, location=(-1.2, 1.0, 1.6))
        box.scale.z = 2.0
    mat = bpy.data.materials.new("Collider_material")
    mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Alpha"].default_value = 0.16
    box.data.materials.append(mat)
    for name, index, y in (("Card", 5, 0.0), ("CardCopy", 6, 0.1)):
        add("primitive_plane_add", name, index, size=2.0, location=(1.8, y, 0.5))
    # A rock of opacity 0.49 in a collection in no view layer, seen through an instance of it
    rocks = bpy.data.collections.new("Rocks")
    rock = add("primitive_ico_sphere_add", "Rock", 7, rocks, radius=0.8, location=(0, 0, 0))
    faint = bpy.data.materials.new("Faint")
    faint.use_nodes = True
    faint.node_tree.nodes["Principled BSDF"].inputs["Alpha"].default_value = 0.49
    rock.data.materials.append(faint)
    pile = bpy.data.objects.new("Pile", None)
    pile.instance_type, pile.instance_collection, pile.location = "COLLECTION", rocks, (0.3, -1.8, 0.8)
    bpy.context.scene.collection.objects.link(pile)


def rename_render_result(scene) -> None:
    """Render once (Workbench, 4x3 px) and rename the Render Result image "Untitled"."""
    import bpy

    r = scene.render
    size, engine = (r.resolution_x, r.resolution_y), r.engine
    r.engine, r.resolution_x, r.resolution_y = "BLENDER_WORKBENCH", 4, 3
    bpy.ops.render.render()
    bpy.data.images["Render Result"].name = "Untitled"
    r.engine, (r.resolution_x, r.resolution_y) = engine, size


def two_layers(scene) -> None:
    """Cubes (active) and Spheres view layers, each excluding the other's collection."""
    import bpy

    cubes = bpy.data.collections.new("CubeSet")
    spheres = bpy.data.collections.new("SphereSet")
    scene.collection.children.link(cubes)
    scene.collection.children.link(spheres)
    add("primitive_cube_add", "Cube", 2, cubes, size=1.5, location=(-1.5, 0, 0.75))
    add("primitive_uv_sphere_add", "Sphere", 3, spheres, radius=1.0, location=(1.5, 0, 1.0))
    first = scene.view_layers[0]
    first.name = "Cubes"
    second = scene.view_layers.new("Spheres")
    first.layer_collection.children["SphereSet"].exclude = True
    second.layer_collection.children["CubeSet"].exclude = True


def checker_alpha_material():
    """A Principled BSDF with a packed 8x6 checker image as Alpha (Closest interpolation)."""
    import bpy

    image = bpy.data.images.new("Checker", 8, 6, alpha=True)
    pixels = []
    for y in range(6):
        for x in range(8):
            pixels += [0.9, 0.6, 0.1, 1.0 if (x + y) % 2 == 0 else 0.0]
    image.pixels = pixels
    image.pack()
    mat = bpy.data.materials.new("CheckerCutout")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    nodes = mat.node_tree.nodes
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    tex = nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, "Closest"
    mat.node_tree.links.new(tex.outputs["Alpha"], bsdf.inputs["Alpha"])
    mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def build(kind: str, out: str) -> None:
    import bpy

    scene = base_scene()
    if kind == "layers":
        two_layers(scene)
    elif kind == "collider":
        colliders()
    else:
        add("primitive_cube_add", "Cube", 2, size=1.5, location=(-1.8, 1.0, 0.75))
        add("primitive_uv_sphere_add", "Sphere", 3, radius=1.0, location=(1.8, 1.0, 1.0))
    if kind == "noindex":
        for k in range(5):
            add("primitive_cube_add", f"Block{k}", 0, size=0.5, location=(-2.0 + k, -1.5, 0.25))
    if kind == "compositor":
        compositor(scene)
    if kind == "untitled":
        rename_render_result(scene)
    if kind == "decal":
        decal = add("primitive_plane_add", "Decal", 4, size=1.0, location=(0, -1.0, 1e-4))
        decal.scale = (4.0, 3.0, 1.0)
        decal.data.materials.append(checker_alpha_material())
    bpy.ops.wm.save_as_mainfile(filepath=out)


if __name__ == "__main__":
    from builder_main import run

    run(build, "make_compare_blend")
