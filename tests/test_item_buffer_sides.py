"""The item buffer with objects whose data passes see one side or none (``SceneObject.data_faces``:
single-sided glTF materials, faint cut-outs): its camera-ray hits are the nearest on any object, the
traversal's bit for bit, and the data passes look past the faces they see through from there
(:func:`rtcore.see_through.data_hits`, only those rays traced on), so every pass equals the
traversal's at every pixel, in one process and in forked strips."""

from __future__ import annotations

import numpy as np
import pytest

from rtcore import Camera, Instance, Mesh, Rectangle, Scene, Sphere, itembuffer, render
from rtcore import materials as m
from rtcore.shapes import instances

PASSES_PER_RAY = ("depth", "index", "normal", "position", "object")


def sided_scene(faces: str) -> Scene:
    """Meshes the camera sees from both sides: closed spheres, open cards facing towards and away,
    an instance array of cards, a ball, a floor; ``faces`` the data faces of all but the floor
    and the ball (``"mixed"``: front, back and none in turn)."""
    rng = np.random.default_rng(4)
    scene = Scene()
    scene.add(Rectangle((-6, -6, -1), (12, 0, 0), (0, 12, 0)), name="floor", index=1, material="grey")
    scene.add(Sphere((2.2, 1.5, 0.2), 0.6), name="ball", index=2, material="grey")
    kinds = ("front", "back", "none") if faces == "mixed" else (faces,)
    card = Mesh([(-0.8, -0.8, 0), (0.8, -0.8, 0), (0.8, 0.8, 0), (-0.8, 0.8, 0)], [(0, 1, 2), (0, 2, 3)])
    for k in range(9):
        # Cards turned towards and away from the eye, spheres (closed: their inside seen through holes of none)
        M = np.eye(4)
        angle = rng.uniform(0, 2 * np.pi)
        M[:3, :3] = [[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]]
        M[:3, 3] = (k % 3 - 1) * 2.2, (k // 3 - 1) * 2.0, rng.uniform(-0.3, 0.6)
        shape = Instance(card, M) if k % 2 else Instance(Mesh.icosphere(1, radius=0.7), M)
        scene.add(shape, name=f"part{k}", index=3 + k, material="grey", data_faces=kinds[k % len(kinds)])
    rows = np.array([np.eye(4)] * 12)
    rows[:, :3, :3] = np.diag([0.4, 0.4, 0.4]) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # upright cards
    rows[:, 0, 3], rows[:, 1, 3], rows[:, 2, 3] = np.linspace(-4, 4, 12), -2.8, np.linspace(-0.5, 0.5, 12)
    rows[::2, :3, :3] = rows[::2, :3, :3] @ np.diag([1.0, -1.0, -1.0])  # every other card turned away
    scene.add(instances.InstanceArray(card, rows), name="cards", index=20, material="grey",
              data_faces=kinds[-1])
    scene.materials["grey"] = m.Diffuse(m.Constant((0.6, 0.6, 0.6)))
    return scene


CAMERA = Camera.look_at((0.5, -9, 5), (0, 0, 0), width=80, height=60)


def counting(monkeypatch):
    """Count the item buffer's frames (``calls[0]``) of this process."""
    calls = [0]
    real = itembuffer.strips.frame_hits

    def counted(*args, **kwargs):
        calls[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(itembuffer.strips, "frame_hits", counted)
    return calls


@pytest.mark.parametrize("faces", ["front", "back", "none", "mixed"])
def test_every_pass_equals_the_traversals_with_one_sided_objects(monkeypatch, faces):
    """The data passes (the frame's images) and the colour passes (tiles from the frame) of the
    item buffer equal the traversal's, bit for bit, and the item buffer did cast the camera rays."""
    scene = sided_scene(faces)
    calls = counting(monkeypatch)
    for passes in (PASSES_PER_RAY, ("index", "diffcol", "combined")):
        got = render(scene, CAMERA, passes, workers=1, camera_rays="item-buffer")
        want = render(scene, CAMERA, passes, workers=1, camera_rays="traverse")
        for name in passes:
            np.testing.assert_array_equal(got[name], want[name], err_msg=f"{faces}: {name}")
    assert calls[0] == 2
    index = want["index"]
    if faces != "front":  # some faces seen through: what is behind them shows in the index
        plain = sided_scene(faces)
        for obj in plain.objects:
            obj.data_faces = "both"
        assert (render(plain, CAMERA, ("index",), workers=1)["index"] != index).sum() > 50


@pytest.mark.parametrize("faces", ["mixed", "none"])
def test_forked_strips_equal_the_traversal_with_one_sided_objects(faces):
    """In strips on two forked workers (each its strip's frame and data hits) as in one process."""
    scene = sided_scene(faces)
    camera = Camera.look_at((0.5, -9, 5), (0, 0, 0), width=160, height=120)
    for passes in (PASSES_PER_RAY, ("index", "diffcol")):  # (the frame's images; tiles cast from the frame)
        got = render(scene, camera, passes, workers=2, camera_rays="item-buffer", tile_size=32)
        want = render(scene, camera, passes, workers=1, camera_rays="traverse")
        for name in passes:
            np.testing.assert_array_equal(got[name], want[name], err_msg=name)


def test_lean_records_wait_for_the_sides():
    """A frame of data passes keeps full records (each hit's side) where some faces are seen through."""
    from rtcore.render import lean_records

    assert lean_records(("index", "depth"), sided_scene("both"))
    assert not lean_records(("index", "depth"), sided_scene("front"))
