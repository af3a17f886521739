"""One door per option (rtcore.options): every command line takes the render options from one
declaration, merges defaults < the input's settings < flags one way, and builds TraceOptions in one place."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pytest

from rtcore import accel, options, tolerances
from rtcore.rays import TraceOptions


def _parsers():
    """Every parser that takes render options: rtcore render, rtcore explain, the .blend commands
    (built without bpy: the parser needs none) and the distributed options."""
    from rtcore import cli
    from rtcore.explain import cli as explain_cli

    core = cli.build_parser()
    found = {"render": _sub(core, "render"), "explain": explain_cli.build_parser()}
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "addon"))  # its bpy-free modules
    try:
        from rtcore_blender.headless import cli as headless
    finally:
        sys.path.pop(0)
    blend = headless.build_parser()
    found.update({f"{name} .blend": _sub(blend, name) for name in ("render", "export", "compare")})
    return found


def _sub(parser, name):
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[name]


def _option_actions(parser):
    return {a.dest: a for a in parser._actions if a.dest in options.OPTIONS}


def test_every_parser_takes_the_options_from_the_one_declaration():
    parsers = _parsers()
    assert {"render", "explain", "render .blend", "compare .blend"} <= set(parsers)
    for where, parser in parsers.items():
        for key, action in _option_actions(parser).items():
            option = options.OPTIONS[key]
            assert action.option_strings == [option.flag], (where, key)
            assert action.type is option.type and action.default is None, (where, key)
            if key == "accel":
                assert tuple(action.choices) == accel.available(), where
    # --accel, --workers (count, the same default) and --tile-size reach every render command
    for where in ("render", "render .blend"):
        taken = _option_actions(parsers[where])
        assert {"accel", "sphere", "triangle", "workers", "tile_size", "passes", "mode", "max_depth"} <= set(taken)
        assert taken["workers"].type is options.OPTIONS["workers"].type
    assert tuple(_option_actions(parsers["explain"])["mode"].choices) == ("cast", "trace")


def test_the_layout_rule_finds_an_option_declared_twice(tmp_path):
    from tests.layout import check_tree

    (tmp_path / "core").mkdir()
    (tmp_path / "core" / "__init__.py").write_text('"""A package."""\n')
    (tmp_path / "core" / "a.py").write_text('"""A."""\ndef f(p):\n    p.add_argument("--accel")\n')
    (tmp_path / "core" / "b.py").write_text('"""B."""\ndef g(p):\n    p.add_argument("-o", "--accel", type=int)\n')
    problems = check_tree({"core": tmp_path / "core"}, core="core")
    assert any("option --accel is declared 2 times" in p for p in problems), problems


def test_defaults_then_the_inputs_settings_then_the_flags():
    parser = argparse.ArgumentParser()
    options.add_options(parser, *options.OPTIONS)
    none_given = parser.parse_args([])
    assert options.merge(none_given) == dict(options.DEFAULTS, tile_size=tolerances.TILE_SIZE)
    file = {"accel": "grid", "tile_size": 16, "samples": None, "threshold": 1e-4}
    settings = options.merge(parser.parse_args(["--accel", "octree", "--max-depth", "0"]), file)
    assert (settings["accel"], settings["tile_size"], settings["max_depth"]) == ("octree", 16, 0)
    assert settings["samples"] == options.DEFAULTS["samples"]
    trace = options.trace_options(settings)
    assert trace == TraceOptions(accel="octree", threshold=1e-4)
    assert options.workers({"workers": 0}) is None and options.workers({"workers": 3}) == 3


def test_render_takes_the_options_one_way():
    import inspect

    from rtcore.explain import explain
    from rtcore.render import render

    for function in (render, explain):
        parameters = inspect.signature(function).parameters
        assert "options" in parameters and not {"accel", "sphere", "triangle"} & set(parameters)
