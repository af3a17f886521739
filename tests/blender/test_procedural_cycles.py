"""Procedural textures and texture coordinates against Cycles (rtcore.procedural; docs/bsdf.md).

One sphere per case, a Diffuse BSDF whose Color is the texture (DiffCol is then the texture's
value): the Noise Texture (fBm 3D of the unlinked Vector, i.e. Generated; its Color with
distortion and a fractional detail of Object coordinates; 4D ridged, 2D hetero terrain and 1D
multifractal), Voronoi (F1 Color, F2 Distance normalised in Manhattan, Smooth F1 Position in
Chebychev, 2D Minkowski with a fractal detail), Gradient (linear, spherical, radial), White
Noise of whole cells, the Texture Coordinate's Normal, Camera, Window, Reflection and Object (of another object), the
Geometry's Position and Tangent, an unlinked Checker Texture, Hue/Saturation/Value and RGB Curves, and
Object Info (the object's colour, alpha, random number, location, pass index, the material's
pass index; a noise of the random number; two collection instances' own random numbers), a Mapping
of linked Location and Rotation, Vector Rotate (axis, Z, Euler inverted) and Vector Transform
(world, object, camera). Before rtcore.procedural (and session 10 for the last ones) every one kept its
socket's own colour. Cycles' exact recipe, 1 sample; where both see the same object at least 99%
of pixels within 0.01 (measured: see the report printed).
"""

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive  # noqa: E402
from .test_diffcol_cycles import cycles_diffcol, rtcore_diffcol  # noqa: E402
from .test_diffcol_nodes import bare  # noqa: E402
from .test_diffcol_values import node  # noqa: E402


def diffuse_of(name, make_color):
    """A material: a Diffuse BSDF whose Color is ``make_color(tree)`` (an output socket)."""
    mat, t, out = bare(name)
    diffuse = node(t, "ShaderNodeBsdfDiffuse")
    t.links.new(make_color(t), diffuse.inputs["Color"])
    t.links.new(diffuse.outputs[0], out.inputs["Surface"])
    return mat


def coordinates(t, output):
    return node(t, "ShaderNodeTexCoord").outputs[output]


def scaled(t, socket, factor=0.5, add=0.5):
    """``socket · factor + add`` (a Vector Math Multiply Add), to keep a colour in [0, 1]."""
    math_node = node(t, "ShaderNodeVectorMath", operation="MULTIPLY_ADD")
    t.links.new(socket, math_node.inputs[0])
    math_node.inputs[1].default_value = (factor,) * 3
    math_node.inputs[2].default_value = (add,) * 3
    return math_node.outputs[0]


def noise(t, vector=None, output="Fac", **settings):
    inputs = settings.pop("inputs", {})
    n = node(t, "ShaderNodeTexNoise", **settings)
    for key, value in inputs.items():
        n.inputs[key].default_value = value
    if vector is not None:
        t.links.new(vector, n.inputs["Vector"])
    return n.outputs[output]


def voronoi(t, vector, output, **settings):
    inputs = settings.pop("inputs", {})
    n = node(t, "ShaderNodeTexVoronoi", **settings)
    for key, value in inputs.items():
        n.inputs[key].default_value = value
    t.links.new(vector, n.inputs["Vector"])
    return n.outputs[output]


def gradient(t, vector, kind):
    n = node(t, "ShaderNodeTexGradient", gradient_type=kind)
    if vector is not None:
        t.links.new(vector, n.inputs["Vector"])
    return n.outputs["Color"]


def white_noise_of_cells(t):
    """White Noise (3D Color) of ``floor(Object · 4)``: whole numbers, the same float bits in both."""
    cells = node(t, "ShaderNodeVectorMath", operation="SCALE")
    t.links.new(coordinates(t, "Object"), cells.inputs[0])
    cells.inputs["Scale"].default_value = 4.0
    floor = node(t, "ShaderNodeVectorMath", operation="FLOOR")
    t.links.new(cells.outputs[0], floor.inputs[0])
    white = node(t, "ShaderNodeTexWhiteNoise")
    t.links.new(floor.outputs[0], white.inputs["Vector"])
    return white.outputs["Color"]


def object_of_target(t):
    """The Texture Coordinate's Object output in the space of the empty "Target" (moved, turned, scaled)."""
    texco = node(t, "ShaderNodeTexCoord")
    texco.object = bpy.data.objects["Target"]
    return scaled(t, texco.outputs["Object"], 0.3, 0.5)


def hue_saturation(t):
    """Hue/Saturation/Value of a Voronoi's cell colours (many hues)."""
    hsv = node(t, "ShaderNodeHueSaturation")
    for key, value in {"Hue": 0.3, "Saturation": 1.4, "Value": 0.8, "Fac": 0.9}.items():
        hsv.inputs[key].default_value = value
    t.links.new(voronoi(t, coordinates(t, "Object"), "Color", inputs={"Scale": 3.0}), hsv.inputs["Color"])
    return hsv.outputs["Color"]


def rgb_curves(t):
    """RGB Curves (the combined curve and the red one bent, extrapolated) of a noise colour."""
    curves = node(t, "ShaderNodeRGBCurve")
    mapping = curves.mapping
    mapping.curves[3].points.new(0.3, 0.6)
    mapping.curves[0].points[1].location = (0.9, 0.7)
    mapping.extend = "EXTRAPOLATED"
    mapping.update()
    curves.inputs["Fac"].default_value = 0.85
    t.links.new(noise(t, coordinates(t, "Object"), "Color", inputs={"Scale": 2.0}), curves.inputs["Color"])
    return curves.outputs["Color"]


def object_info(output, factor=1.0, add=0.0):
    """An Object Info output (the sphere's colour, alpha, random number, location, pass index) as a colour."""
    def make(t):
        info = node(t, "ShaderNodeObjectInfo")
        if factor == 1.0:
            return info.outputs[output]
        return scaled(t, info.outputs[output], factor, add)
    return make


def texture(kind, output, vector=True, **settings):
    """A texture node ``kind`` of Object coordinates (or unlinked: Generated), its inputs set by name."""
    def make(t):
        inputs = settings.pop("inputs", {})
        n = node(t, kind, **settings)
        for key, value in inputs.items():
            n.inputs[key].default_value = value
        if vector:
            t.links.new(coordinates(t, "Object"), n.inputs["Vector"])
        settings["inputs"] = inputs
        return n.outputs[output]
    return make


def mapping_linked(vector_type):
    """A Mapping node whose Location is a Noise Texture's colour and Rotation the Normal coordinates
    (VRM's MToon link them; the node was not evaluated, its input vector used), of the Object
    coordinates, its Scale its own."""
    def make(t):
        mapping = node(t, "ShaderNodeMapping", vector_type=vector_type)
        mapping.inputs["Scale"].default_value = (1.3, 0.7, 1.0)
        t.links.new(coordinates(t, "Object"), mapping.inputs["Vector"])
        t.links.new(noise(t, None, "Color"), mapping.inputs["Location"])
        t.links.new(coordinates(t, "Normal"), mapping.inputs["Rotation"])
        return scaled(t, mapping.outputs[0], 0.3, 0.5)
    return make


def vector_rotate(rotation_type, invert=False):
    """A Vector Rotate of the Object coordinates about a centre, by a Noise Texture's Fac (angle) or
    the Normal coordinates (Euler) (VRM's MToon UV transforms: it was not evaluated)."""
    def make(t):
        rotate = node(t, "ShaderNodeVectorRotate", rotation_type=rotation_type, invert=invert)
        rotate.inputs["Center"].default_value = (0.2, -0.1, 0.3)
        t.links.new(coordinates(t, "Object"), rotate.inputs["Vector"])
        if rotation_type == "EULER_XYZ":  # (the sockets a type does not use are unavailable)
            t.links.new(coordinates(t, "Normal"), rotate.inputs["Rotation"])
        else:
            if rotation_type == "AXIS_ANGLE":
                rotate.inputs["Axis"].default_value = (0.3, 1.0, 0.6)
            t.links.new(scaled(t, noise(t), 6.0, 0.0), rotate.inputs["Angle"])
        return scaled(t, rotate.outputs[0], 0.3, 0.5)
    return make


def vector_transform(vector_type, convert_from, convert_to, source):
    """A Vector Transform (a matcap's World-to-Camera normal, ...) of a Geometry output."""
    def make(t):
        transform = node(t, "ShaderNodeVectorTransform", vector_type=vector_type, convert_from=convert_from,
                         convert_to=convert_to)
        t.links.new(node(t, "ShaderNodeNewGeometry").outputs[source], transform.inputs["Vector"])
        return scaled(t, transform.outputs[0], 0.05 if vector_type == "POINT" else 0.5, 0.5)
    return make


def checker_unlinked(t):
    n = node(t, "ShaderNodeTexChecker")
    n.inputs["Scale"].default_value = 3.0
    return n.outputs["Color"]


CASES = {
    "noise_generated": lambda t: noise(t),
    "noise_color_distorted": lambda t: noise(t, coordinates(t, "Object"), "Color",
                                             inputs={"Detail": 3.5, "Roughness": 0.6, "Lacunarity": 2.3,
                                                     "Distortion": 0.4, "Scale": 3.0}),
    "noise_4d_ridged": lambda t: scaled(t, noise(t, coordinates(t, "Object"), noise_dimensions="4D",
                                                 noise_type="RIDGED_MULTIFRACTAL",
                                                 inputs={"W": 0.7, "Offset": 1.0, "Gain": 1.5, "Detail": 2.5}),
                                        0.3, 0.0),
    "noise_2d_hetero": lambda t: scaled(t, noise(t, coordinates(t, "Object"), noise_dimensions="2D",
                                                 noise_type="HETERO_TERRAIN",
                                                 inputs={"Offset": 0.5, "Detail": 1.7}), 0.3, 0.2),
    "noise_1d_multifractal": lambda t: scaled(t, noise(t, None, noise_dimensions="1D", noise_type="MULTIFRACTAL",
                                                       inputs={"W": 0.37, "Detail": 2.0}), 0.5, 0.0),
    "voronoi_f1_color": lambda t: voronoi(t, coordinates(t, "Object"), "Color", inputs={"Scale": 4.0}),
    "voronoi_f2_manhattan": lambda t: voronoi(t, coordinates(t, "Object"), "Distance", feature="F2",
                                              distance="MANHATTAN", normalize=True, inputs={"Randomness": 0.8}),
    "voronoi_smooth_chebychev": lambda t: scaled(t, voronoi(t, coordinates(t, "Object"), "Position",
                                                            feature="SMOOTH_F1", distance="CHEBYCHEV",
                                                            inputs={"Scale": 3.0, "Smoothness": 0.6}), 0.5, 0.5),
    "voronoi_2d_fractal": lambda t: voronoi(t, coordinates(t, "Generated"), "Color", voronoi_dimensions="2D",
                                            distance="MINKOWSKI", inputs={"Detail": 1.5, "Exponent": 1.5}),
    "gradient_linear": lambda t: gradient(t, None, "LINEAR"),
    "gradient_spherical": lambda t: gradient(t, coordinates(t, "Object"), "SPHERICAL"),
    "gradient_radial": lambda t: gradient(t, coordinates(t, "Object"), "RADIAL"),
    "white_noise_cells": white_noise_of_cells,
    "normal_coordinates": lambda t: scaled(t, coordinates(t, "Normal")),
    "camera_coordinates": lambda t: scaled(t, coordinates(t, "Camera"), 0.02, 0.3),
    "window_coordinates": lambda t: coordinates(t, "Window"),
    "reflection_coordinates": lambda t: scaled(t, coordinates(t, "Reflection")),
    "object_of_target": object_of_target,
    "position": lambda t: scaled(t, node(t, "ShaderNodeNewGeometry").outputs["Position"], 0.1, 0.5),
    "geometry_tangent": lambda t: scaled(t, node(t, "ShaderNodeNewGeometry").outputs["Tangent"]),
    "checker_unlinked": checker_unlinked,
    "mapping_linked_point": mapping_linked("POINT"),
    "mapping_linked_texture": mapping_linked("TEXTURE"),
    "vector_rotate_axis": vector_rotate("AXIS_ANGLE"),
    "vector_rotate_euler_inverted": vector_rotate("EULER_XYZ", True),
    "vector_rotate_z": vector_rotate("Z_AXIS"),
    "transform_normal_world_camera": vector_transform("NORMAL", "WORLD", "CAMERA", "Normal"),
    "transform_point_world_object": vector_transform("POINT", "WORLD", "OBJECT", "Position"),
    "transform_vector_camera_object": vector_transform("VECTOR", "CAMERA", "OBJECT", "Incoming"),
    "transform_normal_object_camera": vector_transform("NORMAL", "OBJECT", "CAMERA", "True Normal"),
    "hue_saturation": hue_saturation,
    "rgb_curves": rgb_curves,
    "object_info_color": object_info("Color"),
    "object_info_random": object_info("Random"),
    "object_info_alpha": object_info("Alpha"),
    "object_info_location": object_info("Location", 0.05, 0.5),
    "object_info_index": object_info("Object Index", 0.04),
    "object_info_material_index": object_info("Material Index", 0.1),
    "magic": texture("ShaderNodeTexMagic", "Color", turbulence_depth=4, inputs={"Scale": 2.0, "Distortion": 1.3}),
    "magic_deep_fac": texture("ShaderNodeTexMagic", "Fac", False, turbulence_depth=10, inputs={"Distortion": 2.1}),
    "wave_bands": texture("ShaderNodeTexWave", "Color", bands_direction="DIAGONAL", wave_profile="SAW",
                          inputs={"Scale": 1.5, "Distortion": 3.0, "Detail": 2.5, "Phase Offset": 0.7}),
    "wave_rings": texture("ShaderNodeTexWave", "Fac", False, wave_type="RINGS", rings_direction="Z",
                          wave_profile="TRI", inputs={"Scale": 2.0}),
    "brick": texture("ShaderNodeTexBrick", "Color", offset=0.3, offset_frequency=3, squash=0.7, squash_frequency=2,
                     inputs={"Scale": 3.0, "Mortar Smooth": 0.4, "Bias": 0.2, "Color1": (0.9, 0.3, 0.1, 1.0)}),
    "noise_of_random": lambda t: noise(t, scaled(t, node(t, "ShaderNodeObjectInfo").outputs["Random"], 10.0, 0.0)),
}


def procedural_scene(scene):
    add_camera(scene, location=(0.0, -30.0, 0.0), rotation=(math.radians(90), 0.0, 0.0))
    target = bpy.data.objects.new("Target", None)
    target.location, target.rotation_euler, target.scale = (1.0, 2.0, -0.5), (0.3, 0.2, 0.9), (1.5, 0.7, 1.2)
    scene.collection.objects.link(target)
    for k, (name, make) in enumerate(CASES.items(), start=1):
        location = (-9.45 + 2.1 * ((k - 1) % 10), 0.0, 3.15 - 2.1 * ((k - 1) // 10))
        sphere = add_primitive("primitive_uv_sphere_add", name, k, location, radius=0.95, segments=48, ring_count=24)
        sphere.rotation_euler = (0.2 * k, 0.1, 0.3)  # Object and Normal differ from the world's
        sphere.color = (0.2 + 0.03 * k, 0.9 - 0.02 * k, 0.5, 0.3 + 0.02 * k)  # what Object Info reads
        material = diffuse_of(name, make)
        material.pass_index = k % 7
        sphere.data.materials.append(material)
    instanced(scene, len(CASES) + 1)
    light = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    light.location = (2.0, -3.0, 5.0)
    scene.collection.objects.link(light)


def instanced(scene, k):
    """Two collection instances of one sphere whose Color is its Object Info Random (each instance's
    own: the depsgraph's random_id), at the next two places of the grid."""
    sphere = add_primitive("primitive_uv_sphere_add", "instanced_random", k, (0.0, 0.0, 0.0), radius=0.95,
                           segments=48, ring_count=24)
    sphere.data.materials.append(diffuse_of("instanced_random", object_info("Random")))
    collection = bpy.data.collections.new("Instanced")
    for users in list(sphere.users_collection):
        users.objects.unlink(sphere)
    collection.objects.link(sphere)
    for j in range(2):
        empty = bpy.data.objects.new(f"Instancer{j}", None)
        empty.instance_type, empty.instance_collection = "COLLECTION", collection
        empty.location = (-9.45 + 2.1 * ((k - 1 + j) % 10), 0.0, 3.15 - 2.1 * ((k - 1 + j) // 10))
        scene.collection.objects.link(empty)


def test_procedural_textures_match_cycles(fresh_scene, addon):
    fresh_scene.render.resolution_x, fresh_scene.render.resolution_y = 520, 260
    procedural_scene(fresh_scene)
    with tempfile.TemporaryDirectory() as tmp:
        cy, cy_index = cycles_diffcol(addon, fresh_scene, Path(tmp))
    rt, rt_index = rtcore_diffcol(addon)
    error = np.abs(rt - cy).max(axis=-1)
    fractions = {}
    for index, name in enumerate(list(CASES) + ["instanced_random"], start=1):
        same = (cy_index == index) & (rt_index == index)
        assert same.sum() > 100, name
        fractions[name] = float((error[same] <= 0.01).mean())
        print(f"{bpy.app.version_string} {name}: {same.sum()} pixels, {fractions[name]:.4f} within 0.01, worst "
              f"{error[same].max():.4f}, mean Cycles {cy[same].mean(axis=0).round(4)} rtcore "
              f"{rt[same].mean(axis=0).round(4)}")
    assert min(fractions.values()) >= 0.99, fractions
