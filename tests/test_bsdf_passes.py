"""DiffCol and GlossCol through render(): every material graph becomes its rtcore.bsdf closures at
the hits' view cosines (issue 20). Against Cycles: tests/blender/test_principled_cycles.py."""

import numpy as np

from rtcore import Camera, Scene, bsdf, materials as m, render
from rtcore.shapes.sphere import Sphere

CENTRE, RADIUS = np.array([0.0, 0.0, 0.0]), 1.0


def sphere_scene(graph):
    scene = Scene()
    scene.add(Sphere(tuple(CENTRE), RADIUS), name="ball", index=1, material="mat")
    scene.materials["mat"] = graph
    camera = Camera.look_at(eye=(0.0, -5.0, 0.0), target=(0.0, 0.0, 0.0), up=(0, 0, 1), fov_deg=30, width=40,
                            height=40)
    return scene, camera


def view_cosines(out, camera):
    """(M,) the cosine between the sphere's normal and the direction to the camera at each hit pixel."""
    hit = out["index"] == 1
    P = out["position"][hit]
    N = (P - CENTRE) / RADIUS
    V = np.asarray(camera.Loc) - P
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    return hit, np.sum(N * V, axis=1)


def test_default_principled_diffcol_and_glosscol_are_the_layered_closures():
    scene, camera = sphere_scene(m.Material(base_color=(0.7, 0.4, 0.2), roughness=0.35))
    out = render(scene, camera, passes=("diffcol", "glosscol", "position", "index"))
    hit, mu = view_cosines(out, camera)
    assert hit.sum() > 300
    want = bsdf.principled(bsdf.PrincipledInputs(len(mu), base_color=(0.7, 0.4, 0.2), roughness=0.35), mu)
    np.testing.assert_allclose(out["diffcol"][hit], want.diffuse_color, atol=1e-6)
    np.testing.assert_allclose(out["glosscol"][hit], want.glossy_color, atol=1e-6)
    # The dielectric layer darkens the diffuse (most at grazing angles) and shows in GlossCol
    ratio = out["diffcol"][hit][:, 0] / 0.7
    assert ratio.max() < 0.98 and ratio.min() < 0.8
    assert (out["glosscol"][hit] > 0.02).all()


def test_a_mix_of_diffuse_and_glossy_splits_the_two_passes():
    red, grey = (0.8, 0.1, 0.1), (0.5, 0.5, 0.5)
    graph = m.Mix(m.Constant(0.25), m.Diffuse(m.Constant(red)), m.Glossy(m.Constant(grey), m.Constant(0.0)))
    scene, camera = sphere_scene(graph)
    out = render(scene, camera, passes=("diffcol", "glosscol", "position", "index"))
    hit = out["index"] == 1
    np.testing.assert_allclose(out["diffcol"][hit], np.tile(0.75 * np.array(red), (hit.sum(), 1)), atol=1e-12)
    # A sharp Glossy BSDF loses no energy (E = 1): its GlossCol is its colour
    np.testing.assert_allclose(out["glosscol"][hit], np.tile(0.25 * np.array(grey), (hit.sum(), 1)), atol=1e-6)
    assert (out["diffcol"][~hit] == 0).all() and (out["glosscol"][~hit] == 0).all()
