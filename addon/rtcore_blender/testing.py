"""rtcore against Cycles in a pipeline's own tests: a pytest plugin (entry point ``pytest11``).

Installed with rtcore, it is loaded by every pytest run; a test asserts that
rtcore sees each object of a .blend as Cycles does::

    from rtcore_blender.testing import assert_matches_cycles

    def test_shot_010():
        assert_matches_cycles("scenes/shot_010.blend", iou=0.98, depth_rel=1e-4)

    def test_shot_020(matches_cycles):          # the fixture: the same call
        verdict = matches_cycles("scenes/shot_020.blend", view_layer="Props")
        assert len(verdict.objects) >= 3

A mismatch fails the test with a message naming each failing object and why
(:meth:`..headless.verdict.Verdict.message`) and the ``rtcore | Cycles |
differences`` picture, written next to the test's report: in
``--rtcore-compare-dir DIR`` (one folder per test) if given, else in the
test's ``tmp_path``; the picture is also a property of the test in
``--junitxml`` reports (``rtcore_compare_picture``).

Blender runs in a child process (:func:`..headless.compare.compare_with_cycles`);
this module imports neither bpy nor the headless tools until a comparison
runs, so loading the plugin costs a pytest run nothing.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

#: The test running now (its request, for the picture's folder); None outside a test.
_running = {"request": None}

#: Names this module offers without importing them at load: ``from rtcore_blender.testing import
#: compare_with_cycles`` (the library call) and the verdict's classes.
_LAZY = {"compare_with_cycles": "compare", "Verdict": "verdict", "ObjectVerdict": "verdict"}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib import import_module

    return getattr(import_module(f"{__package__}.headless.{_LAZY[name]}"), name)


def pytest_addoption(parser) -> None:
    group = parser.getgroup("rtcore", "rtcore against Cycles (rtcore_blender.testing)")
    group.addoption("--rtcore-compare-dir", metavar="DIR", default=None,
                    help="write each test's rtcore | Cycles | differences pictures to DIR/<test> "
                         "(default: the test's tmp_path)")


@pytest.fixture(autouse=True)
def _rtcore_current_test(request):
    """Remember the running test (nothing is created unless it compares)."""
    _running["request"] = request
    yield
    _running["request"] = None


def _picture_dir(request) -> Path | None:
    """Where the running test's pictures go (None outside pytest: no picture)."""
    if request is None:
        return None
    root = request.config.getoption("--rtcore-compare-dir")
    if root is None:
        return request.getfixturevalue("tmp_path")
    folder = Path(root) / re.sub(r"[^\w.-]+", "_", request.node.nodeid).strip("_")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def assert_matches_cycles(path, *, iou: float | None = None, depth_rel: float | None = None,
                          min_pixels: int | None = None, out_dir=None, **options):
    """Compare the .blend at ``path`` with Cycles; fail the test unless every object matches.

    Parameters
    ----------
    path : path-like
        The .blend (never modified).
    iou, depth_rel, min_pixels
        The verdict's thresholds (:func:`..headless.verdict.judge`; default:
        exact objects no pixel blamed, analytic spheres their tessellation
        bound, depth p99 1e-4, objects of 60 px or more).
    out_dir : path-like, optional
        Folder of the picture (default: see the module).
    **options
        ``camera``, ``view_layer``, ``width``, ``height``, ``percentage``,
        ``threads``, ``accel`` (:func:`..headless.compare.compare_with_cycles`).

    Returns
    -------
    Verdict
        When it passes: every object's figures.

    Raises
    ------
    AssertionError
        Naming each failing object, why, and the picture.
    """
    __tracebackhide__ = True
    from .headless.compare import compare_with_cycles

    request = _running["request"]
    thresholds = {k: v for k, v in (("iou", iou), ("depth_rel", depth_rel), ("min_pixels", min_pixels))
                  if v is not None}
    folder = out_dir if out_dir is not None else _picture_dir(request)
    verdict = compare_with_cycles(path, out_dir=folder, **thresholds, **options)
    if request is not None and verdict.picture:
        request.node.user_properties.append(("rtcore_compare_picture", verdict.picture))
    if not verdict.passed:
        raise AssertionError(verdict.message())
    return verdict


@pytest.fixture
def matches_cycles():
    """``matches_cycles(path, **thresholds_and_options)``: :func:`assert_matches_cycles` for this test,
    its picture in this test's ``tmp_path`` (or ``--rtcore-compare-dir``)."""

    def check(path, **kwargs):
        __tracebackhide__ = True
        return assert_matches_cycles(path, **kwargs)

    return check
