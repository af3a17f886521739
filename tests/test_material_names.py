"""The add-on's material reader names materials uniquely (bpy-free): two datablocks of one name
(a local material and a linked library's) stay two materials in rtcore's scene."""

from types import SimpleNamespace

from rtcore_blender.material import Materials


def test_materials_of_one_name_from_two_libraries_get_two_names():
    reader = Materials(report=None, threshold=lambda: 0.5)
    local = SimpleNamespace(name="Paint", name_full="Paint")
    linked = SimpleNamespace(name="Paint", name_full="Paint [props.blend]")
    again = SimpleNamespace(name="Paint", name_full="Paint [props.blend]")
    assert reader.unique_name(local) == "Paint"
    assert reader.unique_name(linked) == "Paint [props.blend]"
    assert reader.unique_name(again) == "Paint (2)"
