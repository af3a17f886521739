"""The version a .blend was saved by, read from its header (plain, gzip, zstd): what names
"saved by a newer Blender" in the one-line error when this Blender cannot read a file."""

import gzip

import pytest

pytest.importorskip("bpy")
pytestmark = pytest.mark.blender

from rtcore_blender.headless.blendfile import saved_version  # noqa: E402  (addon/ on sys.path: conftest.py)

HEADERS = {
    b"BLENDER-v304REND\0\0\0\0": (3, 4),        # up to 4.x: 8-byte pointers, little endian, 3.4
    b"BLENDER_V279REND\0\0\0\0": (2, 79),       # 4-byte pointers, big endian
    b"BLENDER17-01v0502REND\0\0\0": (5, 2),     # from 5.0: header size 17, format 01, 5.2
}


@pytest.mark.parametrize("compression", ["plain", "gzip", "zstd"])
def test_saved_version_from_every_header_and_compression(tmp_path, compression):
    for k, (head, version) in enumerate(HEADERS.items()):
        data = head + bytes(200)
        if compression == "gzip":
            data = gzip.compress(data)
        elif compression == "zstd":
            zstandard = pytest.importorskip("zstandard")
            data = zstandard.ZstdCompressor().compress(data)
        path = tmp_path / f"{k}.blend"
        path.write_bytes(data)
        assert saved_version(path) == version, (compression, head)


def test_no_version_from_what_is_not_a_blend_header(tmp_path):
    for k, data in enumerate([b"", b"BLENDER", b"BLENDER-vXYZ", b"PK\3\4 a zip file", gzip.compress(b"text")]):
        path = tmp_path / f"{k}.blend"
        path.write_bytes(data)
        assert saved_version(path) is None, data
    assert saved_version(tmp_path / "missing.blend") is None
