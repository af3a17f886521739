"""A material's Alpha from a Color Attribute node, against Cycles' IndexOB.

The attribute is interpolated across each triangle, so the exporter traces each triangle
clipped where the interpolated opacity reaches the view layer's alpha threshold
(``cutout.vertex_cutout``). Cycles' one sample always stops where the opacity reaches the
threshold, and below it stops at random (measured: with about half the opacity as probability,
for a Principled BSDF's Alpha): rtcore's card is the part Cycles always sees.
"""

import importlib

import numpy as np
import pytest

pytestmark = pytest.mark.blender

THRESHOLD = 0.5


def _ramp_card(bpy, domain: str, data_type: str, layer_name: str):
    """A 12 x 12 grid card (index 1) over a backdrop (index 2), its Alpha a colour attribute:
    a wave that is 0 on a band, 1 on another, and crosses the threshold inside triangles."""
    from .scenes import add_primitive, principled

    card = add_primitive("primitive_grid_add", "Card", 1, (0, 0, 0), x_subdivisions=12, y_subdivisions=12, size=3.0)
    card.rotation_euler = (0.0, 0.0, 0.3)
    add_primitive("primitive_plane_add", "Back", 2, (0, 0, -1), size=8.0)
    mesh = card.data
    mesh.color_attributes.new("Other", "FLOAT_COLOR", "POINT")  # not the one read (unless default)
    attribute = mesh.color_attributes.new("Wave", data_type, domain)
    mesh.color_attributes.default_color_name = "Other" if layer_name else "Wave"
    co = np.array([v.co[:] for v in mesh.vertices])
    if domain == "CORNER":
        co = co[[loop.vertex_index for loop in mesh.loops]]
    wave = np.clip(0.5 + 0.9 * np.sin(1.7 * co[:, 0] + 0.6 * co[:, 1]), 0.0, 1.0)
    rgba = np.zeros((len(co), 4))
    rgba[:, :3], rgba[:, 3] = 0.5, wave
    attribute.data.foreach_set("color", rgba.ravel().astype(np.float32))
    mat = principled("Waved")
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    node = tree.nodes.new("ShaderNodeVertexColor")
    node.layer_name = layer_name
    tree.links.new(node.outputs["Alpha"], bsdf.inputs["Alpha"])
    mesh.materials.append(mat)
    stored = np.empty(len(co) * 4, np.float32)
    attribute.data.foreach_get("color", stored)
    return stored.reshape(-1, 4)[:, 3], wave


def _card(addon, camera, threshold):
    """rtcore's IndexOB == 1 at ``threshold``, and the export report."""
    import bpy

    render_export = importlib.import_module(f"{addon.__name__}.render_export")
    rtcore = addon.core.rtcore
    bpy.context.view_layer.pass_alpha_threshold = threshold
    rt_scene, rt_camera, report = render_export.export_as_render()
    rt_camera.sample_offset = tuple(float(s) for s in rtcore.CYCLES_SAMPLE_OFFSET)
    return rtcore.render(rt_scene, rt_camera, passes=("index",))["index"] == 1, report


def _near(mask, reach=1):
    """``mask`` grown by ``reach`` pixels (8-neighbourhood)."""
    out = mask.copy()
    for dy in range(-reach, reach + 1):
        for dx in range(-reach, reach + 1):
            out |= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return out


@pytest.mark.parametrize("domain, data_type, layer_name", [
    ("POINT", "FLOAT_COLOR", "Wave"),
    ("CORNER", "BYTE_COLOR", "Wave"),
    ("POINT", "BYTE_COLOR", ""),  # the node's empty name: the default colour attribute
])
def test_vertex_alpha_card_against_cycles(fresh_scene, addon, domain, data_type, layer_name):
    bpy = pytest.importorskip("bpy")
    from .scenes import add_camera

    cycles = importlib.import_module(f"{addon.__name__}.headless.cycles")
    scene = fresh_scene
    scene.render.resolution_x, scene.render.resolution_y = 96, 72
    camera = add_camera(scene, location=(0.3, -1.0, 4.0), rotation=(0.25, 0.0, 0.0))
    stored, wave = _ramp_card(bpy, domain, data_type, layer_name)
    # A byte colour's alpha is stored linear (only its RGB is sRGB-encoded): what was set, to a byte
    assert np.abs(stored - wave).max() <= (0.5 / 255 + 1e-6 if data_type == "BYTE_COLOR" else 1e-6)
    kept, report = _card(addon, camera, THRESHOLD)
    assert any(e.name == "Card" and e.reason.startswith("vertex-alpha cut-out:") for e in report.entries), \
        report.lines()
    # Where the opacity is above 0 at all (a threshold just above 0): Cycles may stop there
    anywhere, _ = _card(addon, camera, 1e-4)
    bpy.context.view_layer.pass_alpha_threshold = THRESHOLD
    want = cycles.render_cycles(camera).index == 1
    fringe = anywhere & ~kept
    print(f"vertex alpha ({domain}, {data_type}, {layer_name!r}): card {kept.sum()} px, Cycles {want.sum()}, "
          f"fringe {fringe.sum()} px")
    # The card is cut: a part always seen, a fringe, and a part never seen, all large
    assert kept.sum() > 800 and fringe.sum() > 500 and (~anywhere).sum() > 500
    # Cycles always sees rtcore's card (but for pixels on its edges) ...
    edges = _near(kept) & _near(~kept)
    assert not (kept & ~want & ~edges).any()
    assert (kept & ~want).sum() <= 0.02 * kept.sum()
    # ... and sees the card nowhere the opacity is 0 ...
    assert not (want & ~_near(anywhere)).any()
    # ... and in the fringe at random, less often than its mean opacity there (measured, bpy 4.5: half
    # as often, 0.086 of 0.172, in all three cases): the integral over t < 0.5 of the part of the
    # fringe whose opacity reaches t (rtcore's card at threshold t), by the midpoint rule
    steps = np.arange(0.025, THRESHOLD, 0.05)
    mean_opacity = sum((_card(addon, camera, t)[0] & fringe).sum() / fringe.sum() * 0.05 for t in steps)
    seen = want[fringe].mean()
    print(f"  Cycles sees {seen:.3f} of the fringe, its mean opacity {mean_opacity:.3f}")
    sigma = np.sqrt(mean_opacity * (1 - mean_opacity) / fringe.sum())
    assert 0.25 * mean_opacity <= seen <= mean_opacity + 5 * sigma
