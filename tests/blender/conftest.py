"""Fixtures for the add-on tests.

Blender's user folders go to a temporary directory (``BLENDER_USER_RESOURCES``,
set before bpy is imported), so installing the extension never touches ``~``.
``addon/`` goes on ``sys.path`` for the bpy-free modules (``recognize``, ...).
"""

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_USER = tempfile.mkdtemp(prefix="rtcore-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = _USER
sys.path.insert(0, str(ROOT / "addon"))

MODULE = "bl_ext.user_default.rtcore_blender"
#: The kinds of make_blend.py that ``made_blend`` builds
MADE_KINDS = ("good", "driver", "fluid", "nocamera", "custom_camera")


def pytest_unconfigure(config):
    shutil.rmtree(_USER, ignore_errors=True)


@pytest.fixture(scope="session")
def source_root(tmp_path_factory):
    """A clean clone of the repository's HEAD (what a user or CI builds from);
    ``RTCORE_ADDON_FROM_WORKTREE=1`` builds from the working tree instead."""
    if os.environ.get("RTCORE_ADDON_FROM_WORKTREE") == "1" or not (ROOT / ".git").exists():
        return ROOT
    clone = tmp_path_factory.mktemp("clone") / "rtcore"
    subprocess.run(["git", "clone", "-q", "--no-hardlinks", str(ROOT), str(clone)], check=True)
    return clone


@pytest.fixture(scope="session")
def built_zip(source_root, tmp_path_factory):
    """The extension zip, built by ``python addon/build.py`` into a temporary folder."""
    out = tmp_path_factory.mktemp("dist")
    done = subprocess.run([sys.executable, str(source_root / "addon" / "build.py"), "--out", str(out)],
                          capture_output=True, text=True, check=True)
    return Path(done.stdout.strip())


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


@pytest.fixture(scope="session")
def made_blend(tmp_path_factory):
    """``made_blend(kind)``: the path of a small .blend built by make_blend.py
    (``good``, ``driver``, ``fluid``, ``nocamera``, ``custom_camera``), built once per session: all of
    them at the first call, in one process of their own (one Blender start-up, not one per kind)."""
    folder = tmp_path_factory.mktemp("made")
    built = {kind: folder / kind / f"{kind}.blend" for kind in MADE_KINDS}

    def make(kind: str) -> Path:
        if not any(path.is_file() for path in built.values()):
            done = subprocess.run([sys.executable, str(Path(__file__).with_name("make_blend.py")), "--each",
                                   str(folder), *MADE_KINDS], capture_output=True, text=True, timeout=300)
            assert done.returncode == 0 and all(p.is_file() for p in built.values()), done.stderr[-2000:]
        return built[kind]

    return make
