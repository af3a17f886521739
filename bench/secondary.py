"""Secondary rays against Embree (issue 13: secondary rays >= 1/8 of Embree's throughput).

One benchmark mesh in front of the benchmark camera (:func:`bench.scenes.mesh_rays`); the
ray sets, all made once from rtcore's own nearest hits of the primary rays:

* ``primary``: the 640x480 camera rays;
* ``mirror``: one mirror bounce from every primary hit, ``R = D - 2 (D . N) N`` about the
  triangle's normal turned towards the eye;
* ``diffuse``: one cosine-weighted hemisphere direction (seeded) about that normal per hit
  (incoherent: neighbouring pixels' rays go anywhere).

Secondary rays start where :func:`rtcore.spawn.spawn_rays` puts them (off the surface,
``tmin`` as rtcore's renderer uses). Engines, timed alternately in one run on one core
(medians of ``repeat`` CPU seconds of the process, ``time.process_time``: on a shared machine
the wall clock counts the other jobs' time too; Embree's CPU time is that of all its threads,
so its figure is single-core throughput whether or not the process is pinned), nearest hits
of the same rays:

* ``per_ray``: the BVH's per-ray stack traversal (``tolerances.STREAM_LEVELS = 0``);
* ``stream``: the top ``STREAM_BENCH_LEVELS`` levels node-major (``rtcore.accel._stream``),
  then the per-ray stacks;
* ``auto``: what ``nearest`` chooses by itself (``tolerances.STREAM_MIN_RAYS``);
* ``embree``: embreex, one thread (its rays start at ``tnear = 0`` from the same origins).
"""

from __future__ import annotations

import time

import numpy as np

from bench.scenes import make_mesh, mesh_rays
from rtcore import accel, tolerances
from rtcore.rays import DEFAULT_OPTIONS, Rays
from rtcore.spawn import spawn_rays

ENGINES = ("per_ray", "stream", "auto", "embree")
#: Node-major top levels of the ``stream`` engine (``tolerances.STREAM_LEVELS`` is 0: off).
STREAM_BENCH_LEVELS = 6


def _secondary(mesh, primary: Rays, t, item, seed: int) -> dict[str, Rays]:
    """Mirror and diffuse rays from the primary hits ``t, item`` (N,)."""
    hit = np.isfinite(t)
    O, D = primary.origins[hit], primary.directions[hit]
    P = O + D * t[hit, None]
    N = mesh.face_normals[item[hit]]
    N = np.where((np.einsum("ij,ij->i", N, D) > 0)[:, None], -N, N)  # towards the eye
    mirror = D - 2.0 * np.einsum("ij,ij->i", D, N)[:, None] * N
    # Cosine-weighted hemisphere about N (Malley: a disc sample lifted to the hemisphere)
    rng = np.random.default_rng(seed)
    u1, u2 = rng.random(len(P)), rng.random(len(P))
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    a = np.where(np.abs(N[:, 0:1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    e1 = np.cross(N, a)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(N, e1)
    diffuse = (e1 * (r * np.cos(phi))[:, None] + e2 * (r * np.sin(phi))[:, None]
               + N * np.sqrt(np.maximum(0.0, 1.0 - u1))[:, None])
    return {"mirror": spawn_rays(P, mirror, N), "diffuse": spawn_rays(P, diffuse, N)}


def _embree_scene(mesh):
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, mesh.vertices[mesh.faces].astype(np.float32))
    return scene


def _engines(structure, scene, rays: Rays):
    """name -> a call tracing ``rays`` to their nearest hits (returning ``t`` (N,))."""
    pair_test_of = {}

    def rtcore(levels):
        def run():
            saved = tolerances.STREAM_LEVELS, tolerances.STREAM_MIN_RAYS
            if levels is not None:
                tolerances.STREAM_LEVELS, tolerances.STREAM_MIN_RAYS = levels, 0
            try:
                return structure.nearest(rays, pair_test_of["p"])[0]
            finally:
                tolerances.STREAM_LEVELS, tolerances.STREAM_MIN_RAYS = saved
        return run

    o, d = rays.origins.astype(np.float32), rays.directions.astype(np.float32)

    def embree():
        res = scene.run(o, d, output=1)
        t = np.asarray(res["tfar"], dtype=np.float64)
        t[np.asarray(res["geomID"]) < 0] = np.inf
        return t

    return pair_test_of, {"per_ray": rtcore(0), "stream": rtcore(STREAM_BENCH_LEVELS),
                          "auto": rtcore(None), "embree": embree}


def measure(log, quick: bool = False, repeat: int = 5) -> list[dict]:
    """Primary, mirror and diffuse rays through rtcore (per ray, stream, auto) and Embree.

    Returns one dict per (mesh, ray set):

    ``case`` str ("ico-80k mirror"); ``rays`` int (rays traced); ``hit_fraction`` float
    (rtcore's hits / rays); ``per_ray_s``, ``stream_s``, ``auto_s``, ``embree_s`` float
    (median CPU seconds, alternated in one run); ``per_ray_vs_embree``, ``stream_vs_embree``,
    ``auto_vs_embree`` float (throughput relative to Embree's: Embree's seconds / rtcore's);
    ``stream_vs_per_ray`` float (per-ray seconds / stream seconds); ``same`` bool (the stream
    and auto paths return the per-ray path's ``t`` and item, bit for bit).
    """
    from rtcore.shapes.mesh import Mesh  # noqa: F401  (the benchmark meshes)

    out = []
    names = ["ico-80k"] if quick else ["ico-80k", "rock-330k"]
    for name in names:
        mesh = make_mesh(name)
        lo, hi = mesh.triangle_bounds()
        structure = accel.build("bvh", lo, hi)
        scene = _embree_scene(mesh)
        primary = mesh_rays(name, 640, 480)
        t, item, _, _ = structure.nearest(primary, mesh.pair_test(DEFAULT_OPTIONS, primary))
        sets = {"primary": primary, **_secondary(mesh, primary, t, item, seed=20261216)}
        for label, rays in sets.items():
            pair_test_of, engines = _engines(structure, scene, rays)
            pair_test_of["p"] = mesh.pair_test(DEFAULT_OPTIONS, rays)
            engines["embree"]()  # Embree commits its BVH on the first call
            times = {k: [] for k in ENGINES}
            for _ in range(repeat):
                for key in ENGINES:
                    t0 = time.process_time()
                    engines[key]()
                    times[key].append(time.process_time() - t0)
            same = _same(structure, rays, pair_test_of["p"])
            med = {k: float(np.median(v)) for k, v in times.items()}
            row = {"case": f"{name} {label}", "rays": len(rays),
                   "hit_fraction": float(np.isfinite(engines["per_ray"]()).mean()),
                   **{f"{k}_s": med[k] for k in ENGINES},
                   **{f"{k}_vs_embree": med["embree"] / med[k] for k in ENGINES if k != "embree"},
                   "stream_vs_per_ray": med["per_ray"] / med["stream"], "same": same}
            log(f"secondary {row['case']}: {len(rays)} rays, hits {row['hit_fraction']:.2f}; vs Embree: "
                f"per ray {row['per_ray_vs_embree']:.3f}, stream {row['stream_vs_embree']:.3f}, "
                f"auto {row['auto_vs_embree']:.3f}; stream/per ray {row['stream_vs_per_ray']:.2f}x; "
                f"same: {same}")
            out.append(row)
    return out


def _same(structure, rays: Rays, pair_test) -> bool:
    """Whether the stream and auto paths give the per-ray path's ``t, item, u, v`` bit for bit."""
    saved = tolerances.STREAM_LEVELS, tolerances.STREAM_MIN_RAYS
    try:
        tolerances.STREAM_LEVELS, tolerances.STREAM_MIN_RAYS = 0, 0
        ref = structure.nearest(rays, pair_test)
        tolerances.STREAM_LEVELS, tolerances.STREAM_MIN_RAYS = STREAM_BENCH_LEVELS, 0
        got = structure.nearest(rays, pair_test)
    finally:
        tolerances.STREAM_LEVELS, tolerances.STREAM_MIN_RAYS = saved
    auto = structure.nearest(rays, pair_test)
    return all(np.array_equal(a, b) and np.array_equal(a, c) for a, b, c in zip(ref, got, auto))


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    measure(print, quick="--quick" in sys.argv)
