"""What compare prints: the table and the verdict of :func:`summary_lines`, the one-line JSON of :func:`dumps` (no bpy)."""

from __future__ import annotations

import json

import numpy as np


def summary_lines(result: dict) -> list[str]:
    """The human-readable report of :func:`.compare.compare_blend`: one line per object, then
    overall, then the verdict (:mod:`.verdict`): a pass/fail line per object."""
    from .verdict import judge, kind_of

    def num(v, fmt):
        return "-" if v is None else format(v, fmt)

    layer = f", view layer {result['view_layer']}" if "view_layer" in result else ""
    lines = [f"{result['file']}: camera {result['camera']}{layer}, {result['resolution'][0]}x{result['resolution'][1]}, "
             f"{result['triangles']:,} triangles traced as triangles"]
    header = f"{'index':>5} {'object':<24} {'kind':<9} {'IoU':>8} {'judged':>8} {'differ':>6} {'nearer':>6} " \
             f"{'farther':>7} {'copl':>5} {'ties':>4} {'depth rel med':>13} {'p99':>9} {'max':>9} {'normal°face':>10}"
    lines.append(header)
    rows = list(result["objects"].items()) + [("all", result["overall"])]
    for key, m in rows:
        names = ",".join(m.get("names", [])) if key != "all" else "(every object)"
        lines.append(
            f"{key:>5} {names[:24]:<24} {kind_of(m) if key != 'all' else '':<9} {num(m['iou'], '.5f'):>8} "
            f"{num(m['judged_iou'] if key != 'all' else None, '.5f'):>8} {m['differing']:>6} "
            f"{m['nearer']:>6} {m['farther']:>7} {m['coplanar']:>5} {m['ties']:>4} "
            f"{num(m['depth_rel']['median'], '.2e'):>13} "
            f"{num(m['depth_rel']['p99'], '.2e'):>9} {num(m['depth_rel']['max'], '.2e'):>9} "
            f"{num(m['normal_deg_faces']['max'], '.4f'):>10}"
        )
    t = result["times"]
    lines.append(f"wall time: rtcore {t['rtcore_s']:.3f} s (export {t['rtcore_export_s']:.3f} s, render "
                 f"{t['rtcore_render_s']:.3f} s), Cycles {t['cycles_s']:.3f} s, ratio rtcore/Cycles "
                 f"{num(t['ratio'], '.2f')} ({result['threads']} thread(s) each)")
    o = result["overall"]
    lines.append(f"{o['differing']} of {o['pixels']} pixels see a different object ({o['nearer']} where rtcore "
                 f"sees nearer, {o['farther']} farther, {o['coplanar']} coplanar, {o['ties']} ties on shared edges)")
    if result.get("volumes"):
        lines.append(f"volumes, not drawn (Cycles' data passes never show one): {', '.join(result['volumes'])}")
    if "picture" in result:
        lines.append(f"picture: {result['picture']}")
    return lines + judge(result).lines()


def dumps(result: dict) -> str:
    """One JSON object on one line (NaN and inf as null)."""
    def clean(v):
        if isinstance(v, float) and not np.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple, set)):
            return [clean(x) for x in v]
        if isinstance(v, np.generic):
            return clean(v.item())
        return v
    return json.dumps(clean(result), sort_keys=True)
