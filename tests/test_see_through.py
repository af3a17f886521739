"""Camera rays through transparent surfaces (rtcore.see_through): the colour passes summed along
the straight path as Cycles' film writes them, and the data passes past the objects below the alpha
threshold; each fast path against its slow twin, ray for ray."""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import Camera, Light, Mesh, Rectangle, Scene, Sphere, render, see_through
from rtcore import materials as m
from rtcore.rays import DEFAULT_OPTIONS

RED, GREEN, BLUE = (0.8, 0.1, 0.1), (0.1, 0.7, 0.2), (0.2, 0.3, 0.9)


def half_card(opacity: float, hidden: bool = False, textured: bool = False, with_card: bool = True) -> Scene:
    """A card (index 1) of ``opacity`` (a Mix of a Transparent and a red Diffuse BSDF) 1 unit above a
    green backdrop (2), a blue ball (3) between them at one side; ``hidden``: the card is below
    the alpha threshold for the data passes; ``textured``: the opacity varies across the card by
    its colour attribute's alpha (0 to 1 along x); ``with_card`` False: the same scene without it."""
    scene = Scene()
    if textured:
        colors = np.zeros((2, 3, 4))
        colors[..., 3] = [[0, 1, 1], [0, 1, 0]]  # alpha 0 at x = -2, 1 at x = 2
        card = Mesh([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], [(0, 1, 2), (0, 2, 3)],
                    colors={"Col": colors}, default_color="Col")
        factor = m.ColorAttribute("Col", "Alpha")
    else:
        card, factor = Rectangle((-2, -2, 0), (4, 0, 0), (0, 4, 0)), m.Constant(opacity)
    if with_card:
        scene.add(card, name="card", index=1, material="card", data_faces="none" if hidden else "both")
    scene.add(Rectangle((-5, -5, -1), (10, 0, 0), (0, 10, 0)), name="back", index=2, material="back")
    scene.add(Sphere((1.2, 0, -0.6), 0.3), name="ball", index=3, material="ball")
    scene.lights.append(Light("sun", energy=3.0))  # shining down, along -Z
    scene.materials["card"] = m.Mix(factor, m.Transparent(), m.Diffuse(m.Constant(RED)))
    scene.materials["back"] = m.Diffuse(m.Constant(GREEN))
    scene.materials["ball"] = m.Mix(m.Constant(0.5), m.Transparent(m.Constant((0.5, 0.5, 0.5))),
                                    m.Diffuse(m.Constant(BLUE)))
    return scene


CAMERA = Camera.look_at(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), width=24, height=24)


def test_a_half_transparent_card_adds_its_share_and_the_backdrop_the_rest():
    scene = half_card(0.3)
    out = render(scene, CAMERA, passes=("diffcol", "index", "depth"))
    centre = out["diffcol"][12, 6]  # card over the backdrop, away from the ball
    assert np.allclose(centre, 0.3 * np.array(RED) + 0.7 * np.array(GREEN))
    # The ball behind the card, both its sides (each 0.5 blue, letting 0.5 · grey 0.5 through), then the backdrop
    ball = out["diffcol"][12, 18]
    assert np.allclose(ball, 0.3 * np.array(RED) + 0.7 * (0.5 * np.array(BLUE) + 0.25 * (
        0.5 * np.array(BLUE) + 0.25 * np.array(GREEN))))
    assert out["index"][12, 6] == 1 and out["index"][12, 18] == 1  # the card is above the threshold


def test_a_card_below_the_threshold_is_drawn_but_not_seen_by_the_data_passes():
    scene = half_card(0.3, hidden=True)
    out = render(scene, CAMERA, passes=("diffcol", "index", "depth", "normal", "combined"), mode="trace")
    assert np.allclose(out["diffcol"][12, 6], 0.3 * np.array(RED) + 0.7 * np.array(GREEN))
    assert out["index"][12, 6] == 2 and out["index"][12, 18] == 3
    assert out["depth"][12, 6] == pytest.approx(6.0)
    assert np.allclose(out["normal"][12, 6], (0, 0, 1))
    # Combined sees it: the same scene with the card gone is another picture
    without = render(half_card(0.3, with_card=False), CAMERA, passes=("combined",), mode="trace")["combined"]
    assert np.abs(out["combined"][12, 6, :3] - without[12, 6, :3]).max() > 0.01


def test_objects_hidden_from_the_data_passes_cast_no_shadow():
    from rtcore.rays import Rays

    scene = half_card(0.3, hidden=True)
    up = Rays(np.array([[0.0, 0.0, -0.5], [0.0, 0.0, 0.5]]), np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]))
    assert not scene.occluded(up, DEFAULT_OPTIONS).any() or scene.occluded(up, DEFAULT_OPTIONS).tolist() == [False, True]
    assert scene.occluded(up, DEFAULT_OPTIONS, per_object=True).tolist() == scene.occluded(up, DEFAULT_OPTIONS).tolist()
    assert not scene.occluded(up.subset(np.array([0])), DEFAULT_OPTIONS)[0]  # through the card: not blocked


def random_rays(count: int, seed: int = 7):
    from rtcore.rays import Rays

    rng = np.random.default_rng(seed)
    origins = np.column_stack([rng.uniform(-2.5, 2.5, (count, 2)), np.full(count, 4.0)])
    directions = np.column_stack([rng.uniform(-0.3, 0.3, (count, 2)), -np.ones(count)])
    return Rays(origins, directions / np.linalg.norm(directions, axis=1)[:, None])


@pytest.mark.parametrize("textured", [False, True], ids=["constant", "vertex alpha"])
def test_colour_passes_equal_their_twin_ray_for_ray(textured):
    scene = half_card(0.4, textured=textured)
    rays = random_rays(300)
    fast = see_through.colour_passes(scene, rays, scene.intersect(rays, DEFAULT_OPTIONS), DEFAULT_OPTIONS)
    slow = see_through.colour_passes_per_ray(scene, rays, DEFAULT_OPTIONS)
    for name in see_through.COLOURS:
        assert np.allclose(fast[name], slow[name], atol=1e-12), name
    assert (fast["diffuse"] > 0).any()


def test_colour_passes_stop_at_the_transparent_bounce_limit():
    scene = Scene()
    for k in range(12):  # twelve clear sheets of a faint red, one under another
        scene.add(Rectangle((-1, -1, -k * 0.1), (2, 0, 0), (0, 2, 0)), material="sheet")
    scene.materials["sheet"] = m.Mix(m.Constant(0.1), m.Transparent(), m.Diffuse(m.Constant(RED)))
    from rtcore.rays import Rays

    rays = Rays(np.array([[0.0, 0.0, 4.0], [0.5, -0.3, 4.0]]), np.array([[0.0, 0.0, -1.0]] * 2))
    fast = see_through.colour_passes(scene, rays, scene.intersect(rays, DEFAULT_OPTIONS), DEFAULT_OPTIONS)
    slow = see_through.colour_passes_per_ray(scene, rays, DEFAULT_OPTIONS)
    expected = sum(0.1 * 0.9 ** k for k in range(see_through.TRANSPARENT_BOUNCES)) * np.array(RED)
    assert np.allclose(fast["diffuse"], expected) and np.allclose(slow["diffuse"], expected)


def _sheets(count: int, limit: int, sheet) -> Scene:
    """``count`` sheets of material ``sheet`` 0.1 apart over a glowing backdrop (Emission 1), the world
    black, its Transparent bounces ``limit``."""
    from rtcore import World

    scene = Scene()
    scene.world = World(color=(0.0, 0.0, 0.0), transparent_bounces=limit)
    for k in range(count):
        scene.add(Rectangle((-1, -1, -k * 0.1), (2, 0, 0), (0, 2, 0)), material="sheet")
    scene.add(Rectangle((-3, -3, -2), (6, 0, 0), (0, 6, 0)), material="glow")
    scene.materials["sheet"] = sheet
    scene.materials["glow"] = m.Emission(m.Constant((1.0, 1.0, 1.0)), m.Constant(1.0))
    return scene


@pytest.mark.parametrize("limit", [0, 1, 3, 8])
def test_the_colour_passes_read_the_worlds_transparent_bounces(limit):
    from rtcore.rays import Rays

    scene = _sheets(12, limit, m.Mix(m.Constant(0.1), m.Transparent(), m.Diffuse(m.Constant(RED))))
    rays = Rays(np.array([[0.0, 0.0, 4.0], [0.5, -0.3, 4.0]]), np.array([[0.0, 0.0, -1.0]] * 2))
    fast = see_through.colour_passes(scene, rays, scene.intersect(rays, DEFAULT_OPTIONS), DEFAULT_OPTIONS)
    slow = see_through.colour_passes_per_ray(scene, rays, DEFAULT_OPTIONS)
    shaded = max(limit, 1)  # Cycles ends the ray at the surface after its last pass; a limit of 0 acts as 1
    expected = sum(0.1 * 0.9 ** k for k in range(shaded)) * np.array(RED)
    assert see_through.surfaces(scene.world) == shaded
    assert np.allclose(fast["diffuse"], expected) and np.allclose(slow["diffuse"], expected)


@pytest.mark.parametrize("limit", [1, 3])
def test_path_mode_ends_a_ray_at_the_surface_after_its_last_transparent_pass(limit):
    """Clear sheets over a glowing backdrop: Cycles passes ``limit`` of them and ends the path at the
    next surface, adding only its emission: the backdrop glows through ``limit`` sheets, not through
    one more (the next sheet, emitting nothing, ends the path)."""
    camera = Camera.look_at(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), width=4, height=4, fov_deg=10)
    for count, glow in ((limit, 1.0), (limit + 1, 0.0)):
        out = render(_sheets(count, limit, m.Transparent()), camera, ("combined",), mode="path", samples=2)
        assert np.allclose(out["combined"][..., :3], glow), (count, limit)


def test_path_mode_does_not_light_the_surface_after_the_last_pass():
    """Half-transparent diffuse sheets with a point light between the first and the second: only the
    second's top is lit. With a limit of 1 the path ends at the second sheet without light sampling
    (Cycles' TERMINATE_ON_NEXT_SURFACE): black; with 2 the second sheet is lit."""
    camera = Camera.look_at(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), width=4, height=4, fov_deg=10)
    sheet = m.Mix(m.Constant(0.5), m.Transparent(), m.Diffuse(m.Constant((0.8, 0.8, 0.8))))
    lamp = np.eye(4)
    lamp[:3, 3] = (0.0, 0.0, -0.05)
    means = {}
    for limit in (1, 2):
        scene = _sheets(3, limit, sheet)
        scene.materials["glow"] = m.Diffuse(m.Constant((0.0, 0.0, 0.0)))
        scene.lights.append(Light("point", energy=20.0, matrix=lamp))
        means[limit] = render(scene, camera, ("combined",), mode="path", samples=8, seed=1)["combined"][..., :3].mean()
    assert means[1] == 0.0 and means[2] > 0.01


def test_a_bad_transparent_bounce_limit_is_a_clear_error():
    from rtcore import World

    for bad in (-1, 2.5, "8", True):
        with pytest.raises(ValueError, match="transparent_bounces"):
            World(transparent_bounces=bad)


def test_data_hits_equal_their_twin_ray_for_ray():
    scene = half_card(0.3, hidden=True)
    scene.add(Rectangle((-0.5, -0.5, 0.5), (1, 0, 0), (0, 1, 0)), name="veil", index=4, material="card",
              data_faces="none")  # a second hidden sheet above the card
    rays = random_rays(400, seed=3)
    nearest = scene.intersect(rays, DEFAULT_OPTIONS)
    fast = see_through.data_hits(scene, rays, nearest, DEFAULT_OPTIONS)
    slow = see_through.data_hits_per_ray(scene, rays, DEFAULT_OPTIONS)
    skipping = scene.intersect(rays, DEFAULT_OPTIONS, skip=scene.data_hidden())  # one query without them
    assert np.array_equal(fast.obj, skipping.obj)
    assert np.array_equal(fast.obj, slow.obj)
    assert np.allclose(fast.t, slow.t, rtol=1e-12)
    assert (nearest.obj == 0).any() and (nearest.obj == 3).any() and not np.isin(fast.obj, (0, 3)).any()


def test_a_scene_file_keeps_which_objects_the_data_passes_see(tmp_path):
    from rtcore import scenefile

    scene = half_card(0.3, hidden=True)
    path = tmp_path / "card.json"
    scenefile.save(scene, path, CAMERA)
    loaded = scenefile.load(path)[0]
    assert [o.data_faces for o in loaded.objects] == ["none", "both", "both"]


def test_a_single_sided_card_is_seen_by_the_data_passes_from_its_front_only():
    scene = half_card(1.0)
    scene.objects[0].data_faces = "back"  # the card faces the camera (+z): its front is the side seen
    out = render(scene, CAMERA, passes=("index",))["index"]
    assert out[12, 6] == 2 and out[12, 18] == 3  # seen from its front: the data passes look past it
    scene.objects[0].data_faces = "front"
    assert render(scene, CAMERA, passes=("index",))["index"][12, 6] == 1
    rays = random_rays(200, seed=5)
    for faces in ("front", "back"):
        scene.objects[0].data_faces = faces
        fast = see_through.data_hits(scene, rays, scene.intersect(rays, DEFAULT_OPTIONS), DEFAULT_OPTIONS)
        slow = see_through.data_hits_per_ray(scene, rays, DEFAULT_OPTIONS)
        assert np.array_equal(fast.obj, slow.obj) and np.allclose(fast.t, slow.t, rtol=1e-12)


@pytest.mark.parametrize("workers", [1, 2])
def test_the_item_buffer_gives_way_to_the_data_passes_past_hidden_objects(workers):
    """Every path of render (one process, forked strips) gives the data passes past the faint card."""
    scene = half_card(0.3, hidden=True, textured=True)  # (the card a mesh, which the item buffer projects)
    camera = Camera.look_at(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), width=64, height=64)
    out = render(scene, camera, passes=("index", "depth"), workers=workers, camera_rays="item-buffer")
    assert not (out["index"] == 1).any() and (out["index"] == 2).sum() > 1000


def _shadow_scene(textured: bool = True) -> Scene:
    """:func:`half_card`'s card (its opacity 0.4, or varying across it) and half-transparent ball over
    the backdrop, and an opaque slab over part of it."""
    scene = half_card(0.4, textured=textured)
    scene.add(Rectangle((-2.5, 1.0, 0.5), (1.5, 0, 0), (0, 1.5, 0)), name="slab", index=5, material="back")
    return scene


def _transparency(scene):
    from rtcore.path import hit_closures, shadow_light_path

    return lambda hits, D: hit_closures(scene, hits, D, shadow_light_path(len(hits.t)))[2]


@pytest.mark.parametrize("textured", [False, True], ids=["constant", "vertex alpha"])
@pytest.mark.parametrize("limit", [1, 8])
def test_shadow_transmission_equals_its_twin_ray_for_ray(textured, limit):
    from rtcore.rays import Rays

    scene = _shadow_scene(textured)
    rng = np.random.default_rng(11)
    origins = np.column_stack([rng.uniform(-2.5, 2.5, (300, 2)), np.full(300, -0.99)])  # on the backdrop
    directions = normalize_rows(np.column_stack([rng.uniform(-0.4, 0.4, (300, 2)), np.ones(300)]))
    rays = Rays(origins, directions, np.full(300, 1e-6), np.full(300, 20.0))
    fast = see_through.shadow_transmission(scene, rays, DEFAULT_OPTIONS, _transparency(scene), limit)
    slow = see_through.shadow_transmission_per_ray(scene, rays, DEFAULT_OPTIONS, _transparency(scene), limit)
    assert np.allclose(fast, slow, atol=1e-12)
    # Some rays open, some whole shadows (the slab), some dimmed by the card (and the ball)
    assert (fast.max(axis=1) == 1).any() and (fast.max(axis=1) == 0).any()
    assert ((fast.max(axis=1) > 0) & (fast.max(axis=1) < 1)).any()
    if not textured:
        through_card = (fast > 0).all(axis=1) & (fast < 1).all(axis=1)
        assert np.isclose(fast[through_card], 0.6).all(axis=1).any()  # the card alone: 1 − 0.4


def normalize_rows(v):
    return v / np.linalg.norm(v, axis=1)[:, None]


def test_a_shadow_ray_meeting_more_transparent_surfaces_than_the_limit_is_blocked():
    from rtcore.rays import Rays

    scene = _sheets(4, 8, m.Mix(m.Constant(0.5), m.Transparent(), m.Diffuse(m.Constant(RED))))
    up = Rays(np.array([[0.0, 0.0, -1.5]]), np.array([[0.0, 0.0, 1.0]]), np.array([1e-6]), np.array([10.0]))
    for limit, expected in ((4, 0.5 ** 4), (3, 0.0), (8, 0.5 ** 4)):
        found = see_through.shadow_transmission(scene, up, DEFAULT_OPTIONS, _transparency(scene), limit)
        assert np.allclose(found, expected), limit


def test_path_mode_shadows_through_a_half_transparent_card_as_cycles_transparent_shadows():
    """A sun over a white floor and a card (a Mix of a black Diffuse and a Transparent BSDF by 0.4) over
    part of it: the floor in the card's shadow gets 0.4 of the sun (Cycles' transparent shadows), not
    none, and the camera sees it through the card dimmed by 0.4 again; a card whose material is fully
    Transparent on shadow rays (a Mix by Is Shadow Ray) lets all of the sun through."""
    from rtcore import World

    camera = Camera.look_at(eye=(0, 0, 8), target=(0, 0, 0), up=(0, 1, 0), width=32, height=32, fov_deg=40)
    card = m.Mix(m.Constant(0.4), m.Diffuse(m.Constant((0.0, 0.0, 0.0))), m.Transparent())
    for material, lit in ((card, 0.4), (m.Mix(m.LightPath("Is Shadow Ray"), card, m.Transparent()), 1.0)):
        scene = Scene()
        scene.world = World(color=(0.0, 0.0, 0.0))
        scene.add(Rectangle((-5, -5, 0), (10, 0, 0), (0, 10, 0)), name="floor", index=1, material="floor")
        scene.add(Rectangle((-5, -5, 1), (5, 0, 0), (0, 10, 0)), name="card", index=2, material="card",
                  data_faces="none")
        scene.materials["floor"] = m.Diffuse(m.Constant((0.8, 0.8, 0.8)))
        scene.materials["card"] = material
        scene.lights.append(Light("sun", energy=2.0))
        out = render(scene, camera, ("combined",), mode="path", samples=4, bounces=(0, 0, 0, 0))["combined"]
        # Left half under the card, right half in the open
        left, right = out[8:24, 2:12, :3].mean(), out[8:24, 20:30, :3].mean()
        assert right > 0.1
        assert left == pytest.approx(right * 0.4 * lit, rel=1e-6), (left, right)


def test_the_ao_pass_sees_through_transparent_surfaces():
    """Cycles' AO rays are shadow rays, and each surface along the camera ray adds its AO times its alpha
    (``surface_shader_alpha``): under a card that lets 0.4 through, the card's 0.6 (its sky open) plus the
    floor's 0.4 (the card before it) x 0.4 (the card over its sky). Cycles 4.5 at 256 samples: 0.76, and
    0.84 for a card letting 0.8 through (0.2 + 0.8 x 0.8)."""
    from rtcore import World

    camera = Camera.look_at(eye=(0, 0, 8), target=(0, 0, 0), up=(0, 1, 0), width=16, height=16, fov_deg=20)
    images = {}
    cards = {f"card {t}": m.Mix(m.Constant(t), m.Diffuse(m.Constant((0.0,) * 3)), m.Transparent()) for t in (0.4, 0.8)}
    for name, material in [("open", None)] + list(cards.items()):
        scene = Scene()
        scene.world = World(color=(0.0, 0.0, 0.0), ao_distance=100.0)
        scene.add(Rectangle((-5, -5, 0), (10, 0, 0), (0, 10, 0)), name="floor", index=1, material="floor")
        scene.materials["floor"] = m.Diffuse(m.Constant((0.8, 0.8, 0.8)))
        if material is not None:
            scene.add(Rectangle((-100, -100, 0.5), (200, 0, 0), (0, 200, 0)), name="card", index=2, material="card",
                      data_faces="none")
            scene.materials["card"] = material
        images[name] = render(scene, camera, ("ao", "index"), mode="path", samples=16, seed=2)
    assert (images["card 0.4"]["index"] == 1).all()
    assert np.allclose(images["open"]["ao"][..., :3], 1.0)
    assert np.allclose(images["card 0.4"]["ao"][..., :3], 0.76)
    assert np.allclose(images["card 0.8"]["ao"][..., :3], 0.84)
