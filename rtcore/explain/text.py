"""The explanation of a pixel as readable text, and as strict JSON."""

from __future__ import annotations

import json
import math

from .outcome import describe

#: Keys of a test's dict that are bookkeeping, not the lecture's numbers.
_NOT_NUMBERS = {"kind", "t", "outcome", "child", "operand_a", "operand_b", "tested", "leaves", "decided_by", "method",
                "a_events", "b_events", "kept_events", "op", "clip", "structure",
                "a_inside_at_start", "b_inside_at_start", "triangle", "nodes_visited", "triangle_tests"}

#: Triangles of a mesh the text shows (the JSON has up to ``shapes.MAX_TRIANGLES_LISTED``).
TEXT_TRIANGLES = 8


def plain(value):
    """``value`` with non-finite floats as the strings ``"inf"``, ``"-inf"``, ``"nan"`` (strict JSON)."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def to_json(result: dict) -> str:
    """``result`` as one strict JSON document."""
    return json.dumps(plain(result), allow_nan=False, indent=1)


def fmt(value) -> str:
    """A number or vector, 6 significant digits."""
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(fmt(v) for v in value) + ")"
    return str(value)


def _numbers(test: dict) -> str:
    return ", ".join(f"{k} = {fmt(v)}" for k, v in test.items() if k not in _NOT_NUMBERS)


def _outcome(test: dict) -> str:
    text = describe(test["outcome"], test.get("t"))
    return f"{text} [{test['decided_by']}]" if test.get("decided_by") else text


def _test_lines(test: dict, indent: str) -> list[str]:
    """Lines for one shape's test, children indented below it."""
    head = test["kind"] + (f" ({test['method']})" if "method" in test else "")
    head += f" {test['op']}" if "op" in test else ""
    lines = [f"{indent}{head}: {_numbers(test)}", f"{indent}  -> {_outcome(test)}"]
    if "clip" in test:
        lines.insert(1, f"{indent}  clip box: {_numbers(test['clip'])}")
    if test["kind"] == "mesh":
        lines.insert(1, f"{indent}  {test['structure']}: {test['nodes_visited']} nodes visited, "
                        f"{len(test['leaves'])} leaves, {test['triangle_tests']} triangles tested")
        for tri in test["tested"][:TEXT_TRIANGLES]:
            lines.append(f"{indent}    triangle {tri['triangle']}: {_numbers(tri)} -> {_outcome(tri)}")
        if test["triangle_tests"] > TEXT_TRIANGLES:
            lines.append(f"{indent}    ... {test['triangle_tests'] - TEXT_TRIANGLES} more triangles tested "
                         "(hits first; --json lists more)")
    if "child" in test:
        lines.append(f"{indent}  in object space:")
        lines += _test_lines(test["child"], indent + "    ")
    if test["kind"] == "csg":
        for side in ("a", "b"):
            events = ", ".join(f"{fmt(e['t'])}{'in' if e['entering'] else 'out'}" for e in test[f"{side}_events"])
            lines.append(f"{indent}  operand {side} (inside at start: {test[f'{side}_inside_at_start']}; "
                         f"events {events or 'none'}):")
            lines += _test_lines(test[f"operand_{side}"], indent + "    ")
        kept = ", ".join(f"{fmt(e['t'])}{'in' if e['entering'] else 'out'}" for e in test["kept_events"])
        lines.append(f"{indent}  kept: {kept or 'none'}")
    return lines


def _tree_lines(node: dict, indent: str) -> list[str]:
    label = f"{node['kind']} ray (depth {node['depth']}, weight {fmt(node['weight'])})"
    if node["hit"] is None:
        return [f"{indent}{label}: sees the world, adds {fmt(node['adds'])}"]
    hit = node["hit"]
    lines = [f"{indent}{label}: hits {hit['name']} at t = {fmt(hit['t'])}, P = {fmt(hit['point'])}, "
             f"adds {fmt(node['adds'])}"]
    for light in node["lights"]:
        if light.get("faces_away"):
            lines.append(f"{indent}  no shadow ray to {light['light']} ({light['light_kind']}): it does not light this point (the surface faces away, or outside its cone)")
            continue
        seen = "visible" if light["visible"] else f"blocked by {light['blocker']}"
        lines.append(f"{indent}  shadow ray to {light['light']} ({light['light_kind']}): {seen}, "
                     f"adds {fmt(light['adds'])}")
    for child in node["children"]:
        lines += _tree_lines(child, indent + "  ")
    return lines


def _camera_lines(cam: dict) -> list[str]:
    """The camera's numbers: the lecture's plane (§3), or a panoramic camera's mapping."""
    if cam.get("model") == "panoramic":
        own = ", ".join(f"{name} = {fmt(cam[name])}" for name in cam if name in PANORAMIC_SETTINGS)
        where = "" if cam["inside"] else " (outside the lens: Cycles traces no ray)"
        return [
            f"camera (panoramic, Cycles' {cam['panorama_type']}):",
            f"  Loc = {fmt(cam['Loc'])}, Dir = {fmt(cam['Dir'])}, Right = {fmt(cam['Right'])}, Up = {fmt(cam['Up'])}",
            f"  Wscr x Hscr = {cam['Wscr']} x {cam['Hscr']}, shift = {fmt(cam['shift'])}" + (f"; {own}" if own else ""),
            f"  image coordinates u = {fmt(cam['u'])}, v = {fmt(cam['v'])} -> direction in the lens frame "
            f"{fmt(cam['d_panorama'])}{where}",
        ]
    return [
        "camera (§3):",
        f"  Loc = {fmt(cam['Loc'])}, Dir = {fmt(cam['Dir'])}, Right = {fmt(cam['Right'])}, Up = {fmt(cam['Up'])}",
        f"  ProjDist = {fmt(cam['ProjDist'])}, Wp = {fmt(cam['Wp'])}, Hp = {fmt(cam['Hp'])}, "
        f"Wscr x Hscr = {cam['Wscr']} x {cam['Hscr']}",
        f"  A = {fmt(cam['A'])}, B = {fmt(cam['B'])}, C = {fmt(cam['C'])}",
        f"  X = A + B + C = {fmt(cam['X'])}; on the projection plane: {fmt(cam['plane_point'])}",
    ]


#: The panoramic numbers :func:`_camera_lines` prints after the image size, when the type reads them.
PANORAMIC_SETTINGS = ("latitude_min", "latitude_max", "longitude_min", "longitude_max", "cylinder_range",
                      "fisheye_fov", "fisheye_lens", "polynomial", "sensor_size")


def to_text(result: dict) -> str:
    """The explanation as the lines a student reads."""
    cam, ray, top = result["camera"], result["ray"], result["top_level"]
    x, y = result["pixel"]
    opts = result["options"]
    lines = [
        f"pixel ({x}, {y}), mode {result['mode']}; sphere {opts['sphere']}, triangle {opts['triangle']}, "
        f"accel {opts['accel']}, Threshold {fmt(opts['threshold'])}",
        *_camera_lines(cam),
        f"ray (§2): O = {fmt(ray['origin'])}, D = {fmt(ray['direction'])}, tmin = {fmt(ray['tmin'])}, "
        f"tmax = {fmt(ray['tmax'])}",
        f"top level: {top['structure']}; {top['objects_tested']} objects tested, {top['visits']} visits, "
        f"{top['tests']} tests",
    ]
    for entry in result["objects"]:
        lines.append(f"object {entry['object']} {entry['name']!r} (index {entry['index']}, {entry['kind']}): "
                     f"box tnear = {fmt(entry['box']['tnear'])}, tfar = {fmt(entry['box']['tfar'])}")
        if entry["tested"]:
            lines += _test_lines(entry["test"], "  ")
        else:
            lines.append(f"  -> {describe(entry['outcome'])}")
    hit = result["hit"]
    if hit is None:
        lines.append("hit: none (the pixel sees the world)")
    else:
        lines.append(f"hit: {hit['name']!r} (index {hit['index']}) at t = {fmt(hit['t'])}, point {fmt(hit['point'])}, "
                     f"normal {fmt(hit['normal'])}, depth {fmt(hit['depth'])}")
        surface = hit["surface"]
        material = repr(surface["material"]) if surface["material"] is not None else "none (the default grey)"
        lines.append(f"surface: material {material}: base colour {fmt(surface['base_color'])}, diffuse "
                     f"{fmt(surface['diffuse'])}, mirror {fmt(surface['mirror'])}, transmission "
                     f"{fmt(surface['transmission'])} (IOR {fmt(surface['ior'])}), emission {fmt(surface['emission'])}, "
                     f"alpha {fmt(surface['alpha'])}")
    if "tree" in result:
        lines.append("rays (§1, traced backwards):")
        lines += _tree_lines(result["tree"]["root"], "  ")
    lines.append(f"colour: {fmt(result['pixel_passes']['combined'])}")
    return "\n".join(lines)
