"""Forward tracing (lecture §1, issue 15 must show 2): photons from the lights, connected to the camera.

On a diffuse scene lit by two point lights the forward image converges to the
backward (trace mode) one: every object's mean within 3% at 4M photons (the
measured need is about 1M; 500k misses on one object), also with an area light
and a soft point light. Trace mode is rendered
with 16 stratified samples per pixel, so that both images average the pixel's
footprint (a single centre sample differs from the footprint's mean at a
box's edges, where one pixel sees two faces). No photon ever passes through the
pinhole on its own.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtcore.camera import Camera
from rtcore import workers
from rtcore.forward import ForwardReport, emit, forward_image, through_pinhole
from rtcore.render import cast_tile, render
from rtcore.rays import TraceOptions
from rtcore.scene import Light, Material, Scene
from rtcore.shapes.box import Box
from rtcore.shapes.mesh import Mesh
from rtcore.shapes.plane import Plane
from rtcore.shapes.quadric import Quadric
from rtcore.shapes.sphere import Sphere

PHOTONS = 4_000_000


def diffuse_scene():
    """A floor, a sphere, a box, a flat icosphere and an ellipsoid, all diffuse; two point lights."""
    scene = Scene()
    scene.materials.update(red=Material(base_color=(0.8, 0.3, 0.2)), blue=Material(base_color=(0.2, 0.6, 0.8)),
                           white=Material(base_color=(0.8, 0.8, 0.8)))
    scene.add(Plane((0, 0, 1), 0), name="floor", index=1, material="white")
    scene.add(Sphere((-1.2, 0, 1), 1), name="ball", index=2, material="red")
    scene.add(Box((0.6, -0.4, 0), (2.2, 1.0, 1.6)), name="box", index=3, material="blue")
    scene.add(Mesh.icosphere(3, 0.8, (-0.2, -1.9, 0.8)), name="ico", index=4, material="white")
    scene.add(Quadric.ellipsoid((1.9, -1.9, 0.7), (0.6, 0.6, 0.7)), name="egg", index=5, material="red")
    for k, (position, energy) in enumerate((((1.8, -3.4, 3.0), 300.0), ((-2.4, -2.4, 2.6), 200.0))):
        M = np.eye(4)
        M[:3, 3] = position
        scene.lights.append(Light("point", name=f"lamp{k}", energy=energy, matrix=M))
    camera = Camera.look_at((0.2, -5.2, 2.6), (0.2, -0.6, 0.7), fov_deg=60, width=64, height=48)
    return scene, camera


def interior(mask):
    """Pixels of ``mask`` whose four neighbours are in it too."""
    inner = mask.copy()
    inner[1:] &= mask[:-1]
    inner[:-1] &= mask[1:]
    inner[:, 1:] &= mask[:, :-1]
    inner[:, :-1] &= mask[:, 1:]
    return inner


def test_forward_converges_to_trace_on_a_diffuse_scene():
    scene, camera = diffuse_scene()
    backward = render(scene, camera, ("combined", "object"), mode="trace", samples=16)
    report = {}
    forward = render(scene, camera, ("combined", "object"), mode="forward", photons=PHOTONS, report=report)
    assert np.array_equal(forward["object"], backward["object"])
    for k, obj in enumerate(scene.objects):
        inner = interior(backward["object"] == k)
        assert inner.sum() > 100, obj.name
        mean_b = backward["combined"][inner, :3].mean()
        mean_f = forward["combined"][inner, :3].mean()
        assert abs(mean_f - mean_b) <= 0.03 * mean_b, (obj.name, mean_f, mean_b)
    # Where the photons went: none through the pinhole, most wasted
    assert report["photons"] == PHOTONS
    assert report["through_pinhole"] == 0
    assert report["connected"] > 0 and report["offscreen"] > report["connected"]
    assert report["escaped"] + report["diffuse_hits"] == PHOTONS  # diffuse scene: one hit or none per photon
    assert report["diffuse_hits"] == report["connected"] + report["offscreen"] + report["hidden"]
    # The background is the world's; alpha is the primary hit
    miss = backward["combined"][..., 3] == 0  # every sample of the pixel sees the world
    assert miss.sum() > 20
    assert np.array_equal(forward["combined"][..., 3], (forward["object"] >= 0).astype(np.float32))
    assert np.array_equal(forward["combined"][miss, :3], backward["combined"][miss, :3])


def test_forward_follows_trace_mode_s_soft_and_area_lights():
    """Photons emitted as rtcore.lights samples them: a square area light and a point light of
    radius 0.4 (Cycles' soft falloff) give every object's mean within 3% too (measured: < 1%)."""
    scene, camera = diffuse_scene()
    M = np.eye(4)
    M[:3, 3] = (0.5, -1.5, 3.2)
    scene.lights = [Light("area", name="panel", energy=400.0, size=1.5, matrix=M),
                    Light("point", name="soft", energy=250.0, size=0.4, matrix=scene.lights[1].matrix)]
    backward = render(scene, camera, ("combined", "object"), mode="trace", samples=16)
    forward = render(scene, camera, ("combined",), mode="forward", photons=PHOTONS)
    for k, obj in enumerate(scene.objects):
        inner = interior(backward["object"] == k)
        mean_b = backward["combined"][inner, :3].mean()
        mean_f = forward["combined"][inner, :3].mean()
        assert abs(mean_f - mean_b) <= 0.03 * mean_b, (obj.name, mean_f, mean_b)


@pytest.mark.parametrize("start_method", ["fork", "spawn"] if workers.available() else ["spawn"])
def test_forward_images_depend_on_the_seed_only(start_method):
    """The same image on one process and on two, forked or spawned (F12 spawns)."""
    scene, camera = diffuse_scene()
    a = render(scene, camera, ("combined",), mode="forward", photons=50_000, seed=3)["combined"]
    report = {}
    b = render(scene, camera, ("combined",), mode="forward", photons=50_000, seed=3, workers=2, tile_size=16,
               start_method=start_method, report=report)
    c = render(scene, camera, ("combined",), mode="forward", photons=50_000, seed=4)["combined"]
    assert np.array_equal(a, b["combined"])
    assert not np.array_equal(a, c)
    assert report["photons"] == 50_000


@pytest.mark.parametrize("start_method", ["fork", "spawn"] if workers.available() else ["spawn"])
def test_photons_go_to_every_worker(start_method, monkeypatch):
    """Photon chunks run on the pool the tiles use (under spawn they ran in one process)."""
    scene, camera = diffuse_scene()
    used = []
    for name in ("forked_map", "spawned_map"):
        real = getattr(workers, name)
        monkeypatch.setattr(workers, name, lambda *a, real=real, name=name: used.append(name) or real(*a))
    forward_image(scene, camera, TraceOptions(), 50_000, workers=2, start_method=start_method)
    assert used == [{"fork": "forked_map", "spawn": "spawned_map"}[start_method]]


def test_a_ray_through_the_pinhole_is_counted():
    """through_pinhole is a real test: rays aimed exactly at Loc count, rays beside it or away do not."""
    camera = Camera.look_at((1.0, 2.0, 3.0), (0, 0, 0), width=8, height=6)
    O = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, 4.0, 6.0], [0.0, 0.0, 0.0]])
    D = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0 + 1e-9], [1.0, 2.0, 3.0], [-1.0, -2.0, -3.0]]) / np.sqrt(14)
    D[0] = camera.Loc / np.sqrt(14)  # exactly along O -> Loc
    assert through_pinhole(camera, O, D) == 1


def test_spot_and_area_lights_send_their_profile():
    rng = np.random.default_rng(0)
    spot = Light("spot", energy=100.0, spot_size=np.pi / 3, spot_blend=0.0)  # shines along -z
    _, D, flux = emit(spot, 100_000, rng)
    lit = flux[:, 0] > 0
    assert np.all(D[lit, 2] < -np.cos(np.pi / 6) + 1e-12)
    assert abs(lit.mean() - (1 - np.cos(np.pi / 6)) / 2) < 0.01
    # An area light: from its square, in front of it (−Z), all of its power
    area = Light("area", energy=100.0, size=2.0)
    O, D, flux = emit(area, 100_000, rng)
    assert np.all(D[:, 2] < 0) and np.all(np.abs(O[:, :2]) <= 1.0) and np.all(O[:, 2] == 0)
    assert np.isclose(flux[:, 0].sum(), 100.0)
    # cosine-distributed: the mean of cos θ is 2/3
    assert abs(-D[:, 2].mean() - 2 / 3) < 0.01
    # A point light of radius 0.5: from its sphere, outwards
    ball = Light("point", energy=100.0, size=0.5)
    O, D, flux = emit(ball, 10_000, rng)
    assert np.allclose(np.sqrt((O**2).sum(axis=1)), 0.5) and np.all((O * D).sum(axis=1) > 0)


def test_forward_mode_needs_the_whole_image():
    scene, camera = diffuse_scene()
    with pytest.raises(ValueError, match="not tile by tile"):
        cast_tile(scene, camera, TraceOptions(), (0, 0, 4, 4), ("combined",), mode="forward")
    with pytest.raises(ValueError, match="photons"):
        render(scene, camera, ("combined",), mode="forward", photons=0)
    scene.lights.append(Light("sun", name="sunny"))
    report = {}
    render(scene, camera, ("combined",), mode="forward", photons=1000, report=report)
    assert report["skipped_lights"] == ["sunny"]
    assert "not traced: sunny" in ForwardReport(**report).summary()


def test_render_command_line_forward(tmp_path):
    import contextlib
    import io

    from rtcore import scenefile
    from rtcore.cli import main

    scene, camera = diffuse_scene()
    path = scenefile.save(scene, tmp_path / "scene.json", camera=camera)
    out = tmp_path / "forward.png"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        status = main(["render", str(path), "-o", str(out), "--mode", "forward", "--photons", "20000"])
    assert status == 0
    assert out.exists()
    report = json.loads((tmp_path / "forward.png.photons.json").read_text())
    assert report["photons"] == 20000 and report["through_pinhole"] == 0
    assert "0 through the pinhole" in stdout.getvalue()
