"""Build every scene of blend/ with bpy, deterministically.

Run from the repository root::

    .venv/bin/python blend/build_scenes.py            # every scene
    .venv/bin/python blend/build_scenes.py spheres_uv  # only some

Each scene is a function below; it starts from Blender's empty factory scene,
adds a camera and objects, and saves ``blend/<name>.blend``. Every object gets
its own ``pass_index >= 1`` (0 is the background in Cycles' IndexOB pass), every
modifier has the same viewport and render settings (the exporter evaluates the
viewport depsgraph, Cycles the render one), and resolutions are small so that
Cycles and rtcore both render in moments. Objects sit a little above the floor
so that no two objects share a face (a tie Cycles and rtcore may break apart).

``SCENES`` lists what each scene checks; ``tests/blender/test_compare.py``
reads it. The corrupt and truncated .blend files the error tests need are made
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


def uv_sphere(name, segments=64, rings=32, radius=1.0, **place):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, radius=radius, calc_uvs=False)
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


@scene("UV spheres 32x16, 64x32, 128x64, 100 px in radius, as ../shared/CYCLES.md's table measured them")
def spheres_uv():
    _, index = new_scene(640, 240)
    add_camera((0, -20, 0), (0, 0, 0), type="ORTHO", ortho_scale=12.8)
    index(uv_sphere("UV32", 32, 16, radius=2.0, location=(-4.2, 0, 0)))
    index(uv_sphere("UV64", 64, 32, radius=2.0, location=(0, 0, 0)))
    index(uv_sphere("UV128", 128, 64, radius=2.0, location=(4.2, 0, 0)))


@scene("icospheres of 4 and 6 subdivisions, 100 px in radius, as ../shared/CYCLES.md's table measured them")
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
