"""docs/lecture/gallery.py: every picture of the lecture's gallery renders at a small size and shows
what its page says (issue 15, must show 3)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
WIDTH = 32


def _gallery():
    spec = importlib.util.spec_from_file_location("lecture_gallery", ROOT / "docs" / "lecture" / "gallery.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


gallery = _gallery()


@pytest.mark.parametrize("name", list(gallery.PICTURES))
def test_each_picture_renders_small(name):
    panels, facts = gallery.PICTURES[name](WIDTH)
    assert panels
    for title, image in panels:
        assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3, title
        assert image.shape[1] >= WIDTH // 2, title
    assert panels[0][1].std() > 0  # the first panel is never blank (others may be: no difference to show)
    check = CHECKS.get(name)
    if check is not None:
        check(facts)


CHECKS = {
    "s01_cast_trace_forward": lambda f: (f["through_pinhole"] == 0 and f["connected"] > 0) or pytest.fail(str(f)),
    "s05_threshold": lambda f: f["lecture_darker_pixels"] > 3 * f["scaled_darker_pixels"] + 5 or pytest.fail(str(f)),
    "s07_s08_sphere": lambda f: (f["same_objects"] and f["max_ulps"] <= 64) or pytest.fail(str(f)),
    "s11_triangle_cracks": lambda f: (f["lecture_cracks"] > 0 and f["watertight_cracks"] == 0) or pytest.fail(str(f)),
    "s12_barycentric": lambda f: f["sum_is_one"] or pytest.fail(str(f)),
    "s13_transformed": lambda f: f["max_depth_difference"] < 1e-9 or pytest.fail(str(f)),
    "s15_heatmaps": lambda f: (f["none_mean_tests"] > f["bounds_mean_tests"] > f["bvh_mean_tests"]
                               > f["item_buffer_mean_pairs"] > 0)
    or pytest.fail(str(f)),
}


@pytest.mark.parametrize("name", list(gallery.FIGURES))
def test_each_figure_draws_small(name, tmp_path):
    facts = gallery.FIGURES[name](WIDTH, tmp_path / f"{name}.png")
    assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    assert facts["hit"] == "mirror" and facts["children"] >= 1  # the mirror's reflected ray is drawn


def test_every_page_shows_a_picture_the_script_makes():
    pages = sorted((ROOT / "docs" / "lecture").glob("[0-9][0-9]-*.md"))
    assert len(pages) == 16
    shown = set()
    for page in pages:
        text = page.read_text()
        for name in {**gallery.PICTURES, **gallery.FIGURES}:
            if f"img/{name}.png" in text:
                shown.add(name)
                assert (ROOT / "docs" / "lecture" / "img" / f"{name}.png").exists(), name
        for link in [part.split(")")[0] for part in text.split("](../../")[1:]]:
            assert (ROOT / link).exists(), f"{page.name}: {link}"
    assert shown == set(gallery.PICTURES) | set(gallery.FIGURES)


def test_the_script_writes_pngs(tmp_path):
    assert gallery.main(["s10_box", "--width", "16", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "s10_box.png").stat().st_size > 1000
