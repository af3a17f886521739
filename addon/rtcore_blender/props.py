"""Settings stored in the .blend: ``scene.rtcore`` and ``object.rtcore``.

The choices of Acceleration, Sphere Method and Triangle Test are rtcore's own
lists (the structure registry :func:`rtcore.accel.available`,
:data:`rtcore.rays.SPHERE_METHODS`, ``TRIANGLE_TESTS``); this module only adds
the words the UI shows for them and the numbers .blend files store.
"""

import zlib

import bpy
from bpy.props import EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, PointerProperty

from .core import rtcore

#: UI label and tooltip of each choice rtcore offers (a choice missing here shows its own name).
CHOICE_TEXT = {
    "bvh": ("BVH", "Bounding volume hierarchy (SAH)"),
    "octree": ("Octree", "Octree of boxes"),
    "grid": ("Grid", "Uniform grid"),
    "bounds": ("Bounds", "Bounding boxes of objects only"),
    "none": ("None", "Test every primitive against every ray"),
    "algebraic": ("Algebraic", "Roots of the quadratic (lecture §7)"),
    "geometric": ("Geometric", "Closest approach to the centre (lecture §8)"),
    "lecture": ("Lecture", "Plane hit, then the precomputed U1, u0, V1, v0 test (lecture §11)"),
    "watertight": ("Watertight", "Woop, Benthin and Wald (2013): no cracks between triangles"),
    "auto": ("Auto", "The item buffer or the traversal, by an estimate of the frame's work"),
    "item-buffer": ("Item Buffer", "Project every item into the image, re-test the candidates of each pixel "
                                   "(Weghorst, Hooper and Greenberg 1984): no structure is built"),
    "traverse": ("Traverse", "Trace each camera ray through the Acceleration structure"),
}
#: A setting's own words for a choice whose name another setting shares (shadow rays' auto, traverse).
SETTING_TEXT = {
    "shadow_rays": {
        "auto": ("Auto", "The light buffer or the traversal, per light, by an estimate of the work"),
        "light-buffer": ("Light Buffer", "Shadow rays to point, spot and sun lights test only the items of their "
                                         "cell of a grid around the light (Haines and Greenberg 1986)"),
        "traverse": ("Traverse", "Trace each shadow ray through the Acceleration structure"),
    },
}

#: The number .blend files store for each choice: never change one, give a new choice the next free
#: number (``tests/blender/test_settings.py`` pins them). The structures keep the add-on's first order.
CHOICE_NUMBERS = {
    "accel": {"bvh": 0, "octree": 1, "grid": 2, "bounds": 3, "none": 4},
    "sphere": {"algebraic": 0, "geometric": 1},
    "triangle": {"lecture": 0, "watertight": 1},
    "camera_rays": {"auto": 0, "item-buffer": 1, "traverse": 2},
    "shadow_rays": {"auto": 0, "light-buffer": 1, "traverse": 2},
    "mode": {"cast": 0, "trace": 1, "path": 2},
}

#: Where the numbers of choices without one start (a registered plug-in structure, say).
UNLISTED_NUMBERS = 1000


def choice_number(setting: str, name: str) -> int:
    """The stored number of choice ``name`` of ``setting``: its entry in :data:`CHOICE_NUMBERS`, else
    one derived from the name alone (stable whatever else is registered, and above the listed ones)."""
    listed = CHOICE_NUMBERS.get(setting, {})
    if name in listed:
        return listed[name]
    return UNLISTED_NUMBERS + zlib.crc32(name.encode()) % 1_000_000


def choice_items(setting: str, names) -> tuple:
    """EnumProperty items ``(identifier, label, tooltip, number)`` of rtcore's choices ``names``
    of ``setting`` (listed ones first, in their numbers' order; the UI words of
    :data:`CHOICE_TEXT`, or the name itself for a choice it lacks)."""
    text = {**CHOICE_TEXT, **SETTING_TEXT.get(setting, {})}
    items = [(name, *text.get(name, (name.title(), name)), choice_number(setting, name)) for name in names]
    return tuple(sorted(items, key=lambda item: item[3]))


#: Structures, the most capable first (the add-on's order since its first version)
ACCELERATOR_ITEMS = choice_items("accel", rtcore.accel.available())
SPHERE_ITEMS = choice_items("sphere", rtcore.rays.SPHERE_METHODS)
TRIANGLE_ITEMS = choice_items("triangle", rtcore.rays.TRIANGLE_TESTS)
#: How camera rays find their first hits
CAMERA_RAYS_ITEMS = choice_items("camera_rays", rtcore.rays.CAMERA_RAYS)
#: How shadow rays find blockers
SHADOW_RAYS_ITEMS = choice_items("shadow_rays", rtcore.rays.SHADOW_RAYS)


class RTCORE_SceneSettings(bpy.types.PropertyGroup):
    """The algorithm choices of one render (Render Properties > rtcore)."""

    mode: EnumProperty(
        name="Mode",
        items=(
            ("CAST", "Cast", "One primary ray per pixel, headlight shading (lecture §1)",
             CHOICE_NUMBERS["mode"]["cast"]),
            ("TRACE", "Trace", "Recursive ray tracing with lights, shadows, reflection and refraction",
             CHOICE_NUMBERS["mode"]["trace"]),
            ("PATH", "Path", "Path tracing with the material's BSDFs, light sampling and MIS; bounces from "
             "the scene's Cycles Light Paths settings", CHOICE_NUMBERS["mode"]["path"]),
        ),
        default="CAST",
    )
    accel: EnumProperty(name="Acceleration", items=ACCELERATOR_ITEMS, default="bvh")
    camera_rays: EnumProperty(name="Camera Rays", items=CAMERA_RAYS_ITEMS, default="auto")
    shadow_rays: EnumProperty(name="Shadow Rays", items=SHADOW_RAYS_ITEMS, default="auto")
    sphere: EnumProperty(name="Sphere Method", items=SPHERE_ITEMS, default="algebraic")
    triangle: EnumProperty(name="Triangle Test", items=TRIANGLE_ITEMS, default="lecture")
    samples: IntProperty(name="Samples", description="Samples per pixel", default=1, min=1, soft_max=64)
    max_depth: IntProperty(name="Max Depth", description="Maximum ray depth (Trace mode)", default=4, min=0, soft_max=16)
    threshold: FloatProperty(
        name="Threshold",
        description="The lecture's intersection Threshold (§5)",
        default=1e-6,
        min=1e-12,
        soft_max=1e-2,
        precision=8,
    )
    workers: IntProperty(
        name="Processes",
        description=(
            "Processes rendering tiles (0: every core). More than 1 starts fresh Python "
            "processes that share the scene's structures, built once; they pay off on long renders"
        ),
        default=1,
        min=0,
        soft_max=16,
    )
    viewport_scale: IntProperty(
        name="Viewport Pixel Size",
        description="Render the viewport at 1/N of its resolution",
        default=4,
        min=1,
        max=16,
    )


class RTCORE_ObjectSettings(bpy.types.PropertyGroup):
    """How rtcore traces one object (Object Properties > rtcore primitive)."""

    primitive: EnumProperty(
        name="Primitive",
        items=(
            ("AUTO", "Auto", "Recognise UV spheres, icospheres, planes and cubes; else a triangle mesh"),
            ("MESH", "Mesh", "Always the evaluated triangle mesh"),
            ("SPHERE", "Sphere", "The sphere filling the mesh's bounding box (object space)"),
            ("PLANE", "Plane", "The infinite plane z = 0 of the object (inside below)"),
            ("BOX", "Box", "The mesh's bounding box (object space)"),
            ("QUADRIC", "Quadric", "The quadric F(x, y, z) = 0 with the ten coefficients below (object space)"),
        ),
        default="AUTO",
    )
    quadric: FloatVectorProperty(
        name="Quadric",
        description=(
            "A..J of F = A·x² + 2B·xy + 2C·xz + 2D·x + E·y² + 2F·yz + 2G·y + H·z² + 2I·z + J (solid where F < 0)"
        ),
        size=len(rtcore.shapes.quadric.COEFFICIENTS),
        default=(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, -1.0),
    )


CLASSES = (RTCORE_SceneSettings, RTCORE_ObjectSettings)


def register_properties():
    bpy.types.Scene.rtcore = PointerProperty(type=RTCORE_SceneSettings)
    bpy.types.Object.rtcore = PointerProperty(type=RTCORE_ObjectSettings)


def unregister_properties():
    del bpy.types.Object.rtcore
    del bpy.types.Scene.rtcore
