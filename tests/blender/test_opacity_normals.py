"""Opacity and normals the exporter used to lose, against Cycles' own data passes:

- a Principled BSDF added to a Volume Absorption (an Add Shader: a volume in the Surface makes
  no closure, so the Principled BSDF's Alpha alone decides),
- an image's Alpha times a constant factor (the glTF importer's pattern) and an image's Color
  times a constant (Cycles reads a colour as its luminance),
- a flat-shaded mesh with custom normals (``normals_domain`` 'CORNER': Cycles shades with them).
"""

import importlib

import numpy as np
import pytest

pytestmark = pytest.mark.blender


def _engines(addon):
    cycles = importlib.import_module(f"{addon.__name__}.headless.cycles")
    render_export = importlib.import_module(f"{addon.__name__}.render_export")
    return cycles, render_export, addon.core.rtcore


def _render_both(addon, camera, passes=("index",)):
    """rtcore's passes of the exported scene, Cycles' data passes, and the export report."""
    cycles, render_export, rtcore = _engines(addon)
    rt_scene, rt_camera, report = render_export.export_as_render()
    rt_camera.sample_offset = tuple(float(s) for s in rtcore.CYCLES_SAMPLE_OFFSET)
    got = rtcore.render(rt_scene, rt_camera, passes=passes)
    return rt_scene, got, cycles.render_cycles(camera), report


# -- Add Shader: Principled + Volume Absorption (+ Velvet) -----------------------------------------


@pytest.mark.parametrize("alpha, velvet", [(0.0, False), (0.0, True), (1.0, True)])
def test_principled_added_to_a_volume_against_cycles(fresh_scene, addon, alpha, velvet):
    """Cycles sums the closures' transparency: a volume in the Surface adds none, a Velvet (Sheen)
    BSDF none; with Alpha 0 the box is seen through (it was traced solid), with Alpha 1 it is
    solid (and the volume adds no 'not supported' line)."""
    from .scenes import add_camera, add_primitive, principled

    camera = add_camera(fresh_scene)
    add_primitive("primitive_cube_add", "Wall", 1, (0, 4, 1), size=6)
    box = add_primitive("primitive_cube_add", "Box", 2, (0, 0, 1), size=2)
    mat = principled("Foggy", Alpha=alpha)
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    surface = bsdf.outputs[0]
    if velvet:
        add = tree.nodes.new("ShaderNodeAddShader")
        tree.links.new(tree.nodes.new("ShaderNodeBsdfSheen").outputs[0], add.inputs[0])
        tree.links.new(surface, add.inputs[1])
        surface = add.outputs[0]
    add = tree.nodes.new("ShaderNodeAddShader")
    tree.links.new(surface, add.inputs[0])
    tree.links.new(tree.nodes.new("ShaderNodeVolumeAbsorption").outputs[0], add.inputs[1])
    tree.links.new(add.outputs[0], out.inputs["Surface"])
    box.data.materials.append(mat)
    rt_scene, got, want, report = _render_both(addon, camera)
    seen = alpha == 1.0
    assert ("Box" in {o.name for o in rt_scene.objects}) == seen, report.lines()
    assert not any("Volume" in e.reason for e in report.entries), report.lines()
    assert ((want.index == 2).sum() > 300) == seen
    got = got["index"]
    if seen or not velvet:
        np.testing.assert_array_equal(got, want.index)
        return
    # The Sheen closure beside the transparent one: Cycles' one sample sometimes stops on the
    # box (index 2, or 0 unwritten) where rtcore, as Cycles mostly, sees the wall behind
    differ = got != want.index
    assert set(np.unique(want.index[differ])) <= {0, 2} and set(np.unique(got[differ])) <= {1}
    assert differ.mean() < 0.1


def test_a_surface_of_volumes_only_is_opaque_against_cycles(fresh_scene, addon):
    """A Volume Absorption alone in the Surface socket makes no closure: Cycles' data passes see
    an opaque surface there (measured), rtcore traces it so, with a line saying why it is black."""
    from .scenes import add_camera, add_primitive, principled

    camera = add_camera(fresh_scene)
    add_primitive("primitive_cube_add", "Wall", 1, (0, 4, 1), size=6)
    box = add_primitive("primitive_cube_add", "Box", 2, (0, 0, 1), size=2)
    mat = principled("Fog")
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    tree.links.new(tree.nodes.new("ShaderNodeVolumeAbsorption").outputs[0], out.inputs["Surface"])
    box.data.materials.append(mat)
    rt_scene, got, want, report = _render_both(addon, camera)
    lines = [e.reason for e in report.entries if e.name == "material Fog"]
    assert len(lines) == 1 and "only volume nodes" in lines[0], report.lines()
    assert (want.index == 2).sum() > 300
    np.testing.assert_array_equal(got["index"], want.index)


# -- image Alpha x factor, image Color x factor (the glTF importer's nodes) --------------------------


def _ring_image(bpy, tmp_path, colour_ring, colour_bars):
    """A 48 x 32 PNG written to ``tmp_path`` and loaded: a ring of ``colour_ring`` and two bars of
    ``colour_bars`` (RGBA), transparent black elsewhere (a byte image: 0 and 1 are exact)."""
    width, height = 48, 32
    v, u = np.mgrid[0:height, 0:width]
    x, y = (u + 0.5) / width - 0.5, (v + 0.5) / height - 0.5
    r = np.hypot(x * 1.5, y)
    ring = (r > 0.2) & (r < 0.35)
    bars = ~ring & (((np.abs(x) < 0.05) & (np.abs(y) < 0.45)) | ((y > 0.3) & (x < -0.2)))
    rgba = np.zeros((height, width, 4), np.float32)
    rgba[ring], rgba[bars] = colour_ring, colour_bars
    made = bpy.data.images.new("Ring", width, height, alpha=True)
    made.pixels.foreach_set(rgba.ravel())
    made.filepath_raw, made.file_format = str(tmp_path / "ring.png"), "PNG"
    made.save()
    bpy.data.images.remove(made)
    return bpy.data.images.load(str(tmp_path / "ring.png"))


def _factor_material(bpy, image, output, factor):
    """Principled BSDF whose Alpha is ``factor`` x the image's ``output`` (a Math Multiply)."""
    from .scenes import principled

    mat = principled("Card")
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, "Closest"
    multiply = tree.nodes.new("ShaderNodeMath")
    multiply.operation = "MULTIPLY"
    tree.links.new(tex.outputs[output], multiply.inputs[0])
    multiply.inputs[1].default_value = factor
    tree.links.new(multiply.outputs[0], bsdf.inputs["Alpha"])
    return mat


@pytest.mark.parametrize("output, factor, ring, bars", [
    ("Alpha", 0.123, (1, 1, 1, 1), (1, 1, 1, 1)),  # 01_factors: 0.123 below 0.5 everywhere
    ("Alpha", 0.8, (1, 1, 1, 1), (1, 1, 1, 0.5)),  # 0.8 opaque, 0.4 not (the alpha alone, 0.5, would be)
    ("Color", 1.0, (0, 1, 0, 1), (1, 0, 0, 1)),  # luminance: green 0.715 opaque, red 0.213 not
])
def test_image_times_a_factor_against_cycles(fresh_scene, addon, tmp_path, output, factor, ring, bars):
    """The card is cut where ``factor x`` the image's Alpha (or Color's luminance) reaches the
    alpha threshold 0.5, as Cycles' data passes see it (it was traced solid, 'Math not followed').
    Where the opacity is above 0 but below the threshold, Cycles' one sample stops on the card at
    random (measured: about as often as the opacity), and rtcore sees the backdrop."""
    import bpy

    from .scenes import add_camera, add_primitive

    scene = fresh_scene
    scene.render.resolution_x, scene.render.resolution_y = 96, 72
    camera = add_camera(scene, location=(0.3, -1.0, 4.0), rotation=(0.25, 0.0, 0.0))
    card = add_primitive("primitive_plane_add", "Card", 1, (0, 0, 0), size=3.0)
    card.rotation_euler = (0.0, 0.0, 0.3)
    image = _ring_image(bpy, tmp_path, ring, bars)
    card.data.materials.append(_factor_material(bpy, image, output, factor))
    add_primitive("primitive_plane_add", "Back", 2, (0, 0, -1), size=8.0)
    rt_scene, got, want, report = _render_both(addon, camera)
    assert not any("not followed" in e.reason for e in report.entries), report.lines()
    got, want = got["index"], want.index
    card_rt, card_cy = got == 1, want == 1
    print(f"{output} x {factor}: rtcore {card_rt.sum()} px of card, Cycles {card_cy.sum()}, "
          f"both {(card_rt & card_cy).sum()}")
    # Where rtcore sees the card, Cycles does (but for texel edges: Closest, one sample a pixel)
    assert (card_rt & ~card_cy).sum() <= 0.01 * max(card_rt.sum(), 1)
    # Elsewhere Cycles sees the backdrop or, at random, the card (or nothing: 0), rtcore the backdrop
    differ = got != want
    assert set(np.unique(want[differ])) <= {0, 1} and set(np.unique(got[differ])) <= {2}
    if factor == 0.123:
        # Opacity 0.123 everywhere on the ring and bars (about 1700 px of the card's 96 x 72)
        # (exported for Combined only: the data passes see through it)
        assert "Card" not in {o.name for o in rt_scene.objects if o.data_faces != "none"} and card_cy.sum() < 500
    else:
        # The ring, opaque enough, is all there; Cycles' random stops on the bars are the rest
        assert card_rt.sum() > 900 and (card_cy & ~card_rt).sum() < 0.5 * card_rt.sum()


# -- custom normals on flat-shaded faces ----------------------------------------------------------


def _set_custom_normals(mesh, normals):
    """Per-corner custom normals (``set_custom_normals`` where bpy has it, else the 4.x name)."""
    setter = getattr(mesh, "set_custom_normals", None) or mesh.normals_split_custom_set
    setter([tuple(n) for n in normals])


def test_flat_faces_with_custom_normals_against_cycles(fresh_scene, addon):
    """A flat-shaded grid whose corners have custom normals leaning 20 degrees (a modifier on
    top, as in cam_10_custom_normals_with_modifier): Cycles' Normal pass shows them, and so does
    rtcore's (it showed the face normal). Seen from above: at grazing views Cycles 5.x bends a
    shading normal that would reflect below the surface (measured: 10 degrees at 40 degrees of
    lean seen at 37 degrees), which is not what this test is about."""
    import bpy

    from .scenes import add_camera, add_primitive

    scene = fresh_scene
    camera = add_camera(scene, location=(0.0, -0.5, 5.0), rotation=(0.1, 0.0, 0.0))
    grid = add_primitive("primitive_grid_add", "Grid", 1, (0, 0, 0), x_subdivisions=4, y_subdivisions=4, size=3.0)
    mesh = grid.data
    mesh.shade_flat()
    # Corner normals leaning away from the grid's centre, by 20 degrees (the centre's upright)
    corners = np.array([mesh.vertices[loop.vertex_index].co[:] for loop in mesh.loops])
    lean = np.radians(20.0)
    away = corners[:, :2] / np.maximum(np.linalg.norm(corners[:, :2], axis=1, keepdims=True), 1e-9)
    normals = np.column_stack((np.sin(lean) * away, np.full(len(corners), np.cos(lean))))
    _set_custom_normals(mesh, normals)
    grid.modifiers.new("Move", "DISPLACE").strength = 0.0  # a modifier: the evaluated mesh is a copy
    mesh.update()
    assert not any(p.use_smooth for p in mesh.polygons)
    if hasattr(mesh, "normals_domain"):
        assert mesh.normals_domain == "CORNER"
    rt_scene, got, want, report = _render_both(addon, camera, passes=("index", "normal"))
    inside = (got["index"] == 1) & (want.index == 1)
    # Pixels whose 3 x 3 neighbourhood is all grid (the grid's outline is sampled differently)
    interior = inside.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            interior &= np.roll(np.roll(inside, dy, axis=0), dx, axis=1)
    assert interior.sum() > 200
    a, b = got["normal"][interior], want.normal[interior]
    cosine = (a * b).sum(axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    degrees = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    # The normals lean: far from the face normal (0, 0, 1) in Cycles, and rtcore follows them
    assert np.percentile(np.degrees(np.arccos(np.clip(b[:, 2] / np.linalg.norm(b, axis=1), -1, 1))), 50) > 4.0
    assert degrees.max() < 0.1, degrees.max()
