"""Scaling plot from the benchmark's JSON: trace and build time against triangle count.

Usage::

    python bench/plot.py BENCH.json [--out scaling.png]

Two log-log panels, one line per engine (rtcore structures, Embree, trimesh):
seconds to trace the whole frame (sampled engines scaled to the frame) and
seconds to build, against the number of triangles. Icospheres are joined by
lines; other meshes (the uneven "rock") are drawn as lone markers.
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
