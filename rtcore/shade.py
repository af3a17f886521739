"""Shading: the headlight of ray casting, and Whitted ray tracing (lecture §1).

Ray casting (``mode="cast"``) shades the first hit with a headlight,
``base_color · |N·D|``.

Ray tracing (``mode="trace"``) follows the lecture's backward tracing: at each
hit it sends a shadow ray to every light, a reflected ray for the metallic part
and a refracted ray for the transmissive part, recursively up to ``max_depth``
bounces. Rays leave the surface by :func:`rtcore.spawn.spawn_rays` (§5). It is
the classic Whitted model, not a path tracer (roughness is ignored), but its
direct light is Cycles': every light in Blender's units with Cycles' conversions
and shapes (:mod:`rtcore.lights`: soft point and spot lights, area lights, a
sun's angle), one sample per light and per pixel sample, so soft shadows
converge as samples grow; a world with ``lights_surfaces`` lights the diffuse
surfaces as Cycles' background light does. The diffuse reflection is
``base_color / π`` times the irradiance.
"""

from __future__ import annotations

import dataclasses
import weakref

import numpy as np
from numpy.typing import NDArray

from . import accel, lightbuffer, lights, materials
from .bsdf.normals import average_normal
from . import world as world_module
from .rays import Rays, TraceOptions, dot, normalize
from .scene import Scene

DEFAULT_MATERIAL = materials.DEFAULT_MATERIAL


def surfaces(scene: Scene, hits, directions: NDArray | None = None) -> materials.Surface:
    """What the surface is at ``hits`` (all hits): the one function every mode and
    pass asks (cast's headlight, trace, forward, DiffCol, explain).

    Each hit object's material graph (``scene.materials``; :data:`DEFAULT_MATERIAL`
    without one) is evaluated by :func:`rtcore.materials.evaluate`: once per
    material when it is constant (:func:`constant_surfaces`, gathered per hit),
    else at the object's hits with their texture coordinates and corner colours
    (and, given the rays' ``directions`` (N, 3), how each hit is seen: its side, for a
    single-sided material's Backfacing).

    Returns
    -------
    rtcore.materials.Surface
        One row per hit, ``normal`` the hits' shading normals.
    """
    obj = hits.obj
    graphs, of_object, table, varying = constant_surfaces(scene)
    surface = table.take(of_object[obj])
    # Graphs that read images or corner colours: at their objects' hits (a loop over objects)
    for k in np.intersect1d(np.unique(obj), varying):
        rows = np.flatnonzero(obj == k)
        ctx = _hit_context(scene.objects[k].shape, hits.subset(rows), scene.objects[k])
        if directions is not None:
            ctx = _seen_along(ctx, hits.subset(rows), directions[rows])
        surface.put(rows, materials.evaluate(graphs[of_object[k]], ctx))
    surface.normal = hits.shading_normal
    return surface


#: Per scene, its last material table (:func:`constant_surfaces`), kept while its graphs are the same.
_TABLES: "weakref.WeakKeyDictionary[Scene, tuple]" = weakref.WeakKeyDictionary()


def constant_surfaces(scene: Scene) -> tuple[list, NDArray, materials.Surface, NDArray]:
    """The scene's material table: its distinct graphs, per object its graph's position ((K,) int;
    no material, or an unknown name: the default's, 0), the :class:`~rtcore.materials.Surface`
    of every constant graph (one row per graph) and the objects whose graph varies per hit.

    Built once while the objects' materials and the graphs (immutable) stay the same."""
    names = [o.material for o in scene.objects]
    key = (names, list(scene.materials.items()))
    cached = _TABLES.get(scene)
    if cached is not None and cached[0][0] == key[0] and len(cached[0][1]) == len(key[1]) and all(
            a[0] == b[0] and a[1] is b[1] for a, b in zip(cached[0][1], key[1])):
        return cached[1]
    graphs, position = [DEFAULT_MATERIAL], {None: 0}
    for name, graph in scene.materials.items():
        position[name] = len(graphs)
        graphs.append(graph)
    of_object = np.array([position.get(name, 0) for name in names], dtype=np.int64)
    # Constant graphs: one row each (the rows of varying graphs stay empty)
    constant = [i for i, graph in enumerate(graphs) if not materials.varies(graph)]
    table = materials.Surface.zeros(len(graphs))
    if constant:
        table.put(np.array(constant), materials.evaluate_constants([graphs[i] for i in constant]))
    varying = np.flatnonzero(~np.isin(of_object, constant))
    found = (graphs, of_object, table, varying)
    _TABLES[scene] = (key, found)
    return found


def diffuse_color(scene: Scene, hits, directions: NDArray) -> NDArray:
    """(N, 3) the DiffCol pass at ``hits`` seen along ``directions`` (N, 3): the diffuse
    closures' weights as Cycles' layers leave them (:func:`closure_colors`; 0 on misses)."""
    return closure_colors(scene, hits, directions)["diffuse"]


def closure_colors(scene: Scene, hits, directions: NDArray) -> dict[str, NDArray]:
    """The colours Cycles' passes read from the closures at ``hits`` seen along ``directions``
    (N, 3), each (N, 3) and 0 on misses: ``diffuse`` (DiffCol), ``glossy`` (GlossCol),
    ``transmission`` (TransCol) and ``transparent`` (what goes on straight through: :mod:`rtcore.see_through`). Each object's material graph becomes its closures as Cycles
    builds them (:func:`rtcore.bsdf.graph.closures`, at the hits' view cosines; a loop over objects)."""
    from .bsdf import graph

    n = len(hits.t)
    out = {name: np.zeros((n, 3)) for name in ("diffuse", "glossy", "transmission", "transparent")}
    graphs, of_object, _, varying = constant_surfaces(scene)
    hit = hits.hit
    # The shading normal on the side the ray comes from, and the cosine to the viewer (a BSDF with
    # a Normal input takes its own: rtcore.bsdf.graph)
    back = dot(hits.normal, directions) > 0
    N = normalize(hits.shading_normal * np.where(back, -1.0, 1.0)[:, None])
    Ng = normalize(hits.normal * np.where(back, -1.0, 1.0)[:, None])
    length = hits.t * np.sqrt(dot(directions, directions))
    mu = np.clip(-dot(N, directions), 1e-6, 1.0)
    for k in np.unique(hits.obj[hit]):
        rows = np.flatnonzero(hit & (hits.obj == k))
        graph_k = graphs[of_object[k]]
        ctx = (_hit_context(scene.objects[k].shape, hits.subset(rows), scene.objects[k]) if k in varying
               else materials.HitContext(len(rows)))
        ctx = ctx.seen(N[rows], Ng[rows], normalize(-directions[rows]), back[rows], length[rows])
        found = graph.closures(graph_k, ctx, mu[rows], back[rows])
        out["diffuse"][rows] = found.diffuse_color
        out["glossy"][rows] = found.glossy_color
        out["transmission"][rows] = found.transmission_color
        out["transparent"][rows] = found.transparent
    return out


def material_normals(scene: Scene, hits, directions: NDArray, valid: bool = False) -> NDArray:
    """(N, 3) the unit normals the hits' materials shade with (:func:`rtcore.materials.shading_normal`:
    their BSDFs' Normal inputs, a Normal Map), pointing out of the solid as ``hits.shading_normal``
    does; ``hits.shading_normal`` itself where no BSDF of the hit object's graph has a Normal input.
    ``directions`` (N, 3): the rays' (which side the surface is seen from). ``valid``: the closures'
    average normal instead, as Cycles' Normal pass (:func:`rtcore.bsdf.normals.average_normal`)."""
    graphs, of_object, _, _ = constant_surfaces(scene)
    objects = [k for k in np.unique(hits.obj[hits.hit]) if materials.reads_normal(graphs[of_object[k]])]
    if not objects:
        return hits.shading_normal
    out = np.array(hits.shading_normal, dtype=np.float64)
    side = np.where(dot(hits.normal, directions) > 0, -1.0, 1.0)[:, None]
    Ns, Ng = normalize(hits.shading_normal * side), hits.normal * side
    length = hits.t * np.sqrt(dot(directions, directions))
    for k in objects:  # a loop over objects
        rows = np.flatnonzero(hits.hit & (hits.obj == k))
        ctx = _hit_context(scene.objects[k].shape, hits.subset(rows), scene.objects[k]).seen(
            Ns[rows], Ng[rows], normalize(-directions[rows]), side[rows, 0] < 0, length[rows])
        graph = graphs[of_object[k]]
        found = average_normal(graph, ctx, directions[rows]) if valid else materials.shading_normal(graph, ctx)
        out[rows] = found * side[rows]
    return out


def _hit_context(shape, hits, obj=None) -> materials.HitContext:
    """Texture coordinates, corner colours, tangent frames and a Bump's neighbouring points at ``hits``
    of an object's one mesh (none otherwise), the object's matrices at each hit (an instance array's
    row's, :func:`rtcore.shapes.instances.placement`) and the scene object ``obj``'s Object Info values
    (an instance array's rows' own where it has them)."""
    from .scene import walk
    from .shapes.instance import normals_to_world
    from .shapes.instances import placement
    from .shapes.mesh_surface import interpolate_corners

    placed = placement(shape, hits.instance)
    info = None if obj is None else {
        "color": obj.color if placed.colors is None else placed.colors,
        "random": obj.random if placed.random is None else placed.random, "index": obj.index}
    meshes = [s for s in walk(shape) if s.kind == "mesh"]
    if len(meshes) != 1:
        return materials.HitContext(len(hits.t), object_info=info, world_from_object=placed.world_from_object)
    mesh = meshes[0]

    def attribute(name):
        values = mesh.color(name)
        return None if values is None else interpolate_corners(values, hits.prim, hits.uv)

    def uv_map(name):  # a map the exporter did not name is its default (render) one
        return mesh.interpolate_uv(hits.prim, hits.uv, name if name in mesh.uv_layers else "")

    inverse = placed.object_from_world

    def to_world(n):  # object-space normals to world space
        return normals_to_world(inverse, n)

    def tangent_frame(name):  # a tangent-space Normal Map's frame (rtcore.normal_map), object space
        found = mesh.tangent_frame(name, hits.prim, hits.uv)
        return None if found is None else found + (to_world,)

    def moved(du, dv):  # a Bump's neighbouring points: the barycentrics moved along the triangle's edges
        shifted = hits.subset(np.arange(len(hits.t)))
        shifted.uv = hits.uv + (du, dv)
        along_u, along_v = mesh.edges(hits.prim)
        return _hit_context(shape, shifted, obj), _vectors_to_world(inverse, along_u * du + along_v * dv)

    ctx = materials.HitContext(len(hits.t), mesh.interpolate_uv(hits.prim, hits.uv), attribute, uv_map,
                               object_info=info, tangent_frame=tangent_frame, to_world=to_world, moved=moved)
    return _with_coordinates(ctx, mesh, hits, placed.world_from_object)


def _vectors_to_world(inverse: NDArray, v: NDArray) -> NDArray:
    """(N, 3) object-space offsets ``v`` to the world: through the inverse of ``object_from_world``'s
    linear part, (3, 3) of (4, 4) ``inverse`` for all, or per hit of (N, 4, 4)."""
    if inverse.ndim == 2:
        return v @ np.linalg.inv(inverse[:3, :3]).T
    return np.einsum("nij,nj->ni", np.linalg.inv(inverse[:, :3, :3]), v)


def _with_coordinates(ctx: materials.HitContext, mesh, hits, world_from_object: NDArray) -> materials.HitContext:
    """``ctx`` with the hits' object-space positions (the mesh's corners interpolated), their Generated
    coordinates (the mesh's texture space) and the object's ``world_from_object`` ((4, 4), or (N, 4, 4):
    an instance array's rows')."""
    from .procedural import auto_texspace, generated

    # The hit's triangle corners, blended by its barycentrics (w, u, v)
    corner = mesh.faces[np.maximum(hits.prim, 0)]
    u, v = hits.uv[:, :1], hits.uv[:, 1:2]
    blend = lambda V: (1.0 - u - v) * V[corner[:, 0]] + u * V[corner[:, 1]] + v * V[corner[:, 2]]  # noqa: E731
    local = blend(mesh.vertices)
    undeformed = local if mesh.orco is None else blend(mesh.orco)  # Generated follows the undeformed mesh
    texspace = mesh.texspace if mesh.texspace is not None else auto_texspace(mesh.vertices)
    return dataclasses.replace(ctx, object_position=local, generated=generated(undeformed, texspace),
                               world_from_object=world_from_object)


def _seen_along(ctx: materials.HitContext, hits, D: NDArray) -> materials.HitContext:
    """``ctx`` with how ``hits`` are seen along ``D`` (normals turned to the ray's side, the side, the distance)."""
    back = dot(hits.normal, D) > 0
    flip = np.where(back, -1.0, 1.0)[:, None]
    return ctx.seen(normalize(hits.shading_normal * flip), normalize(hits.normal * flip), normalize(-D), back,
                    hits.t * np.sqrt(dot(D, D)))


def world_seen(scene: Scene, D: NDArray, camera=True) -> NDArray:
    """(N, 3) the world's radiance along unit directions ``D`` (N, 3), its graph's Is Camera Ray
    ``camera`` (bool or (N,) bool): :func:`rtcore.world.radiance`."""
    return world_module.radiance(scene.world, D, camera)


def headlight(scene: Scene, hits, directions: NDArray) -> NDArray:
    """(N, 4) RGBA: ``base_color · |N·D|`` where hit (the surface's colour,
    :func:`surfaces`), the world (as the camera sees it) elsewhere."""
    hit = hits.hit
    rgb = np.zeros((len(hit), 3))
    rgb[~hit] = world_seen(scene, directions[~hit])
    if hit.any():
        base = surfaces(scene, hits.subset(hit)).base_color
        N = material_normals(scene, hits.subset(hit), directions[hit])
        rgb[hit] = base * np.abs(dot(N, directions[hit]))[:, None]
    return np.concatenate((rgb, hit[:, None].astype(np.float64)), axis=1)


class _WorldLight:
    """What :func:`trace`'s record names the world's light by (for explain)."""

    name = "world"
    kind = "world"


WORLD_LIGHT = _WorldLight()


#: Trace mode's shadow rays that take the traversal, all lights' of a bounce in one
#: :meth:`Scene.occluded` call (False: one call per light, the slow twin; same verdicts).
BATCH_SHADOW_RAYS = True


def _direct_light(scene: Scene, P: NDArray, N: NDArray, Ng: NDArray, options: TraceOptions,
                  record: list | None = None, sampler: lights.LightSampler | None = None,
                  pixel: NDArray | None = None) -> NDArray:
    """(N, 3) diffuse radiance (per unit albedo) at points ``P`` with normals ``N``
    from every light (one sample each, :func:`rtcore.lights.sample`, numbers from
    ``sampler`` for the points' primary rays ``pixel``)
    and from the world when it lights surfaces, shadows included: irradiance / π.
    ``record`` (a list) receives per light its shadow rays, which were visible
    and what each added."""
    sampler = sampler if sampler is not None else lights.LightSampler(np.random.default_rng(0))
    pixel = pixel if pixel is not None else np.arange(len(P))
    jobs = []
    for light in scene.lights:
        color = np.asarray(light.color[:3], dtype=np.float64) * light.energy
        L, distance, factor = lights.sample(light, P, sampler.uniform(pixel))
        jobs.append(_ShadowJob.towards(light, P, N, Ng, L, distance, factor[:, None] * color, options))
    if scene.world.lights_surfaces and len(P):
        # The world: cosine-weighted directions about N, its radiance where they escape
        L = lights.cosine_hemisphere(N, sampler.uniform(pixel))
        with np.errstate(divide="ignore", invalid="ignore"):
            per_cosine = world_seen(scene, L, False) / np.maximum(dot(N, L), 1e-300)[:, None]
        jobs.append(_ShadowJob.towards(WORLD_LIGHT, P, N, Ng, L, np.full(len(P), np.inf), per_cosine, options))
    jobs = [job for job in jobs if job is not None]
    _resolve_shadows(scene, jobs, options)
    E = np.zeros_like(P)
    for job in jobs:
        E[job.rows[job.visible]] += job.added[job.visible]
        if record is not None:
            record.append({"light": job.light, "rows": job.rows, "shadow": job.shadow, "visible": job.visible,
                           "added": job.added * job.visible[:, None]})
    return E


class _ShadowJob:
    """One light's shadow rays at a bounce: the points' ``rows`` it may light, their
    ``shadow`` rays, the radiance · (N·L) each ``added`` (rows, 3) and, once resolved,
    which are ``visible`` (rows,) bool."""

    def __init__(self, light, rows: NDArray, shadow: Rays, added: NDArray):
        self.light, self.rows, self.shadow, self.added = light, rows, shadow, added
        self.visible: NDArray | None = None

    @classmethod
    def towards(cls, light, P, N, Ng, L, distance, radiance, options) -> "_ShadowJob | None":
        """The shadow rays along ``L`` reaching ``distance`` from the points whose surface
        ``L`` leaves by its front and that the light's ``radiance`` (N, 3) reaches (None: none)."""
        from .spawn import spawn_rays

        cosine = dot(N, L)
        lit = (cosine > 0) & (dot(Ng, L) > 0) & (radiance.max(axis=1) > 0)
        if not lit.any():
            return None
        # Shadow rays towards the light
        shadow = spawn_rays(P[lit], L[lit], Ng[lit], rule=options.spawn, threshold=options.threshold)
        shadow.tmax = np.minimum(shadow.tmax, distance[lit] * (1 - 1e-9))
        return cls(light, np.flatnonzero(lit), shadow, cosine[lit, None] * radiance[lit])


def _resolve_shadows(scene: Scene, jobs: list, options: TraceOptions) -> None:
    """Set each job's ``visible``: the light buffer's verdicts (:func:`rtcore.lightbuffer.shadowed`),
    light by light; the rays it leaves to the traversal in one :meth:`Scene.occluded` call for
    all lights (:data:`BATCH_SHADOW_RAYS`: each ray's verdict does not depend on the rays
    traced with it) or, without it, one call per light."""
    deferred = []
    for job in jobs:
        if not getattr(job.light, "cast_shadow", True):
            job.visible = np.ones(len(job.rows), bool)
            continue
        coherent = getattr(job.light, "kind", None) in ("point", "spot")  # rays towards one point: packets
        with accel.coherent(coherent):
            blocked = lightbuffer.shadowed(scene, job.shadow, options, job.light,
                                           traverse=_defer if BATCH_SHADOW_RAYS else None)
        if blocked is None:
            deferred.append(job)
        else:
            job.visible = ~blocked
    if not deferred:
        return
    # The deferred lights' rays, traced at once
    rays = [job.shadow for job in deferred]
    batch = Rays(np.concatenate([r.origins for r in rays]), np.concatenate([r.directions for r in rays]),
                 np.concatenate([r.tmin for r in rays]), np.concatenate([r.tmax for r in rays]))
    with accel.coherent(False):  # (rays towards several lights: no packets)
        blocked = scene.occluded(batch, options)
    for job, part in zip(deferred, np.split(blocked, np.cumsum([len(r) for r in rays])[:-1])):
        job.visible = ~part


def _defer(rays: Rays, options: TraceOptions) -> None:
    """The traversal's stand-in while a bounce's shadow rays are gathered (:func:`_resolve_shadows`)."""
    return None


def specular_bounce(D: NDArray, N: NDArray, outside: NDArray, ior: NDArray, metallic: NDArray,
                    transmission: NDArray, base: NDArray, weight: NDArray):
    """The mirror and refracted directions at hits, and the weights they carry on.

    Parameters
    ----------
    D : (N, 3) float64
        Incoming unit directions.
    N : (N, 3) float64
        Unit shading normals facing the incoming rays.
    outside : (N,) bool
        The rays arrive from outside the solid (``Ng·D < 0``).
    ior, metallic, transmission : (N,) float64
        The hit materials' (``transmission`` already scaled by ``1 - metallic``).
    base, weight : (N, 3) float64
        Base colours, and the weights the incoming rays carry.

    Returns
    -------
    R, T : (N, 3) float64
        Reflected and refracted unit directions (Snell; ``T`` is meaningless under
        total internal reflection, where its weight is 0).
    reflect_w, refract_w : (N, 3) float64
        ``weight · (metallic · base + transmission · F)`` and
        ``weight · transmission · (1 - F) · base`` with Schlick's Fresnel ``F``.
    """
    cos_i = -dot(D, N)
    R = normalize(D + 2 * cos_i[:, None] * N)
    eta = np.where(outside, 1.0 / ior, ior)
    k = 1 - eta**2 * (1 - cos_i**2)
    total = k < 0
    T = normalize(eta[:, None] * D + (eta * cos_i - np.sqrt(np.maximum(k, 0)))[:, None] * N)
    r0 = ((1 - eta) / (1 + eta)) ** 2
    fresnel = np.where(total, 1.0, r0 + (1 - r0) * (1 - np.clip(cos_i, 0, 1)) ** 5)
    reflect_w = weight * (metallic[:, None] * base + (transmission * fresnel)[:, None])
    refract_w = weight * (transmission * (1 - fresnel))[:, None] * base
    return R, T, reflect_w, refract_w


def trace(scene: Scene, rays: Rays, options: TraceOptions, max_depth: int = 4, first_hits=None,
          record: list | None = None, rng: np.random.Generator | None = None,
          strata: tuple[NDArray, float] | None = None) -> NDArray:
    """Whitted ray tracing of primary ``rays``.

    Parameters
    ----------
    first_hits : Hits, optional
        The primary rays' hits, if already found.
    record : list, optional
        Receives one dict per bounce (``rays``, ``hits``, ``weight``, and for the
        rays that hit: ``local``, ``lights``, ``children``), from which
        :mod:`rtcore.explain` draws a pixel's tree of rays.
    rng : numpy Generator, optional
        The light samples' random numbers (default seeded 0); delta lights
        (radius 0, sun angle 0) do not use them.
    strata : ((N, 2) float64, float), optional
        Per primary ray the corner of the stratum its light samples fall in,
        and the strata's width (:func:`rtcore.lights.strata`).

    Returns
    -------
    (N, 4) float64
        RGBA; alpha is 1 where the primary ray hit something.
    """
    from .spawn import spawn_rays

    sampler = lights.LightSampler(rng if rng is not None else np.random.default_rng(0),
                                  *(strata if strata is not None else ()))
    n = len(rays)
    rgb = np.zeros((n, 3))
    pixel = np.arange(n)
    weight = np.ones((n, 3))
    camera = np.ones(n, bool)  # camera rays and what they see straight through transparency
    hits = first_hits if first_hits is not None else scene.intersect(rays, options)
    alpha = hits.hit.astype(np.float64)
    for depth in range(max_depth + 1):
        hit = hits.hit
        step = {"rays": rays, "hits": hits, "weight": weight, "camera": camera, "lights": [], "children": []}
        if record is not None:
            record.append(step)
        # Rays that escape see the world
        np.add.at(rgb, pixel[~hit], weight[~hit] * world_seen(scene, rays.directions[~hit], camera[~hit]))
        if not hit.any():
            break
        rays, hits, pixel, weight, camera = rays.subset(hit), hits.subset(hit), pixel[hit], weight[hit], camera[hit]
        obj = hits.obj
        D = rays.directions
        P = rays.point(hits.t)
        # Orient the normals against the incoming ray
        outside = dot(hits.normal, D) < 0
        flip = np.where(outside, 1.0, -1.0)[:, None]
        Ng = hits.normal * flip
        N = normalize(material_normals(scene, hits, D) * flip)
        surface = surfaces(scene, hits, D)
        # Emission and diffuse direct light
        albedo = surface.diffuse
        local = surface.emission + albedo * _direct_light(
            scene, P, N, Ng, options, step["lights"] if record is not None else None, sampler, pixel)
        np.add.at(rgb, pixel, weight * local)
        step.update(local=local, albedo=albedo, emission=surface.emission)
        if depth == max_depth:
            break
        # Secondary rays: reflection (mirror), refraction (Snell, Schlick's Fresnel), straight through
        R, T, reflect_w, refract_w = specular_bounce(D, N, outside, surface.ior, np.zeros(len(D)),
                                                     surface.transmission, surface.tint, weight)
        reflect_w = reflect_w * surface.reflect_tint + weight * surface.mirror
        children = []
        for kind, direction, w, normal in (("reflected", R, reflect_w, Ng), ("refracted", T, refract_w, Ng),
                                           ("transparent", D, weight * surface.transparent, -Ng)):
            go = w.max(axis=1) > 1e-4
            if go.any():
                step["children"].append((kind, np.flatnonzero(go)))
                children.append((spawn_rays(P[go], direction[go], normal[go], rule=options.spawn,
                                            threshold=options.threshold), pixel[go], w[go],
                                 camera[go] & (kind == "transparent")))
        if not children:
            break
        rays = Rays(
            np.concatenate([c[0].origins for c in children]),
            np.concatenate([c[0].directions for c in children]),
            np.concatenate([c[0].tmin for c in children]),
            np.concatenate([c[0].tmax for c in children]),
        )
        pixel = np.concatenate([c[1] for c in children])
        weight = np.concatenate([c[2] for c in children])
        camera = np.concatenate([c[3] for c in children])
        hits = scene.intersect(rays, options)
    return np.concatenate((rgb, alpha[:, None]), axis=1)
