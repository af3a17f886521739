"""rtcore.bsdf against Cycles' DiffCol and GlossCol, lobe by lobe (issue 20, must-show 1).

Spheres in front of an orthographic camera, one material each: the Principled BSDF at
Blender's defaults and with one layer changed at a time, and the plain BSDF nodes. Cycles
renders DiffCol, GlossCol and Normal at one sample; rtcore.bsdf evaluates the node's own
inputs (read from the node, so Blender's defaults are the file's) at each pixel's view
cosine (from Cycles' Normal pass). Pixels on an object's outline are left out (their
normal is the outline's). Every case must have 99% of its pixels within 0.01 per channel.
"""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from rtcore import bsdf  # noqa: E402
from rtcore.io.images import read_exr  # noqa: E402
from .scenes import exr_output  # noqa: E402

#: Principled cases: (name, {socket: value}, distribution or None)
PRINCIPLED = (
    ("default", {}, None),
    ("specular_0", {"Specular IOR Level": 0.0}, None),
    ("specular_1", {"Specular IOR Level": 1.0, "Roughness": 0.2}, None),
    ("smooth", {"Roughness": 0.05}, None),
    ("rough", {"Roughness": 1.0}, None),
    ("ior_2_5", {"IOR": 2.5, "Roughness": 0.3}, None),
    ("spec_tint", {"Specular Tint": (0.9, 0.5, 0.2, 1.0), "Roughness": 0.4}, None),
    ("ggx", {"Roughness": 0.6}, "GGX"),
    ("anisotropic", {"Anisotropic": 0.7, "Roughness": 0.4}, None),
    ("metal", {"Metallic": 1.0, "Roughness": 0.3}, None),
    ("metal_f82", {"Metallic": 1.0, "Roughness": 0.5, "Specular Tint": (0.4, 0.8, 1.0, 1.0)}, None),
    ("half_metal", {"Metallic": 0.5, "Roughness": 0.7}, None),
    ("glass", {"Transmission Weight": 1.0, "Roughness": 0.2}, None),
    ("half_glass", {"Transmission Weight": 0.5, "Roughness": 0.5, "Metallic": 0.2}, None),
    ("coat", {"Coat Weight": 1.0, "Coat Roughness": 0.1, "Coat Tint": (0.8, 0.9, 0.6, 1.0)}, None),
    ("coat_rough", {"Coat Weight": 0.6, "Coat Roughness": 0.6, "Coat IOR": 1.8}, None),
    ("subsurface", {"Subsurface Weight": 0.5}, None),
    # Sheen darkens the layers below by its albedo (Cycles' fitted table, measured: bench/sheen_albedo.py),
    # at roughnesses between the table's nodes
    ("sheen", {"Sheen Weight": 1.0, "Sheen Roughness": 0.3, "Sheen Tint": (0.9, 0.7, 0.5, 1.0)}, None),
    ("sheen_coat", {"Sheen Weight": 0.6, "Sheen Roughness": 0.77, "Coat Weight": 0.5, "Roughness": 0.3}, None),
    ("sheen_metal", {"Sheen Weight": 0.8, "Sheen Roughness": 0.12, "Metallic": 0.5, "Roughness": 0.4}, None),
)
#: other nodes: (name, node type, {socket: value}, distribution or None)
NODES = (
    ("diffuse_bsdf", "ShaderNodeBsdfDiffuse", {"Roughness": 0.5}, None),
    ("glossy_bsdf", "ShaderNodeBsdfGlossy", {"Roughness": 0.4}, None),
    ("glossy_ggx", "ShaderNodeBsdfGlossy", {"Roughness": 0.4}, "GGX"),
    ("glass_bsdf", "ShaderNodeBsdfGlass", {"Roughness": 0.3, "IOR": 1.5}, None),
    ("translucent", "ShaderNodeBsdfTranslucent", {}, None),
)
BASE = (0.8, 0.35, 0.15)
RADIUS, SPACING = 1.0, 2.2


def _cases():
    return [(n, "ShaderNodeBsdfPrincipled", i, d) for n, i, d in PRINCIPLED] + list(NODES)


def build_scene():
    """The spheres (pass index k + 1 for case k) and the camera; returns the node of each case."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    cases = _cases()
    cols = 6
    rows = (len(cases) + cols - 1) // cols
    nodes = []
    for k, (name, kind, inputs, distribution) in enumerate(cases):
        x, z = (k % cols - (cols - 1) / 2) * SPACING, ((rows - 1) / 2 - k // cols) * SPACING
        bpy.ops.mesh.primitive_uv_sphere_add(segments=96, ring_count=48, radius=RADIUS, location=(x, 0.0, z))
        obj = bpy.context.active_object
        obj.name, obj.pass_index = name, k + 1
        bpy.ops.object.shade_smooth()
        mat = bpy.data.materials.new(name)
        if bpy.app.version < (5, 0, 0):
            mat.use_nodes = True
        tree = mat.node_tree
        for node in list(tree.nodes):
            if node.type != "OUTPUT_MATERIAL":
                tree.nodes.remove(node)
        node = tree.nodes.new(kind)
        colour = "Base Color" if "Base Color" in node.inputs else "Color"
        node.inputs[colour].default_value = (*BASE, 1.0)
        for key, value in inputs.items():
            node.inputs[key].default_value = value
        if distribution:
            node.distribution = distribution
        output = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
        tree.links.new(node.outputs[0], output.inputs["Surface"])
        obj.data.materials.append(mat)
        nodes.append(node)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.type, cam.data.ortho_scale = "ORTHO", cols * SPACING
    cam.location, cam.rotation_euler = (0.0, -10.0, 0.0), (np.pi / 2, 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 66 * cols, 66 * rows, 100
    return scene, nodes


def render_cycles(scene, tmp_path):
    """Cycles' DiffCol, GlossCol, Normal and IndexOB at one sample (Blender's pass names)."""
    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device, c.samples, c.use_adaptive_sampling, c.use_denoising, c.seed = "CPU", 1, False, False, 0
    c.pixel_filter_type, c.filter_width = "BOX", 0.01
    layer = scene.view_layers[0]
    layer.use_pass_diffuse_color = layer.use_pass_glossy_color = True
    layer.use_pass_normal = layer.use_pass_object_index = True
    path = tmp_path / "cycles.exr"
    exr_output(scene, path)
    bpy.ops.render.render(write_still=False)
    bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
    passes = read_exr(path, names="blender", layer=layer.name)

    def get(*names):
        return next(passes[n] for n in names if n in passes).astype(np.float64)
    return (get("DiffCol", "Diffuse Color"), get("GlossCol", "Glossy Color"), get("Normal"),
            np.rint(get("IndexOB", "Object Index")).astype(int))


def _value(socket):
    v = socket.default_value
    return tuple(v[:3]) if hasattr(v, "__len__") else float(v)


def closures_of(node, mu):
    """rtcore.bsdf's closures of ``node`` (its own inputs) at view cosines ``mu`` (N,)."""
    n = len(mu)
    get = {s.name: _value(s) for s in node.inputs if hasattr(s, "default_value")}
    colour = np.broadcast_to(get.get("Base Color", get.get("Color")), (n, 3))
    if node.type == "BSDF_PRINCIPLED":
        fields = {"Metallic": "metallic", "Roughness": "roughness", "IOR": "ior", "Alpha": "alpha",
                  "Subsurface Weight": "subsurface_weight", "Specular IOR Level": "specular_ior_level",
                  "Specular Tint": "specular_tint", "Anisotropic": "anisotropic",
                  "Transmission Weight": "transmission", "Coat Weight": "coat_weight",
                  "Coat Roughness": "coat_roughness", "Coat IOR": "coat_ior", "Coat Tint": "coat_tint",
                  "Sheen Weight": "sheen_weight", "Sheen Tint": "sheen_tint", "Sheen Roughness": "sheen_roughness"}
        inputs = bsdf.PrincipledInputs(n, base_color=colour, distribution=node.distribution,
                                       version=tuple(bpy.app.version[:2]),
                                       **{f: get[s] for s, f in fields.items() if s in get})
        return bsdf.principled(inputs, mu)
    if node.type == "BSDF_DIFFUSE":
        return bsdf.diffuse(colour)
    if node.type == "BSDF_TRANSLUCENT":
        return bsdf.translucent(colour)
    rough = np.full(n, get["Roughness"])
    if node.type == "BSDF_GLOSSY":
        return bsdf.glossy(colour, rough, mu, node.distribution)
    return bsdf.glass(colour, rough, np.full(n, get["IOR"]), mu, np.zeros(n, bool), node.distribution)


def interior(index):
    """(H, W) bool: pixels whose four neighbours see the same object."""
    same = np.ones(index.shape, bool)
    for axis in (0, 1):
        for shift in (1, -1):
            same &= np.roll(index, shift, axis=axis) == index
    return same & (index > 0)


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    scene, nodes = build_scene()
    diffcol, glosscol, normal, index = render_cycles(scene, tmp_path_factory.mktemp("cycles"))
    keep = interior(index)
    results = {}
    for k, (node, case) in enumerate(zip(nodes, [c[0] for c in _cases()])):
        rows = keep & (index == k + 1)
        n = normal[rows][:, :3]
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        mu = -n[:, 1]  # the camera looks along +Y: the direction to it is -Y
        closures = closures_of(node, mu)
        for name, cy, rt in (("DiffCol", diffcol, closures.diffuse_color), ("GlossCol", glosscol, closures.glossy_color)):
            error = np.abs(rt - cy[rows][:, :3]).max(axis=1)
            results[(case, name)] = (float((error <= 0.01).mean()), float(error.max()), int(rows.sum()),
                                     float(cy[rows][:, :3].mean()))
    for (case, name), (fraction, worst, count, mean) in sorted(results.items()):
        print(f"Blender {bpy.app.version_string} {case:14s} {name}: {fraction:.4f} of {count} px within 0.01 "
              f"(worst {worst:.4f}, Cycles' mean {mean:.4f})")
    return results


@pytest.mark.parametrize("case", [c[0] for c in _cases()])
@pytest.mark.parametrize("passname", ["DiffCol", "GlossCol"])
def test_pass_matches_cycles(measured, case, passname):
    fraction, worst, count, mean = measured[(case, passname)]
    assert count > 500
    # Every case has a diffuse or a glossy part: the pass compared is not black by accident
    assert measured[(case, "DiffCol")][3] + measured[(case, "GlossCol")][3] > 0.02
    assert fraction >= 0.99, f"{case} {passname}: {fraction:.4f} within 0.01 (worst {worst:.4f})"
