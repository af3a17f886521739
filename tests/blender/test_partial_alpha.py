"""Transparency as Cycles renders it (rtcore.see_through, the add-on's cut-outs and single-sided
materials), against Cycles on scenes built here.

A card over a coloured backdrop, each an Emission (Combined: no light, a black world, so Combined is
the emission seen along the camera ray, trace and path mode alike) added to a Principled BSDF (the
colour passes), the card's in a Mix with a Transparent BSDF by its opacity:

- partial alpha (an image's alpha of 1, 0.7, 0.35 and 0.1 in bands, the view layer's threshold 0.5):
  DiffCol, GlossCol and Combined are the card's colours times its opacity plus the backdrop's times
  the rest (Cycles at many samples: its one sample picks the transparency at random), the index
  mask Cycles' exact one (the bands below the threshold are the backdrop's);
- a constant opacity below the threshold: drawn in Combined, absent from the index and depth passes;
- single-sided (glTF's DoubleSided off: the Mix by ``1 − Backfacing``): seen from behind, the card
  is transparent in the masks and the picture; Blender's own Backface Culling setting, which Cycles
  ignores in renders, changes nothing.
"""

from __future__ import annotations

import importlib
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive  # noqa: E402

CARD, BACK = (0.8, 0.15, 0.1), (0.1, 0.5, 0.8)
#: The card image's alpha bands along u (threshold 0.5: the last two are below it)
BANDS = (1.0, 0.7, 0.35, 0.1)
#: Cycles' samples for the colour passes and Combined (its transparency is picked at random per sample)
SAMPLES = 512


def banded_image(name="Bands", width=32, height=8):
    image = bpy.data.images.new(name, width, height, alpha=True, float_buffer=True)
    rgba = np.ones((height, width, 4), np.float32)
    rgba[..., 3] = np.repeat(np.array(BANDS, np.float32), width // len(BANDS))[None, :]
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    return image


def surface(name, color, opacity=None, single_sided=False, emission=True):
    """An Emission of ``color`` (``emission``: Combined is then the emission seen along the camera ray,
    no light reaching anything) or a Principled BSDF of it, roughness 0.4 (the colour passes);
    ``opacity``: a number, an image (its alpha, Closest) or None, in a Mix with a Transparent BSDF;
    ``single_sided``: a second Mix by ``1 − Backfacing`` (the glTF importer's, DoubleSided off)."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.4
    shader = bsdf.outputs[0]
    if emission:
        node = tree.nodes.new("ShaderNodeEmission")
        node.inputs["Color"].default_value = (*color, 1.0)
        shader = node.outputs[0]
    if opacity is not None:
        shader = mix(tree, opacity, shader)
    if single_sided:
        geometry = tree.nodes.new("ShaderNodeNewGeometry")
        front = tree.nodes.new("ShaderNodeMath")
        front.operation = "SUBTRACT"
        front.inputs[0].default_value = 1.0
        tree.links.new(geometry.outputs["Backfacing"], front.inputs[1])
        shader = mix(tree, front.outputs[0], shader)
    tree.links.new(shader, out.inputs["Surface"])
    return mat


def mix(tree, fac, shader):
    """Mix Shader(fac, Transparent, shader); ``fac`` a number, an output socket or an image (its alpha)."""
    node = tree.nodes.new("ShaderNodeMixShader")
    if isinstance(fac, float):
        node.inputs[0].default_value = fac
    elif isinstance(fac, bpy.types.Image):
        tex = tree.nodes.new("ShaderNodeTexImage")
        tex.image, tex.interpolation = fac, "Closest"
        tree.links.new(tex.outputs["Alpha"], node.inputs[0])
    else:
        tree.links.new(fac, node.inputs[0])
    tree.links.new(tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], node.inputs[1])
    tree.links.new(shader, node.inputs[2])
    return node.outputs[0]


def card_scene(scene, cards, emission=True):
    """A black world, the camera, a backdrop (index 9) and ``cards`` ``[(name, index, x, opacity,
    single-sided, facing the camera)]`` (an opacity may be a function making it), 1.8-unit squares in a row (:func:`surface` materials); 96 × 48 px."""
    scene.render.resolution_x, scene.render.resolution_y = 96, 48
    world = bpy.data.worlds.new("Black")
    world.color = (0.0, 0.0, 0.0)
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = False
    scene.world = world
    camera = add_camera(scene, location=(0.0, 0.0, 6.0), rotation=(0.0, 0.0, 0.0), lens=30.0)
    back = add_primitive("primitive_plane_add", "Back", 9, (0, 0, -1), size=12.0)
    back.data.materials.append(surface("BackMat", BACK, emission=emission))
    for name, index, x, opacity, single_sided, facing in cards:
        opacity = opacity() if callable(opacity) else opacity  # (an image: made in this file's data)
        card = add_primitive("primitive_plane_add", name, index, (x, 0, 0), size=1.8)
        card.rotation_euler = (0.0 if facing else np.pi, 0.0, 0.0)
        card.data.materials.append(surface(name + "Mat", CARD, opacity, single_sided, emission))
    return camera


def rendered(addon, cards, samples=SAMPLES):
    """Both engines on :func:`card_scene` twice, its emission materials (Combined) and its Principled
    ones (the colour passes): ``(cycles, rtcore, rtcore's scene, Cycles' first-sample index)``, each
    engine's passes a dict (``combined`` from the first, ``diffcol``, ``glosscol`` from the second)."""
    cy, rt = {}, {}
    for emission in (True, False):
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.engine = "RTCORE"
        camera = card_scene(scene, cards, emission)
        first = importlib.import_module(addon.__name__ + ".headless.cycles").render_cycles(camera).index
        cy_pass, (rt_pass, _, rt_scene) = cycles_passes(addon, camera, samples), rtcore_passes(addon)
        for name in (("combined", "index", "depth") if emission else ("diffcol", "glosscol")):
            cy[name], rt[name] = cy_pass[name], rt_pass[name]
        if emission:
            cy["first"], scene_kept = first, rt_scene
    return cy, rt, scene_kept


def cycles_passes(addon, camera, samples):
    """Cycles' Combined, DiffCol, GlossCol (H, W, 3) and IndexOB (H, W) at ``samples``, the exact recipe's
    other settings (its data passes are its first sample's)."""
    from rtcore.io.images import read_exr

    cycles = importlib.import_module(addon.__name__ + ".headless.cycles")
    scene = bpy.context.scene
    cycles.configure_cycles(scene, camera, threads=2)
    scene.cycles.samples = samples
    layer = scene.view_layers[0]
    layer.use_pass_diffuse_color = layer.use_pass_glossy_color = True
    with tempfile.TemporaryDirectory() as tmp:
        bpy.ops.render.render(write_still=False)
        path = Path(tmp) / "cycles.exr"
        bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
        passes = read_exr(path, layer=layer.name)
    scene.render.engine = "RTCORE"
    out = {name: np.asarray(passes[name])[..., :3].astype(np.float64) for name in ("combined", "diffcol", "glosscol")}
    out["index"] = np.rint(passes["index"]).astype(int)
    out["depth"] = np.asarray(passes["depth"], np.float64)
    return out


def rtcore_passes(addon, mode="trace"):
    bridge = importlib.import_module(addon.__name__ + ".headless.bridge")
    rtcore = addon.core.rtcore
    rt_scene, camera, report, _ = bridge.export_rtcore(bpy.context.scene.camera)
    camera.sample_offset = tuple(float(s) for s in rtcore.CYCLES_SAMPLE_OFFSET)
    out = rtcore.render(rt_scene, camera, passes=("combined", "diffcol", "glosscol", "index", "depth"), mode=mode)
    out["combined"] = out["combined"][..., :3].astype(np.float64)
    return out, report, rt_scene


def blurred(image, k=5):
    """``image`` (H, W, 3) averaged over k × k pixels (edges: the pixels there are)."""
    from numpy.lib.stride_tricks import sliding_window_view

    padded = np.pad(image, ((k // 2, k // 2), (k // 2, k // 2), (0, 0)), mode="edge")
    return sliding_window_view(padded, (k, k), axis=(0, 1)).mean(axis=(-1, -2))


def agree(ours, theirs, where, name, tol=0.02):
    """Per-pixel (after a 5 × 5 blur of both, Cycles' noise) within ``tol`` on 95% of ``where``,
    and the means within 0.01; returns the figures."""
    error = np.abs(blurred(ours) - blurred(theirs)).max(axis=-1)[where]
    share = float((error <= tol).mean())
    means = ours[where].mean(axis=0), theirs[where].mean(axis=0)
    print(f"{name}: {share:.1%} of {where.sum()} px within {tol} (blurred), means {means[0].round(4)} / "
          f"{means[1].round(4)}")
    assert share >= 0.95, name
    assert np.abs(means[0] - means[1]).max() <= 0.01, name
    return share


def inner(mask, k=2):
    """``mask`` (H, W) shrunk by ``k`` pixels (away from edges, where blurs mix objects)."""
    out = mask.copy()
    for axis in (0, 1):
        for shift in range(1, k + 1):
            out &= np.roll(mask, shift, axis) & np.roll(mask, -shift, axis)
    return out


def card_pixels(cy):
    """(H, W) bool: where Cycles' Combined is not the backdrop's emission alone (a card in front), away
    from the edges."""
    return inner(np.abs(cy["combined"] - np.array(BACK)).max(axis=-1) > 0.02, 3)


def path_verdict(addon, path):
    """The current scene saved (a copy) to ``path`` and ``compare --combined``'s verdict of it (rtcore path
    64 samples against Cycles 256), printed and asserted passed."""
    combined_render = importlib.import_module(addon.__name__ + ".headless.combined_render")
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    verdict = combined_render.compare_combined(path, samples=64, cycles_samples=256)
    for line in verdict.lines():
        print(line)
    assert verdict.passed, verdict.lines()
    return verdict


def test_a_half_transparent_card_over_a_backdrop_matches_cycles(fresh_scene, addon):
    cy, rt, rt_scene = rendered(addon, [("Card", 1, 0.0, banded_image, False, True)])
    # The masks: the bands below the threshold are the backdrop's, exactly as Cycles' first sample
    card_rt, card_cy = rt["index"] == 1, cy["first"] == 1
    iou = (card_rt & card_cy).sum() / (card_rt | card_cy).sum()
    print(f"card mask IoU {iou:.4f}, {card_cy.sum()} px")
    assert iou >= 0.98 and card_cy.sum() > 200, iou
    assert sorted(o.data_faces for o in rt_scene.objects if o.name == "Card") == ["both", "none"]
    # The colours where the card is (all its bands)
    where = card_pixels(cy)
    assert where.sum() > card_cy.sum() and (where & ~card_cy).sum() > 100  # the bands below the threshold too
    for name in ("combined", "diffcol", "glosscol"):
        agree(rt[name], cy[name], where, name)
    # Combined: each band the card's emission x its opacity + the backdrop's x the rest, fainter to the right
    row = rt["combined"][24][where[24]]
    assert row[0, 0] > row[-1, 0] + 0.3 and np.allclose(row[0], CARD, atol=1e-4)


def test_path_mode_draws_the_half_transparent_card_as_cycles(fresh_scene, addon, tmp_path):
    card_scene(fresh_scene, [("Card", 1, -1.1, banded_image, False, True), ("Faint", 2, 1.1, 0.2, False, True)])
    verdict = path_verdict(addon, tmp_path / "cards.blend")
    assert "Back" in {o.name for o in verdict.objects}


def test_an_object_below_the_threshold_is_drawn_but_absent_from_the_data_passes(fresh_scene, addon):
    cy, rt, rt_scene = rendered(addon, [("Faint", 1, 0.0, 0.2, False, True)])
    assert [o.data_faces for o in rt_scene.objects if o.name == "Faint"] == ["none"]
    assert not (rt["index"] == 1).any()  # absent from the index, and depth is the backdrop's
    assert rt["depth"][24, 48] == pytest.approx(7.0, rel=1e-6)
    # Cycles' one sample stops on it at random: a stipple on about a fifth of it, never a solid card
    square = np.zeros_like(cy["first"], bool)
    square[17:31, 41:55] = True
    print(f"Cycles' first sample: the faint card on {(cy['first'][square] == 1).mean():.1%} of its square")
    assert (cy["first"][square] == 1).mean() < 0.5 and (cy["first"][square] == 9).mean() > 0.5
    # Drawn in Combined (0.2 of its colour) and the colour passes, as Cycles
    assert rt["combined"][24, 48, 0] > BACK[0] + 0.1
    for name in ("combined", "diffcol", "glosscol"):
        agree(rt[name], cy[name], inner(square), name)


def test_single_sided_cards_are_transparent_from_behind(fresh_scene, addon):
    """Cards facing the camera (1) and away (2) of a single-sided material, and one facing away whose
    material has Blender's Backface Culling on (3: Cycles ignores it in renders, and so does rtcore)."""
    cards = [("Front", 1, -2.2, None, True, True), ("Behind", 2, 0.0, None, True, False),
             ("Culled", 3, 2.2, None, False, False)]
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "RTCORE"
    camera = card_scene(scene, cards)
    bpy.data.materials["CulledMat"].use_backface_culling = True
    first = importlib.import_module(addon.__name__ + ".headless.cycles").render_cycles(camera).index
    cy = cycles_passes(addon, camera, 16)  # (no randomness here: Backfacing is 0 or 1)
    rt, report, rt_scene = rtcore_passes(addon)
    assert {o.name: o.data_faces for o in rt_scene.objects} == {"Back": "both", "Front": "front", "Behind": "front",
                                                                "Culled": "both"}
    for index, seen in ((1, True), (2, False), (3, True)):
        card_rt, card_cy = rt["index"] == index, first == index
        assert (card_cy.sum() > 200) == seen, index
        if seen:
            assert (card_rt & card_cy).sum() / (card_rt | card_cy).sum() >= 0.98, index
        else:
            assert not card_rt.any()
    assert (rt["index"] != first).mean() < 0.01
    # The picture: from behind the backdrop's emission, from the front the card's, as Cycles (away
    # from the cards' edges, where Cycles' samples spread over the pixel and rtcore's one ray does not)
    everywhere = inner(np.ones_like(first, bool))
    for shift in [(a, b) for a in range(-3, 4) for b in range(-3, 4)]:
        everywhere &= np.roll(first, shift, (0, 1)) == first
    for mode in ("trace", "path"):
        ours = rt if mode == "trace" else rtcore_passes(addon, "path")[0]
        agree(ours["combined"], cy["combined"], everywhere, f"Combined ({mode} mode)")


@pytest.mark.parametrize("facing", [True, False], ids=["front", "behind"])
def test_the_gltf_group_single_sided_against_cycles(fresh_scene, addon, facing):
    """The legacy glTF group (test_opacity_groups' "MR": alpha cut-out by a cutoff, a Backfacing switch)
    with DoubleSided 0: from the front its cut-out, from behind nothing, in rtcore's masks as in Cycles'."""
    from .test_opacity_groups import graded_image, gltf_like_material

    material = gltf_like_material(bpy, graded_image(bpy))
    next(n for n in material.node_tree.nodes if n.type == "GROUP").inputs["DoubleSided"].default_value = 0.0
    camera = card_scene(fresh_scene, [])
    card = add_primitive("primitive_plane_add", "Card", 1, (0, 0, 0), size=3.0)
    card.rotation_euler = (0.0 if facing else np.pi, 0.0, 0.3)
    card.data.materials.append(material)
    first = importlib.import_module(addon.__name__ + ".headless.cycles").render_cycles(camera).index
    rt, report, rt_scene = rtcore_passes(addon)
    assert {o.data_faces for o in rt_scene.objects if o.name == "Card"} == {"front", "none"}
    card_rt, card_cy = rt["index"] == 1, first == 1
    print(f"glTF group, DoubleSided 0, seen from the {'front' if facing else 'back'}: rtcore {card_rt.sum()} px, "
          f"Cycles {card_cy.sum()}, both {(card_rt & card_cy).sum()}")
    if facing:
        assert card_cy.sum() > 200 and (card_rt & card_cy).sum() / (card_rt | card_cy).sum() >= 0.98
    else:
        assert not card_cy.any() and not card_rt.any()


#: Four cards stacked one behind another (opacity 0.6 each: the front one is in the data passes)
STACK = ((0.8, 0.15, 0.1), (0.1, 0.8, 0.2), (0.9, 0.9, 0.1), (0.6, 0.1, 0.8))


def stacked_scene(scene, emission, limit):
    """:func:`card_scene`'s backdrop and camera, :data:`STACK`'s cards at z = 0, −0.2, −0.4, −0.6 (index 1
    the front one), the file's Transparent bounces ``limit``."""
    camera = card_scene(scene, [], emission)
    for k, color in enumerate(STACK):
        card = add_primitive("primitive_plane_add", f"Card{k}", k + 1, (0, 0, -0.2 * k), size=1.8)
        card.data.materials.append(surface(f"Card{k}Mat", color, 0.6, emission=emission))
    scene.cycles.transparent_max_bounces = limit
    return camera


def test_the_colour_passes_stop_at_the_files_transparent_bounces(fresh_scene, addon):
    """Cycles shades the first cards and ends the ray at the next (the file's Transparent bounces 2:
    three cards on Blender 4.x, whose kernel adds one, two from 5.0): DiffCol and GlossCol are those
    cards' and nothing behind them, as rtcore's."""
    camera = stacked_scene(fresh_scene, False, 2)
    first = importlib.import_module(addon.__name__ + ".headless.cycles").render_cycles(camera).index
    cy = cycles_passes(addon, camera, SAMPLES)
    rt, report, rt_scene = rtcore_passes(addon)
    assert rt_scene.world.transparent_bounces == (2 if bpy.app.version >= (5, 0, 0) else 3)
    where = inner(first == 1, 3)
    assert where.sum() > 150
    for name in ("diffcol", "glosscol"):
        agree(rt[name], cy[name], where, name)
    # What the cards behind would add (the same export at Cycles' default of 8): beyond agree's tolerance
    rtcore = addon.core.rtcore
    scene8, camera8, _, _ = importlib.import_module(addon.__name__ + ".headless.bridge").export_rtcore(camera)
    scene8.world.transparent_bounces = 8
    camera8.sample_offset = tuple(float(s) for s in rtcore.CYCLES_SAMPLE_OFFSET)
    deeper = rtcore.render(scene8, camera8, passes=("diffcol",))["diffcol"][..., :3]
    gap = np.abs(deeper[where] - cy["diffcol"][where]).max(axis=-1).mean()
    print(f"DiffCol at 8 transparent bounces: {gap:.3f} from Cycles' at 2")
    assert gap > 0.02


def test_path_mode_ends_the_ray_at_the_files_transparent_bounces(fresh_scene, addon, tmp_path):
    """Emitting cards: Cycles adds the emission of the cards it passes through and of the one that ends
    the path (its emission still written), not what is behind (the file's Transparent bounces 2: all four
    cards but not the backdrop on Blender 4.x, three from 5.0); rtcore's path mode the same."""
    stacked_scene(fresh_scene, True, 2)
    path_verdict(addon, tmp_path / "stack.blend")


def test_path_mode_casts_transparent_shadows_as_cycles(fresh_scene, addon, tmp_path):
    """A sun at 35° over a half-transparent card (opacity 0.6) and a backdrop: Cycles' shadow of the card
    lets 0.4 of the sun through (its transparent shadows), and so does rtcore's path mode."""
    card_scene(fresh_scene, [("Card", 1, -0.6, 0.6, False, True)], emission=False)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy, sun.data.angle = 3.0, 0.0
    sun.rotation_euler = (0.0, np.radians(35.0), 0.0)
    fresh_scene.collection.objects.link(sun)
    path_verdict(addon, tmp_path / "shadow.blend")
