"""rtcore's path mode beside Cycles' path tracer, one picture per .blend.

Run from the repository root::

    .venv/bin/python blend/side_by_side.py blend/demo.blend ../shared/realworld/*.blend

Each file is rendered twice at the same size, each in its own process (scripts
never run, the .blend never saved): by ``rtcore render X.blend --mode path``
(``--samples``, the file's Light Paths bounces; ``--mode trace`` for the
lecture's Whitted picture) and by Cycles (``--cycles-samples``, denoising off,
the file's colour management), one core each. The
two PNGs are put side by side, rtcore on the left, in
``docs/pictures/NAME.png``, and ``docs/side-by-side.md`` lists them with the
wall time of each engine. A file that fails in one engine gets a line saying
so, and the others go on.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

ROOT = Path(__file__).resolve().parents[1]

#: Renders Cycles' picture of argv[1] into argv[2], argv[3] pixels wide, with the file's own view settings.
CYCLES_SCRIPT = """
import os, sys
from rtcore_blender.headless import blendfile
path, out, width, samples = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
bpy = blendfile.import_bpy()
blendfile.open_blend(path)
blendfile.set_resolution(width, None)
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = samples
scene.cycles.use_denoising = False
scene.render.threads_mode, scene.render.threads = "FIXED", 1  # one core each
scene.render.use_compositing = False
scene.render.image_settings.file_format = "PNG"
scene.render.filepath = out
with blendfile.quiet_stdout():
    bpy.ops.render.render(write_still=True)
sys.stdout.flush()
os._exit(0)  # bpy's exit clean-up can hang on some files (drivers, fluids)
"""


def render_rtcore(path: Path, out: Path, width: int, samples: int, mode: str = "path") -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "rtcore", "render", str(path), "-o", str(out), "--mode", mode,
                    "--samples", str(samples), "--width", str(width), "-q"], check=True, capture_output=True,
                   text=True, timeout=1800)
    return time.perf_counter() - start


def render_cycles(path: Path, out: Path, width: int, samples: int) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", CYCLES_SCRIPT, str(path), str(out), str(width), str(samples)],
                   check=True, capture_output=True, text=True, timeout=1800)
    return time.perf_counter() - start


def side_by_side(left: Path, right: Path, out: Path, gap: int = 4) -> None:
    """``left | right`` on one white-separated RGB canvas (both PNGs of the same height)."""
    images = [oiio.ImageBuf(str(p)).get_pixels(oiio.FLOAT)[..., :3] for p in (left, right)]
    height = max(im.shape[0] for im in images)
    padded = [np.pad(im, ((0, height - im.shape[0]), (0, 0), (0, 0)), constant_values=1.0) for im in images]
    canvas = np.concatenate([padded[0], np.ones((height, gap, 3)), padded[1]], axis=1)
    spec = oiio.ImageSpec(canvas.shape[1], canvas.shape[0], 3, oiio.UINT8)
    buf = oiio.ImageBuf(spec)
    buf.set_pixels(oiio.ROI(), canvas.astype(np.float32))
    out.parent.mkdir(parents=True, exist_ok=True)
    if not buf.write(str(out)):
        raise OSError(f"{out}: {buf.geterror()}")


#: What the page says of each mode's picture.
PATH_NOTE = ("rtcore's path mode of that commit (docs/bsdf.md: what it does and does not yet), lights seen by "
             "the camera and the world's graph included; the file's pixel filter and clamps, as Cycles reads them (rows made before bfd3eab: a 1 px box, no clamping); "
             "the noise is rtcore's few samples.")
TRACE_NOTE = ("rtcore is a Whitted tracer (direct light, mirror and refraction, no indirect diffuse light), so "
              "Cycles' bounce light is what differs.")


#: Files rendered smaller than the page's size, ``name: (width, rtcore samples, why)``
SMALLER: dict[str, tuple[int, int, str]] = {}  # (none: lux_full_export_nofluid took 788 s at 128 px, 16 samples)


def render_row(path: Path, args) -> str:
    """Render ``path`` with both engines into ``args.out/NAME.png``; its table row (or why it failed)."""
    name = path.stem
    work = args.out / f".{name}"
    work.mkdir(parents=True, exist_ok=True)
    width, samples, why = SMALLER.get(name, (args.width, args.samples, None))
    cycles_samples = args.cycles_samples if why is None else max(1, args.cycles_samples * samples // args.samples)
    try:
        t_rt = render_rtcore(path, work / "rtcore.png", width, samples, args.mode)
        t_cy = render_cycles(path, work / "cycles.png", width, cycles_samples)
        side_by_side(work / "rtcore.png", work / "cycles.png", args.out / f"{name}.png")
        note = "" if why is None else f" ({width} px, rtcore {samples} and Cycles {cycles_samples} samples: {why})"
        made = page_commit(args.md) if earlier_rows(args.md, args) else None
        note += f" (made from {commit()})" if made not in (None, commit()) else ""
        return f"| {name}{note} | ![{name}](pictures/{name}.png) | {t_rt:.1f} s | {t_cy:.1f} s |"
    except subprocess.CalledProcessError as exc:
        reason = (exc.stderr or "").strip().splitlines()[-1:] or [f"status {exc.returncode}"]
        return f"| {name} | failed: {reason[0]} | | |"
    except subprocess.TimeoutExpired as exc:
        engine = "Cycles" if exc.cmd[1] == "-c" else "rtcore"
        return f"| {name} | {engine} timed out after {exc.timeout:.0f} s (a shared machine) | | |"
    finally:
        for p in work.glob("*"):
            p.unlink()
        work.rmdir()


def commit() -> str:
    """The short hash of the checked-out commit the pictures are made from (``+`` if the tree had
    changes), read once: the run's first look, whatever is committed while it renders."""
    global _COMMIT
    if _COMMIT is None:
        run = lambda *a: subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True).stdout.strip()  # noqa: E731
        _COMMIT = run("rev-parse", "--short", "HEAD") + (
            "+" if run("status", "--porcelain", "--untracked-files=no") else "")
    return _COMMIT


_COMMIT = None


def header(args, made: str | None = None) -> str:
    """The page above the table (what was run, from commit ``made`` (default: this run's), and what
    the pictures show)."""
    return (f"# rtcore {args.mode} | Cycles\n\nMade from commit {made or commit()}. "
            f"Left: `rtcore render X.blend --mode {args.mode} --samples "
            f"{args.samples}`; right: Cycles, {args.cycles_samples} samples, no denoising; {args.width} px wide, "
            "the file's colour management and Light Paths bounces, wall times on a shared machine, made by "
            f"`blend/side_by_side.py{' --mode trace' if args.mode == 'trace' else ''}`. "
            + (PATH_NOTE if args.mode == "path" else TRACE_NOTE) + "\n\n"
            "| file | rtcore \\| Cycles | rtcore | Cycles |\n|---|---|---:|---:|\n")


#: The page's hand-written part below the table starts at this line (kept when the table is remade).
NOTES = "<!-- notes: kept by blend/side_by_side.py -->"


def page_commit(md: Path) -> str | None:
    """The commit the page at ``md`` says it was made from (None: no page)."""
    found = re.search(r"Made from commit (\S+?)\. ", md.read_text()) if md.is_file() else None
    return found.group(1) if found else None


def earlier_rows(md: Path, args) -> dict[str, str]:
    """File name -> row of the page at ``md`` if it was made with the same settings, from whichever
    commit (else none); rows below the table's notes are not rows."""
    made = page_commit(md)
    if made is None or not md.read_text().startswith(header(args, made)):
        return {}
    lines = md.read_text()[len(header(args, made)):].split(NOTES)[0].splitlines()
    return {line.split("|")[1].split()[0]: line for line in lines if line.startswith("| ")}


def write_page(md: Path, args, rows: dict[str, str]) -> None:
    """The page: the header (the commit of the page's earlier rows if there are), one row per file
    (``demo`` first, then by name) and the page's notes below the table, kept."""
    order = sorted(rows, key=lambda name: (name != "demo", name))
    made = page_commit(md) if earlier_rows(md, args) else None
    text = md.read_text() if md.is_file() else ""
    notes = "\n" + text[text.index(NOTES):] if NOTES in text else ""
    partial = md.with_suffix(".partial")
    partial.write_text(header(args, made) + "\n".join(rows[name] for name in order) + "\n" + notes)
    os.replace(partial, md)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", type=Path)
    parser.add_argument("--width", type=int, default=128)
    parser.add_argument("--samples", type=int, default=16, help="rtcore's samples per pixel (default 16)")
    parser.add_argument("--mode", choices=("path", "trace"), default="path", help="rtcore's mode (default path)")
    parser.add_argument("--cycles-samples", type=int, default=128)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "pictures")
    parser.add_argument("--md", type=Path, default=ROOT / "docs" / "side-by-side.md")
    args = parser.parse_args(argv)
    commit()  # the commit the renders start from, before anything is committed while they run
    made = {}
    for path in args.files:
        made[path.stem] = render_row(path, args)
        print(made[path.stem], flush=True)
        # After each file (a stopped run keeps what it made), over the page's rows as they are now
        # (same settings: another run may have added some meanwhile)
        write_page(args.md, args, earlier_rows(args.md, args) | made)
    return 0


if __name__ == "__main__":
    sys.exit(main())
