"""compare --combined's renders: rtcore's path mode and Cycles, each in two seeded halves, in the Blender child.

:func:`combined_blend` is the Blender side (it runs where bpy is imported, the
headless child): it opens the .blend (scripts off), exports it as F12 does,
renders rtcore's path mode twice at ``samples / 2`` (seeds 1 and 2) and Cycles
twice at ``cycles_samples / 2`` (seeds 0 and 1), and returns the four pictures
with IndexOB and the object names. :func:`compare_combined` is the library call:
it runs that in a child process and returns the :class:`.combined.CombinedVerdict`
of :func:`.combined.judge_combined`. The user's .blend is never saved.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from . import BlendError
from .combined import PIXEL_SHARE, PIXEL_TOL, TOLERANCE, Z, CombinedVerdict, Estimate, judge_combined

#: What a ``--combined`` job carries besides compare's options.
COMBINED_OPTIONS = ("samples", "cycles_samples", "tolerance")
#: Default sample counts (rtcore, Cycles): the issue's goal figures are at 1024 and 4096.
SAMPLES, CYCLES_SAMPLES = 256, 1024


def _halves(samples: int, what: str) -> int:
    if int(samples) < 2 or int(samples) % 2:
        raise BlendError(f"--{what}={samples}: compare --combined renders two halves, give an even count >= 2")
    return int(samples) // 2


def configure(camera_obj, samples: int, threads: int, view_layer):
    """Cycles set (in memory) for Combined at ``samples``: compare's recipe (CPU, no denoising, no
    adaptive sampling), a 1 px box filter (the pixel rtcore's jittered samples cover), no clamping
    (rtcore does not clamp); returns ``scene.cycles``."""
    import bpy

    from .cycles import configure_cycles

    scene = bpy.context.scene
    configure_cycles(scene, camera_obj, threads, view_layer)
    c = scene.cycles
    c.samples = int(samples)
    c.pixel_filter_type, c.filter_width = "BOX", 1.0
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    return c


def cycles_halves(camera_obj, samples: int, threads: int, view_layer) -> tuple[list, np.ndarray, float]:
    """Cycles' Combined (H, W, 3) twice at ``samples / 2`` (seeds 0 and 1), IndexOB, wall seconds."""
    import bpy

    from rtcore.io.images import read_exr

    from .blendfile import quiet_stdout
    from .cycles import render_result

    scene = bpy.context.scene
    c = configure(camera_obj, _halves(samples, "cycles-samples"), threads, view_layer)
    pictures, index, seconds = [], None, 0.0
    with tempfile.TemporaryDirectory(prefix="rtcore-combined-") as tmp:
        for seed in (0, 1):
            c.seed = seed
            path = Path(tmp) / f"cycles{seed}.exr"
            start = time.perf_counter()
            with quiet_stdout():
                bpy.ops.render.render(write_still=False)
            seconds += time.perf_counter() - start
            render_result().save_render(filepath=str(path), scene=scene)
            passes = read_exr(path, layer=view_layer.name)
            pictures.append(np.asarray(passes["combined"], np.float64)[..., :3])
            index = np.rint(passes["index"]).astype(np.int64).reshape(pictures[-1].shape[:2])
    return pictures, index, seconds


def cycles_seconds(camera_obj, samples: int, threads: int, view_layer) -> tuple[float, float]:
    """Wall and CPU seconds (this process's, Cycles' threads included) of one Cycles render of
    Combined at ``samples`` (the speed at equal samples)."""
    import bpy

    from .blendfile import quiet_stdout

    configure(camera_obj, samples, threads, view_layer)
    start, cpu = time.perf_counter(), time.process_time()
    with quiet_stdout():
        bpy.ops.render.render(write_still=False)
    return time.perf_counter() - start, time.process_time() - cpu


def cached(cache_dir, key: str, render):
    """``render()``'s (pictures, index, seconds), kept in ``cache_dir/KEY.npz`` (None: not kept)."""
    if cache_dir is None:
        return render()
    path = Path(cache_dir) / f"{key}.npz"
    if path.exists():
        with np.load(path) as data:
            return [data["a"], data["b"]], data["index"], float(data["seconds"])
    pictures, index, seconds = render()
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".partial.npz")
    np.savez_compressed(partial, a=pictures[0], b=pictures[1], index=index, seconds=seconds)
    os.replace(partial, path)  # whole or not at all
    return pictures, index, seconds


def rtcore_halves(scene, camera, samples: int, bounces, threads: int) -> tuple[list, np.ndarray, float, float]:
    """rtcore's path-mode Combined (H, W, 3) twice at ``samples / 2`` (seeds 1 and 2), IndexOB, wall
    seconds and this process's CPU seconds (all of the render's with ``threads`` 1)."""
    from rtcore.render import render

    pictures, index, start, cpu = [], None, time.perf_counter(), time.process_time()
    for seed in (1, 2):
        out = render(scene, camera, ("combined", "index"), mode="path", samples=_halves(samples, "samples"),
                     bounces=bounces, seed=seed, workers=threads)
        pictures.append(np.asarray(out["combined"], np.float64)[..., :3])
        index = np.asarray(out["index"], np.int64)
    return pictures, index, time.perf_counter() - start, time.process_time() - cpu


def combined_blend(path, *, samples: int = SAMPLES, cycles_samples: int = CYCLES_SAMPLES, camera_name=None,
                   view_layer=None, width=None, height=None, percentage=None, threads: int = 1, cycles_cache=None,
                   time_cycles_at: int | None = None, framing_camera: bool = False, log=None, stage=None) -> dict:
    """Open ``path`` (scripts off) and render its Combined with rtcore's path mode and Cycles.

    ``framing_camera``: a scene without a camera is seen through :func:`.blendfile.framing_camera`.

    ``cycles_cache``: a directory keeping Cycles' halves (keyed by the file's hash, size,
    samples and Blender's version); ``time_cycles_at``: also time one Cycles render at
    that many samples (``times["cycles_at_s"]``: the speed at equal samples).

    Returns a dict: ``rtcore`` and ``cycles`` (two (H, W, 3) halves each), ``index``
    and ``cycles_index`` (H, W), ``names`` (pass index -> object name), ``samples``,
    ``cycles_samples``, ``bounces``, ``times``, ``resolution``, ``blender``, ``report``, ``view``
    (the file's colour management, :func:`.colour.view_settings`).
    """
    import bpy

    from ..settings import cycles_bounces
    from .blendfile import file_hash
    from .colour import view_settings
    from .bridge import object_facts
    from .compare import open_and_export

    stage = stage or (lambda key, text: None)
    path = Path(path)
    before, camera_obj, layer, _, exported = open_and_export(path, camera_name, view_layer, width, height,
                                                             percentage, stage, framing=framing_camera)
    scene, camera, report, export_s = exported
    scene.world.clamp_direct = scene.world.clamp_indirect = 0.0  # unclamped, as Cycles renders here
    scene.world.pixel_filter, scene.world.filter_width = "BOX", 1.0  # Cycles' filter here (cycles_settings)
    with bpy.context.temp_override(view_layer=layer):
        facts = object_facts(scene)
    bounces = cycles_bounces(bpy.context.scene)
    stage("rtcore", f"rendering rtcore's path mode, {samples} samples")
    rt, index, rt_s, rt_cpu = rtcore_halves(scene, camera, samples, bounces, threads)
    stage("cycles", f"rendering with Cycles, {cycles_samples} samples")
    key = f"{before[:16]}-{camera.width}x{camera.height}-{cycles_samples}-{bpy.app.version_string}".replace(" ", "")
    cy, cy_index, cy_s = cached(cycles_cache, key, lambda: cycles_halves(camera_obj, cycles_samples, threads, layer))
    # CPU seconds beside the wall's: on a shared machine the wall time is mostly waiting
    times = {"rtcore_s": rt_s, "rtcore_export_s": export_s, "cycles_s": cy_s}
    if threads == 1:
        times["rtcore_cpu_s"] = rt_cpu
    if time_cycles_at:
        stage("cycles", f"timing Cycles at {time_cycles_at} samples")
        times["cycles_at_s"], times["cycles_at_cpu_s"] = cycles_seconds(camera_obj, time_cycles_at, threads, layer)
    if file_hash(path) != before:
        raise BlendError(f"{path}: the file changed during the comparison (it must never be written)")
    names = {int(k): " / ".join(v["names"]) or f"index {k}" for k, v in facts.items()}
    return {"file": str(path), "rtcore": rt, "cycles": cy, "index": index, "cycles_index": cy_index,
            "names": names, "samples": int(samples), "cycles_samples": int(cycles_samples), "bounces": list(bounces),
            "resolution": [int(camera.width), int(camera.height)], "blender": bpy.app.version_string,
            "threads": int(threads), "report": report.lines(), "view": view_settings(bpy.context.scene),
            "times": {**times, "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}}


def combined_job(job: dict, log=None, stage=None) -> dict:
    """:func:`combined_blend` on a compare job dict with ``combined`` set, as the child runs it."""
    keys = ("samples", "cycles_samples", "view_layer", "width", "height", "percentage", "threads", "cycles_cache",
            "time_cycles_at", "framing_camera")
    options = {k: job[k] for k in keys if job.get(k) is not None}
    return combined_blend(job["scene"], camera_name=job.get("camera"), **options, log=log, stage=stage)


def verdict_of(result: dict, *, tolerance: float = TOLERANCE, pixel_tol: float = PIXEL_TOL,
               pixel_share: float = PIXEL_SHARE, z: float = Z) -> CombinedVerdict:
    """The verdict on a :func:`combined_blend` result (its figures in ``.result``, no pictures)."""
    rt = Estimate.from_halves(*result["rtcore"], result["samples"])
    cy = Estimate.from_halves(*result["cycles"], result["cycles_samples"])
    verdict = judge_combined(rt, cy, result["index"], result["names"], tolerance=tolerance, pixel_tol=pixel_tol,
                             pixel_share=pixel_share, z=z, cy_index=result["cycles_index"])
    verdict.result = {k: v for k, v in result.items() if k not in ("rtcore", "cycles", "index", "cycles_index")}
    verdict.result["verdict"] = verdict.to_json()
    verdict.pictures = (rt, cy)
    return verdict


def compare_combined(path, *, samples: int = SAMPLES, cycles_samples: int = CYCLES_SAMPLES,
                     tolerance: float = TOLERANCE, pixel_tol: float = PIXEL_TOL, pixel_share: float = PIXEL_SHARE,
                     camera: str | None = None, view_layer: str | None = None, width: int | None = None,
                     height: int | None = None, percentage: int | None = None, threads: int = 1,
                     cycles_cache=None, time_cycles_at: int | None = None, log=None) -> CombinedVerdict:
    """Render the .blend at ``path``'s Combined with rtcore's path mode and Cycles; the noise-aware verdict.

    Blender runs in a child process; errors are :class:`.BlendError` with one line.

    Parameters
    ----------
    path : path-like
        The .blend (never modified).
    samples, cycles_samples : int
        rtcore's and Cycles' samples per pixel (even: each renders two halves).
    tolerance, pixel_tol, pixel_share
        Object means within ``tolerance`` plus their confidence; ``pixel_share`` of the
        pixels within ``pixel_tol`` after a 5 x 5 blur (issue 20's goal: 0.02, 0.05, 0.95).
    camera, view_layer, width, height, percentage, threads
        As :func:`.compare.compare_with_cycles`.
    cycles_cache, time_cycles_at
        As :func:`combined_blend`.

    Returns
    -------
    CombinedVerdict
        ``.passed``, ``.failures()`` (object names, ``"pixels"``), ``.objects``, ``.lines()``,
        ``.result`` (times, sizes, settings).
    """
    from .compare import run_in_child

    _halves(samples, "samples"), _halves(cycles_samples, "cycles-samples")
    job = {"scene": str(path), "combined": True, "samples": samples, "cycles_samples": cycles_samples,
           "camera": camera, "view_layer": view_layer, "width": width, "height": height, "percentage": percentage,
           "threads": threads, "cycles_cache": None if cycles_cache is None else str(Path(cycles_cache).resolve()),
           "time_cycles_at": time_cycles_at}
    result = run_in_child(job, log=log)
    return verdict_of(result, tolerance=tolerance, pixel_tol=pixel_tol, pixel_share=pixel_share)


# -- the command line ---------------------------------------------------------------------


def add_options(parser) -> None:
    """``rtcore compare``'s ``--combined``, ``--samples``, ``--cycles-samples`` and ``--tolerance``."""
    from rtcore import options
    from rtcore.commandline import positive_int

    parser.add_argument("--combined", action="store_true",
                        help="compare the picture (rtcore's path mode at --samples, even, default "
                             f"{SAMPLES}, against Cycles' Combined) with a noise-aware verdict instead of the "
                             "data passes")
    options.add_options(parser, "samples")
    parser.add_argument("--cycles-samples", type=positive_int, default=CYCLES_SAMPLES, metavar="M",
                        help=f"with --combined: Cycles' samples per pixel, even (default {CYCLES_SAMPLES})")
    parser.add_argument("--tolerance", type=float, default=TOLERANCE, metavar="T",
                        help=f"with --combined: each object's mean within T plus its confidence "
                             f"(default {TOLERANCE})")


def cmd_combined(args, job: dict, log) -> int:
    """``rtcore compare --combined``: print the verdict (or ``--json``), exit 1 naming what differs."""
    from .compare import run_in_child
    from .summary import dumps

    job["samples"] = job.get("samples") or SAMPLES
    result = run_in_child(job, log=log, debug=args.debug)
    verdict = verdict_of(result, tolerance=args.tolerance)
    for line in result["report"]:
        log(line)
    if args.out:
        verdict.result["picture"] = str(write_picture(verdict, Path(args.out) / f"{Path(args.scene).stem}_combined.png"))
    times = result["times"]
    lines = verdict.lines() + [f"  times: rtcore {times['rtcore_s']:.1f} s, Cycles {times['cycles_s']:.1f} s "
                               f"({result['threads']} thread(s) each)"]
    print(dumps(verdict.result) if args.json else "\n".join(lines))
    if verdict.failures():
        log(f"error: {args.scene}: rtcore's Combined differs from Cycles' on {', '.join(verdict.failures())}")
        return 1
    return 0


def write_picture(verdict: CombinedVerdict, path: Path) -> Path:
    """``rtcore | Cycles | blurred error`` as one PNG (the file's colour management, as Blender saves a
    render, if the result has it, else a plain sRGB curve; the error 0 black, 10% white)."""
    import OpenImageIO as oiio

    from .colour import display_values
    from .combined import box_blur

    rt, cy = verdict.pictures
    view = verdict.result.get("view")

    def srgb(x):
        if view is not None:
            return display_values(x, view)
        x = np.clip(x, 0.0, 1.0)
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)

    a, b = box_blur(rt.mean), box_blur(cy.mean)
    error = np.abs(a - b).max(axis=2) / np.maximum(b.mean(axis=2), 1e-3)
    heat = np.repeat(np.clip(error / 0.1, 0, 1)[..., None], 3, axis=2)
    gap = np.ones((rt.mean.shape[0], 2, 3))
    canvas = np.concatenate([srgb(rt.mean), gap, srgb(cy.mean), gap, heat], axis=1).astype(np.float32)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = oiio.ImageBuf(oiio.ImageSpec(canvas.shape[1], canvas.shape[0], 3, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), canvas)
    if not buf.write(str(path)):
        raise BlendError(f"{path}: {buf.geterror()}")
    return path
