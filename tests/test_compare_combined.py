"""compare --combined's noise-aware verdict on synthetic pictures with known noise (no bpy).

A made-up truth (a world, a floor with a gradient, a box, a ball) rendered by two fake
renderers: each half-render is the truth plus Gaussian noise of a path tracer's kind (its
standard deviation proportional to the pixel's value, over the square root of the samples).
Same truth and noise passes; a box 5% too bright fails and is named; fewer samples widen the
confidence (by the square root of the samples); a bias inside the noise is not blamed while the
same bias at many samples is; a wrong shadow that leaves the mean right fails on the pixels.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtcore_blender.headless.combined import (Estimate, box_blur, erf, interior, judge_combined)

H, W = 48, 64
NAMES = {1: "Floor", 2: "Box", 3: "Ball"}
#: A path tracer's per-sample noise: this share of the pixel's value
SPREAD = 0.8


def truth():
    """(H, W, 3) picture and (H, W) IndexOB: the world above, a floor, a box and a ball."""
    y, x = np.mgrid[0:H, 0:W]
    index = np.where(y > 16, 1, 0)
    index[20:36, 8:24] = 2
    index[(y - 30) ** 2 + (x - 44) ** 2 < 81] = 3
    colours = {0: (0.4, 0.5, 0.7), 1: (0.5, 0.5, 0.45), 2: (0.6, 0.3, 0.2), 3: (0.1, 0.2, 0.8)}
    image = np.zeros((H, W, 3))
    for k, rgb in colours.items():
        image[index == k] = rgb
    image *= (0.6 + 0.8 * x / W)[..., None]  # a gradient: the light falls off across the picture
    return image, index


def render(image, samples, rng, bias=None):
    """Two independent half-renders of ``samples / 2`` samples each, as an :class:`Estimate`."""
    target = image if bias is None else image * bias
    halves = [target + rng.normal(size=image.shape) * SPREAD * image / np.sqrt(samples / 2) for _ in range(2)]
    return Estimate.from_halves(*halves, samples)


def judged(rt_samples=1024, cy_samples=4096, seed=0, bias=None, **kwargs):
    image, index = truth()
    rng = np.random.default_rng(seed)
    rt = render(image, rt_samples, rng, bias)
    cy = render(image, cy_samples, rng)
    return judge_combined(rt, cy, index, NAMES, **kwargs)


def object_bias(index, k, factor):
    bias = np.ones((H, W, 1))
    bias[index == k] = factor
    return bias


@pytest.mark.parametrize("seed", range(5))
def test_same_picture_with_noise_passes(seed):
    verdict = judged(seed=seed)
    assert verdict.passed, verdict.lines()
    assert verdict.failures() == []
    assert [o.name for o in verdict.objects] == ["Floor", "Box", "Ball"]
    assert verdict.within > 0.99 and verdict.within_noise > 0.99


def test_a_five_percent_bias_fails_and_names_the_object():
    _, index = truth()
    verdict = judged(bias=object_bias(index, 2, 1.05))
    assert not verdict.passed
    assert verdict.failures() in (["Box"], ["Box", "pixels"]), verdict.lines()  # the box is 8% of the pixels
    box = next(o for o in verdict.objects if o.name == "Box")
    assert box.error == pytest.approx(0.05, abs=0.01)
    assert box.confidence < 0.01
    assert any("Box" in line and "DIFFERS" in line for line in verdict.lines())


def test_a_colour_shift_fails_though_the_grey_level_is_right():
    """Red up, blue down: the grey mean is unchanged, the worst channel is not."""
    _, index = truth()
    bias = np.ones((H, W, 3))
    bias[index == 2] = (1.06, 1.0, 0.88)
    verdict = judged(bias=bias)
    assert verdict.failures()[0] == "Box" and "Floor" not in verdict.failures()


def test_fewer_samples_widen_the_interval():
    wide, narrow = judged(rt_samples=64, cy_samples=256), judged(rt_samples=1024, cy_samples=4096)
    for a, b in zip(wide.objects, narrow.objects):
        assert a.confidence / b.confidence == pytest.approx(4.0, rel=0.2), a.name
    assert wide.within_noise < narrow.within_noise


def test_a_bias_inside_the_noise_is_not_blamed_but_the_same_bias_at_many_samples_is():
    _, index = truth()
    bias = object_bias(index, 3, 1.04)  # the ball 4% too bright: twice the tolerance
    few = judged(rt_samples=4, cy_samples=16, bias=bias)
    many = judged(rt_samples=1024, cy_samples=4096, bias=bias)
    ball_few = next(o for o in few.objects if o.name == "Ball")
    assert ball_few.passed and ball_few.confidence > 0.02
    assert "Ball" in many.failures()


def test_too_few_samples_for_the_pixel_criterion_is_said():
    verdict = judged(rt_samples=2, cy_samples=8)
    assert verdict.noise_limited and verdict.within_noise < 0.95
    assert "too few samples" in verdict.lines()[-1]
    assert not judged().noise_limited


def test_a_wrong_shadow_with_the_right_mean_fails_on_the_pixels():
    """The floor's left half 10% too dark, its right half 10% too bright: its mean is right."""
    image, index = truth()
    bias = np.ones((H, W, 1))
    floor = index == 1
    left = np.zeros((H, W), bool)
    left[:, : W // 2] = True
    bias[floor & left] = 0.9
    bias[floor & ~left] = 1.0 + 0.1 * (floor & left).sum() / (floor & ~left).sum() * np.mean(
        image[floor & left]) / np.mean(image[floor & ~left])
    verdict = judged(bias=bias, tolerance=0.03)
    assert next(o for o in verdict.objects if o.name == "Floor").passed
    assert verdict.failures() == ["pixels"], verdict.lines()


def test_the_variance_from_two_halves_is_unbiased():
    rng = np.random.default_rng(7)
    a, b = rng.normal(1.0, 0.3, (2, 200, 200, 3))
    est = Estimate.from_halves(a, b, 2)
    assert est.variance.mean() == pytest.approx(0.3 ** 2 / 2, rel=0.02)  # the variance of the mean of two
    many = Estimate.from_renders(rng.normal(1.0, 0.3, (6, 100, 100, 3)), 1)
    assert many.variance.mean() == pytest.approx(0.3 ** 2 / 6, rel=0.03)
    assert many.samples == 6


def test_objects_below_the_minimum_are_listed_not_judged():
    image, index = truth()
    index = index.copy()
    index[2:4, 2:4] = 9  # a 2 x 2 object: no interior pixel
    rng = np.random.default_rng(1)
    verdict = judge_combined(render(image, 64, rng), render(image, 256, rng), index, NAMES)
    tiny = next(o for o in verdict.objects if o.index == 9)
    assert tiny.passed is None and tiny.name == "index 9"
    assert "index 9" not in verdict.failures()


def test_helpers():
    image = np.arange(7 * 9 * 1, dtype=float).reshape(7, 9, 1)
    blurred = box_blur(image)
    assert blurred[3, 4, 0] == pytest.approx(image[1:6, 2:7].mean())
    assert box_blur(np.ones((6, 6, 3))) == pytest.approx(np.ones((6, 6, 3)))
    index = np.zeros((5, 5), int)
    index[1:4, 1:4] = 1
    assert interior(index)[2, 2] and not interior(index)[1, 2]
    x = np.linspace(-4, 4, 81)
    assert erf(x) == pytest.approx([__import__("math").erf(v) for v in x], abs=2e-7)


def test_path_mode_seeds_give_independent_halves_with_an_honest_variance():
    """render(seed=) in path mode: seed 0 is the default image, another seed the same image's
    independent twin; two halves' variance estimate matches the spread of many renders."""
    from rtcore import render
    from tests.test_path import ball_on_floor

    scene, camera = ball_on_floor(world=0.5, size=12)

    def picture(seed, samples=2):
        return render(scene, camera, ("combined",), mode="path", samples=samples, seed=seed)["combined"][..., :3]

    default = render(scene, camera, ("combined",), mode="path", samples=2)["combined"][..., :3]
    np.testing.assert_array_equal(picture(0), default)
    np.testing.assert_array_equal(picture(5), picture(5))
    renders = np.array([picture(seed) for seed in range(1, 9)], np.float64)
    assert not np.array_equal(renders[0], renders[1])
    # Over the picture, (a - b)^2 / 4 of two seeds estimates the variance of their mean as the 8 renders do
    halves = Estimate.from_halves(renders[0], renders[1], 4).variance.mean()
    spread = renders.var(axis=0, ddof=1).mean() / 2
    assert halves == pytest.approx(spread, rel=0.35)
