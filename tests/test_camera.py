"""Camera rays against the lecture's formulas (§3) and Cycles' measured mapping."""

import itertools
import math

import numpy as np
import pytest

from rtcore import CYCLES_SAMPLE_OFFSET, Camera
from rtcore.tolerances import Threshold


def _normalize(v):
    n = math.sqrt(sum(c * c for c in v))
    return [c / n for c in v]


def lecture_ray(cam, xs, ys):
    """§3 literally, one pixel at a time in plain Python floats."""
    Wscr, Hscr = cam.width, cam.height
    A = [d * cam.ProjDist for d in cam.Dir]
    b = (xs + 0.5 - Wscr / 2) * cam.Wp / Wscr
    c = (-(ys + 0.5) + Hscr / 2) * cam.Hp / Hscr
    X = [A[k] + cam.Right[k] * b + cam.Up[k] * c for k in range(3)]
    return [cam.Loc[k] + X[k] for k in range(3)], _normalize(X)


def cycles_ray(M, res_x, res_y, i, r, *, type, lens, sw, sh, fit, ortho_scale, sx, sy, pax, pay, offset):
    """docs/cycles-facts.md's mapping, literally, for pixel column i and row r (from the top)."""
    jb = res_y - 1 - r
    W, H = res_x * pax, res_y * pay
    if fit == "AUTO":
        horizontal, size = W >= H, sw
    elif fit == "HORIZONTAL":
        horizontal, size = True, sw
    else:
        horizontal, size = False, sh
    F = size / lens if type == "PERSP" else ortho_scale
    if horizontal:
        hw = F / 2
        hh = hw * H / W
    else:
        hh = F / 2
        hw = hh * W / H
    ox, oy = sx * F, sy * F
    # offset is (right, up) from the pixel's lower-left corner in Cycles' terms
    u = (2 * (i + offset[0]) / res_x - 1) * hw + ox
    v = (2 * (jb + offset[1]) / res_y - 1) * hh + oy
    R = [_normalize([M[k][c] for k in range(3)]) for c in range(3)]
    loc = [M[k][3] for k in range(3)]
    if type == "PERSP":
        d_cam = _normalize([u, v, -1.0])
        d = [sum(R[c][k] * d_cam[c] for c in range(3)) for k in range(3)]
        return loc, d
    o = [loc[k] + R[0][k] * u + R[1][k] * v for k in range(3)]
    return o, [-R[2][k] for k in range(3)]


def random_pixels(rng, w, h, n=40):
    xs = np.concatenate(([0, w - 1, 0, w - 1], rng.integers(0, w, n)))
    ys = np.concatenate(([0, 0, h - 1, h - 1], rng.integers(0, h, n)))
    return xs, ys


def test_look_at_follows_section_3():
    rng = np.random.default_rng(3)
    for _ in range(20):
        eye = rng.normal(size=3) * 5
        target = eye + rng.normal(size=3)
        w, h = int(rng.integers(1, 400)), int(rng.integers(1, 400))
        cam = Camera.look_at(eye, target, up=(0, 0, 1), fov_deg=rng.uniform(10, 120), width=w, height=h)
        # The frame of §3
        np.testing.assert_allclose(np.linalg.norm([cam.Dir, cam.Right, cam.Up], axis=1), 1, rtol=1e-14)
        assert abs(cam.Dir @ cam.Right) < 1e-14 and abs(cam.Dir @ cam.Up) < 1e-14
        assert cam.Hp == pytest.approx(cam.Wp * h / w, rel=1e-15)
        xs, ys = random_pixels(rng, w, h)
        rays = cam.rays(xs, ys)
        for k, (x, y) in enumerate(zip(xs, ys)):
            O, D = lecture_ray(cam, int(x), int(y))
            np.testing.assert_allclose(rays.origins[k], O, rtol=0, atol=1e-12 * (1 + np.abs(eye).max()))
            np.testing.assert_allclose(rays.directions[k], D, rtol=0, atol=1e-12)
        # Origins on the projection plane: a near clip at ProjDist, roots > Threshold
        np.testing.assert_allclose((rays.origins - cam.Loc) @ cam.Dir, cam.ProjDist, rtol=1e-9)
        assert (rays.tmin == Threshold).all()


def test_look_at_row_zero_is_the_top_and_centre_is_forward():
    cam = Camera.look_at((0, -5, 0), (0, 0, 0), up=(0, 0, 1), fov_deg=60, width=3, height=3)
    rays = cam.rays()
    d = rays.directions.reshape(3, 3, 3)
    assert d[0, 1, 2] > 0 > d[2, 1, 2]  # top row looks up
    assert d[1, 0, 0] < 0 < d[1, 2, 0]  # left column looks left (-x when looking along +y)
    np.testing.assert_allclose(d[1, 1], (0, 1, 0), atol=1e-15)


def _random_matrix(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    M = np.eye(4)
    M[:3, :3] = q * rng.uniform(0.5, 2.0, size=3)  # scale must be ignored
    M[:3, 3] = rng.normal(size=3) * 4
    return M


CONFIGS = list(
    itertools.product(
        ("PERSP", "ORTHO"),
        ("AUTO", "HORIZONTAL", "VERTICAL"),
        ((64, 48), (48, 64), (50, 50)),
        ((1.0, 1.0), (2.0, 1.0), (1.0, 1.5)),
        ((0.0, 0.0), (0.13, -0.27)),
    )
)


@pytest.mark.parametrize("type,fit,res,aspect,shift", CONFIGS)
def test_blender_mapping_matches_cycles(type, fit, res, aspect, shift):
    rng = np.random.default_rng(hash((type, fit, res, aspect, shift)) % 2**32)
    M = _random_matrix(rng)
    params = dict(lens=rng.uniform(15, 120), sw=rng.uniform(20, 40), sh=rng.uniform(15, 30),
                  ortho_scale=rng.uniform(1, 10))
    res_x, res_y = res
    for offset_name, offset in (("centre", (0.5, 0.5)), ("cycles", CYCLES_SAMPLE_OFFSET)):
        cam = Camera.blender(
            M, res_x=res_x, res_y=res_y, type=type, lens=params["lens"], sensor_width=params["sw"],
            sensor_height=params["sh"], sensor_fit=fit, ortho_scale=params["ortho_scale"],
            shift_x=shift[0], shift_y=shift[1], pixel_aspect_x=aspect[0], pixel_aspect_y=aspect[1],
            clip_start=0.25, clip_end=80.0, sample_offset=offset,
        )
        # Our offset is from the top-left corner (y down); Cycles' from the bottom-left (y up)
        cycles_offset = (offset[0], 1.0 - offset[1])
        xs, ys = random_pixels(rng, res_x, res_y)
        rays = cam.rays(xs, ys)
        for k, (i, r) in enumerate(zip(xs, ys)):
            o, d = cycles_ray(M, res_x, res_y, int(i), int(r), type=type, fit=fit, sx=shift[0], sy=shift[1],
                              pax=aspect[0], pay=aspect[1], offset=cycles_offset, **params)
            np.testing.assert_allclose(rays.directions[k], d, rtol=0, atol=1e-12, err_msg=offset_name)
            np.testing.assert_allclose(rays.origins[k], o, rtol=0, atol=1e-12 * 8, err_msg=offset_name)
        # Clipping along the view axis, as Cycles
        forward = -M[:3, 2] / np.linalg.norm(M[:3, 2])
        cos_view = rays.directions @ forward
        np.testing.assert_allclose(rays.tmin * cos_view, 0.25, rtol=1e-12)
        np.testing.assert_allclose(rays.tmax * cos_view, 80.0, rtol=1e-12)


def test_planar_depth_is_along_the_view_axis():
    rng = np.random.default_rng(5)
    M = _random_matrix(rng)
    for type in ("PERSP", "ORTHO"):
        cam = Camera.blender(M, res_x=40, res_y=30, type=type)
        rays = cam.rays()
        t = rng.uniform(1, 10, len(rays))
        P = rays.point(t)
        expected = (P - M[:3, 3]) @ cam.Dir
        np.testing.assert_allclose(cam.planar_depth(rays, t), expected, rtol=1e-12)
        assert np.isinf(cam.planar_depth(rays, np.full(len(rays), np.inf))).all()


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(fov_deg=40, width=0, height=10), "width"),
        (dict(fov_deg=40, width=10, height=2.5), "height"),
        (dict(fov_deg=0, width=10, height=10), "Wp"),
    ],
)
def test_bad_camera_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Camera.look_at((0, 0, 0), (0, 1, 0), **kwargs)


def test_bad_blender_camera_names_the_field():
    with pytest.raises(ValueError, match="sensor_fit"):
        Camera.blender(np.eye(4), res_x=4, res_y=4, sensor_fit="DIAGONAL")
    with pytest.raises(ValueError, match="matrix_world"):
        Camera.blender(np.full((4, 4), np.nan), res_x=4, res_y=4)


# -- panoramic cameras (Cycles' projections; measured against Cycles in tests/blender/test_panoramic.py)

from rtcore import PanoramicCamera  # noqa: E402
from rtcore.camera import PANORAMA_TYPES  # noqa: E402


@pytest.mark.parametrize("kind", PANORAMA_TYPES)
def test_panoramic_centre_looks_along_dir_and_rays_are_unit_or_zero(kind):
    M = _random_matrix(np.random.default_rng(11))
    cam = PanoramicCamera.blender(M, res_x=41, res_y=31, panorama_type=kind, sample_offset=(0.5, 0.5),
                                  fisheye_fov=np.pi, polynomial=(0.0, -0.05, 0.0, 0.0, 0.0))
    rays = cam.rays()
    length = np.linalg.norm(rays.directions, axis=1)
    assert np.all((np.abs(length - 1) < 1e-12) | (length == 0))
    centre = cam.rays(np.array([20]), np.array([15])).directions[0]
    np.testing.assert_allclose(centre, cam.Dir, atol=1e-12)
    np.testing.assert_allclose(rays.origins, np.broadcast_to(M[:3, 3], rays.origins.shape))
    # Clipped along the ray: t is the distance
    assert (rays.tmin == cam.clip_start).all() and (rays.tmax == cam.clip_end).all()


def test_fisheye_has_no_ray_outside_its_circle_and_the_top_looks_up():
    cam = PanoramicCamera(Loc=(0, 0, 0), Dir=(0, 1, 0), Right=(1, 0, 0), Up=(0, 0, 1), width=40, height=20,
                          panorama_type="FISHEYE_EQUIDISTANT", fisheye_fov=np.pi)
    rays = cam.rays()
    u, v = cam.image_coordinates(*cam.pixel_grid())
    inside = (2 * u - 1) ** 2 + (2 * v - 1) ** 2 <= 1
    np.testing.assert_array_equal(rays.valid, inside)
    # The circle's top edge looks 90° up, its right edge 90° right (equidistant, 180° field of view)
    top = cam.rays(np.array([19.5]), np.array([-0.5]))
    np.testing.assert_allclose(top.directions[0], (0, 0, 1), atol=1e-12)
    wide = PanoramicCamera(Loc=(0, 0, 0), Dir=(0, 1, 0), Right=(1, 0, 0), Up=(0, 0, 1), width=20, height=20,
                           panorama_type="FISHEYE_EQUIDISTANT", fisheye_fov=np.pi)
    np.testing.assert_allclose(wide.rays(np.array([19.5]), np.array([9.5])).directions[0], (1, 0, 0), atol=1e-12)


def test_equirectangular_ranges_and_depth_is_the_distance():
    cam = PanoramicCamera(Loc=(1, 2, 3), Dir=(0, 1, 0), Right=(1, 0, 0), Up=(0, 0, 1), width=8, height=4,
                          latitude_min=-0.5, latitude_max=1.0, longitude_min=-2.0, longitude_max=1.0,
                          sample_offset=(0.0, 0.0))
    # Pixel (0, 0)'s corner: the left (longitude_min) and top (latitude_max) of the ranges
    d = cam.rays(np.array([0]), np.array([0])).directions[0]
    lon, lat = -2.0, 1.0  # a negative longitude looks left of Dir (Right is +x)
    want = np.array((np.cos(lat) * np.sin(lon), np.cos(lat) * np.cos(lon), np.sin(lat)))
    np.testing.assert_allclose(d, want, atol=1e-12)
    rays = cam.rays(np.array([3]), np.array([1]))
    t = np.array([2.5])
    np.testing.assert_allclose(cam.planar_depth(rays, t), 2.5)


def test_panoramic_bad_fields_and_forward_mode_are_one_line_errors():
    with pytest.raises(ValueError, match="panorama_type 'FISHEYE'"):
        PanoramicCamera(Loc=(0, 0, 0), Dir=(0, 1, 0), Right=(1, 0, 0), Up=(0, 0, 1), width=4, height=4,
                        panorama_type="FISHEYE")
    with pytest.raises(ValueError, match="central_cylindrical_radius"):
        PanoramicCamera.blender(np.eye(4), res_x=4, res_y=4, central_cylindrical_radius=0.0)
    from rtcore import Scene, render

    cam = PanoramicCamera(Loc=(0, 0, 0), Dir=(0, 1, 0), Right=(1, 0, 0), Up=(0, 0, 1), width=4, height=4)
    with pytest.raises(ValueError, match="panoramic camera takes cast or trace"):
        render(Scene(), cam, mode="forward")
    assert cam.panoramic and not Camera.look_at((0, 0, 0), (0, 1, 0)).panoramic
