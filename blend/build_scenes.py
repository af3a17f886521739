"""Build every scene of blend/ with bpy, deterministically.

Run from the repository root::

    .venv/bin/python blend/build_scenes.py            # every scene
    .venv/bin/python blend/build_scenes.py spheres_uv  # only some

Each scene is a function below; it starts from Blender's empty factory scene,
adds a camera and objects, and saves ``blend/<name>.blend``. Every object gets
its own ``pass_index >= 1`` (0 is the background in Cycles' IndexOB pass), and
resolutions are small so that Cycles and rtcore both render in moments. The
scenes of issue 10 (``ISSUE10``: render levels and display percentage, hidden
instancers, alpha cut-outs, point clouds, hair and Curves, low-poly spheres,
several materials, ray visibility, holdouts) set viewport and render settings
apart on purpose: headless runs evaluate as a render does. Objects sit a little above the floor
so that no two objects share a face (a tie Cycles and rtcore may break apart).

``SCENES`` lists what each scene checks; ``tests/blender/test_compare.py``
checks the first ones against Cycles, ``tests/blender/test_issue10_scenes.py``
those of issue 10. The corrupt and truncated .blend files the error tests need are made
by the tests themselves.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import bpy
from mathutils import Matrix, Vector

HERE = Path(__file__).resolve().parent

#: Environment variable naming the file the script-marker scene's embedded
#: script would write (were scripts run on load).
MARKER_ENV = "RTCORE_TEST_MARKER"


# -- helpers ------------------------------------------------------------------------------


class _Indices:
    """Hands out pass indices 1, 2, 3, ... in creation order."""

    def __init__(self):
        self.next = 1

    def __call__(self, obj):
        obj.pass_index = self.next
        self.next += 1
        return obj


def new_scene(res_x=320, res_y=240, pixel_aspect=(1.0, 1.0), world=(0.05, 0.05, 0.05)):
    """Blender's empty factory scene at the given resolution."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = res_x, res_y, 100
    r.pixel_aspect_x, r.pixel_aspect_y = pixel_aspect
    scene.frame_start, scene.frame_end = 1, 3
    w = bpy.data.worlds.new("World")
    w.color = world
    scene.world = w
    return scene, _Indices()


def add_camera(loc, target, *, type="PERSP", lens=35.0, sensor_fit="AUTO", sensor_width=36.0,
               sensor_height=24.0, ortho_scale=6.0, shift=(0.0, 0.0), clip_start=0.1, name="Camera",
               active=True):
    """A camera at ``loc`` looking at ``target`` (+Z up), made the scene camera."""
    data = bpy.data.cameras.new(name)
    data.type = type
    data.lens = lens
    data.sensor_fit = sensor_fit
    data.sensor_width, data.sensor_height = sensor_width, sensor_height
    data.ortho_scale = ortho_scale
    data.shift_x, data.shift_y = shift
    data.clip_start, data.clip_end = clip_start, 1000.0
    cam = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(cam)
    cam.location = loc
    cam.rotation_euler = (Vector(target) - Vector(loc)).to_track_quat("-Z", "Y").to_euler()
    if active:
        bpy.context.scene.camera = cam
    return cam


def _placed(obj, name, location=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1)):
    obj.name = name
    obj.data.name = name
    obj.location, obj.rotation_euler, obj.scale = location, [math.radians(a) for a in rotation], scale
    return obj


def uv_sphere(name, segments=64, rings=32, radius=1.0, smooth=False, **place):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, radius=radius, calc_uvs=False)
    if smooth:
        bpy.ops.object.shade_smooth()  # (flat, Auto keeps the facets: a mesh, as Cycles shades it)
    return _placed(bpy.context.object, name, **place)


def ico_sphere(name, subdivisions=4, radius=1.0, **place):
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=subdivisions, radius=radius, calc_uvs=False)
    return _placed(bpy.context.object, name, **place)


def cube(name, size=2.0, **place):
    bpy.ops.mesh.primitive_cube_add(size=size)
    return _placed(bpy.context.object, name, **place)


def plane(name, size=2.0, **place):
    bpy.ops.mesh.primitive_plane_add(size=size)
    return _placed(bpy.context.object, name, **place)


def suzanne(name, subdivision=0, smooth=False, **place):
    bpy.ops.mesh.primitive_monkey_add()
    obj = _placed(bpy.context.object, name, **place)
    if subdivision:
        mod = obj.modifiers.new("Subdivision", "SUBSURF")
        mod.levels = mod.render_levels = subdivision
    if smooth:
        obj.data.polygons.foreach_set("use_smooth", [True] * len(obj.data.polygons))
    return obj


def floor(index, size=12.0, z=0.0):
    return index(plane("Floor", size=size, location=(0, 0, z)))


def material(name, color, metallic=0.0, roughness=0.5, transmission=0.0, ior=1.45, emission=None):
    """A Principled BSDF material (the inputs the exporter reads)."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["IOR"].default_value = ior
    trans = bsdf.inputs.get("Transmission Weight") or bsdf.inputs.get("Transmission")
    trans.default_value = transmission
    if emission is not None:
        (bsdf.inputs.get("Emission Color") or bsdf.inputs.get("Emission")).default_value = (*emission, 1.0)
        bsdf.inputs["Emission Strength"].default_value = 1.0
    mat.diffuse_color = (*color, 1.0)
    return mat


def assign(obj, mat):
    obj.data.materials.clear()
    obj.data.materials.append(mat)
    return obj


def light(name, kind, location, energy, target=(0, 0, 0), size=None, color=(1.0, 1.0, 1.0)):
    data = bpy.data.lights.new(name, kind)
    data.energy = energy
    data.color = color
    if size is not None:
        if kind == "AREA":
            data.size = size
        elif kind in ("POINT", "SPOT"):
            data.shadow_soft_size = size
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    obj.location = location
    obj.rotation_euler = (Vector(target) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    return obj


def boolean(target, cutter, operation):
    """A Boolean modifier on ``target`` with ``cutter`` hidden from render, as Blender users do."""
    mod = target.modifiers.new(f"Boolean {operation.title()}", "BOOLEAN")
    mod.operation = operation
    mod.object = cutter
    mod.solver = "EXACT"
    cutter.hide_render = True
    cutter.display_type = "WIRE"
    return mod


def content(index):
    """The objects the camera scenes look at: a floor, a cube, Suzanne, a sphere."""
    floor(index)
    index(cube("Cube", size=1.2, location=(-1.6, 0.4, 0.62), rotation=(0, 0, 25)))
    index(suzanne("Suzanne", location=(0.1, -0.3, 1.0), rotation=(0, 0, 15)))
    index(uv_sphere("Sphere", 64, 32, radius=0.6, location=(1.7, 0.5, 0.62)))
    index(plane("Panel", size=1.5, location=(0.0, 2.2, 1.5), rotation=(80, 0, 10)))


def save(name: str) -> Path:
    path = HERE / f"{name}.blend"
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 backups
    bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=True, check_existing=False)
    return path


# -- the scenes ---------------------------------------------------------------------------

#: Scene name -> (what it checks, builder). Filled by @scene.
SCENES: dict[str, tuple[str, object]] = {}


def scene(description):
    def register(fn):
        SCENES[fn.__name__] = (description, fn)
        return fn
    return register


EYE, LOOK = (0.5, -7.0, 3.2), (0.0, 0.4, 0.7)


@scene("perspective camera, AUTO sensor fit, landscape 320x240")
def cam_persp_auto():
    _, index = new_scene(320, 240)
    add_camera(EYE, LOOK, lens=35)
    content(index)


@scene("perspective camera, AUTO sensor fit, portrait 120x160")
def cam_persp_auto_portrait():
    _, index = new_scene(120, 160)
    add_camera(EYE, LOOK, lens=30)
    content(index)


@scene("perspective camera, HORIZONTAL sensor fit, portrait 150x200")
def cam_persp_horizontal():
    _, index = new_scene(150, 200)
    add_camera(EYE, LOOK, lens=40, sensor_fit="HORIZONTAL", sensor_width=32.0)
    content(index)


@scene("perspective camera, VERTICAL sensor fit, landscape 240x160")
def cam_persp_vertical():
    _, index = new_scene(240, 160)
    add_camera(EYE, LOOK, lens=30, sensor_fit="VERTICAL", sensor_height=20.0)
    content(index)


@scene("perspective camera, shift x and y, 240x180")
def cam_persp_shift():
    _, index = new_scene(240, 180)
    add_camera(EYE, LOOK, lens=32, shift=(0.12, -0.08))
    content(index)


@scene("perspective camera, pixel aspect 1.5:1, 160x180")
def cam_persp_pixel_aspect():
    _, index = new_scene(160, 180, pixel_aspect=(1.5, 1.0))
    add_camera(EYE, LOOK, lens=35)
    content(index)


@scene("perspective camera, pixel aspect 1:1.25, VERTICAL fit and shift, 240x150, clip start 3")
def cam_persp_pixel_aspect_y():
    _, index = new_scene(240, 150, pixel_aspect=(1.0, 1.25))
    add_camera(EYE, LOOK, lens=30, sensor_fit="VERTICAL", shift=(-0.05, 0.1), clip_start=3.0)
    content(index)


@scene("orthographic camera, AUTO fit, 320x240")
def cam_ortho_auto():
    _, index = new_scene(320, 240)
    add_camera((4.0, -8.0, 6.0), LOOK, type="ORTHO", ortho_scale=6.5)
    content(index)


@scene("orthographic camera, VERTICAL fit, shift, pixel aspect 1.25:1, portrait 150x200")
def cam_ortho_vertical_shift():
    _, index = new_scene(150, 200, pixel_aspect=(1.25, 1.0))
    add_camera((-3.0, -8.0, 5.0), LOOK, type="ORTHO", ortho_scale=5.0, sensor_fit="VERTICAL",
               shift=(0.1, 0.05))
    content(index)


@scene("orthographic camera, HORIZONTAL fit, looking straight down, 200x200")
def cam_ortho_top():
    _, index = new_scene(200, 200)
    add_camera((0.3, 0.2, 10.0), (0.3, 0.2, 0.0), type="ORTHO", ortho_scale=7.0, sensor_fit="HORIZONTAL")
    content(index)


@scene("UV spheres 32x16, 64x32, 128x64, 100 px in radius, as docs/cycles-facts.md's table measured them")
def spheres_uv():
    _, index = new_scene(640, 240)
    add_camera((0, -20, 0), (0, 0, 0), type="ORTHO", ortho_scale=12.8)
    index(uv_sphere("UV32", 32, 16, radius=2.0, smooth=True, location=(-4.2, 0, 0)))
    index(uv_sphere("UV64", 64, 32, radius=2.0, smooth=True, location=(0, 0, 0)))
    index(uv_sphere("UV128", 128, 64, radius=2.0, smooth=True, location=(4.2, 0, 0)))


@scene("icospheres of 4 and 6 subdivisions, 100 px in radius, as docs/cycles-facts.md's table measured them")
def spheres_ico():
    _, index = new_scene(440, 240)
    add_camera((0, -20, 0), (0, 0, 0), type="ORTHO", ortho_scale=8.8)
    index(ico_sphere("Ico4", 4, radius=2.0, location=(-2.1, 0, 0)))
    index(ico_sphere("Ico6", 6, radius=2.0, location=(2.1, 0, 0)))


@scene("UV and icospheres rotated and non-uniformly scaled, about 90 px in radius")
def spheres_transformed():
    _, index = new_scene(720, 220)
    add_camera((0, -20, 0), (0, 0, 0), type="ORTHO", ortho_scale=14.4)
    index(uv_sphere("UV64", 64, 32, radius=1.0, location=(-4.8, 0, 0), rotation=(30, 20, 10), scale=(1.7, 2.0, 1.8)))
    index(ico_sphere("Ico4", 4, radius=1.0, location=(0, 0, 0), rotation=(10, 50, 30), scale=(2.0, 1.6, 1.8)))
    index(uv_sphere("UV128", 128, 64, radius=1.0, location=(4.8, 0, 0), rotation=(-15, 40, 0), scale=(2.0, 2.1, 1.8)))


@scene("spheres in perspective: UV and ico, rotated, non-uniformly scaled, in front of each other")
def spheres_persp():
    _, index = new_scene(320, 240)
    add_camera((0, -9, 1.5), (0, 0, 0.8), lens=40)
    floor(index, z=-0.5)
    index(uv_sphere("UV64", 64, 32, radius=1.0, location=(-1.2, 0, 0.8), rotation=(0, 30, 0), scale=(1.0, 1.0, 1.3)))
    index(ico_sphere("Ico6", 6, radius=0.9, location=(1.1, 0.5, 0.8), rotation=(20, 0, 0)))
    index(uv_sphere("UV128", 128, 64, radius=0.5, location=(0.0, -2.0, 0.4), scale=(1.5, 1.0, 1.0)))


@scene("planes and cubes: rotated, non-uniformly scaled, flat shading")
def planes_cubes():
    _, index = new_scene(320, 240)
    add_camera((2.0, -8.0, 4.0), (0, 0, 0.6), lens=35)
    floor(index)
    index(cube("CubeA", location=(-1.8, 0, 0.81), scale=(0.8, 0.8, 0.8)))
    index(cube("CubeB", location=(0.4, 0.6, 1.2), rotation=(20, 35, 10), scale=(0.5, 1.0, 0.7)))
    index(cube("CubeC", size=0.6, location=(1.9, -1.2, 0.8), rotation=(45, 45, 0)))
    index(plane("PlaneA", size=1.6, location=(-0.6, -1.8, 1.4), rotation=(70, 0, -20), scale=(1.0, 0.6, 1.0)))
    index(plane("PlaneB", size=1.0, location=(2.4, 1.8, 2.0), rotation=(90, 0, 30)))


@scene("Suzanne with a subdivision modifier (levels 2, flat) and smooth-shaded Suzanne (level 1)")
def suzanne_subsurf():
    _, index = new_scene(320, 240)
    add_camera((0, -6.5, 1.6), (0, 0, 1.0), lens=40)
    floor(index)
    index(suzanne("SuzanneFlat", subdivision=2, location=(-1.2, 0, 1.0), rotation=(0, 0, 20)))
    index(suzanne("SuzanneSmooth", subdivision=1, smooth=True, location=(1.2, 0, 1.0), rotation=(0, 0, -20)))


@scene("array modifier (a row of cubes) and mirror modifier (an offset Suzanne mirrored in X)")
def modifiers_array_mirror():
    _, index = new_scene(320, 240)
    add_camera((0, -8, 3.5), (0, 0, 0.8), lens=35)
    floor(index)
    row = index(cube("CubeRow", size=0.6, location=(-2.4, 1.0, 0.32), rotation=(0, 0, 10)))
    arr = row.modifiers.new("Array", "ARRAY")
    arr.count = 5
    arr.relative_offset_displace = (1.6, 0.0, 0.0)
    monkey = index(suzanne("SuzanneMirror", location=(0, -0.5, 1.0)))
    monkey.data.transform(Matrix.Translation((0.9, 0, 0)))
    mirror = monkey.modifiers.new("Mirror", "MIRROR")
    mirror.use_axis = (True, False, False)
    mirror.use_clip = False
    mirror.use_mirror_merge = False


@scene("parenting: a rotated, scaled empty parents a cube, which parents a sphere and Suzanne")
def parenting():
    _, index = new_scene(320, 240)
    add_camera((1.0, -8, 3.0), (0, 0, 1.0), lens=35)
    floor(index)
    root = bpy.data.objects.new("Root", None)
    bpy.context.scene.collection.objects.link(root)
    root.location, root.rotation_euler, root.scale = (0.2, 0.3, 1.2), (0.2, -0.1, 0.5), (1.2, 0.9, 1.0)
    box = index(cube("ChildCube", size=1.0, location=(-1.2, 0, 0)))
    box.parent = root
    ball = index(uv_sphere("GrandchildSphere", 64, 32, radius=0.4, location=(0, 0, 1.0)))
    ball.parent = box
    monkey = index(suzanne("GrandchildSuzanne", location=(2.0, 0, 0.2), rotation=(0, 0, -30), scale=(0.6, 0.6, 0.6)))
    monkey.parent = box


@scene("negative scale: mirrored Suzanne, cube and sphere (flipped winding)")
def negative_scale():
    _, index = new_scene(320, 240)
    add_camera((0, -8, 3.0), (0, 0, 1.0), lens=35)
    floor(index)
    index(suzanne("SuzanneNeg", location=(-1.8, 0, 1.0), rotation=(0, 0, 20), scale=(-1.0, 1.0, 1.0)))
    index(cube("CubeNeg", size=1.0, location=(0.3, 0.6, 0.8), rotation=(10, 0, 30), scale=(-1.0, -0.8, 1.2)))
    index(uv_sphere("SphereNeg", 64, 32, radius=0.7, location=(1.9, -0.3, 0.9), scale=(1.0, -1.0, -1.0)))


@scene("collection instances: three empties instancing a collection of Suzanne and a cube")
def instances_collection():
    _, index = new_scene(320, 240)
    add_camera((0, -9, 4.0), (0, 0, 0.8), lens=35)
    floor(index)
    source = bpy.data.collections.new("Props")
    monkey = index(suzanne("PropSuzanne", location=(0, 0, 0.8), scale=(0.6, 0.6, 0.6)))
    box = index(cube("PropCube", size=0.5, location=(0.7, 0.3, 0.3), rotation=(0, 0, 30)))
    for obj in (monkey, box):
        for c in obj.users_collection:
            c.objects.unlink(obj)
        source.objects.link(obj)
    for k, (x, y, angle, s) in enumerate(((-2.2, 0.5, 20, 1.0), (0.0, -0.5, -15, 1.3), (2.3, 1.0, 60, 0.8))):
        holder = bpy.data.objects.new(f"PropsInstance{k}", None)
        holder.instance_type = "COLLECTION"
        holder.instance_collection = source
        holder.location, holder.rotation_euler, holder.scale = (x, y, 0.01), (0, 0, math.radians(angle)), (s, s, s)
        bpy.context.scene.collection.objects.link(holder)


@scene("geometry-nodes instances: cones instanced on the points of a grid")
def instances_geonodes():
    _, index = new_scene(320, 240)
    add_camera((0, -8, 5.0), (0, 0, 0.3), lens=35)
    floor(index)
    bpy.ops.mesh.primitive_plane_add(size=1.0)
    holder = index(_placed(bpy.context.object, "ConeField", location=(0, 0, 0.01)))
    tree = bpy.data.node_groups.new("ConeField", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = tree.nodes, tree.links
    out = nodes.new("NodeGroupOutput")
    grid = nodes.new("GeometryNodeMeshGrid")
    grid.inputs["Size X"].default_value, grid.inputs["Size Y"].default_value = 4.0, 3.0
    grid.inputs["Vertices X"].default_value, grid.inputs["Vertices Y"].default_value = 4, 3
    points = nodes.new("GeometryNodeMeshToPoints")
    cone = nodes.new("GeometryNodeMeshCone")
    cone.inputs["Vertices"].default_value = 16
    cone.inputs["Radius Bottom"].default_value = 0.35
    cone.inputs["Depth"].default_value = 0.9
    inst = nodes.new("GeometryNodeInstanceOnPoints")
    inst.inputs["Rotation"].default_value = (0.0, 0.0, 0.3)
    links.new(grid.outputs["Mesh"], points.inputs["Mesh"])
    links.new(points.outputs["Points"], inst.inputs["Points"])
    links.new(cone.outputs["Mesh"], inst.inputs["Instance"])
    links.new(inst.outputs["Instances"], out.inputs[0])
    mod = holder.modifiers.new("Cones", "NODES")
    mod.node_group = tree
    holder.location.z = 0.46


@scene("Boolean union, difference and intersection of a cube and a 64x32 UV sphere")
def booleans():
    _, index = new_scene(360, 200)
    add_camera((0.5, -9, 4.5), (0, 0, 0.9), lens=35)
    floor(index)
    for x, op in ((-2.6, "UNION"), (0.0, "DIFFERENCE"), (2.6, "INTERSECT")):
        name = op.title()
        box = index(cube(f"Bool{name}", size=1.6, location=(x, 0, 1.0), rotation=(0, 0, 15)))
        ball = uv_sphere(f"Cutter{name}", 64, 32, radius=1.0, location=(x + 0.5, -0.5, 1.5))
        ball.pass_index = 100 + index.next  # hidden from render, never seen
        boolean(box, ball, op)


@scene("about a million triangles: Suzanne subdivided 5 times (1.0M triangles)")
def million():
    _, index = new_scene(320, 240)
    add_camera((0, -4.2, 1.2), (0, 0, 1.0), lens=40)
    floor(index)
    index(suzanne("SuzanneMillion", subdivision=5, location=(0, 0, 1.0)))


@scene("an empty scene: a camera and nothing to see")
def empty():
    new_scene(160, 120)
    add_camera((0, -5, 1), (0, 0, 0))


@scene("no camera: objects but no scene camera (an error for render and compare)")
def no_camera():
    _, index = new_scene(160, 120)
    index(cube("Cube"))


@scene("animation: a cube moving across frames 1-3 (for frame ranges)")
def animated():
    scene, index = new_scene(160, 120)
    add_camera((0, -8, 1.5), (0, 0, 0.5))
    box = index(cube("MovingCube", size=1.0, location=(-1.5, 0, 0.5)))
    for frame, x in ((1, -1.5), (2, 0.0), (3, 1.5)):
        box.location.x = x
        box.keyframe_insert("location", index=0, frame=frame)
    scene.frame_set(1)


@scene("an embedded text block registered to run on load, that would write a marker file")
def script_marker():
    _, index = new_scene(160, 120)
    add_camera((0, -6, 2), (0, 0, 0.5))
    index(cube("Cube", location=(0, 0, 0.5)))
    text = bpy.data.texts.new("write_marker.py")
    text.write(
        "# Runs on load only when scripts are auto-run: writes the file named by $"
        f"{MARKER_ENV}.\n"
        "import os\n"
        f"path = os.environ.get({MARKER_ENV!r})\n"
        "if path:\n"
        "    with open(path, 'w') as f:\n"
        "        f.write('the embedded script ran')\n"
    )
    text.use_module = True


@scene("the README demo: spheres, floor, cube, Suzanne, instances, a Boolean, lights, colours")
def demo():
    scene, index = new_scene(320, 240, world=(0.35, 0.45, 0.6))
    add_camera((3.4, -7.0, 4.0), (0.0, 0.5, 0.6), lens=30)
    red = material("Red", (0.8, 0.1, 0.08), roughness=0.3)
    blue = material("Blue", (0.1, 0.25, 0.8), metallic=0.6, roughness=0.2)
    glass = material("Glass", (0.95, 0.95, 1.0), roughness=0.0, transmission=1.0, ior=1.5)
    gold = material("Gold", (0.9, 0.65, 0.2), metallic=1.0, roughness=0.25)
    grey = material("Floor", (0.6, 0.6, 0.55), roughness=0.8)
    green = material("Green", (0.15, 0.6, 0.2))
    lamp = material("Lamp", (1.0, 0.9, 0.6), emission=(1.0, 0.8, 0.4))
    assign(floor(index, size=40.0), grey)
    assign(index(uv_sphere("RedBall", 64, 32, radius=0.8, location=(-2.6, 1.2, 0.81))), red)
    assign(index(ico_sphere("GlassBall", 5, radius=0.6, location=(-1.3, -1.5, 0.61))), glass)
    assign(index(cube("BlueCube", size=1.2, location=(0.2, 2.4, 0.61), rotation=(0, 0, 30))), blue)
    assign(index(suzanne("Suzanne", subdivision=2, smooth=True, location=(0.5, -0.3, 0.9), rotation=(0, 0, 25))),
           gold)
    # A Boolean: a cube with a sphere carved out of its corner
    carved = assign(index(cube("Carved", size=1.2, location=(2.6, 0.9, 0.61), rotation=(0, 0, -20))), green)
    cutter = uv_sphere("Carver", 64, 32, radius=0.8, location=(2.75, 0.25, 1.1))
    boolean(carved, cutter, "DIFFERENCE")
    cutter.pass_index = 99
    # Collection instances: a ring of small emissive spheres around Suzanne
    pebbles = bpy.data.collections.new("Pebbles")
    pebble = assign(index(uv_sphere("Pebble", 32, 16, radius=0.2)), lamp)
    for c in pebble.users_collection:
        c.objects.unlink(pebble)
    pebbles.objects.link(pebble)
    for k in range(8):
        angle = 2 * math.pi * k / 8
        holder = bpy.data.objects.new(f"Pebble{k}", None)
        holder.instance_type, holder.instance_collection = "COLLECTION", pebbles
        holder.location = (0.5 + 1.5 * math.cos(angle), -0.3 + 1.5 * math.sin(angle), 0.21)
        scene.collection.objects.link(holder)
    light("Sun", "SUN", (4, -4, 8), 3.0, target=(0, 0, 0))
    light("Key", "AREA", (-4, -3, 5), 400.0, target=(0, 0, 0.5), size=2.0)
    light("Fill", "POINT", (3, 3, 3), 150.0, size=0.3, color=(0.9, 0.95, 1.0))


# -- issue 10: what real files hold -------------------------------------------------------

#: The scenes of issue 10 (tests/blender/test_issue10_scenes.py checks each against Cycles).
ISSUE10: list[str] = []


def issue10(description):
    """@scene, and listed in ISSUE10."""
    def register(fn):
        ISSUE10.append(fn.__name__)
        return scene(description)(fn)
    return register


SMALL = (160, 120)
TOP_EYE, TOP_LOOK = (0.0, -6.0, 4.5), (0.0, 0.0, 0.6)


def small_scene(res=SMALL, eye=TOP_EYE, look=TOP_LOOK, lens=35.0):
    """A small scene, a camera looking down at it and a floor (pass index 1)."""
    _, index = new_scene(*res)
    add_camera(eye, look, lens=lens)
    floor(index, size=14.0, z=-0.01)
    return index


def node_group(name, build):
    """A geometry-nodes group Geometry -> ... -> Geometry; ``build(nodes, links, group_in, group_out)``."""
    tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    build(tree.nodes, tree.links, tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput"))
    return tree


def with_nodes(obj, tree):
    obj.modifiers.new(tree.name, "NODES").node_group = tree
    return obj


def see_through(name):
    """A material Cycles' data passes see through (a Transparent BSDF as its surface)."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    tree.links.new(tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], out.inputs["Surface"])
    return mat


def particle_grains(emitter, grain, count, *, display=100, show_emitter=True, seed=3):
    """Particles on ``emitter``'s faces at frame 1, each an instance of ``grain`` (no physics)."""
    emitter.modifiers.new("Grains", "PARTICLE_SYSTEM")
    system = emitter.particle_systems[0]
    system.seed = seed
    settings = system.settings
    settings.count, settings.frame_start, settings.frame_end = count, 1, 1
    settings.physics_type, settings.render_type, settings.instance_object = "NO", "OBJECT", grain
    settings.display_percentage, settings.particle_size = display, 1.0
    settings.use_rotations, settings.rotation_mode = True, "NOR"
    emitter.show_instancer_for_render = show_emitter
    emitter.show_instancer_for_viewport = True
    return settings


def mask_image(name, width, height):
    """A packed RGBA image: alpha 1 on a ring, a bar and a corner block, 0 elsewhere."""
    import numpy as np

    image = bpy.data.images.new(name, width, height, alpha=True)
    v, u = np.mgrid[0:height, 0:width]
    x, y = (u + 0.5) / width - 0.5, (v + 0.5) / height - 0.5
    r = np.hypot(x * 1.3, y)
    alpha = ((r > 0.22) & (r < 0.38)) | ((np.abs(x) < 0.06) & (np.abs(y) < 0.45)) | ((y > 0.3) & (x < -0.25))
    rgba = np.empty((height, width, 4), np.float32)
    rgba[..., 0], rgba[..., 1], rgba[..., 2] = 0.9, 0.5 + 0.4 * (u / width), 0.2
    rgba[..., 3] = alpha
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    return image


def cutout_material(name, image, interpolation, principled_alpha=False):
    """The image's colour on a Principled BSDF, its alpha cutting out: a Mix with a Transparent
    BSDF (or the Principled BSDF's Alpha)."""
    mat = material(name, (0.8, 0.6, 0.2))
    tree = mat.node_tree
    bsdf = tree.nodes["Principled BSDF"]
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, interpolation
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    if principled_alpha:
        tree.links.new(tex.outputs["Alpha"], bsdf.inputs["Alpha"])
        return mat
    mix = tree.nodes.new("ShaderNodeMixShader")
    tree.links.new(tex.outputs["Alpha"], mix.inputs["Fac"])
    tree.links.new(tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[1])
    tree.links.new(bsdf.outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], out.inputs["Surface"])
    return mat


@issue10("render settings: Subdivision at viewport level 0 / render level 2, particles at 17% display")
def render_levels():
    index = small_scene()
    monkey = index(suzanne("SubdividedSuzanne", location=(-1.1, 0.3, 1.0), rotation=(0, 0, 20)))
    sub = monkey.modifiers.new("Subdivision", "SUBSURF")
    sub.levels, sub.render_levels = 0, 2
    emitter = index(plane("Emitter", size=2.4, location=(1.4, -0.4, 0.4), rotation=(0, 0, 10)))
    # The grain itself lies out of view; its instances are the particles
    grain = index(ico_sphere("Grain", subdivisions=1, radius=0.14, location=(0, 60, 0)))
    particle_grains(emitter, grain, 80, display=17)


@issue10("hidden emitter: particles of an emitter whose Show Emitter is off for renders (on in the viewport)")
def hidden_emitter():
    index = small_scene()
    emitter = index(ico_sphere("Emitter", subdivisions=2, radius=1.0, location=(0, 0.2, 1.1)))
    grain = index(cube("Pebble", size=0.22, location=(0, 60, 0)))
    particle_grains(emitter, grain, 120, show_emitter=False)


@issue10("hidden vertex instancer: a mesh instancing a cube on its vertices, Show Instancer off for renders")
def hidden_vertex_instancer():
    index = small_scene()
    parent = index(ico_sphere("Dots", subdivisions=1, radius=1.3, location=(0, 0.2, 1.4)))
    parent.instance_type = "VERTS"
    parent.show_instancer_for_render = False
    parent.show_instancer_for_viewport = True
    bead = index(cube("Bead", size=0.45, location=(0, 0.2, 1.4), rotation=(0, 0, 20)))
    bead.parent = parent
    bead.matrix_parent_inverse = parent.matrix_world.inverted()


def cutout_scene(interpolation, image_size):
    index = small_scene(eye=(0.3, -1.6, 4.2), look=(0, 0, 0), lens=35)
    card = index(plane("Card", size=3.0, location=(0, 0, 0.6), rotation=(0, 0, 15)))
    assign(card, cutout_material("Cut", mask_image("Mask", *image_size), interpolation))
    return card


@issue10("alpha cut-out: a packed 48x32 image (Closest) whose alpha mixes a Transparent BSDF in, on a plane")
def cutout_closest():
    cutout_scene("Closest", (48, 32))


@issue10("alpha cut-out: a packed 192x128 image (Linear) through the Principled BSDF's Alpha, on a plane")
def cutout_linear():
    card = cutout_scene("Linear", (192, 128))
    assign(card, cutout_material("CutLinear", bpy.data.images["Mask"], "Linear", principled_alpha=True))


@issue10("point cloud: an icosphere's vertices as points of radius 0.12 (geometry nodes Mesh to Points)")
def points_mesh():
    index = small_scene()
    dots = index(ico_sphere("Dots", subdivisions=2, radius=1.4, location=(0, 0, 1.5)))

    def build(nodes, links, gi, go):
        m2p = nodes.new("GeometryNodeMeshToPoints")
        m2p.inputs["Radius"].default_value = 0.12
        links.new(gi.outputs[0], m2p.inputs["Mesh"])
        links.new(m2p.outputs[0], go.inputs[0])

    with_nodes(dots, node_group("MeshToPoints", build))


@issue10("point cloud: 150 points distributed on a plane by geometry nodes (seeded), random radii 0.04-0.16")
def points_geonodes():
    index = small_scene()
    field = index(plane("Scatter", size=3.2, location=(0, 0, 0.3)))

    def build(nodes, links, gi, go):
        dist = nodes.new("GeometryNodeDistributePointsOnFaces")
        dist.inputs["Density"].default_value = 150 / 3.2 ** 2
        dist.inputs["Seed"].default_value = 7
        rand = nodes.new("FunctionNodeRandomValue")
        rand.data_type = "FLOAT"
        # The float Min and Max (the node has one pair per data type)
        low, high = (next(i for i in rand.inputs if i.name == n and i.type == "VALUE") for n in ("Min", "Max"))
        low.default_value, high.default_value = 0.04, 0.16
        radius = nodes.new("GeometryNodeSetPointRadius")
        links.new(gi.outputs[0], dist.inputs["Mesh"])
        links.new(dist.outputs["Points"], radius.inputs["Points"])
        links.new(next(o for o in rand.outputs if o.type == "VALUE"), radius.inputs["Radius"])
        links.new(radius.outputs[0], go.inputs[0])

    with_nodes(field, node_group("Scatter", build))


@issue10("particle hair: 300 strands (3D curves, root radius 0.03, pointed tips) on a shown UV sphere, 320x240")
def hair_particles():
    index = small_scene(res=(320, 240))
    bpy.context.scene.cycles_curves.shape = "THICK"
    head = index(uv_sphere("Head", 32, 16, radius=0.9, location=(0, 0, 1.1)))
    head.data.polygons.foreach_set("use_smooth", [True] * len(head.data.polygons))
    head.modifiers.new("Fur", "PARTICLE_SYSTEM")
    settings = head.particle_systems[0].settings
    settings.type, settings.count, settings.hair_length = "HAIR", 300, 0.8
    settings.root_radius, settings.tip_radius, settings.radius_scale = 1.0, 0.0, 0.06
    settings.use_emit_random = True
    settings.render_step, settings.display_step = 3, 2
    settings.use_hair_bspline = False
    settings.display_percentage = 40


@issue10("Curves object: 40 Catmull-Rom curves of 6 points in a ring (ribbons), radius 0.045 to 0.015, 320x240")
def curves_object():
    import numpy as np

    index = small_scene(res=(320, 240))
    bpy.context.scene.cycles_curves.shape = "RIBBONS"
    data = bpy.data.hair_curves.new("Ring")
    n_curves, n_points = 40, 6
    data.add_curves([n_points] * n_curves)
    angle = np.repeat(np.linspace(0, 2 * np.pi, n_curves, endpoint=False), n_points)
    step = np.tile(np.arange(n_points), n_curves) / (n_points - 1)
    spread = 1.1 + 0.6 * step
    points = np.stack((spread * np.cos(angle), spread * np.sin(angle), 0.2 + 1.3 * np.sin(step * 2.5)), axis=1)
    data.position_data.foreach_set("vector", points.astype(np.float32).ravel())
    if data.attributes.get("radius") is None:
        data.attributes.new("radius", "FLOAT", "POINT")
    data.attributes["radius"].data.foreach_set("value", (0.045 - 0.03 * step).astype(np.float32))
    ring = bpy.data.objects.new("Ring", data)
    bpy.context.scene.collection.objects.link(ring)
    index(ring)


@issue10("low-poly spheres: icospheres of 2 subdivisions, flat and smooth (both faceted in Cycles: meshes)")
def lowpoly_spheres():
    index = small_scene(eye=(0, -7.0, 2.5), look=(0, 0, 0.9))
    index(ico_sphere("RockFlat", subdivisions=2, radius=1.0, location=(-1.15, 0, 1.0), rotation=(10, 20, 0)))
    smooth = index(ico_sphere("RockSmooth", subdivisions=2, radius=1.0, location=(1.15, 0, 1.0)))
    smooth.data.polygons.foreach_set("use_smooth", [True] * len(smooth.data.polygons))


@issue10("several materials: a cube (object-linked slot 2 see-through), Suzanne (data slot 2 see-through), "
         "a grid whose geometry nodes set a see-through material on half its faces")
def multi_material():
    index = small_scene()
    solid, clear = material("Solid", (0.7, 0.2, 0.1)), see_through("Clear")
    box = index(cube("Crate", size=1.5, location=(-1.3, 0.3, 0.76), rotation=(0, 0, 30)))
    box.data.materials.append(solid)
    box.data.materials.append(solid)
    box.material_slots[1].link = "OBJECT"  # slot 2: the object's own material, not the mesh's
    box.material_slots[1].material = clear
    # The top and the two faces nearest the camera use slot 2: the crate's inside shows
    centers = [p.center for p in box.data.polygons]
    for poly, c in zip(box.data.polygons, centers):
        poly.material_index = 1 if c.z > 0.5 or c.y < -0.5 else 0
    monkey = index(suzanne("Suzanne", location=(1.3, 0, 1.0), rotation=(0, 0, -20)))
    monkey.data.materials.append(material("Skin", (0.2, 0.5, 0.8)))
    monkey.data.materials.append(clear)
    for poly in monkey.data.polygons:  # the left half sees through
        poly.material_index = 1 if poly.center.x > 0.05 else 0
    tiles = index(plane("Tiles", size=1.0, location=(0.1, -1.6, 0.02)))

    def build(nodes, links, gi, go):
        grid = nodes.new("GeometryNodeMeshGrid")
        grid.inputs["Size X"].default_value, grid.inputs["Size Y"].default_value = 2.4, 1.2
        grid.inputs["Vertices X"].default_value, grid.inputs["Vertices Y"].default_value = 9, 5
        base, cut = nodes.new("GeometryNodeSetMaterial"), nodes.new("GeometryNodeSetMaterial")
        base.inputs["Material"].default_value, cut.inputs["Material"].default_value = solid, clear
        # Faces of odd index see through (stripes across the 8 x 4 faces)
        parity = nodes.new("ShaderNodeMath")
        parity.operation, parity.inputs[1].default_value = "MODULO", 2.0
        links.new(nodes.new("GeometryNodeInputIndex").outputs[0], parity.inputs[0])
        links.new(grid.outputs["Mesh"], base.inputs["Geometry"])
        links.new(base.outputs[0], cut.inputs["Geometry"])
        links.new(parity.outputs[0], cut.inputs["Selection"])
        links.new(cut.outputs[0], go.inputs[0])

    with_nodes(tiles, node_group("Tiles", build))


@issue10("ray visibility: camera-invisible Suzanne, a hide_render cube and an excluded collection in front of a wall")
def camera_invisible():
    index = small_scene()
    index(cube("Wall", size=1.0, location=(0, 1.6, 1.2), scale=(3.0, 0.2, 1.2)))
    ghost = index(suzanne("Ghost", location=(-1.0, -0.4, 1.0)))
    ghost.visible_camera = False
    hidden = index(cube("Hidden", size=0.9, location=(1.2, -0.6, 0.5)))
    hidden.hide_render = True
    index(cube("Seen", size=0.7, location=(1.6, 0.8, 0.36), rotation=(0, 0, 35)))
    away = bpy.data.collections.new("Excluded")
    bpy.context.scene.collection.children.link(away)
    stray = index(cube("Stray", size=1.0, location=(0, -1.5, 0.5)))
    for c in stray.users_collection:
        c.objects.unlink(stray)
    away.objects.link(stray)
    bpy.context.view_layer.layer_collection.children["Excluded"].exclude = True


@issue10("holdouts: a cube and Suzanne in a holdout collection, a holdout object, in front of a wall")
def holdout_collection():
    index = small_scene()
    index(cube("Wall", size=1.0, location=(0, 1.6, 1.2), scale=(3.0, 0.2, 1.2)))
    group = bpy.data.collections.new("Holdouts")
    bpy.context.scene.collection.children.link(group)
    for obj in (index(cube("HoleCube", size=1.0, location=(-1.3, 0.2, 0.8), rotation=(0, 0, 25))),
                index(suzanne("HoleSuzanne", location=(0.2, 0.0, 1.1)))):
        for c in obj.users_collection:
            c.objects.unlink(obj)
        group.objects.link(obj)
    bpy.context.view_layer.layer_collection.children["Holdouts"].holdout = True
    index(cube("HoleObject", size=0.8, location=(1.7, 0.3, 0.5), rotation=(0, 0, -20))).is_holdout = True
    index(cube("Seen", size=0.6, location=(1.7, -1.0, 0.31)))


def main(argv: list[str]) -> int:
    names = argv or list(SCENES)
    unknown = [n for n in names if n not in SCENES]
    if unknown:
        print(f"build_scenes: unknown scene(s) {', '.join(unknown)}; known: {', '.join(SCENES)}", file=sys.stderr)
        return 2
    for name in names:
        description, build = SCENES[name]
        build()
        path = save(name)
        print(f"{path.relative_to(HERE.parent)}: {description}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
