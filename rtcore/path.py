"""Path tracing (``mode="path"``): unidirectional paths with light sampling and multiple importance sampling.

Each primary ray starts a path (more than one sample a pixel: drawn through the film's pixel filter,
``World.pixel_filter``/``filter_width``, as Cycles does: :mod:`rtcore.pixel_filter`); at every hit the material's closures
(:mod:`rtcore.bsdf`, flattened by :mod:`rtcore.bsdf.sampling`) are

- lit by next-event estimation: one sample of every light (:func:`rtcore.lights.sample`:
  point, spot, sun, area) with a shadow ray, and one of the world (:mod:`rtcore.world`:
  a colour, sampled cosine-weighted about the normal, or an environment texture, sampled by
  its brightness: :class:`rtcore.world.TextureSampler`);
- sampled for the next direction (cosine-weighted diffuse, GGX visible normals, glass by
  its Fresnel; a Transparent closure passes straight on).

Lights are seen as Cycles draws them (:func:`rtcore.lights.intersect`: an area light's
front, a point light's disk or sphere, a sun's disc): camera and BSDF rays that pass one
add its radiance and go on (Cycles' lights block nothing), each ray type only where the
light's ray visibility allows it (its light sampling likewise only lights the lobes of
the visible types). The world is seen by every ray that leaves the scene. A light or the
world reached both ways has its two estimates combined by the power heuristic
(``strategy="mis"``; ``"nee"`` or ``"bsdf"`` keep one, for tests). Emitting meshes of a
constant material are lights too (:mod:`rtcore.mesh_lights`: a point on them sampled at every
hit, MIS against BSDF rays finding them); other emitting surfaces are found by BSDF (and
camera) rays only.

Film transparency (``scene.world.film_transparent``): the world seen by camera rays
(straight or through Transparent closures) is left out and Combined's alpha is ``1 −``
what of it the camera saw; otherwise alpha is 1 everywhere, as Cycles.

Bounces follow Cycles' limits (:data:`DEFAULT_BOUNCES`: max, diffuse, glossy,
transmission; transparent: the world's ``transparent_bounces``, the file's) as Cycles counts them
(``kernel/integrator/path_state.h``, ``path_state_next``): a bounce that brings its kind's
counter, or the total, past its setting ends the path at the next surface, which adds only its
emission (no light sampling, no further bounce; Transparent closures are still passed
through); a pass through a Transparent closure that brings the transparent count to its
setting ends the path at the next surface too, without passing through it
(``PATH_RAY_TERMINATE_ON_NEXT_SURFACE``: its emission only, no passes written). Russian roulette as Cycles' ``path_state_continuation_probability``: after
:data:`ROULETTE_AFTER` bounces (:data:`TRANSPARENT_ROULETTE_AFTER` transparent ones) a path
goes on with probability ``min(sqrt(max |throughput|), 1)`` (:func:`continuation_probability`).
Glossy lobes met after a diffuse (wide) bounce are blurred as Cycles' Filter Glossy does
(:data:`BLUR_GLOSSY`), which Cycles uses by default. The light passes (:class:`Parts`) split the same contributions as Cycles does.
Cycles' Clamp Direct and Indirect (``World.clamp_direct``, ``clamp_indirect``) scale each path
contribution down as Cycles' film does (:func:`clamp_factor`); Blender's default clamps indirect
light at 10 (``rtcore compare --combined`` turns both off, as it does for Cycles).
Material graphs see the ray that hits as Cycles' Light Path node does (:func:`light_path_values`:
its last scattering's kind and the path's bounce counts), not a camera ray's first hit.
The random numbers are Cycles' Sobol-Burley pattern (:mod:`rtcore.sampling_pattern`,
:data:`SAMPLING_PATTERN`): every draw of a bounce (a pixel offset, each light's point, the
world's direction, a lobe and its direction, Russian roulette) is its own 4D set, stratified over
the pixel's samples, so a dark corner lit through a bounce off a small sunlit patch gets its
samples spread over that patch instead of clumped by chance.
Vectorised over rays: the only loops are over bounces, lights and objects.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import lights, materials, mesh_lights, pixel_filter, sampling_pattern, see_through
from . import world as world_module
from .bsdf import graph, sampling
from .passes import PASSES
from .rays import Rays, TraceOptions, dot, normalize
from .scene import Scene

#: Paths traced together (a tile's samples go in wavefronts of about this many paths: each
#: bounce's work is one set of array operations for all of them)
WAVEFRONT_PATHS = 32768
#: Cycles' defaults: max, diffuse, glossy and transmission bounces
DEFAULT_BOUNCES = (12, 4, 4, 12)
#: The bounce counters of a path (its ``counts`` columns), in the order of the limits
COUNTERS = ("max", "diffuse", "glossy", "transmission")
#: Each lobe kind's counter (its column in ``counts``); a glass lobe's reflection spends the
#: glossy one (:func:`_counter_column`)
COUNTER_COLUMN = np.array([COUNTERS.index(sampling.COUNTER[k]) for k in sampling.KINDS])
#: A bounce's shadow rays of every light, the emitting meshes and the world in one occlusion
#: call (:class:`ShadowBatch`); False: one call per light (the twin the tests compare it with)
BATCH_SHADOW_RAYS = True
#: Cycles' default transparent bounces (a scene's own: ``World.transparent_bounces``)
TRANSPARENT_BOUNCES = see_through.TRANSPARENT_BOUNCES
#: Bounces (and transparent bounces) a path makes before Russian roulette may end it: Cycles'
#: kernel ``min_bounce`` and ``transparent_min_bounce``, Min Light Bounces and Min Transparent
#: Bounces (default 0) plus one (``scene/integrator.cpp``)
ROULETTE_AFTER = 1
TRANSPARENT_ROULETTE_AFTER = 1
#: Cycles' Filter Glossy (``scene.cycles.blur_glossy``, Light Paths > Caustics), its default 1:
#: after a bounce of density ``p`` (the least so far), glossy lobes are at least
#: ``sqrt(1 − p / blur_glossy) / 2`` rough (GGX alpha) where ``p < blur_glossy``; 0 turns it off
BLUR_GLOSSY = 1.0
#: How the world's and the lights' light is estimated
STRATEGIES = ("mis", "nee", "bsdf")
#: Where a render's random numbers come from (:func:`render_samples`): ``"sobol_burley"``, Cycles'
#: pattern (:mod:`rtcore.sampling_pattern`: each pixel's samples stratified in every draw);
#: ``"random"``, independent numbers after a jittered grid of pixel offsets (the plain Monte Carlo
#: of the lecture, the twin the tests compare it with)
SAMPLING_PATTERNS = ("sobol_burley", "random")
SAMPLING_PATTERN = "sobol_burley"
#: The ray types of :data:`rtcore.lights.RAY_TYPES` by number: what the path's last scattering was
CAMERA, DIFFUSE, GLOSSY, TRANSMISSION = range(4)
#: The class (diffuse, glossy, transmission) of the light each lobe kind scatters, for the passes
KIND_CLASS = {"diffuse": 0, "translucent": 0, "reflection": 1, "glass": 2, "velvet": 1}
#: The ray type (diffuse, glossy, transmission) a bounce of each kind makes (Cycles' sampled label;
#: a velvet lobe's is diffuse: ``LABEL_REFLECT | LABEL_DIFFUSE``)
KIND_RAY = {"diffuse": 0, "translucent": 0, "reflection": 1, "glass": 2, "velvet": 0}
#: The light passes' prefixes by class
CLASSES = ("diff", "gloss", "trans")
#: Cycles' path flags (``PATH_RAY_*``) of a path's last scattering that the Light Path node reads,
#: as bits of its ``flags`` (a camera ray's until it scatters; a Transparent closure keeps them)
RAY_FLAGS = {"Is Camera Ray": 1, "Is Reflection Ray": 2, "Is Transmission Ray": 4, "Is Diffuse Ray": 8,
             "Is Glossy Ray": 16, "Is Singular Ray": 32}
#: The Light Path node's depths and the path counters they read (a ``counts`` column, or ``transparent``)
RAY_DEPTHS = {"Ray Depth": 0, "Diffuse Depth": 1, "Glossy Depth": 2, "Transmission Depth": 3,
              "Transparent Depth": "transparent"}


class Parts:
    """Per primary ray (n), the light passes of Cycles' ``film_write_*``: ``emit`` (emission and
    lights seen before any scattering), ``env`` (the world seen so), ``diffdir``, ``diffind``,
    ``glossdir``, ``glossind``, ``transdir``, ``transind`` (light through the first scattering's
    diffuse, glossy or transmission part: direct when it arrives right after it, indirect after
    more), the first scattering's colours ``diffcol``, ``glosscol``, ``transcol`` (for the division) and ``ao``,
    each (n, 3), undivided."""

    #: The light passes of the pass table and the colours they are divided by
    NAMES = tuple(dict.fromkeys([name for name, row in PASSES.items() if row.light]
                                + [row.divided_by for row in PASSES.values() if row.light and row.divided_by]))

    def __init__(self, n: int, rng: np.random.Generator | None = None):
        for name in self.NAMES:
            setattr(self, name, np.zeros((n, 3)))
        #: The AO rays' random numbers (their own: the paths' are the same with or without passes)
        self.rng = rng if rng is not None else np.random.default_rng(1)

    def add_light(self, pixel, stage, split, value):
        """Add ``value`` (m, 3) arriving after ``stage`` (m,) scatterings at rays ``pixel`` (m,), split
        (m, 3 classes, 3) by class from the first scattering on (``split`` None at stage 0)."""
        for s, names in ((1, [c + "dir" for c in CLASSES]), (2, [c + "ind" for c in CLASSES])):
            rows = (stage == s) if s == 1 else (stage >= 2)
            if split is not None and rows.any():
                for c, name in enumerate(names):
                    np.add.at(getattr(self, name), pixel[rows], split[rows, c] * value[rows])


def light_path_values(state: dict) -> dict:
    """The Light Path node's outputs (name -> (n,)) for the rays of the paths ``state``: their
    last scattering's kind (:data:`RAY_FLAGS`) and their bounce counts (:data:`RAY_DEPTHS`), as
    Cycles' ``svm_node_light_path`` reads the path state at a surface."""
    out = {name: ((state["flags"] & bit) > 0).astype(np.float64) for name, bit in RAY_FLAGS.items()}
    for name, column in RAY_DEPTHS.items():
        counts = state["transparent"] if column == "transparent" else state["counts"][:, column]
        out[name] = counts.astype(np.float64)
    return out


def _scattering_flags(kind: NDArray, refracted: NDArray, singular: NDArray) -> NDArray:
    """(n,) the :data:`RAY_FLAGS` bits of bounces of lobe ``kind`` (n,) that went through the surface
    or not (``refracted``), from a singular lobe or not, as Cycles' ``path_state_next`` sets them."""
    diffuse = np.isin(kind, [sampling.KINDS.index(k) for k in ("diffuse", "translucent", "velvet")])
    side = np.where(refracted, RAY_FLAGS["Is Transmission Ray"], RAY_FLAGS["Is Reflection Ray"])
    lobe = np.where(diffuse, RAY_FLAGS["Is Diffuse Ray"],
                    RAY_FLAGS["Is Glossy Ray"] | np.where(singular, RAY_FLAGS["Is Singular Ray"], 0))
    return side | lobe


def hit_closures(scene: Scene, hits, D: NDArray, light_path: dict | None = None):
    """The closures at ``hits`` (all hit) seen along ``D`` (n, 3), by rays of the Light Path
    values ``light_path`` (name -> (n,); None: camera rays', :func:`light_path_values`).

    Returns
    -------
    table : :class:`~rtcore.bsdf.sampling.LobeTable`
    emission, transparent : (n, 3)
    N, Ng, Ns : (n, 3) shading (the material's), geometric and smoothed (before the material's
        Normal inputs) normals on the incoming ray's side
    """
    from .shade import _hit_context, constant_surfaces, material_normals

    n = len(hits.t)
    back = dot(hits.normal, D) > 0
    flip = np.where(back, -1.0, 1.0)[:, None]
    N, Ng = normalize(material_normals(scene, hits, D) * flip), hits.normal * flip
    Ns = normalize(hits.shading_normal * flip)  # (what a Geometry node's Normal reads: before the material's)
    mu = np.clip(-dot(N, D), 1e-6, 1.0)
    length = hits.t * np.sqrt(dot(D, D))
    graphs, of_object, _, varying = constant_surfaces(scene)
    emission, transparent, parts = np.zeros((n, 3)), np.zeros((n, 3)), []
    # Objects whose graph varies per hit one by one; the others' hits by graph (one call per material)
    per_hit = np.isin(hits.obj, varying)
    groups = [(graphs[of_object[k]], np.flatnonzero(hits.obj == k), k) for k in np.unique(hits.obj[per_hit])]
    material = of_object[hits.obj]
    groups += [(graphs[g], np.flatnonzero(~per_hit & (material == g)), None) for g in np.unique(material[~per_hit])]
    for surface, rows, k in groups:  # a loop over objects and materials
        ctx = (_hit_context(scene.objects[k].shape, hits.subset(rows), scene.objects[k]) if k is not None
               else materials.HitContext(len(rows)))
        ray = None if light_path is None else {name: v[rows] for name, v in light_path.items()}
        ctx = ctx.seen(Ns[rows], Ng[rows], normalize(-D[rows]), back[rows], length[rows], ray)
        found = graph.closures(surface, ctx, mu[rows], back[rows])
        emission[rows], transparent[rows] = found.emission, found.transparent
        parts.append((rows, found))
    return sampling.LobeTable.of(n, parts), emission, transparent, N, Ng, Ns


def _local(v: NDArray, T: NDArray, B: NDArray, N: NDArray) -> NDArray:
    return np.stack([dot(v, T), dot(v, B), dot(v, N)], axis=1)


def _world(v: NDArray, T: NDArray, B: NDArray, N: NDArray) -> NDArray:
    return T * v[:, :1] + B * v[:, 1:2] + N * v[:, 2:]


def _shadow_rays(options, P, Ng, L, distance) -> Rays:
    """Shadow rays from ``P`` (n, 3) along ``L`` (n, 3), leaving on ``L``'s side of ``Ng``, ending
    just short of ``distance`` (n,)."""
    from .spawn import spawn_rays

    side = np.where((dot(Ng, L) >= 0)[:, None], Ng, -Ng)
    shadow = spawn_rays(P, L, side, rule=options.spawn, threshold=options.threshold)
    shadow.tmax = np.minimum(shadow.tmax, distance * (1 - 1e-9))
    return shadow


def _visible(scene, options, P, Ng, L, distance) -> NDArray:
    """(n, 3) what shadow rays from ``P`` along ``L`` to ``distance`` let through (:func:`shadow_transmission`)."""
    if not len(P):
        return np.ones((0, 3))
    return shadow_transmission(scene, options, _shadow_rays(options, P, Ng, L, distance))


def shadow_light_path(n: int) -> dict:
    """The Light Path node's outputs (name -> (n,)) on a shadow ray, as Cycles evaluates a surface a
    shadow ray meets (``PATH_RAY_VISIBILITY_SHADOW`` alone): Is Shadow Ray 1, the rest 0 (the depths
    too: rtcore's shadow rays do not carry their path's counts)."""
    out = {name: np.zeros(n) for name in list(RAY_FLAGS) + list(RAY_DEPTHS)}
    out["Is Shadow Ray"] = np.ones(n)
    return out


def shadow_transmission(scene, options, shadow: Rays) -> NDArray:
    """(m, 3) what of the light reaches the origins of ``shadow`` rays (m): 0 or 1 where no material
    of the scene lets light through (one any-hit query), else Cycles' transparent shadows
    (:func:`rtcore.see_through.shadow_transmission`: each surface's Transparent closures seen by a
    shadow ray, at most the world's ``transparent_bounces`` of them; the count a path has already
    spent is not taken off)."""
    casters = see_through.shadow_casters(scene)
    if not casters.any():
        return (~scene.occluded(shadow, options)).astype(np.float64)[:, None] * np.ones(3)

    def transparency(hits, D):
        return hit_closures(scene, hits, D, shadow_light_path(len(hits.t)))[2]

    limit = getattr(scene.world, "transparent_bounces", TRANSPARENT_BOUNCES)
    return see_through.shadow_transmission(scene, shadow, options, transparency, limit, casters)


class ShadowBatch:
    """A bounce's shadow rays, gathered from every light, the emitting meshes and the world
    and traced in one query (:data:`BATCH_SHADOW_RAYS`; each ray's verdict does not depend on the
    rays traced with it, so the picture is the same either way): each light's light (m, 3 classes,
    3) is added to ``out`` at its rows times what of it its ray lets through (:func:`shadow_transmission`)."""

    def __init__(self, scene, options, out: NDArray):
        self.scene, self.options, self.out, self.jobs = scene, options, out, []

    def add(self, rows, P, Ng, L, distance, light, cast_shadow=True) -> None:
        """Queue the light ``light`` (m, 3, 3) reaching rows ``rows`` (m,) from ``P`` along ``L``."""
        if not len(rows):
            return
        if not cast_shadow:
            self.out[rows] += light
            return
        shadow = _shadow_rays(self.options, P, Ng, L, distance)
        if not BATCH_SHADOW_RAYS:  # the obvious twin: one call per light
            self.out[rows] += light * shadow_transmission(self.scene, self.options, shadow)[:, None, :]
            return
        self.jobs.append((rows, shadow, light))

    def resolve(self) -> NDArray:
        """Trace the queued rays at once; ``out`` with their light added."""
        if self.jobs:
            rays = [shadow for _, shadow, _ in self.jobs]
            batch = Rays(np.concatenate([r.origins for r in rays]), np.concatenate([r.directions for r in rays]),
                         np.concatenate([r.tmin for r in rays]), np.concatenate([r.tmax for r in rays]))
            seen = shadow_transmission(self.scene, self.options, batch)
            for (rows, _, light), part in zip(self.jobs, np.split(seen, np.cumsum([len(r) for r in rays])[:-1])):
                self.out[rows] += light * part[:, None, :]
            self.jobs = []
        return self.out


def world_pdf(N: NDArray, L: NDArray, world=None) -> NDArray:
    """(n,) the world's light-sampling density of directions ``L`` at normals ``N``: its texture's
    (:class:`rtcore.world.TextureSampler`) or ``cos / π``."""
    found = world_module.sampler(world) if world is not None else None
    if found is not None:
        return found.pdf(L)
    return np.maximum(dot(N, L), 0.0) / np.pi


def _world_sample(world, N: NDArray, rng) -> tuple[NDArray, NDArray]:
    """``(L (n, 3), pdf (n,))``: one light-sampling direction of the world per normal ``N``."""
    found = world_module.sampler(world)
    if found is not None:
        return found.sample(rng.random((len(N), 4)))
    L = lights.cosine_hemisphere(N, rng.random((len(N), 2)))
    return L, world_pdf(N, L)


def power_heuristic(a: NDArray, b: NDArray) -> NDArray:
    """(n,) the weight ``a² / (a² + b²)`` of the strategy of density ``a`` (1 where ``b`` is 0)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        w = np.where(np.isinf(a), 1.0, a * a / (a * a + b * b))
    return np.where(b > 0, np.nan_to_num(w, nan=1.0), 1.0)


def _light_weight(pl: NDArray, pb: NDArray, strategy: str) -> NDArray:
    """(n,) the weight of a light sample of density ``pl`` (``inf``: a point or sharp sun no ray
    finds) against the BSDF's ``pb`` (n,)."""
    if strategy == "mis":
        return power_heuristic(pl, pb)
    return np.ones(len(pl)) if strategy == "nee" else ((pb == 0) | np.isinf(pl)).astype(np.float64)


def _hit_weight(pb: NDArray, pl: NDArray, strategy: str) -> NDArray:
    """(n,) the weight of a BSDF (or camera, ``pb`` inf) ray of density ``pb`` finding a light
    that light sampling draws with density ``pl``."""
    if strategy == "mis":
        return power_heuristic(pb, pl)
    return ((pl == 0) | np.isinf(pb)).astype(np.float64) if strategy == "nee" else np.ones(len(pb))


def _lit_lobes(table, light) -> NDArray:
    """(L,) bool: the lobes ``light`` lights, by its ray visibility (diffuse, glossy)."""
    kinds = [k for k, name in enumerate(sampling.KINDS)
             if lights.visible_to(light, ("diffuse", "diffuse", "glossy", "transmission", "glossy")[k])]
    return np.isin(table.kind, kinds)


def _weighted_light(table, wi, local, usable, lit, pl, strategy) -> NDArray:
    """(n, 3 classes, 3): the lobes ``lit`` (L,) at directions ``local`` (n, 3) by class, weighted
    against BSDF sampling (light density ``pl``, n); lobes not ``usable`` (L,) (their path ends
    at this hit) are not lit."""
    v, p = sampling.lobe_values(table, wi, local)
    pb = sampling.mixture_pdf(table, p, usable)
    w = _light_weight(pl, pb, strategy)[table.row]
    weight = w * (lit & usable & ~table.singular())
    classes = np.array([KIND_CLASS[k] for k in sampling.KINDS])[table.kind]
    out = np.zeros((table.n, 3, 3))
    np.add.at(out, (table.row, classes), v * weight[:, None])
    return out


def direct_light(scene, options, rng, P, frame, Ng, wi, table, usable, strategy) -> NDArray:
    """(n, 3 classes, 3) light sampled at the hits ``P`` (n, 3) by class of lobe (diffuse, glossy,
    transmission): every light once and the world, each weighted by the power heuristic against
    the BSDF's density over its ``usable`` lobes where rays can find it too (``strategy``); their
    shadow rays traced together (:class:`ShadowBatch`)."""
    T, B, N = frame
    n = len(P)
    shadows = ShadowBatch(scene, options, np.zeros((n, 3, 3)))
    everything = np.ones(len(table.row), bool)
    for light in scene.lights:
        color = np.asarray(light.color[:3], dtype=np.float64) * light.energy
        L, distance, factor = lights.sample(light, P, rng.random((n, 2)))
        pl = lights.intersect(light, P, L)[2] if lights.hittable(light) else np.full(n, np.inf)
        f = _weighted_light(table, wi, _local(L, T, B, N), usable, _lit_lobes(table, light), pl, strategy)
        rows = np.flatnonzero((factor > 0) & (f.max(axis=(1, 2)) > 0))
        shadows.add(rows, P[rows], Ng[rows], L[rows], distance[rows],
                    f[rows] * (np.pi * factor[rows])[:, None, None] * color, getattr(light, "cast_shadow", True))
    if not n:
        return shadows.out
    _emitting_meshes(scene, rng, P, frame, Ng, wi, table, usable, strategy, shadows)
    # The world: by its texture's brightness (or cosine-weighted about the normal), radiance where
    # the shadow ray escapes (BSDF sampling alone still lights the directions no usable lobe can draw)
    L, pl = _world_sample(scene.world, N, rng)
    f = _weighted_light(table, wi, _local(L, T, B, N), usable, everything, pl, strategy)
    rows = np.flatnonzero((pl > 0) & (f.max(axis=(1, 2)) > 0))
    if len(rows):
        radiance = world_module.radiance(scene.world, L[rows]) / pl[rows, None]
        shadows.add(rows, P[rows], Ng[rows], L[rows], np.full(len(rows), np.inf), f[rows] * radiance[:, None, :])
    return shadows.resolve()


def _emitting_meshes(scene, rng, P, frame, Ng, wi, table, usable, strategy, shadows: ShadowBatch) -> None:
    """Queue on ``shadows`` the light of the emitting meshes (:mod:`rtcore.mesh_lights`) sampled at
    the hits ``P`` (n, 3): one point on them per hit, weighted against BSDF sampling (:func:`direct_light`)."""
    T, B, N = frame
    emitters = mesh_lights.of(scene)
    if emitters is None:
        return
    L, distance, pl, row = emitters.sample(P, rng.random((len(P), 3)))
    f = _weighted_light(table, wi, _local(L, T, B, N), usable, np.ones(len(table.row), bool), pl, strategy)
    rows = np.flatnonzero((pl > 0) & (f.max(axis=(1, 2)) > 0))
    if len(rows):
        # Shadow rays stop short of the sampled point (its own surface does not hide it)
        radiance = emitters.radiance(row[rows], L[rows]) / pl[rows, None]
        shadows.add(rows, P[rows], Ng[rows], L[rows], distance[rows] * (1 - 1e-7), f[rows] * radiance[:, None, :])


def _emission_weight(scene, state, rays, hits, strategy) -> NDArray:
    """(n,) the weight of the emission the rays (n) find at their hits against the emitting meshes'
    light sampling from the rays' origins (1 for objects it does not sample, and camera rays)."""
    emitters = mesh_lights.of(scene)
    if emitters is None:
        return np.ones(len(rays))
    pb = state["pdf"]
    pl = np.where(np.isinf(pb), 0.0, emitters.pdf(rays.origins, rays.directions, hits))
    return _hit_weight(pb, pl, strategy)


def _counter_column(kind: NDArray, refracted: NDArray) -> NDArray:
    """(n,) the column of ``counts`` a bounce of lobe ``kind`` (n,) spends, as Cycles'
    ``path_state_next`` counts by the sampled label: a reflection spends the diffuse counter if
    diffuse, else the glossy one (a glass lobe's reflection too); a transmission, the
    transmission counter (a translucent lobe's too: :data:`rtcore.bsdf.sampling.COUNTER`)."""
    glass_reflection = (kind == sampling.KINDS.index("glass")) & ~refracted
    return np.where(glass_reflection, COUNTERS.index("glossy"), COUNTER_COLUMN[kind])


def _ending(counts: NDArray, column: NDArray, bounces) -> NDArray:
    """(n,) bool: paths whose bounce just brought its counter ``column`` (n,) or the total
    (``counts``, n × 4: max, diffuse, glossy, transmission, already counted) past the setting
    ``bounces``: they end at the next surface (Cycles' ``PATH_RAY_TERMINATE_AFTER_TRANSPARENT``).
    Cycles' kernel limit is the setting plus one (``scene/integrator.cpp``: "so that a bounce
    of 0 indicates no global illumination, only direct illumination")."""
    limits = np.asarray(bounces) + 1
    return (counts[:, 0] >= limits[0]) | (counts[np.arange(len(column)), column] >= limits[column])


def _escaped(scene, state, miss, strategy) -> NDArray:
    """(m, 3) what the paths ``miss`` (bool, n) that left the scene bring back from the world."""
    pb, N_prev, D = state["pdf"][miss], state["N"][miss], state["D"][miss]
    pl = np.where(np.isinf(pb), 0.0, world_pdf(N_prev, D, scene.world))
    w = _hit_weight(pb, pl, strategy)
    camera = state["ray"][miss] == lights.RAY_TYPES.index("camera")  # the world's Is Camera Ray
    return state["throughput"][miss] * world_module.radiance(scene.world, D, camera) * w[:, None]


def _lights_passed(scene, state, rays, hits, strategy) -> NDArray:
    """(n, 3) the radiance of the lights the rays (n) pass before their hit (or escaping), as each
    ray's type may see them, weighted against light sampling from the ray's origin."""
    reach = np.where(hits.hit, hits.t, np.inf)
    out = np.zeros((len(rays), 3))
    for light in scene.lights:
        if not lights.hittable(light):
            continue
        sees = np.array([lights.visible_to(light, name) for name in lights.RAY_TYPES])[state["ray"]]
        if not sees.any():
            continue
        t, radiance, pl = lights.intersect(light, rays.origins, rays.directions)
        found = sees & (radiance > 0) & ((t < reach) if light.kind != "sun" else ~hits.hit)
        if found.any():
            w = _hit_weight(state["pdf"], np.where(np.isinf(state["pdf"]), 0.0, pl), strategy)
            color = np.asarray(light.color[:3], dtype=np.float64) * light.energy
            out[found] += (radiance * w)[found, None] * color
    return out


def clamp_factor(contribution: NDArray, bounce: NDArray, world) -> NDArray:
    """(n,) the scale of each path contribution (n, 3) that Cycles' Clamp Direct / Indirect
    leaves (``film_clamp_light``): where the channels' absolute sum passes three times the
    world's ``clamp_indirect`` (``bounce`` > 0) or ``clamp_direct`` (0 off; ``scene/integrator.cpp``
    keeps the setting times 3), it is scaled down to it. ``bounce`` (n,) is Cycles' for the
    contribution: a vertex's light sampling its own scatterings so far, emission and the world
    found by a ray those of the vertex it left (one fewer)."""
    direct, indirect = (float(getattr(world, name, 0.0)) for name in ("clamp_direct", "clamp_indirect"))
    if direct <= 0 and indirect <= 0:
        return np.ones(len(contribution))
    setting = np.where(np.asarray(bounce) > 0, indirect, direct)
    limit = np.where(setting > 0, 3.0 * setting, np.inf)
    total = np.abs(contribution).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(total > limit, limit / total, 1.0)


def _record_seen(parts, state, seen, escaped, miss, film_transparent):
    """Add what the rays saw on their way (lights passed ``seen`` (n, 3); the world ``escaped``
    (m, 3) by the rays ``miss``) to the passes; returns (n, 3) the part of it Combined shows."""
    stage = state["counts"][:, 0]
    world = np.zeros_like(seen)
    world[miss] = escaped
    camera = stage == 0
    if parts is not None:
        np.add.at(parts.emit, state["pixel"][camera], (seen * state["throughput"])[camera])
        np.add.at(parts.env, state["pixel"][camera], world[camera])
        later = ~camera
        parts.add_light(state["pixel"][later], stage[later], state["share"][later],
                        (seen * state["throughput"] + world)[later])
    shown = seen * state["throughput"] + world
    if film_transparent:
        shown = np.where((camera & miss)[:, None], seen * state["throughput"], shown)
    return shown


def trace_paths(scene: Scene, rays: Rays, options: TraceOptions, hits=None, rng: np.random.Generator | None = None,
                bounces=DEFAULT_BOUNCES, strategy: str = "mis", parts: Parts | None = None,
                blur_glossy: float = BLUR_GLOSSY) -> NDArray:
    """(n, 4) RGBA: one path per primary ray of ``rays`` (n); alpha 1, or with film
    transparency ``1 −`` the part of the world the camera saw.

    ``hits``: the primary rays' hits if already found; ``rng``: the paths' random numbers
    (default seeded 0); ``bounces``: (max, diffuse, glossy, transmission) limits;
    ``strategy``: how the world's and the lights' light is found (:data:`STRATEGIES`);
    ``parts``: a :class:`Parts` of ``n`` rows receiving the light passes (added to);
    ``blur_glossy``: Cycles' Filter Glossy (:data:`BLUR_GLOSSY`, 0: off)."""
    n = len(rays)
    rgb, transparency = _trace(scene, rays, options, hits, rng, (bounces, blur_glossy), strategy, parts,
                               np.arange(n), n)
    film_transparent = bool(getattr(scene.world, "film_transparent", False))
    alpha = 1.0 - np.clip(transparency, 0.0, 1.0) if film_transparent else np.ones(n)
    return np.concatenate((rgb, alpha[:, None]), axis=1)


def render_samples(scene: Scene, camera, options: TraceOptions, first: tuple, samples: int, stream: tuple,
                   bounces=DEFAULT_BOUNCES, parts: Parts | None = None, strategy: str = "mis",
                   blur_glossy: float = BLUR_GLOSSY) -> NDArray:
    """(N, 4) RGBA of ``N`` pixels averaged over ``samples`` paths each, the samples traced
    together in wavefronts of about :data:`WAVEFRONT_PATHS` paths (one trace call per bounce
    for all of them, not one per sample).

    ``first``: ``(xs, ys, rays, hits)`` the pixels (N,) and their rays and hits at the camera's
    ``sample_offset`` (a single sample's); more samples are spread over each pixel by its filter
    (:func:`_jittered`). ``stream``: a tile's corner, its samples and the render's seed (a
    tuple of ints, the seed last if not 0). The numbers come from :data:`SAMPLING_PATTERN`:
    Cycles' Sobol-Burley pattern seeded by each pixel and the render's seed (the image depends
    on neither tiles nor wavefronts), or ``"random"``, numbers seeded by ``stream`` (the image
    does not depend on how tiles are shared out). ``parts``: a :class:`Parts` of ``N`` rows
    receiving the light passes summed over the samples."""
    if SAMPLING_PATTERN not in SAMPLING_PATTERNS:
        raise ValueError(f"SAMPLING_PATTERN {SAMPLING_PATTERN!r}: expected one of {', '.join(SAMPLING_PATTERNS)}")
    xs, ys, rays, hits = first
    n = len(xs)
    chunk = max(1, min(samples, WAVEFRONT_PATHS // max(n, 1)))
    rgb, transparency = np.zeros((n, 3)), np.zeros(n)
    pattern = (sampling_pattern.Pattern(samples, stream[3] if len(stream) > 3 else 0)
               if SAMPLING_PATTERN == "sobol_burley" else None)
    seeds = pattern.pixel_seeds(xs, ys) if pattern is not None else np.zeros(n, np.uint32)
    for s0 in range(0, samples, chunk):  # a loop over wavefronts of samples
        count = min(chunk, samples - s0)
        which = range(s0, s0 + count)
        ids = (np.tile(seeds, count), np.repeat(np.arange(s0, s0 + count), n))
        if pattern is None:
            u = stratified_offsets(samples, which, n, np.random.default_rng(stream + (s0, 4)))
            rng = np.random.default_rng(stream + (s0, 2))
        else:
            u, rng = pattern.filter(*ids), pattern
        chunk_rays, chunk_hits = _jittered(scene, camera, options, first, samples, which, u)
        pixel = np.tile(np.arange(n), count)
        light, seen = _trace(scene, chunk_rays, options, chunk_hits, rng, (bounces, blur_glossy), strategy, parts,
                             pixel, n, ids)
        rgb += light
        transparency += seen
    film_transparent = bool(getattr(scene.world, "film_transparent", False))
    alpha = 1.0 - np.clip(transparency / samples, 0.0, 1.0) if film_transparent else np.ones(n)
    return np.concatenate((rgb / samples, alpha[:, None]), axis=1)


def stratified_offsets(samples: int, which, n: int, rng: np.random.Generator) -> NDArray:
    """(n · len(which), 2) uniform numbers in the unit square for samples ``which`` (a range) of
    ``n`` pixels, sample after sample (the ``"random"`` pattern's): the first ``side²``
    (``side = floor(√samples)``) jittered one in each cell of a ``side × side`` grid, the
    others uniform over it."""
    side, count = int(np.sqrt(samples)), len(which)
    s = np.asarray(which)
    strata = s < side * side
    cells = np.stack([s % side, s // side], axis=1).astype(np.float64)
    scale = np.where(strata, 1.0 / side, 1.0)[:, None]
    return (np.repeat(np.where(strata[:, None], cells, 0.0), n, axis=0) + rng.random((n * count, 2))) \
        * np.repeat(scale, n, axis=0)


def _jittered(scene, camera, options, first, samples, which, u) -> tuple[Rays, object]:
    """The camera rays (and their hits) of samples ``which`` (a range) of the pixels of ``first``,
    sample after sample: one sample, ``first``'s own (at the camera's ``sample_offset``); more,
    at the numbers ``u`` (n · len(which), 2) in the unit square (:func:`stratified_offsets`
    or :meth:`rtcore.sampling_pattern.Pattern.filter`) drawn through the world's pixel filter
    as Cycles does (:func:`rtcore.pixel_filter.pixel_offsets`: the box one pixel wide keeps
    them, uniform over the pixel); traced in one call."""
    xs, ys, rays, hits = first
    if samples == 1:
        return rays, hits
    count = len(which)
    # Those uniform numbers through the film's pixel filter (Cycles' inverted-CDF table)
    film = getattr(scene, "world", None)
    kind, width = getattr(film, "pixel_filter", "BOX"), getattr(film, "filter_width", 1.0)
    offset = pixel_filter.pixel_offsets(kind, width, u)
    X = np.tile(xs, count) + offset[:, 0] - camera.sample_offset[0]
    Y = np.tile(ys, count) + offset[:, 1] - camera.sample_offset[1]
    jittered = camera.rays(X, Y)
    return jittered, scene.intersect(jittered, options)


def _trace(scene, rays, options, hits, rng, limits, strategy, parts, pixel, m, ids=None) -> tuple[NDArray, NDArray]:
    """The paths of ``rays`` (n) for the pixels ``pixel`` (n,) of ``m``: ``(rgb (m, 3), transparency
    (m,))`` summed over each pixel's paths (transparency: the world the camera saw, as a share).
    ``limits``: the bounce limits and Filter Glossy. ``rng``: a ``numpy.random.Generator`` or a
    :class:`rtcore.sampling_pattern.Pattern`, whose numbers at each bounce are those of the
    paths' pixel seeds and sample indices ``ids`` (two (n,) arrays)."""
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy {strategy!r}: expected one of {', '.join(STRATEGIES)}")
    rng = rng if rng is not None else np.random.default_rng(0)
    bounces = limits[0]
    n = len(rays)
    hits = hits if hits is not None else scene.intersect(rays, options)
    film_transparent = bool(getattr(scene.world, "film_transparent", False))
    rgb, transparency = np.zeros((m, 3)), np.zeros(m)
    state = {"pixel": np.asarray(pixel, np.int64), "throughput": np.ones((n, 3)), "pdf": np.full(n, np.inf),
             "N": np.zeros((n, 3)), "D": rays.directions, "counts": np.zeros((n, 4), np.int64),
             "transparent": np.zeros(n, np.int64), "ray": np.zeros(n, np.int64), "share": np.zeros((n, 3, 3)),
             "min_pdf": np.full(n, np.inf), "ending": np.zeros(n, bool), "stop": np.zeros(n, bool),
             "flags": np.full(n, RAY_FLAGS["Is Camera Ray"], np.int64)}
    if isinstance(rng, sampling_pattern.Pattern):
        state["seed"], state["sample"] = ids
    # Each surface is a bounce or a transparent pass; past the transparent limit a bounce allows one more pass
    for depth in range(2 * sum(bounces) + see_through.surfaces(scene.world) + 2):
        miss = ~hits.hit
        seen = _lights_passed(scene, state, rays, hits, strategy)
        escaped = _escaped(scene, state, miss, strategy)
        # Clamped as Cycles' film does, at the bounce of the vertex the rays left
        found_at = state["counts"][:, 0] - 1
        seen = seen * clamp_factor(seen * state["throughput"], found_at, scene.world)[:, None]
        escaped = escaped * clamp_factor(escaped, found_at[miss], scene.world)[:, None]
        _add_rows(rgb, state["pixel"], _record_seen(parts, state, seen, escaped, miss, film_transparent))
        camera_miss = miss & (state["counts"][:, 0] == 0)
        _add_rows(transparency, state["pixel"][camera_miss], state["throughput"][camera_miss].mean(axis=1))
        state = {k: v[~miss] for k, v in state.items()}
        rays, hits = rays.subset(~miss), hits.subset(~miss)
        if not len(rays):
            break
        draws = rng.bounce(state["seed"], state["sample"], depth) if "seed" in state else rng
        state, rays, hits = _bounce(scene, options, draws, limits, strategy, state, rays, hits, rgb, parts)
        if not len(rays):
            break
    return rgb, transparency


def _add_rows(out: NDArray, rows: NDArray, values: NDArray) -> None:
    """``out[rows] += values`` with repeated ``rows`` (m,) summed: ``out`` (M,) or (M, C)."""
    if out.ndim == 1:
        out += np.bincount(rows, values, len(out))
        return
    for c in range(out.shape[1]):
        out[:, c] += np.bincount(rows, values[:, c], len(out))


def _bounce(scene, options, rng, limits, strategy, state, rays, hits, rgb, parts):
    """Shade the hits of one bounce (``rgb`` and ``parts`` receive their light) and spawn the
    surviving paths' next rays: ``(state, rays, hits)`` of the next bounce. ``limits``:
    the bounce limits and Filter Glossy."""
    from .spawn import spawn_rays

    bounces, blur_glossy = limits
    D = rays.directions
    P = rays.point(hits.t)
    table, emission, transparent, N, Ng, Ns = hit_closures(scene, hits, D, light_path_values(state))
    emission = emission * _emission_weight(scene, state, rays, hits, strategy)[:, None]
    table = sampling.blurred(table, state["min_pdf"], blur_glossy)
    T, B = lights.frame(N)
    wi = _local(-D, T, B, N)
    table = table.in_frame(T, B, N, Ns, Ng)  # (the lobes' own normals; Cycles' bump shadowing)
    stop = state["stop"]  # past the transparent limit: this surface's emission only
    usable = ~(state["ending"] | stop)[table.row]  # a path that ends here samples neither lights nor lobes
    stage = state["counts"][:, 0]
    first = stage == 0
    if parts is not None and (first & ~stop).any():
        _first_hit_passes(scene, options, parts, state, hits, D, P, N, Ng, first & ~stop, rng)
    # Emission (camera and BSDF rays), then the lights by class of lobe
    nee = direct_light(scene, options, rng, P, (T, B, N), Ng, wi, table, usable, strategy)
    # Clamped as Cycles' film does: emission at the bounce of the vertex the ray left, light sampling at this one's
    emission = emission * clamp_factor(emission * state["throughput"], stage - 1, scene.world)[:, None]
    nee = nee * clamp_factor(nee.sum(axis=1) * state["throughput"], stage, scene.world)[:, None, None]
    total = nee.sum(axis=1)
    _add_rows(rgb, state["pixel"], (emission + total) * state["throughput"])
    if parts is not None:
        later = ~first
        np.add.at(parts.emit, state["pixel"][first], (emission * state["throughput"])[first])
        parts.add_light(state["pixel"][later], stage[later], state["share"][later],
                        (emission * state["throughput"])[later])
        with np.errstate(divide="ignore", invalid="ignore"):
            by_lobe = np.where(total[:, None] > 0, nee / total[:, None], 0.0)
        parts.add_light(state["pixel"], stage + 1, np.where(first[:, None, None], by_lobe, state["share"]),
                        total * state["throughput"])
    # The next direction: straight through a Transparent closure, or from a lobe
    # (the lobe by the third number, its direction by the first two: the best stratified pair)
    wo, weight, pdf, lobe = sampling.sample(table, wi, usable, rng.random((len(P), 4))[:, [2, 0, 1, 3]])
    share = np.bincount(table.row, sampling.selection(table) * usable, len(P))
    passes = transparent.mean(axis=1) * ~stop
    p_through = np.where(passes > 0, passes / np.maximum(passes + share, 1e-300), 0.0)
    through = rng.random(len(P)) < p_through
    with np.errstate(divide="ignore", invalid="ignore"):
        weight = np.where(through[:, None], transparent / p_through[:, None],
                          weight / (1.0 - p_through)[:, None])
    direction = np.where(through[:, None], D, _world(wo, T, B, N))
    pdf = np.where(through, np.inf, pdf)
    # Bounce counters, the ray's type, and Russian roulette after a few bounces
    kind = np.where(lobe >= 0, table.kind[np.maximum(lobe, 0)] if len(table.kind) else 0, 0)
    counted = ~through & (lobe >= 0)
    refracted = dot(direction, Ng) < 0  # (Ng faces the incoming ray)
    ray_class = np.where(kind == 3, np.where(refracted, 2, 1), np.array([KIND_RAY[k] for k in sampling.KINDS])[kind])
    if first.any():
        state["share"] = _first_share(state["share"], table, wi, wo, first & counted, ray_class)
    state["ray"] = np.where(counted, ray_class + 1, state["ray"])
    # A microfacet lobe at Cycles' roughness threshold scatters as a singular (mirror, window) ray
    microfacet = np.isin(table.kind, (sampling.KINDS.index("reflection"), sampling.KINDS.index("glass")))
    mirror = microfacet & (table.alpha ** 2 <= sampling.ROUGHNESS_SQ_THRESH)
    singular = mirror[np.maximum(lobe, 0)] if len(table.kind) else np.zeros(len(P), bool)
    state["flags"] = np.where(counted, _scattering_flags(kind, refracted, singular), state["flags"])
    state["counts"][counted, 0] += 1
    rows = np.flatnonzero(counted)
    column = _counter_column(kind, refracted)
    np.add.at(state["counts"], (rows, column[rows]), 1)
    state["ending"] = np.where(counted, _ending(state["counts"], column, bounces), state["ending"])
    state["transparent"] += through
    state["stop"] = through & (state["transparent"] >= getattr(scene.world, "transparent_bounces", TRANSPARENT_BOUNCES))
    state["min_pdf"] = np.where(counted, np.minimum(pdf, state["min_pdf"]), state["min_pdf"])
    throughput = state["throughput"] * np.nan_to_num(weight, nan=0.0, posinf=0.0)
    q = continuation_probability(throughput, state["counts"][:, 0], state["transparent"], through)
    alive = (throughput.max(axis=1) > 0) & (rng.random(len(P)) < q)
    state.update(throughput=throughput / np.maximum(q, 1e-300)[:, None], pdf=pdf, N=N, D=direction)
    state = {k: v[alive] for k, v in state.items()}
    if not alive.any():
        return state, rays.subset(alive), hits.subset(alive)
    side = np.where((dot(Ng[alive], direction[alive]) >= 0)[:, None], Ng[alive], -Ng[alive])
    rays = spawn_rays(P[alive], direction[alive], side, rule=options.spawn, threshold=options.threshold)
    return state, rays, scene.intersect(rays, options)


def continuation_probability(throughput: NDArray, bounce: NDArray, transparent: NDArray, through: NDArray) -> NDArray:
    """(n,) the probability that Russian roulette lets a path go on, as Cycles'
    ``path_state_continuation_probability``: 1 while its ``bounce`` count (n,) is at most
    :data:`ROULETTE_AFTER` (after a pass ``through`` a Transparent closure, its ``transparent``
    count at most :data:`TRANSPARENT_ROULETTE_AFTER`), else ``min(sqrt(max |throughput|), 1)``
    of its throughput (n, 3) (the square root "to roughly match typical view transform")."""
    early = np.where(through, transparent <= TRANSPARENT_ROULETTE_AFTER, bounce <= ROULETTE_AFTER)
    return np.where(early, 1.0, np.minimum(np.sqrt(np.abs(throughput).max(axis=1)), 1.0))


def _first_share(share, table, wi, wo, rows, ray_class) -> NDArray:
    """(n, 3 classes, 3): at the first scattering ``rows`` (n bool), the part of the sampled
    direction's BSDF value (or, singular, the drawn lobe) of each class, as Cycles'
    ``pass_diffuse_weight`` and ``pass_glossy_weight``; ``share`` elsewhere."""
    v, _ = sampling.lobe_values(table, wi, wo)
    classes = np.array([KIND_CLASS[k] for k in sampling.KINDS])[table.kind]
    by_class = np.zeros((table.n, 3, 3))
    keep = ~table.singular()
    np.add.at(by_class, (table.row[keep], classes[keep]), v[keep])
    total = by_class.sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = np.where(total > 0, by_class / total, 0.0)
    singular = (total.max(axis=(1, 2)) <= 0)
    fraction[singular] = 0.0
    fraction[singular, ray_class[singular]] = 1.0
    return np.where(rows[:, None, None], fraction, share)


def _first_hit_passes(scene, options, parts, state, hits, D, P, N, Ng, first, rng=None):
    """At the first scattering hits ``first`` (n bool): the colours ``diffcol``, ``glosscol``, ``transcol``
    (times what of the ray reached them) and ``ao`` (a cosine-weighted ray within the world's AO
    distance: what of it gets through, transparent surfaces dimming it as Cycles' AO shadow rays,
    times the surface's alpha, ``1 −`` its transparency: ``surface_shader_alpha``) of the passes.
    ``rng``: the bounce's :class:`~rtcore.sampling_pattern.Draws` (the AO rays take the pattern's own
    set), or a generator or None (the AO rays take ``parts.rng``'s numbers)."""
    from .shade import closure_colors

    rows = np.flatnonzero(first)
    colors = closure_colors(scene, hits.subset(first), D[rows])
    throughput, pixel = state["throughput"][rows], state["pixel"][rows]
    np.add.at(parts.diffcol, pixel, colors["diffuse"] * throughput)
    np.add.at(parts.glosscol, pixel, colors["glossy"] * throughput)
    np.add.at(parts.transcol, pixel, colors["transmission"] * throughput)
    # The AO rays' numbers: the pattern's own set (the paths' draws are the same with or without passes)
    u = (rng.pattern.ao(state["seed"][rows], state["sample"][rows]) if isinstance(rng, sampling_pattern.Draws)
         else parts.rng.random((len(rows), 2)))
    L = lights.cosine_hemisphere(N[rows], u)
    up = dot(Ng[rows], L) > 0
    distance = float(getattr(scene.world, "ao_distance", 10.0))
    open_ = np.zeros((len(rows), 3))
    open_[up] = _visible(scene, options, P[rows][up], Ng[rows][up], L[up], np.full(up.sum(), distance))
    alpha = np.clip(1.0 - colors["transparent"], 0.0, 1.0)
    np.add.at(parts.ao, pixel, throughput * alpha * open_)
