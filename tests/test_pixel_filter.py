"""The film's pixel filter (rtcore.pixel_filter): Cycles' inverted-CDF table and path mode's samples.

Closed form used: filter importance sampling draws each camera sample's offset from the pixel's
centre with the density of the normalised 1-D filter (separably in x and y), so a histogram of
the table's samples is the filter's integral over each bin (``film.cpp``'s ``filter_func_*``:
Blackman-Harris over ``2 w``, Gaussian ``exp(-8 v² / w²)`` over ``3 w``, box over ``w``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtcore import Scene, Sphere, World, pixel_filter, scenefile
from rtcore import path as path_mode
from rtcore.scenefile import SceneFileError

N = 400_000


def _density(kind, width, v):
    """The filter (unnormalised) at distances ``v`` from the pixel's centre, and its reach."""
    if kind == "BLACKMAN_HARRIS":
        x = 2 * np.pi * (v / (2 * width) + 0.5)
        return 0.35875 - 0.48829 * np.cos(x) + 0.14128 * np.cos(2 * x) - 0.01168 * np.cos(3 * x), width
    if kind == "GAUSSIAN":
        return np.exp(-8.0 * v ** 2 / width ** 2), 1.5 * width
    return np.ones_like(v), 0.5 * width


def _bins(kind, width, bins=24):
    """Edges (bins + 1,) of the filter's support (offsets from the pixel's corner) and each bin's share."""
    _, reach = _density(kind, width, np.zeros(1))
    edges = np.linspace(0.5 - reach, 0.5 + reach, bins + 1)
    fine = np.linspace(-reach, reach, bins * 400 + 1)
    mids = 0.5 * (fine[1:] + fine[:-1])
    weights, _ = _density(kind, width, mids)
    share = np.add.reduceat(weights, np.arange(0, len(mids), 400)) / weights.sum()
    return edges, share


@pytest.mark.parametrize("kind, width", [("BLACKMAN_HARRIS", 1.5), ("BLACKMAN_HARRIS", 1.0), ("GAUSSIAN", 1.5),
                                         ("GAUSSIAN", 0.7), ("BOX", 2.0), ("BOX", 1.0)])
def test_the_tables_samples_have_the_filters_distribution(kind, width):
    u = np.random.default_rng(7).random(N)
    offsets = pixel_filter.sample(kind, width, u)
    edges, share = _bins(kind, width)
    assert edges[0] - 1e-6 <= offsets.min() and offsets.max() <= edges[-1] + 1e-6
    counts, _ = np.histogram(offsets, bins=edges)
    # Noise ~3e-4 a bin; Cycles' last table entry (0) spreads 1/1023 of the samples over [0, 0.5 + reach]
    np.testing.assert_allclose(counts / N, share, atol=2e-3)
    centred = offsets - 0.5
    assert abs(centred.mean()) < 5e-3


def test_the_box_one_pixel_wide_keeps_todays_samples_and_is_cycles_table_in_distribution():
    u = np.random.default_rng(3).random((1000, 2))
    assert np.array_equal(pixel_filter.sample("BOX", 1.0, u), u)  # bit for bit: no table read
    assert np.array_equal(pixel_filter.pixel_offsets("BOX", 1.0, u), u)
    # Cycles' own box table (read through lookup_table_read) is uniform over the pixel as well
    table = pixel_filter.table("BOX", 1.0)
    x = np.random.default_rng(4).random(N) * (pixel_filter.FILTER_TABLE_SIZE - 1)
    index = x.astype(int)
    t = x - index
    read = (1 - t) * table[index] + t * table[np.minimum(index + 1, pixel_filter.FILTER_TABLE_SIZE - 1)]
    counts, _ = np.histogram(read, bins=np.linspace(0, 1, 21))
    np.testing.assert_allclose(counts / N, 1 / 20, atol=2e-3)


def test_the_table_is_symmetric_about_the_centre_as_cycles():
    table = pixel_filter.table("BLACKMAN_HARRIS", 1.5)
    half = (pixel_filter.FILTER_TABLE_SIZE - 1) // 2
    assert table.dtype == np.float32 and table.shape == (pixel_filter.FILTER_TABLE_SIZE,)
    np.testing.assert_allclose(table[half], 0.5, atol=1e-6)
    np.testing.assert_allclose(table[:half] - 0.5, -(table[half + 1:2 * half + 1] - 0.5)[::-1], atol=1e-6)
    assert table[0] == pytest.approx(-1.0) and table[2 * half] == pytest.approx(2.0) and table[-1] == 0.0
    assert np.all(np.diff(table[:-1]) > 0)


class _Recorder:
    sample_offset = (0.5, 0.5)

    def rays(self, X, Y):
        self.X, self.Y = X, Y


class _Film:
    def __init__(self, world):
        self.world = world

    def intersect(self, rays, options):
        return None


def _path_offsets(world, samples=16, n=20000):
    camera = _Recorder()
    xs = np.zeros(n)
    u = path_mode.stratified_offsets(samples, range(samples), n, np.random.default_rng(11))
    path_mode._jittered(_Film(world), camera, None, (xs, xs, None, None), samples, range(samples), u)
    return np.stack([camera.X, camera.Y], axis=1) + 0.5


def test_path_mode_draws_its_camera_samples_through_the_worlds_filter():
    box = _path_offsets(World())
    assert np.all((box >= 0) & (box < 1))
    blackman = _path_offsets(World(pixel_filter="BLACKMAN_HARRIS", filter_width=1.5))
    # The same uniform numbers (stratified), drawn through the filter's table
    drawn = pixel_filter.sample("BLACKMAN_HARRIS", 1.5, box)
    np.testing.assert_allclose(blackman[:, 0], drawn[:, 0], atol=1e-12)
    np.testing.assert_allclose(blackman[:, 1], 1.0 - drawn[:, 1], atol=1e-12)  # Cycles' raster y runs up
    edges, share = _bins("BLACKMAN_HARRIS", 1.5)
    for axis in (0, 1):
        counts, _ = np.histogram(blackman[:, axis], bins=edges)
        np.testing.assert_allclose(counts / len(blackman), share, atol=2e-3)
    assert blackman.min() < -0.5 and blackman.max() > 1.5  # reaching into the neighbours


def test_bad_filters_are_one_line_errors():
    with pytest.raises(ValueError, match="pixel_filter 'MITCHELL'"):
        World(pixel_filter="MITCHELL")
    with pytest.raises(ValueError, match="filter_width"):
        World(pixel_filter="GAUSSIAN", filter_width=0.0)


def test_scene_files_keep_the_filter_and_default_to_the_box(tmp_path):
    scene = Scene()
    scene.add(Sphere(center=(0, 0, 0), radius=1), name="ball", index=1)
    scene.world = World(pixel_filter="GAUSSIAN", filter_width=2.25)
    path = scenefile.save(scene, tmp_path / "scene.json")
    world = scenefile.load(path)[0].world
    assert (world.pixel_filter, world.filter_width) == ("GAUSSIAN", 2.25)
    data = json.loads(path.read_text())
    del data["world"]["pixel_filter"], data["world"]["filter_width"]  # an older file: today's box
    path.write_text(json.dumps(data))
    world = scenefile.load(path)[0].world
    assert (world.pixel_filter, world.filter_width) == ("BOX", 1.0)
    data["world"]["pixel_filter"] = "LANCZOS"
    path.write_text(json.dumps(data))
    with pytest.raises(SceneFileError, match="pixel_filter"):
        scenefile.load(path)
