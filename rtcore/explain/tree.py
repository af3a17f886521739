"""The tree of rays behind one traced pixel (lecture §1, backward ray tracing).

:func:`ray_tree` rebuilds a pixel's tree from the bounces
:func:`rtcore.shade.trace` recorded while tracing the pixel's tile for
:func:`rtcore.render.cast_tile` (the render's own call): each ray's hit, the shadow ray towards every light and what blocked
it, the reflected and refracted rays with their weights, and the colour each
ray adds. The colours of all the nodes add up to the pixel's colour, which is
the renderer's own.
"""

from __future__ import annotations

import numpy as np

from .. import shade
from ..rays import Rays, TraceOptions


def _v(x) -> list[float]:
    return [float(c) for c in np.asarray(x, dtype=np.float64).reshape(-1)]


def _blocker(scene, shadow: Rays, row: int, options: TraceOptions) -> str | None:
    """Name of the nearest object on shadow ray ``row`` before the light, if any."""
    hits = scene.intersect(shadow.subset(np.array([row])), options)
    return scene.objects[int(hits.obj[0])].name if hits.hit[0] else None


def _lights(scene, step: dict, i: int, weight, options: TraceOptions) -> list[dict]:
    """The shadow rays of the ``i``-th hit of a bounce, one per light that faces it."""
    out, traced = [], set()
    for entry in step["lights"]:
        where = np.flatnonzero(entry["rows"] == i)
        if not len(where):
            continue
        traced.add(id(entry["light"]))
        r = int(where[0])
        visible = bool(entry["visible"][r])
        shadow = entry["shadow"]
        out.append({
            "light": entry["light"].name, "light_kind": entry["light"].kind,
            "origin": _v(shadow.origins[r]), "direction": _v(shadow.directions[r]),
            "tmin": float(shadow.tmin[r]), "tmax": float(shadow.tmax[r]), "visible": visible,
            "blocker": None if visible else _blocker(scene, shadow, r, options),
            "adds": _v(weight * step["albedo"][i] * entry["added"][r]),
        })
    # Lights the surface faces away from (N·L <= 0, or outside a spot's cone): no shadow ray
    for light in scene.lights:
        if id(light) not in traced:
            out.append({"light": light.name, "light_kind": light.kind, "visible": False, "faces_away": True,
                        "blocker": None, "adds": [0.0, 0.0, 0.0]})
    return out


def _node(scene, record: list, depth: int, j: int, kind: str, options: TraceOptions) -> dict:
    """The ``j``-th ray of bounce ``depth`` and, recursively, its children."""
    step = record[depth]
    rays, hits, weight = step["rays"], step["hits"], step["weight"][j]
    node = {"kind": kind, "depth": depth, "origin": _v(rays.origins[j]), "direction": _v(rays.directions[j]),
            "tmin": float(rays.tmin[j]), "weight": _v(weight), "hit": None, "lights": [], "children": []}
    if not hits.hit[j]:
        camera = step["camera"][j] if "camera" in step else depth == 0
        node["adds"] = _v(weight * shade.world_seen(scene, rays.directions[j:j + 1], camera)[0])
        node["sees"] = "the world"
        return node
    i = int(np.count_nonzero(hits.hit[:j]))  # position among the bounce's hits
    k = int(hits.obj[j])
    t = hits.t[j : j + 1]
    node["hit"] = {"object": k, "name": scene.objects[k].name, "t": float(t[0]),
                   "point": _v(rays.subset(np.array([j])).point(t)), "normal": _v(hits.normal[j])}
    node["adds"] = _v(weight * step["local"][i])
    node["emission"] = _v(weight * step["emission"][i])
    node["lights"] = _lights(scene, step, i, weight, options)
    if depth + 1 < len(record):
        start = 0
        for child_kind, parents in step["children"]:
            for c in np.flatnonzero(parents == i):
                node["children"].append(_node(scene, record, depth + 1, start + int(c), child_kind, options))
            start += len(parents)
    return node


def ray_tree(scene, record: list, index: int, options: TraceOptions, colour) -> dict:
    """The traced tree of primary ray ``index`` of the batch whose bounces ``record`` holds
    (:func:`rtcore.shade.trace`'s record).

    Returns
    -------
    dict
        ``colour`` (the pixel's RGBA, given) and ``root``, the primary ray's node:
        ``kind``, ``depth``, ``origin``, ``direction``, ``weight``, ``hit``, ``adds``
        (RGB it contributes), ``lights`` (shadow rays) and ``children``.
    """
    return {"colour": [float(c) for c in colour], "root": _node(scene, record, 0, index, "primary", options)}


def contributions(node: dict) -> np.ndarray:
    """(3,) the sum of what ``node`` and all its descendants add."""
    total = np.asarray(node["adds"], dtype=np.float64).copy()
    for child in node["children"]:
        total += contributions(child)
    return total
