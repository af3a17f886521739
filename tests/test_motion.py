"""Tests of the Vector pass in the core: object, deformation and camera motion, against hand-computed pixels."""

import numpy as np

import rtcore
from rtcore.motion import Motion
from rtcore.scene import Scene


def _camera(x=0.0):
    return rtcore.Camera(Loc=(x, 0, 10), Dir=(0, 0, -1), Right=(1, 0, 0), Up=(0, 1, 0), ProjDist=1.0,
                         Wp=8.0, Hp=6.0, width=64, height=48, orthographic=True)


def _shift(dx, dy):
    m = np.eye(4)
    m[:2, 3] = dx, dy
    return m


def _scene():
    scene = Scene()
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    scene.add(rtcore.Mesh(v, [[0, 1, 2], [0, 2, 3]]), name="quad", index=1)
    return scene


def test_rigid_motion_gives_blenders_vector():
    # +0.5 then +1.0 world units right, +1 then +2 up: 8 px per unit (Cycles gave -4, -8, -8, -16)
    scene = _scene()
    scene.objects[0].motion = Motion([_shift(-0.5, -1.0), _shift(1.0, 2.0)])
    vec = rtcore.render(scene, _camera(), passes=("vector", "index"))
    inside = vec["index"] == 1
    assert inside.sum() > 100
    np.testing.assert_allclose(vec["vector"][inside], np.broadcast_to([-4, -8, -8, -16], (inside.sum(), 4)), atol=1e-9)
    assert not vec["vector"][~inside].any()


def test_still_scene_has_zero_vector_and_camera_motion_moves_everything():
    scene = _scene()
    assert not rtcore.render(scene, _camera(), passes=("vector",))["vector"].any()
    scene.cameras = (_camera(-0.5), _camera(0.5))  # the camera pans right: the quad moves left
    vec = rtcore.render(scene, _camera(), passes=("vector", "index"))
    inside = vec["index"] == 1
    np.testing.assert_allclose(vec["vector"][inside], np.broadcast_to([4, 0, 4, 0], (inside.sum(), 4)), atol=1e-9)


def test_deformation_uses_the_triangle_corners_at_each_frame():
    scene = _scene()
    mesh = scene.objects[0].shape
    corners = mesh.vertices[mesh.faces]
    scaled = np.stack((corners * 0.5, corners * 2.0))  # shrinks from half size, grows to double
    scene.objects[0].motion = Motion(np.stack((np.eye(4), np.eye(4))), corners=scaled)
    cam = _camera()
    vec = rtcore.render(scene, cam, passes=("vector", "position", "index"))
    inside = vec["index"] == 1
    p = vec["position"][inside]
    px = p[:, :2] * 8.0  # pixels from the centre, y up
    expected = np.concatenate((px * 0.5 - px, px - px * 2.0), axis=1)
    np.testing.assert_allclose(vec["vector"][inside], expected, atol=1e-6)


def test_workers_render_the_same_vector():
    # The motion and the neighbouring cameras travel with the scene to spawned workers
    scene = _scene()
    scene.objects[0].motion = Motion([_shift(-0.5, -1.0), _shift(1.0, 2.0)])
    scene.cameras = (_camera(-0.25), _camera(0.5))
    one = rtcore.render(scene, _camera(), passes=("vector",), tile_size=16)["vector"]
    two = rtcore.render(scene, _camera(), passes=("vector",), tile_size=16, workers=2)["vector"]
    assert np.abs(one).max() > 1.0
    np.testing.assert_array_equal(one, two)


def test_a_panoramic_camera_refuses_the_vector_pass():
    import pytest

    camera = rtcore.PanoramicCamera.blender(np.eye(4), res_x=32, res_y=16)
    with pytest.raises(ValueError, match="vector"):
        rtcore.render(_scene(), camera, passes=("vector",))
