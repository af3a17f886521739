"""Path tracing (``mode="path"``): unidirectional paths with light sampling and multiple importance sampling.

Each primary ray starts a path; at every hit the material's closures
(:mod:`rtcore.bsdf`, flattened by :mod:`rtcore.bsdf.sampling`) are

- lit by next-event estimation: one sample of every light (:func:`rtcore.lights.sample`:
  point, spot, sun, area) with a shadow ray, and one of the world, a constant-colour
  environment light sampled cosine-weighted about the normal;
- sampled for the next direction (cosine-weighted diffuse, GGX visible normals, glass by
  its Fresnel; a Transparent closure passes straight on).

The world is reached both ways, so its two estimates are combined by the power heuristic
(``strategy="mis"``; ``"nee"`` or ``"bsdf"`` keep one, for tests). Lights are not in the
geometry, so only light sampling finds them; emitting surfaces only BSDF (and camera) rays.
Bounces follow Cycles' limits (:data:`DEFAULT_BOUNCES`: max, diffuse, glossy,
transmission; transparent :data:`TRANSPARENT_BOUNCES`): a lobe whose counter is full is not
sampled (its direct light still is). Russian roulette after :data:`ROULETTE_AFTER` bounces.
Vectorised over rays: the only loops are over bounces, lights and objects.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import lights, materials
from .bsdf import graph, sampling
from .rays import Rays, TraceOptions, dot, normalize
from .scene import Scene

#: Cycles' defaults: max, diffuse, glossy and transmission bounces
DEFAULT_BOUNCES = (12, 4, 4, 12)
#: Cycles' default transparent bounces
TRANSPARENT_BOUNCES = 8
#: Bounces before Russian roulette may end a path (Cycles' min bounce is 3)
ROULETTE_AFTER = 3
#: How the world's light is estimated
STRATEGIES = ("mis", "nee", "bsdf")


def hit_closures(scene: Scene, hits, D: NDArray):
    """The closures at ``hits`` (all hit) seen along ``D`` (n, 3).

    Returns
    -------
    table : :class:`~rtcore.bsdf.sampling.LobeTable`
    emission, transparent : (n, 3)
    N, Ng : (n, 3) shading and geometric normals on the incoming ray's side
    """
    from .shade import _hit_context, constant_surfaces

    n = len(hits.t)
    back = dot(hits.normal, D) > 0
    flip = np.where(back, -1.0, 1.0)[:, None]
    N, Ng = normalize(hits.shading_normal * flip), hits.normal * flip
    mu = np.clip(-dot(N, D), 1e-6, 1.0)
    graphs, of_object, _, varying = constant_surfaces(scene)
    emission, transparent, parts = np.zeros((n, 3)), np.zeros((n, 3)), []
    for k in np.unique(hits.obj):  # a loop over objects
        rows = np.flatnonzero(hits.obj == k)
        ctx = (_hit_context(scene.objects[k].shape, hits.subset(rows)) if k in varying
               else materials.HitContext(len(rows)))
        found = graph.closures(graphs[of_object[k]], ctx, mu[rows], back[rows])
        emission[rows], transparent[rows] = found.emission, found.transparent
        parts.append((rows, found))
    return sampling.LobeTable.of(n, parts), emission, transparent, N, Ng


def _local(v: NDArray, T: NDArray, B: NDArray, N: NDArray) -> NDArray:
    return np.stack([dot(v, T), dot(v, B), dot(v, N)], axis=1)


def _world(v: NDArray, T: NDArray, B: NDArray, N: NDArray) -> NDArray:
    return T * v[:, :1] + B * v[:, 1:2] + N * v[:, 2:]


def _visible(scene, options, P, Ng, L, distance, cast_shadow=True) -> NDArray:
    """(n,) bool: shadow rays from ``P`` along ``L`` reach ``distance`` unblocked."""
    from .spawn import spawn_rays

    if not cast_shadow or not len(P):
        return np.ones(len(P), bool)
    side = np.where((dot(Ng, L) >= 0)[:, None], Ng, -Ng)
    shadow = spawn_rays(P, L, side, rule=options.spawn, threshold=options.threshold)
    shadow.tmax = np.minimum(shadow.tmax, distance * (1 - 1e-9))
    return ~scene.occluded(shadow, options)


def world_pdf(N: NDArray, L: NDArray) -> NDArray:
    """(n,) the world's light-sampling density of directions ``L`` at normals ``N``: ``cos / π``."""
    return np.maximum(dot(N, L), 0.0) / np.pi


def power_heuristic(a: NDArray, b: NDArray) -> NDArray:
    """(n,) the weight ``a² / (a² + b²)`` of the strategy of density ``a`` (1 where ``b`` is 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(np.isinf(a), 1.0, a * a / (a * a + b * b))
    return np.where(b > 0, np.nan_to_num(w, nan=1.0), 1.0)


def direct_light(scene, options, rng, P, frame, Ng, wi, table, usable, strategy) -> NDArray:
    """(n, 3) light sampled at the hits ``P`` (n, 3): every light once, and the world
    (unless ``strategy == "bsdf"``), weighted by the power heuristic against the BSDF's
    density over its ``usable`` lobes (when ``strategy == "mis"``)."""
    T, B, N = frame
    n = len(P)
    out = np.zeros((n, 3))
    for light in scene.lights:
        color = np.asarray(light.color[:3], dtype=np.float64) * light.energy
        L, distance, factor = lights.sample(light, P, rng.random((n, 2)))
        f, _ = sampling.evaluate(table, wi, _local(L, T, B, N))
        go = (factor > 0) & (f.max(axis=1) > 0)
        if go.any():
            seen = _visible(scene, options, P[go], Ng[go], L[go], distance[go], getattr(light, "cast_shadow", True))
            out[np.flatnonzero(go)[seen]] += (f[go] * (np.pi * factor[go])[:, None] * color)[seen]
    if not n:
        return out
    # The world: cosine-weighted about the normal, radiance where the shadow ray escapes
    # (BSDF sampling alone still lights the directions no usable lobe can draw: the last bounce)
    L = lights.cosine_hemisphere(N, rng.random((n, 2)))
    pl = world_pdf(N, L)
    # (the lobes that cannot be sampled any more, a full bounce counter, are lit by light sampling alone)
    local = _local(L, T, B, N)
    f = sampling.evaluate(table, wi, local)[0]
    f_usable, pb = sampling.evaluate(table, wi, local, usable, only_usable=True)
    w = {"mis": power_heuristic(pl, pb), "nee": np.ones(n), "bsdf": (pb == 0).astype(np.float64)}[strategy]
    f = f_usable * w[:, None] + (f - f_usable)
    go = (pl > 0) & (f.max(axis=1) > 0)
    if go.any():
        seen = _visible(scene, options, P[go], Ng[go], L[go], np.full(go.sum(), np.inf))
        radiance = _background(scene) * (1.0 / np.maximum(pl, 1e-300))[:, None] * f
        out[np.flatnonzero(go)[seen]] += radiance[go][seen]
    return out


def _background(scene: Scene) -> NDArray:
    return np.asarray(scene.world.color[:3], dtype=np.float64) * scene.world.strength


def _usable(table, counts: NDArray, bounces) -> NDArray:
    """(L,) bool: lobes whose hit's bounce counters (n, 4: max, diffuse, glossy, transmission)
    leave room for one more bounce of their kind."""
    names = ("max", "diffuse", "glossy", "transmission")
    counter = np.array([names.index(sampling.COUNTER[k]) for k in sampling.KINDS])[table.kind]
    limits = np.asarray(bounces)
    c = counts[table.row]
    return (c[:, 0] < limits[0]) & (c[np.arange(len(counter)), counter] < limits[counter])


def _escaped(scene, state, miss, strategy) -> NDArray:
    """(m, 3) what the paths ``miss`` (bool, n) that left the scene bring back from the world."""
    pb, N_prev, D = state["pdf"][miss], state["N"][miss], state["D"][miss]
    pl = np.where(np.isinf(pb), 0.0, world_pdf(N_prev, D))
    if strategy == "mis":
        w = power_heuristic(pb, pl)
    elif strategy == "nee":
        w = (pl == 0).astype(np.float64)  # only what light sampling cannot reach
    else:
        w = np.ones(len(pb))
    return state["throughput"][miss] * _background(scene) * w[:, None]


def trace_paths(scene: Scene, rays: Rays, options: TraceOptions, hits=None, rng: np.random.Generator | None = None,
                bounces=DEFAULT_BOUNCES, strategy: str = "mis") -> NDArray:
    """(n, 4) RGBA: one path per primary ray of ``rays`` (n), alpha 1 where it hit.

    ``hits``: the primary rays' hits if already found; ``rng``: the paths' random numbers
    (default seeded 0); ``bounces``: (max, diffuse, glossy, transmission) limits;
    ``strategy``: how the world's light is found (:data:`STRATEGIES`)."""
    from .spawn import spawn_rays

    if strategy not in STRATEGIES:
        raise ValueError(f"strategy {strategy!r}: expected one of {', '.join(STRATEGIES)}")
    rng = rng if rng is not None else np.random.default_rng(0)
    n = len(rays)
    hits = hits if hits is not None else scene.intersect(rays, options)
    alpha = hits.hit.astype(np.float64)
    rgb = np.zeros((n, 3))
    state = {"pixel": np.arange(n), "throughput": np.ones((n, 3)), "pdf": np.full(n, np.inf),
             "N": np.zeros((n, 3)), "D": rays.directions, "counts": np.zeros((n, 4), np.int64),
             "transparent": np.zeros(n, np.int64)}
    for depth in range(sum(bounces) + TRANSPARENT_BOUNCES + 1):
        miss = ~hits.hit
        np.add.at(rgb, state["pixel"][miss], _escaped(scene, state, miss, strategy))
        state = {k: v[~miss] for k, v in state.items()}
        rays, hits = rays.subset(~miss), hits.subset(~miss)
        if not len(rays):
            break
        D = rays.directions
        P = rays.point(hits.t)
        table, emission, transparent, N, Ng = hit_closures(scene, hits, D)
        T, B = lights.frame(N)
        wi = _local(-D, T, B, N)
        usable = _usable(table, state["counts"], bounces)
        # Emission (camera and BSDF rays), then the lights
        local = emission + direct_light(scene, options, rng, P, (T, B, N), Ng, wi, table, usable, strategy)
        np.add.at(rgb, state["pixel"], state["throughput"] * local)
        # The next direction: straight through a Transparent closure, or from a lobe
        wo, weight, pdf, lobe = sampling.sample(table, wi, usable, rng.random((len(P), 4)))
        share = np.bincount(table.row, sampling.selection(table) * usable, len(P))
        passes = transparent.mean(axis=1) * (state["transparent"] < TRANSPARENT_BOUNCES)
        p_through = np.where(passes > 0, passes / np.maximum(passes + share, 1e-300), 0.0)
        through = rng.random(len(P)) < p_through
        with np.errstate(divide="ignore", invalid="ignore"):
            weight = np.where(through[:, None], transparent / p_through[:, None],
                              weight / (1.0 - p_through)[:, None])
        direction = np.where(through[:, None], D, _world(wo, T, B, N))
        pdf = np.where(through, np.inf, pdf)
        # Bounce counters, and Russian roulette after a few bounces
        kind = np.where(lobe >= 0, table.kind[np.maximum(lobe, 0)] if len(table.kind) else 0, 0)
        counted = ~through & (lobe >= 0)
        state["counts"][counted, 0] += 1
        for k, name in enumerate(sampling.KINDS):
            column = ("max", "diffuse", "glossy", "transmission").index(sampling.COUNTER[name])
            state["counts"][counted & (kind == k), column] += 1
        state["transparent"] += through
        throughput = state["throughput"] * np.nan_to_num(weight, nan=0.0, posinf=0.0)
        q = np.clip(throughput.max(axis=1), 0.0, 1.0)
        q = np.where(state["counts"][:, 0] >= ROULETTE_AFTER, q, 1.0)
        alive = (throughput.max(axis=1) > 0) & (rng.random(len(P)) < q)
        state.update(throughput=throughput / np.maximum(q, 1e-300)[:, None], pdf=pdf, N=N, D=direction)
        state = {k: v[alive] for k, v in state.items()}
        if not alive.any():
            break
        side = np.where((dot(Ng[alive], direction[alive]) >= 0)[:, None], Ng[alive], -Ng[alive])
        rays = spawn_rays(P[alive], direction[alive], side, rule=options.spawn, threshold=options.threshold)
        hits = scene.intersect(rays, options)
    return np.concatenate((rgb, alpha[:, None]), axis=1)
