"""Visibility cases a zoo of adversarial scenes found (bpy 4.5 against Cycles), each against Cycles' IndexOB:

- an object in an indirect-only collection, and the instances of a collection-instance Empty
  in one, are invisible to camera rays (a holdout collection wins over indirect-only);
- a material whose surface is a Holdout (the node, or a Mix Shader with Fac 1 towards one) is
  background in the data passes while it hides what is behind it, per material slot;
- a zero scale: Cycles applies the transform of a mesh with one user and traces it flat (a
  sphere of scale (1, 1, 0) seen from above is a disc); linked duplicates it instances, unseen;
- a dense volume: Cycles writes the background there, not what is behind (rtcore skips it).
"""

import importlib

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from .scenes import add_camera, add_primitive, principled  # noqa: E402

#: Share of the pixels allowed to differ from Cycles where a smooth rim is traced (a pixel or two).
RIM = 0.002


@pytest.fixture
def against_cycles(addon):
    """``against_cycles(camera)``: (rtcore's IndexOB, Cycles' IndexOB, the report) of the scene exported as F12."""
    cycles = importlib.import_module(f"{addon.__name__}.headless.cycles")
    render_export = importlib.import_module(f"{addon.__name__}.render_export")
    rtcore = addon.core.rtcore

    def run(camera):
        scene, rt_camera, report = render_export.export_as_render()
        rt_camera.sample_offset = tuple(float(s) for s in rtcore.CYCLES_SAMPLE_OFFSET)
        got = rtcore.render(scene, rt_camera, passes=("index",))["index"]
        return got, cycles.render_cycles(camera).index, report

    return run


def collection(scene, name, *objects):
    """A new child collection of the scene holding ``objects`` (moved out of the scene's own)."""
    group = bpy.data.collections.new(name)
    scene.collection.children.link(group)
    for obj in objects:
        for owner in list(obj.users_collection):
            owner.objects.unlink(obj)
        group.objects.link(obj)
    return group


def layer(name):
    return bpy.context.view_layer.layer_collection.children[name]


def lines(report) -> list[str]:
    return [f"{e.name}: {e.action}: {e.reason}" for e in report.entries]


# -- D2: indirect-only collections ---------------------------------------------------------------


@pytest.mark.parametrize("flags", [("indirect_only",), ("indirect_only", "holdout")])
def test_indirect_only_object_against_cycles(fresh_scene, against_cycles, flags):
    """Indirect-only: not in Cycles' camera passes, nor in rtcore's; holdout as well: a holdout."""
    camera = add_camera(fresh_scene)
    add_primitive("primitive_cube_add", "Wall", 1, (0, 3, 1), size=4)
    bouncer = add_primitive("primitive_cube_add", "Bouncer", 2, (-0.8, 0, 1), size=1.2)
    add_primitive("primitive_cube_add", "Direct", 3, (1.2, 0, 1), size=1.0)
    collection(fresh_scene, "Indirect", bouncer)
    for flag in flags:
        setattr(layer("Indirect"), flag, True)
    got, want, report = against_cycles(camera)
    assert (want == 1).sum() > 100 and (want == 3).sum() > 50 and not (want == 2).any()
    if flags == ("indirect_only",):
        assert "Bouncer: skipped: in an indirect-only collection" in "\n".join(lines(report))
        np.testing.assert_array_equal(got, want)
    else:  # Cycles: a holdout is never indirect-only
        assert (want == 0).sum() > (want == 3).sum() and "Bouncer" not in report.reasons()
        np.testing.assert_array_equal(got, want)


def test_instances_of_an_indirect_only_instancer_against_cycles(fresh_scene, against_cycles):
    """A collection-instance Empty in an indirect-only collection: its instances unseen, another Empty's seen."""
    camera = add_camera(fresh_scene)
    add_primitive("primitive_cube_add", "Wall", 1, (0, 3, 1), size=4)
    head = add_primitive("primitive_monkey_add", "Head", 2, (0, 0, 0))
    head.scale = (0.6, 0.6, 0.6)
    source = collection(fresh_scene, "Src", head)
    layer("Src").exclude = True
    for x, name in ((-1.6, "IndirectHolder"), (1.6, "Plain")):
        empty = bpy.data.objects.new(name + "Inst", None)
        empty.instance_type, empty.instance_collection = "COLLECTION", source
        empty.location = (x, 0, 1)
        collection(fresh_scene, name).objects.link(empty)
    layer("IndirectHolder").indirect_only = True
    got, want, report = against_cycles(camera)
    columns = np.flatnonzero((want == 2).any(axis=0))
    assert len(columns) > 5 and columns.min() > want.shape[1] // 2  # only the Plain one, right of the middle
    assert "IndirectHolderInst/Head: skipped: in an indirect-only collection" in "\n".join(lines(report))
    assert (got != want).mean() <= RIM


# -- D3: Holdout shader nodes --------------------------------------------------------------------


def holdout_material(name, kind):
    """A material whose surface is a Holdout node, or a Mix Shader between a Principled BSDF and one."""
    mat = principled(name)
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    holdout = tree.nodes.new("ShaderNodeHoldout")
    if kind == "node":
        tree.links.new(holdout.outputs[0], out.inputs["Surface"])
        return mat
    mix = tree.nodes.new("ShaderNodeMixShader")
    mix.inputs[0].default_value = {"mix 1": 1.0, "mix 0.5": 0.5}[kind]
    tree.links.new(next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED").outputs[0], mix.inputs[1])
    tree.links.new(holdout.outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], out.inputs["Surface"])
    return mat


@pytest.mark.parametrize("kind", ["node", "mix 1", "mix 0.5"])
def test_holdout_material_against_cycles(fresh_scene, against_cycles, kind):
    """A surface all Holdout is background in IndexOB and hides the wall; half a Holdout is the object."""
    camera = add_camera(fresh_scene)
    add_primitive("primitive_cube_add", "Wall", 1, (0, 3, 1), size=4)
    box = add_primitive("primitive_cube_add", "Box", 2, (0, 0, 1), size=1.5)
    box.data.materials.append(holdout_material("Hold", kind))
    got, want, report = against_cycles(camera)
    held = kind != "mix 0.5"
    assert (want == 1).sum() > 100 and ((want == 0) if held else (want == 2)).sum() > 100
    assert not (want == 2).any() if held else True
    assert any(line.startswith("Box: approximated: material Hold is a Holdout") for line in lines(report)) == held
    np.testing.assert_array_equal(got, want)


def test_holdout_material_slot_against_cycles(fresh_scene, against_cycles):
    """A cube whose front face has a Holdout material and the others not: only that face is held out."""
    camera = add_camera(fresh_scene, location=(0.0, -8.0, 6.0), rotation=(np.radians(55), 0.0, 0.0))
    add_primitive("primitive_cube_add", "Wall", 1, (0, 3, 1), size=4)
    box = add_primitive("primitive_cube_add", "Box", 2, (0, 0, 1), size=2)
    box.data.materials.append(principled("Solid"))
    box.data.materials.append(holdout_material("Hold", "node"))
    front = [p.index for p in box.data.polygons if p.normal.y < -0.5]
    assert len(front) == 1
    box.data.polygons[front[0]].material_index = 1
    got, want, report = against_cycles(camera)
    # The top face is the box; the front face (below it in the picture) the background
    assert (want == 2).sum() > 100 and (want == 0).sum() > 100
    rows_box, rows_hole = np.flatnonzero((want == 2).any(axis=1)), np.flatnonzero((want == 0).any(axis=1))
    assert rows_box.mean() < rows_hole.mean()
    assert "Box: approximated: material Hold is a Holdout" in "\n".join(lines(report))
    np.testing.assert_array_equal(got, want)


# -- D4: zero scales -----------------------------------------------------------------------------


def test_zero_scale_against_cycles(fresh_scene, against_cycles):
    """Seen from above: single-user meshes of a zero z scale are flat shapes (a disc, a flat Suzanne,
    a flat Boolean), as in Cycles; three linked duplicates of a flattened rock are not seen in either."""
    camera = add_camera(fresh_scene, location=(0.0, 0.0, 9.0), rotation=(0.0, 0.0, 0.0))
    add_primitive("primitive_plane_add", "Floor", 1, (0, 0, 0), size=30)
    ball = add_primitive("primitive_uv_sphere_add", "FlatBall", 2, (-2.2, 0, 0.8), radius=1.0)
    monkey = add_primitive("primitive_monkey_add", "FlatMonkey", 3, (0.4, 1.2, 0.5))
    rock = add_primitive("primitive_ico_sphere_add", "FlatRock", 4, (2.2, -1, 0.5), radius=0.7, subdivisions=2)
    gone = add_primitive("primitive_cube_add", "ZeroAll", 5, (0.4, -1.5, 0.5), size=1.0)
    crate = add_primitive("primitive_cube_add", "FlatCrate", 6, (-0.9, -1.6, 0.5), size=0.8)
    cutter = add_primitive("primitive_uv_sphere_add", "Cutter", 7, (-0.9, -1.6, 0.9), radius=0.3)
    cutter.hide_render = True
    crate.modifiers.new("Cut", "BOOLEAN").object = cutter
    for k in range(2):
        dup = bpy.data.objects.new(f"FlatRockDup{k}", rock.data)
        fresh_scene.collection.objects.link(dup)
        dup.location, dup.pass_index = (2.2, 0.6 + 1.4 * k, 0.5), 4
    for obj in (ball, monkey, rock, crate, *(o for o in fresh_scene.objects if o.name.startswith("FlatRockDup"))):
        obj.scale = (1.0, 1.0, 0.0)
    gone.scale = (0.0, 0.0, 0.0)
    got, want, report = against_cycles(camera)
    assert (want == 2).sum() > 200 and (want == 3).sum() > 100
    assert not (want == 4).any() and not (want == 5).any()
    text = "\n".join(lines(report))
    flat = ["FlatBall", "FlatMonkey"]
    if (want == 6).any():
        assert (want == 6).sum() > 20
        flat.append("FlatCrate")
    else:  # Blender's Boolean of the flattened crate has no faces (measured: 4.2.23), in Cycles too
        assert "FlatCrate: skipped: the evaluated mesh has no faces" in text
    for name in flat:
        assert f"{name}: mesh: a zero scale flattens it" in text
    assert "FlatRockDup1: skipped: a zero scale flattens it, and its mesh is used by 3 objects" in text
    assert "ZeroAll: skipped: a zero scale flattens it to a line or a point" in text
    assert (got != want).mean() <= RIM


# -- D7: dense volumes ---------------------------------------------------------------------------


def test_dense_volume_message_against_cycles(fresh_scene, against_cycles):
    """A dense volume: Cycles writes the background there (not the wall behind), as the skip line says."""
    camera = add_camera(fresh_scene)
    add_primitive("primitive_cube_add", "Wall", 1, (0, 3, 1), size=4)
    fog = add_primitive("primitive_cube_add", "Fog", 2, (0, 0, 1), size=2)
    mat = principled("Fog")
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    tree.links.remove(out.inputs["Surface"].links[0])
    volume = tree.nodes.new("ShaderNodeVolumePrincipled")
    volume.inputs["Density"].default_value = 5.0
    tree.links.new(volume.outputs[0], out.inputs["Volume"])
    fog.data.materials.append(mat)
    got, want, report = against_cycles(camera)
    reason = report.reasons()["Fog"]
    assert reason.startswith("a volume: not drawn") and "without scattering" in reason
    assert "see through" not in reason
    # Inside the fog's silhouette (rtcore's wall pixels in front of which Cycles sees the fog) Cycles writes 0
    hidden = (got == 1) & (want != 1)
    assert hidden.sum() > 200 and (want[hidden] == 0).mean() > 0.9
