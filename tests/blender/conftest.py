"""Fixtures for the add-on tests.

Blender's user folders go to a temporary directory (``BLENDER_USER_RESOURCES``,
set before bpy is imported), so installing the extension never touches ``~``.
``addon/`` goes on ``sys.path`` for the bpy-free modules (``recognize``, ...).
"""

import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_USER = tempfile.mkdtemp(prefix="rtcore-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = _USER
sys.path.insert(0, str(ROOT / "addon"))

MODULE = "bl_ext.user_default.rtcore_blender"


def pytest_unconfigure(config):
    shutil.rmtree(_USER, ignore_errors=True)


@pytest.fixture(scope="session")
def built_zip(tmp_path_factory):
    """The extension zip, built by addon/build.py into a temporary folder."""
    sys.path.insert(0, str(ROOT / "addon"))
    import build

    return build.build(tmp_path_factory.mktemp("dist"))


@pytest.fixture(scope="session")
def addon(built_zip):
    """The extension installed from the zip by Blender's own operator, enabled."""
    bpy = pytest.importorskip("bpy")
    import importlib

    if MODULE not in sys.modules:
        result = bpy.ops.extensions.package_install_files(
            filepath=str(built_zip), repo="user_default", enable_on_install=True
        )
        assert result == {"FINISHED"}, result
    return importlib.import_module(MODULE)


@pytest.fixture
def fresh_scene(addon):
    """An empty scene (factory settings kept: Cycles and the rest registered) set to RTCORE."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "RTCORE"
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 64, 48, 100
    return scene
