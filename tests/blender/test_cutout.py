"""Alpha cut-outs (addon/rtcore_blender/cutout.py): the geometry of the opaque texels, checked
ray by ray against the obvious definition (a point is solid when the texel under its UV is
opaque); then an image-textured plane whose alpha drives a Mix with a Transparent BSDF, and one
through the Principled BSDF's Alpha, against Cycles' own data passes."""

import numpy as np
import pytest

from rtcore import Rays
from rtcore_blender import cutout


def down_rays(points):
    """Rays straight down (−z) onto the points (N, 2) of the plane z = 0."""
    P = np.column_stack((points, np.ones(len(points))))
    return Rays(P, np.tile((0.0, 0.0, -1.0), (len(P), 1)))


def traced(vertices, faces, points):
    """Whether a ray down onto each point hits the mesh (watertight: a point on the diagonal
    two triangles of a quad share is hit)."""
    from rtcore import Mesh, TraceOptions

    return Mesh(vertices, faces).occluded(down_rays(points), TraceOptions(triangle="watertight"))


def samples(n_per_texel, W, H, lo=(0.0, 0.0), hi=(1.0, 1.0)):
    """Points at fixed sub-texel offsets (never on a texel edge) over the UV box [lo, hi]."""
    offsets = (np.arange(n_per_texel) + 0.5) / n_per_texel
    cols = (np.arange(int(lo[0] * W), int(hi[0] * W))[:, None] + offsets).ravel() / W
    rows = (np.arange(int(lo[1] * H), int(hi[1] * H))[:, None] + offsets).ravel() / H
    u, v = np.meshgrid(cols, rows)
    return np.column_stack((u.ravel(), v.ravel()))


def texel_of(opaque, uv):
    """The obvious twin: whether the texel under each UV (REPEAT) is opaque."""
    H, W = opaque.shape
    return opaque[np.floor(uv[:, 1] * H).astype(int) % H, np.floor(uv[:, 0] * W).astype(int) % W]


def unit_square():
    """The plane z = 0 over [0, 1]², UVs equal to x, y (two triangles)."""
    V = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], float)
    F = np.array([(0, 1, 2), (0, 2, 3)])
    return V, F, V[F][..., :2]


def test_square_cutout_equals_the_mask_ray_by_ray():
    rng = np.random.default_rng(7)
    opaque = rng.random((24, 40)) < 0.4
    V, F, uvs = unit_square()
    vertices, faces = cutout.cutout_mesh(V, F, uvs, opaque)
    points = samples(3, 40, 24)
    np.testing.assert_array_equal(traced(vertices, faces, points), texel_of(opaque, points))
    # One quad per run of opaque texels in a row (the diagonal splits no run: texels go by centre)
    runs = sum(int(np.count_nonzero(np.diff(np.concatenate(([0], r.astype(int), [0]))) == 1)) for r in opaque)
    assert len(faces) // 2 >= runs and np.isclose(np.abs(np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])[:, 2]).sum() / 2,
        opaque.mean())


def test_sheared_triangle_matches_away_from_its_edges():
    """A triangle whose UVs are rotated and scaled against its positions: every point farther
    than a texel from the triangle's edges is solid exactly where its texel is opaque."""
    rng = np.random.default_rng(11)
    opaque = rng.random((32, 32)) < 0.5
    V = np.array([(0, 0, 0), (2, 0.5, 0), (0.3, 1.7, 0)], float)
    F = np.array([(0, 1, 2)])
    uvs = np.array([[(0.1, 0.2), (0.9, 0.35), (0.3, 0.95)]])
    vertices, faces = cutout.cutout_mesh(V, F, uvs, opaque)
    # Random barycentric points, their positions and UVs
    b = rng.random((20000, 3))
    b /= b.sum(axis=1, keepdims=True)
    points, uv = b @ V[:, :2], b @ uvs[0]
    # Distance (in texels) of each UV point to the UV triangle's edges
    T = uvs[0] * 32
    P = uv * 32
    d = np.full(len(P), np.inf)
    for i in range(3):
        a, e = T[i], T[(i + 1) % 3] - T[i]
        t = np.clip(((P - a) @ e) / (e @ e), 0, 1)
        d = np.minimum(d, np.linalg.norm(P - (a + t[:, None] * e), axis=1))
    far = d > 1.5
    got, want = traced(vertices, faces, points), texel_of(opaque, uv)
    # Off texel edges (a point on a run's border may go either way)
    frac = (P % 1.0)
    clear = far & (np.abs(frac - 0.5) < 0.45).all(axis=1)
    assert clear.sum() > 10000
    np.testing.assert_array_equal(got[clear], want[clear])


@pytest.mark.parametrize("extension", ["REPEAT", "EXTEND", "CLIP", "MIRROR"])
def test_uvs_outside_the_image_follow_the_extension(extension):
    opaque = np.array([[True, False, False], [False, True, True]])
    V = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], float)
    F = np.array([(0, 1, 2), (0, 2, 3)])
    uvs = (V[F][..., :2] * 3.0) - 1.0  # UV from -1 to 2 over the square: the image 3 × 3 times
    vertices, faces = cutout.cutout_mesh(V, F, uvs, opaque, extension)
    points = samples(2, 9, 6)
    uv = points * 3.0 - 1.0
    row, col = np.floor(uv[:, 1] * 2).astype(int), np.floor(uv[:, 0] * 3).astype(int)
    if extension == "REPEAT":
        want = opaque[row % 2, col % 3]
    elif extension == "EXTEND":
        want = opaque[np.clip(row, 0, 1), np.clip(col, 0, 2)]
    elif extension == "CLIP":
        want = (row >= 0) & (row < 2) & (col >= 0) & (col < 3) & opaque[np.clip(row, 0, 1), np.clip(col, 0, 2)]
    else:
        r, c = row % 4, col % 6
        want = opaque[np.where(r < 2, r, 3 - r), np.where(c < 3, c, 5 - c)]
    np.testing.assert_array_equal(traced(vertices, faces, points), want)


def test_degenerate_and_oversized(monkeypatch):
    V, F, uvs = unit_square()
    flat = uvs.copy()
    flat[:, :, 1] = 0.5  # no UV area: no texel
    vertices, faces = cutout.cutout_mesh(V, F, flat, np.ones((8, 8), bool))
    assert len(faces) == 0 and len(vertices) == 0
    monkeypatch.setattr(cutout, "CUTOUT_MAX_TEXELS", 10)
    assert cutout.cutout_mesh(V, F, uvs, np.ones((8, 8), bool)) is None
    # Small blocks give the same mesh as one block
    monkeypatch.setattr(cutout, "CUTOUT_MAX_TEXELS", 10 ** 9)
    opaque = np.random.default_rng(3).random((16, 16)) < 0.5
    whole = cutout.cutout_mesh(V, F, uvs, opaque)
    monkeypatch.setattr(cutout, "CUTOUT_BLOCK_TEXELS", 7)
    blocks = cutout.cutout_mesh(V, F, uvs, opaque)
    np.testing.assert_array_equal(whole[0], blocks[0])
    np.testing.assert_array_equal(whole[1], blocks[1])


# -- against Cycles (bpy) ------------------------------------------------------------------------


def mask_image(bpy, width=48, height=32):
    """An RGBA image whose alpha is 1 inside a ring and two bars, 0 elsewhere."""
    image = bpy.data.images.new("Mask", width, height, alpha=True)
    v, u = np.mgrid[0:height, 0:width]
    x, y = (u + 0.5) / width - 0.5, (v + 0.5) / height - 0.5
    r = np.hypot(x * 1.5, y)
    alpha = ((r > 0.2) & (r < 0.35)) | ((np.abs(x) < 0.05) & (np.abs(y) < 0.45)) | ((y > 0.3) & (x < -0.2))
    rgba = np.ones((height, width, 4), np.float32)
    rgba[..., 3] = alpha
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    return image


def cutout_material(bpy, image, principled_alpha, interpolation):
    from .scenes import principled

    mat = principled("Cut")
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, interpolation
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    if principled_alpha:
        tree.links.new(tex.outputs["Alpha"], bsdf.inputs["Alpha"])
    else:
        mix = tree.nodes.new("ShaderNodeMixShader")
        clear = tree.nodes.new("ShaderNodeBsdfTransparent")
        tree.links.new(tex.outputs["Alpha"], mix.inputs[0])
        tree.links.new(clear.outputs[0], mix.inputs[1])
        tree.links.new(bsdf.outputs[0], mix.inputs[2])
        tree.links.new(mix.outputs[0], out.inputs["Surface"])
    return mat


@pytest.mark.blender
@pytest.mark.parametrize("principled_alpha, interpolation", [(False, "Closest"), (True, "Closest"), (False, "Linear")])
def test_cutout_plane_against_cycles(fresh_scene, addon, principled_alpha, interpolation):
    bpy = pytest.importorskip("bpy")
    from .scenes import card_against_cycles

    rtcore = addon.core.rtcore
    material = cutout_material(bpy, mask_image(bpy), principled_alpha, interpolation)
    report, rt_scene, got, want = card_against_cycles(fresh_scene, addon, material)
    assert any(e.name == "Card" and e.reason.startswith("alpha cut-out") for e in report.entries), report.lines()
    # The Mix with a Transparent BSDF and the image colour are read as a node graph: nothing to note
    assert [e.reason for e in report.entries if e.name == "material Cut"] == []
    graph = rt_scene.materials["Cut"]
    assert isinstance(graph, rtcore.materials.Principled if principled_alpha else rtcore.materials.Mix)
    textured = graph if principled_alpha else graph.b
    assert isinstance(textured.base_color, rtcore.materials.Image)
    card_rt, card_cy = got == 1, want == 1
    iou = (card_rt & card_cy).sum() / (card_rt | card_cy).sum()
    differ = (got != want).mean()
    print(f"cut-out ({'Alpha' if principled_alpha else 'Mix'}, {interpolation}): IoU {iou:.4f}, {differ:.2%} differ")
    # The card is holed: Cycles sees the backdrop through it in many pixels, and so does rtcore
    assert (want == 2).sum() > (want == 1).sum() / 2 and card_cy.sum() > 500
    if interpolation == "Closest":
        assert iou >= 0.98 and differ <= 0.01
        return
    # Linear: between texels alpha is fractional, and Cycles' one sample crosses a surface of
    # alpha a < threshold at random (it stops there with probability a: measured, an alpha ramp).
    # rtcore's card is where a >= threshold: Cycles sees it there too; the rest of what Cycles
    # sees is that fringe, within 2 pixels of rtcore's card
    assert (card_rt & ~card_cy).mean() <= 0.002
    near = np.zeros_like(card_rt)
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            near |= np.roll(np.roll(card_rt, dy, axis=0), dx, axis=1)
    assert not (card_cy & ~card_rt & ~near).any() and iou >= 0.9


@pytest.mark.blender
@pytest.mark.parametrize("surface", ["transparent", "volume", "alpha 0.3", "no surface", "alpha 0.7"])
def test_see_through_materials_against_cycles(fresh_scene, addon, surface):
    """Materials Cycles' data passes see through everywhere leave their object out of them (a Transparent
    BSDF, a volume with no surface: out of the export; a constant opacity below the threshold: exported
    for Combined only); a material with no shader at all, or an opacity above the threshold, is a solid
    surface there as here."""
    bpy = pytest.importorskip("bpy")
    import importlib

    from .scenes import add_camera, add_primitive, principled

    cycles = importlib.import_module(f"{addon.__name__}.headless.cycles")
    render_export = importlib.import_module(f"{addon.__name__}.render_export")
    rtcore = addon.core.rtcore
    camera = add_camera(fresh_scene)
    add_primitive("primitive_cube_add", "Wall", 1, (0, 4, 1), size=6)
    box = add_primitive("primitive_cube_add", "Box", 2, (0, 0, 1), size=2)
    mat = principled("Glass")
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    if surface == "transparent":
        tree.links.new(tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], out.inputs["Surface"])
    elif surface in ("volume", "no surface"):
        tree.links.remove(out.inputs["Surface"].links[0])
        if surface == "volume":
            tree.links.new(tree.nodes.new("ShaderNodeVolumePrincipled").outputs[0], out.inputs["Volume"])
    else:
        bsdf.inputs["Alpha"].default_value = float(surface.split()[1])
    box.data.materials.append(mat)
    scene, rt_camera, report = render_export.export_as_render()
    seen, drawn = surface in ("no surface", "alpha 0.7"), surface == "alpha 0.3"  # (drawn: in Combined only)
    assert ("Box" in {o.name for o in scene.objects if o.data_faces != "none"}) == seen
    exported = seen or drawn
    assert ("Box" in {o.name for o in scene.objects}) == exported and ("Box" in report.reasons()) != exported
    rt_camera.sample_offset = tuple(float(s) for s in rtcore.CYCLES_SAMPLE_OFFSET)
    got = rtcore.render(scene, rt_camera, passes=("index",))["index"]
    want = cycles.render_cycles(camera).index
    if surface in ("no surface", "transparent"):
        np.testing.assert_array_equal(got, want)
    else:
        # Cycles' one sample stops on a partly transparent box, or in a volume, at random: rtcore
        # sees the wall where Cycles sometimes sees the box (or nothing), never anything else
        differ = got != want
        assert set(np.unique(want[differ])) <= {0, 2} and set(np.unique(got[differ])) <= ({2} if seen else {1})
        assert differ.mean() < 0.3
