"""Cycles' sheen albedo table, measured from its DiffCol pass (writes ``rtcore/bsdf/sheen_albedo.npz``).

Cycles' sheen (``kernel/closure/bsdf_sheen.h``, Zeltner, Burley and Chiang 2022, "Practical
Multiple-Scattering Sheen Using Linearly Transformed Cosines") scales its weight by an albedo
read from a fitted 32 × 32 table (``kernel_data.tables.sheen_ltc``, its third block) at
``(cos NI, roughness)``, interpolated bilinearly between the nodes ``k / 31``
(``lookup_table_read_2D``). The fit is of a volumetric microflake model, not of a formula
rtcore could integrate, so rtcore measures the table: a Principled of base colour 0 and Sheen
Weight 1 has DiffCol = that albedo (the sheen is a diffuse closure, nothing above it). One
render of 32 × 32 flat quads under an orthographic camera: each row a sheen roughness
``j / 31`` (through the object's colour and an Object Info node), each column a view cosine
``i / 31`` (column 0 at ``0.5 / 31``, from which node 0 follows by the linear interpolation;
row 0 at Cycles' clamp 1e-3 likewise). Each quad's median DiffCol is a node's value.

Run with bpy: ``.venv/bin/python -m bench.sheen_albedo [--out PATH]`` (about 10 s).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

SIZE = 32
#: projected quad size and spacing in pixels (1 world unit a pixel)
QUAD, STEP = 8, 10
#: Cycles' clamp of the sheen roughness (bsdf_sheen_setup)
ROUGHNESS_MIN = 1e-3


def cosines() -> np.ndarray:
    """(SIZE,) the view cosines measured: ``0.5 / 31`` then ``i / 31`` for i = 1..31."""
    return np.concatenate(([0.5 / (SIZE - 1)], np.arange(1, SIZE) / (SIZE - 1)))


def build_scene():
    """The quads, their material and the camera (in the current, emptied file)."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    mat = bpy.data.materials.new("Sheen")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    bsdf.inputs["Sheen Weight"].default_value = 1.0
    bsdf.inputs["Sheen Tint"].default_value = (1.0, 1.0, 1.0, 1.0)
    info, split = tree.nodes.new("ShaderNodeObjectInfo"), tree.nodes.new("ShaderNodeSeparateColor")
    tree.links.new(info.outputs["Color"], split.inputs[0])
    tree.links.new(split.outputs[0], bsdf.inputs["Sheen Roughness"])
    columns = cosines()
    for i, mu in enumerate(columns):
        # A quad whose normal makes cosine mu with the view (-y), projected QUAD × QUAD pixels
        s, c = math.sqrt(1.0 - mu * mu), mu
        length = QUAD / mu
        d = np.array([0.0, s, c]) * length / 2
        verts = [(-QUAD / 2, *(-d[1:])), (QUAD / 2, *(-d[1:])), (QUAD / 2, *d[1:]), (-QUAD / 2, *d[1:])]
        mesh = bpy.data.meshes.new(f"quad{i}")
        mesh.from_pydata(verts, [], [(0, 1, 2, 3)])
        mesh.materials.append(mat)
        for j in range(SIZE):
            obj = bpy.data.objects.new(f"q{i}_{j}", mesh)
            obj.location = (i * STEP, 0.0, j * STEP)
            obj.color = (j / (SIZE - 1), 0.0, 0.0, 1.0)
            obj.pass_index = 1 + i * SIZE + j
            scene.collection.objects.link(obj)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.type = "ORTHO"
    width, height = len(columns) * STEP, SIZE * STEP
    cam.data.ortho_scale = width
    cam.data.clip_start, cam.data.clip_end = 0.1, 10_000.0
    cam.location = ((len(columns) - 1) * STEP / 2, -1000.0, (SIZE - 1) * STEP / 2)
    cam.rotation_euler = (math.radians(90), 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = width, height, 100
    return scene, cam


def render_nodes() -> np.ndarray:
    """(SIZE roughness, SIZE cosines) the median DiffCol of each quad (Cycles, 1 sample)."""
    import bpy

    from rtcore.io.images import read_exr
    from rtcore_blender.headless.cycles import configure_cycles

    scene, cam = build_scene()
    configure_cycles(scene, cam, threads=1)
    scene.view_layers[0].use_pass_diffuse_color = True
    with tempfile.TemporaryDirectory() as tmp:
        bpy.ops.render.render(write_still=False)
        path = Path(tmp) / "sheen.exr"
        bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
        passes = read_exr(path, layer=scene.view_layers[0].name)
    index = np.rint(passes["index"]).astype(int).ravel()
    red = passes["diffcol"][..., 0].astype(np.float64).ravel()
    found = np.full((SIZE, SIZE), np.nan)
    for i in range(SIZE):
        for j in range(SIZE):
            values = red[index == 1 + i * SIZE + j]
            if len(values) < QUAD * QUAD // 2:
                raise RuntimeError(f"quad {i}, {j}: only {len(values)} pixels seen")
            found[j, i] = np.median(values)
    return found


def table_from(measured: np.ndarray) -> np.ndarray:
    """(SIZE roughness, SIZE cosine) node values from the measurements (see the module's notes)."""
    table = measured[:, 1:].copy()
    table = np.concatenate((2.0 * measured[:, :1] - table[:, :1], table), axis=1)  # cosine 0.5/31: halfway
    t = ROUGHNESS_MIN * (SIZE - 1)  # row 0 is read at Cycles' clamped roughness
    table[0] = (table[0] - t * table[1]) / (1.0 - t)
    return table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "rtcore" / "bsdf"
                                             / "sheen_albedo.npz"))
    args = parser.parse_args(argv)
    import bpy

    measured = render_nodes()
    table = table_from(measured)
    np.savez_compressed(args.out, sheen_albedo=table.astype(np.float32), measured=measured.astype(np.float32),
                        blender=np.array(bpy.app.version))
    print(f"wrote {args.out}: sheen albedo {table.min():.4f} to {table.max():.4f} (Blender {bpy.app.version_string})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
