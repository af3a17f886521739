"""Scaling plot from the benchmark's JSON: trace and build time against triangle count.

Usage::

    python bench/plot.py BENCH.json [--out scaling.png] [--ratios ratios.png]

Two log-log panels, one line per engine (rtcore structures, Embree, trimesh):
seconds to trace the whole frame (sampled engines scaled to the frame) and
seconds to build, against the number of triangles. Icospheres are joined by
lines; other meshes (the uneven "rock") are drawn as lone markers. ``--ratios`` also draws
issue 13's ratio goals as bars against their targets: ``render()`` over one trace call per
mesh, and rtcore over Cycles per ``.blend`` scene (when the report has those cases).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("json", help="file written by bench/run.py --json")
    parser.add_argument("--out", default="scaling.png", help="PNG to write")
    parser.add_argument("--ratios", metavar="PNG", help="also draw issue 13's ratio goals to this PNG")
    args = parser.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    try:
        report = json.loads(Path(args.json).read_text())
    except (OSError, ValueError) as exc:
        print(f"{args.json}: cannot read the benchmark JSON ({exc})", file=sys.stderr)
        return 1

    series = {}
    for mesh in report["meshes"]:
        for r in mesh["results"]:
            series.setdefault(r["engine"], []).append((mesh["triangles"], mesh["mesh"], r))

    fig, (ax_t, ax_b) = plt.subplots(1, 2, figsize=(12, 5))
    for i, (engine, rows) in enumerate(sorted(series.items())):
        color = f"C{i}"
        ico = sorted((n, r) for n, name, r in rows if name.startswith("ico"))
        other = [(n, r) for n, name, r in rows if not name.startswith("ico")]
        for ax, key in ((ax_t, "trace_s_frame"), (ax_b, "build_s")):
            if ico:
                ax.plot([n for n, _ in ico], [max(r[key], 1e-5) for _, r in ico], "o-",
                        color=color, label=engine)
            if other:
                ax.plot([n for n, _ in other], [max(r[key], 1e-5) for _, r in other], "s",
                        color=color, mfc="none", label=None if ico else engine)
    frame = f"{report['width']}×{report['height']}"
    ax_t.set_title(f"Trace time of one {frame} frame (one core)")
    ax_t.set_ylabel("seconds (sampled engines scaled)")
    ax_b.set_title("Build time")
    ax_b.set_ylabel("seconds")
    for ax in (ax_t, ax_b):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("triangles (circles: icospheres, squares: rock)")
        ax.grid(True, which="both", alpha=0.3)
    ax_t.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    if args.ratios:
        ratio_bars(plt, report, args.ratios)
    return 0


def ratio_bars(plt, report: dict, out: str) -> None:
    """Bars of ``render()`` / one call (target 1.10) and rtcore / Cycles per .blend (target 1.0)."""
    panels = [(f"render() / one trace call (CPU), {r.get('mesh', r['case'])}", r["ratio"], 1.10)
              for r in report.get("render_path") or []]
    panels += [(f"rtcore / Cycles, {r['scene']} ({r['triangles']:,} tris)", r["ratio"], 1.0)
               for r in report.get("cycles_blend") or []]
    if not panels:
        print(f"{out}: no render_path or cycles_blend rows in the report, nothing drawn")
        return
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(panels) + 1.2))
    y = range(len(panels))
    ax.barh(y, [v for _, v, _ in panels], color=["C2" if v <= t else "C3" for _, v, t in panels])
    for k, (_, v, t) in enumerate(panels):
        ax.plot([t, t], [k - 0.4, k + 0.4], "k-", lw=1.5)
        ax.text(v, k, f" {v:.2f}", va="center", fontsize=8)
    ax.set_yticks(list(y), [label for label, _, _ in panels], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("ratio (black tick: the goal's bound; green: met)")
    ax.set_title("Issue 13: ratio goals")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    sys.exit(main())
