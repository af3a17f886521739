"""Forward ray tracing (lecture §1): light followed from the sources to the eye.

The lecture names two directions. Backward tracing (``mode="trace"``,
:mod:`rtcore.shade`) starts at the eye. Forward tracing starts at the lights:
photons leave them, hit surfaces, and only the light that reaches the eye
makes the image. Through a pinhole, that is none of it: a diffusely reflected
photon passes exactly through one point with probability zero. That is the
lecture's reason for tracing backwards, and :func:`forward_image` counts it
(``through_pinhole``: every photon ray, emitted, bounced, or diffusely
re-emitted in a sampled direction, that passes through the pinhole).

What makes forward tracing work anyway is *light tracing*: every photon hit on
a diffuse surface is connected to the camera by a shadow ray, and adds to the
pixel it projects to the radiance it contributes there::

    L += (albedo / π) · φ · (N·L_light)/(Ng·L_light) · cos_cam · ProjDist² / (A_pix · cos³α · d²)

with ``φ`` the photon's flux, ``cos_cam`` the angle of the surface to the
camera, ``α`` that of the pixel's ray to ``Dir``, ``d`` the distance to
``Loc`` and ``A_pix = (Wp/Wscr)·(Hp/Hscr)`` (the pixel's footprint on the
surface is ``A_pix·cos³α·d² / (ProjDist²·cos_cam)``). Orthographic cameras:
``L += (albedo/π)·φ·(N·L)/(Ng·L)·cos_cam / A_pix``.

Which light paths: photons start at point, spot and area lights, emitted as
trace mode samples them (:func:`emit`, :mod:`rtcore.lights`; sun lights and
the world's light are not traced and are reported), and bounce as the Whitted
model allows: specularly, off
mirrors and through glass (:func:`rtcore.shade.specular_bounce`), up to
``max_depth`` bounces, each diffuse hit connected. On a scene of diffuse
surfaces this is exactly trace mode's light (``L D E``), so the images
converge to each other; with mirrors and glass forward tracing adds caustics
(``L S+ D E``) that backward Whitted tracing cannot make, and lacks what
mirrors show of diffuse surfaces (``L D S+ E``), which no light path through a
pinhole reaches. What the camera sees directly (the world where a primary ray
escapes, emission) comes from the primary rays.

Photons are traced in chunks of :data:`PHOTON_CHUNK`, vectorised; the random
numbers come from ``np.random.default_rng((seed, light, chunk))``, so the image
depends on the seed and the photon count only.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from functools import partial

import numpy as np
from numpy.typing import NDArray

from .camera import Camera
from .rays import Rays, TraceOptions, cross, dot, normalize
from .scene import Scene
from .shade import material_normals, specular_bounce, surfaces, world_seen
from .spawn import spawn_rays

#: Photons traced at once (memory: a few hundred bytes each).
PHOTON_CHUNK = 1 << 16

#: Light kinds forward tracing emits photons from.
FORWARD_LIGHTS = ("point", "spot", "area")

#: A ray passes through the pinhole when its line misses ``Loc`` by at most this
#: fraction of its distance to it: float64 rounding of the direction (a few ulps), no more.
PINHOLE_ROUNDING = 1e-14

#: Bounce weights below this end a photon (as trace mode's secondary rays).
MIN_WEIGHT = 1e-4


@dataclass
class ForwardReport:
    """Where the photons went.

    Attributes
    ----------
    photons : int
        Emitted (over every traced light).
    dark : int
        Emitted where the light sends nothing (outside a spot's cone, behind an area light).
    escaped : int
        Photon rays (emitted or bounced) that hit nothing.
    diffuse_hits : int
        Hits on surfaces with a diffuse part.
    connected : int
        Diffuse hits whose connection reached the image: the photons that make it.
    offscreen : int
        Diffuse hits outside the image (or behind the camera, or nearer than its near plane).
    hidden : int
        Diffuse hits in the image but hidden from the camera (the connection is
        blocked, or the camera sees the surface's other side).
    through_pinhole : int
        Photon rays that pass exactly through the pinhole (along ``-Dir`` into the
        film for an orthographic camera): the photons the camera would have
        received without the connection.
    skipped_lights : list of str
        Lights forward tracing does not emit from (sun lights).
    """

    photons: int = 0
    dark: int = 0
    escaped: int = 0
    diffuse_hits: int = 0
    connected: int = 0
    offscreen: int = 0
    hidden: int = 0
    through_pinhole: int = 0
    skipped_lights: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)

    def summary(self) -> str:
        """One line for the command line."""
        if not self.photons:
            skipped = f" (not traced: {', '.join(self.skipped_lights)})" if self.skipped_lights else ""
            return f"forward: no point, spot or area light to emit photons from{skipped}"
        return (f"forward: {self.photons} photons, {self.through_pinhole} through the pinhole, "
                f"{self.connected} connected to the camera, {self.escaped + self.offscreen} wasted off-screen "
                f"({self.escaped} escaped the scene, {self.offscreen} hit outside the view), "
                f"{self.hidden} hidden from the camera, {self.dark} emitted dark (outside a spot's cone)"
                + (f"; not traced: {', '.join(self.skipped_lights)}" if self.skipped_lights else ""))


# -- emission ----------------------------------------------------------------------------------


def uniform_sphere(n: int, rng: np.random.Generator) -> NDArray:
    """(n, 3) unit directions uniform over the sphere (z uniform in [-1, 1], azimuth uniform)."""
    z = rng.uniform(-1.0, 1.0, n)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    r = np.sqrt(np.maximum(0.0, 1 - z * z))
    return np.stack((r * np.cos(phi), r * np.sin(phi), z), axis=-1)


def emit(light, n: int, rng: np.random.Generator):
    """``n`` photons of ``light``, each carrying ``energy · color / n`` times the light's
    profile, as trace mode's lights (:mod:`rtcore.lights`) emit them:

    * a point or spot light of radius 0: from its centre, uniformly over the sphere;
    * of radius ``r``: from a point uniform on the sphere of radius ``r``, cosine-distributed
      about its normal (a sphere of uniform radiance, which every receiver sees as the
      disk of radius ``r`` that Cycles' soft falloff samples);
    * a spot: times :func:`rtcore.lights.spot_attenuation` of the photon's direction;
    * an area light: from a point uniform on its rectangle or ellipse, cosine-distributed
      about its front (−Z).

    Returns
    -------
    O, D, flux : (n, 3) float64
    """
    from . import lights

    centre = light.matrix[:3, 3]
    if light.kind == "area":
        # A point on the rectangle (ellipse), a cosine-distributed direction in front
        edge_u, edge_v, area, ellipse = lights.area_extent(light)
        rand = rng.random((n, 2))
        x, y = lights.uniform_disk(rand) if ellipse else (rand[:, 0] - 0.5, rand[:, 1] - 0.5)
        if ellipse:
            x, y = x / 2, y / 2
        O = centre + x[:, None] * edge_u + y[:, None] * edge_v
        front = np.broadcast_to(-normalize(light.matrix[:3, 2]), (n, 3))
        D = lights.cosine_hemisphere(np.ascontiguousarray(front), rng.random((n, 2)))
        profile = np.full(n, 1.0 if area > 0 else 0.0)
    else:
        normal = uniform_sphere(n, rng)
        if light.size > 0:  # a sphere of radius size, cosine-distributed about its normals
            O = centre + light.size * normal
            D = lights.cosine_hemisphere(normal, rng.random((n, 2)))
        else:
            O, D = np.broadcast_to(centre, (n, 3)).copy(), normal
        profile = lights.spot_attenuation(light, D) if light.kind == "spot" else np.ones(n)
    color = np.asarray(light.color[:3], dtype=np.float64) * light.energy
    return O, D, profile[:, None] * color / n


# -- the camera's side ----------------------------------------------------------------------------


def project(camera: Camera, P: NDArray):
    """Where points ``P`` (N, 3) land on the screen, and the geometry of their connection.

    Returns
    -------
    pixel : (N,) int64
        ``row · Wscr + column``, ``-1`` outside the image (or nearer than the near plane).
    to_camera : (N, 3) float64
        Unit direction from ``P`` towards the camera (``-Dir`` for an orthographic one).
    reach : (N,) float64
        Distance from ``P`` to where the camera's ray starts (its near plane).
    footprint : (N,) float64
        ``cos³α · d² / ProjDist²`` (1 for orthographic cameras): the pixel's
        footprint on a surface facing the camera, in units of ``A_pix``.
    """
    rel = P - camera.Loc
    near = camera.ProjDist if camera.clip_start is None else camera.clip_start
    depth = dot(rel, camera.Dir)
    with np.errstate(divide="ignore", invalid="ignore"):
        if camera.orthographic:
            b, c = dot(rel, camera.Right), dot(rel, camera.Up)
            to_camera = np.broadcast_to(-camera.Dir, P.shape)
            reach = depth - near
            footprint = np.ones(len(P))
        else:
            d = np.sqrt(dot(rel, rel))
            view = rel / d[:, None]
            cos_alpha = dot(view, camera.Dir)
            b = camera.ProjDist * dot(view, camera.Right) / cos_alpha
            c = camera.ProjDist * dot(view, camera.Up) / cos_alpha
            to_camera = -view
            reach = d - near / cos_alpha
            footprint = cos_alpha**3 * d * d / camera.ProjDist**2
        # The plane coordinates to pixels (as Camera.plane_points, inverted)
        column = np.floor((b - camera.shift[0]) * camera.width / camera.Wp + camera.width / 2.0)
        row = np.floor(camera.height / 2.0 - (c - camera.shift[1]) * camera.height / camera.Hp)
    inside = (depth > near) & (depth < camera.clip_end) & (column >= 0) & (column < camera.width)
    inside &= (row >= 0) & (row < camera.height) & np.isfinite(footprint)
    pixel = np.where(inside, row * camera.width + column, -1).astype(np.int64)
    return pixel, to_camera, reach, footprint


def through_pinhole(camera: Camera, O: NDArray, D: NDArray) -> int:
    """How many rays ``O + D·t`` (t > 0, unit ``D``) pass through the pinhole ``Loc``,
    to float64 rounding: within :data:`PINHOLE_ROUNDING` of their length to it
    (orthographic: run along ``-Dir``, to that angle, from in front of the film)."""
    with np.errstate(invalid="ignore", over="ignore"):
        if camera.orthographic:
            off = cross(D, -camera.Dir)
            along = (dot(D, -camera.Dir) > 0) & (dot(O - camera.Loc, camera.Dir) > 0)
            return int(np.count_nonzero(along & (np.sqrt(dot(off, off)) <= PINHOLE_ROUNDING)))
        w = camera.Loc - O
        off = cross(w, D)  # |w × D|: the distance from Loc to the ray's line
        close = np.sqrt(dot(off, off)) <= PINHOLE_ROUNDING * np.sqrt(dot(w, w))
    return int(np.count_nonzero((dot(w, D) > 0) & close))


def diffuse_directions(N: NDArray, rng: np.random.Generator) -> NDArray:
    """(N, 3) cosine-distributed unit directions about unit normals ``N`` (N, 3)."""
    u1, u2 = rng.random(len(N)), rng.random(len(N))
    helper = np.where((np.abs(N[:, 0]) < 0.9)[:, None], np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    T1 = normalize(cross(N, helper))
    T2 = cross(N, T1)
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    return normalize(T1 * (r * np.cos(phi))[:, None] + T2 * (r * np.sin(phi))[:, None]
                     + N * np.sqrt(np.maximum(0.0, 1 - u1))[:, None])


# -- photon hits ---------------------------------------------------------------------------------


def connect(scene: Scene, camera: Camera, options: TraceOptions, P, Ng, Ns, D, flux, albedo, report):
    """The diffuse photon hits' contributions to the image.

    ``P`` (M, 3) hit points, ``Ng``/``Ns`` geometric and shading unit normals facing
    the photon, ``D`` the photons' directions, ``flux``, ``albedo`` (M, 3)
    (``base_color · diffuse``). Returns ``(pixel (K,), radiance (K, 3))``.
    """
    pixel, to_camera, reach, footprint = project(camera, P)
    report.offscreen += int(np.count_nonzero(pixel < 0))
    cos_cam = dot(Ng, to_camera)
    cos_g, cos_s = -dot(Ng, D), -dot(Ns, D)
    # The camera must see the lit side, and the shading normal must face the light (as trace's cosine)
    facing = (pixel >= 0) & (cos_cam > 0) & (cos_s > 0) & (cos_g > 0)
    rows = np.flatnonzero(facing)
    link = spawn_rays(P[rows], to_camera[rows], Ng[rows], rule=options.spawn, threshold=options.threshold)
    link.tmax = np.minimum(link.tmax, reach[rows] * (1 - 1e-9))
    seen = ~scene.occluded(link, options)
    rows = rows[seen]
    report.connected += len(rows)
    report.hidden += int(np.count_nonzero(pixel >= 0)) - len(rows)
    # (albedo / π) · φ · (cos_s / cos_g) · cos_cam / (A_pix · footprint)
    A_pix = (camera.Wp / camera.width) * (camera.Hp / camera.height)
    scale = (cos_s[rows] / cos_g[rows]) * cos_cam[rows] / (np.pi * A_pix * footprint[rows])
    return pixel[rows], albedo[rows] * flux[rows] * scale[:, None]


def trace_photons(scene, camera, options, rays: Rays, flux, max_depth: int, rng, found: list, report) -> None:
    """Follow one chunk of photons through ``max_depth`` specular bounces, appending every
    diffuse hit's contribution ``(pixel (K,), radiance (K, 3))`` to ``found``, bounce by bounce."""
    for depth in range(max_depth + 1):
        report.through_pinhole += through_pinhole(camera, rays.origins, rays.directions)
        hits = scene.intersect(rays, options)
        report.escaped += int(np.count_nonzero(~hits.hit))
        rays, hits, flux = rays.subset(hits.hit), hits.subset(hits.hit), flux[hits.hit]
        if not len(rays):
            return
        D = rays.directions
        P = rays.point(hits.t)
        # Normals facing the photon
        outside = dot(hits.normal, D) < 0
        flip = np.where(outside, 1.0, -1.0)[:, None]
        Ng = hits.normal * flip
        Ns = normalize(material_normals(scene, hits, D) * flip)
        surface = surfaces(scene, hits)
        albedo = surface.diffuse
        # Diffuse part: connected to the camera; its re-emission counted at the pinhole
        lit = albedo.max(axis=1) > 0
        report.diffuse_hits += int(np.count_nonzero(lit))
        pixel, radiance = connect(scene, camera, options, P[lit], Ng[lit], Ns[lit], D[lit], flux[lit],
                                  albedo[lit], report)
        found.append((pixel, radiance))
        report.through_pinhole += through_pinhole(camera, P[lit], diffuse_directions(Ns[lit], rng))
        if depth == max_depth:
            return
        # Specular part: the photon goes on, as the Whitted model allows (trace's rule, shade.trace)
        R, T, reflect_w, refract_w = specular_bounce(D, Ns, outside, surface.ior, np.zeros(len(D)),
                                                     surface.transmission, surface.tint, flux)
        reflect_w = reflect_w * surface.reflect_tint + flux * surface.mirror
        parts = []
        for direction, w, normal in ((R, reflect_w, Ng), (T, refract_w, Ng), (D, flux * surface.transparent, -Ng)):
            go = w.max(axis=1) > MIN_WEIGHT * flux.max(axis=1)
            if go.any():
                parts.append((spawn_rays(P[go], direction[go], normal[go], rule=options.spawn,
                                         threshold=options.threshold), w[go]))
        if not parts:
            return
        rays = Rays(*(np.concatenate([getattr(p[0], k) for p in parts]) for k in ("origins", "directions", "tmin",
                                                                                  "tmax")))
        flux = np.concatenate([p[1] for p in parts])


def photon_counts(scene: Scene, photons: int) -> list[tuple[int, object, int]]:
    """``(light index, light, photons)`` for every traced light, shared in proportion to power."""
    traced = [(k, light) for k, light in enumerate(scene.lights) if light.kind in FORWARD_LIGHTS]
    power = np.array([light.energy * max(light.color[:3]) for _, light in traced], dtype=np.float64)
    if not traced or power.sum() <= 0:
        return []
    share = np.floor(photons * power / power.sum()).astype(np.int64)
    share[np.argmax(power)] += photons - share.sum()
    return [(k, light, int(n)) for (k, light), n in zip(traced, share) if n > 0]


def photon_chunks(scene: Scene, photons: int) -> list[tuple]:
    """``(light index, light, chunk, photons in the chunk, photons of the light)`` of every chunk."""
    return [(k, light, chunk, min(PHOTON_CHUNK, n - start), n)
            for k, light, n in photon_counts(scene, photons)
            for chunk, start in enumerate(range(0, n, PHOTON_CHUNK))]


def trace_chunk(scene, camera, options, task, max_depth: int, seed: int):
    """Emit and trace one chunk; returns its ``(pixel (K,), radiance (K, 3), ForwardReport)``."""
    k, light, chunk, m, n = task
    report = ForwardReport()
    rng = np.random.default_rng((seed, k, chunk))
    O, D, flux = emit(light, m, rng)
    flux *= m / n  # emit() shares the light's power over m photons; over n in all
    report.photons += m
    bright = flux.max(axis=1) > 0
    report.dark += int(np.count_nonzero(~bright))
    found: list = []
    trace_photons(scene, camera, options, Rays(O[bright], D[bright], tmin=0.0), flux[bright], max_depth, rng,
                  found, report)
    pixel = np.concatenate([f[0] for f in found]) if found else np.zeros(0, dtype=np.int64)
    radiance = np.concatenate([f[1] for f in found]) if found else np.zeros((0, 3))
    return pixel, radiance, report


def forward_image(scene: Scene, camera: Camera, options: TraceOptions, photons: int, max_depth: int = 4,
                  seed: int = 0, workers: int = 1, check=None, start_method: str | None = None,
                  ) -> tuple[NDArray, ForwardReport]:
    """Light tracing of ``photons`` photons (see the module docstring).

    Chunks go to ``workers`` processes, forked or spawned as ``start_method``
    says (:func:`rtcore.workers.start_method`: spawned ones map the prepared
    scene from shared memory); their contributions are added in chunk order, so
    the image is the same for any number of workers and either start method.
    ``check()``, if given, is called after each chunk and while workers start
    (it raises to cancel).

    Returns
    -------
    rgb : (H, W, 3) float64
        The light the photons bring to each pixel (the camera's direct view of
        the world and of emission not included).
    report : ForwardReport
    """
    from . import workers as process_pool

    skipped = [light.name for light in scene.lights if light.kind not in FORWARD_LIGHTS]
    if getattr(scene.world, "lights_surfaces", False):
        skipped.append("the world")
    report = ForwardReport(skipped_lights=skipped)
    image = np.zeros((camera.height * camera.width, 3))
    scene.prepare(options)
    tasks = photon_chunks(scene, photons)

    job = (scene, camera, options, max_depth, seed)
    if workers > 1 and len(tasks) > 1:
        if process_pool.start_method(start_method) == "fork":
            done = process_pool.forked_map(partial(_trace_shared, job), tasks, workers, check)
        else:
            done = process_pool.spawned_map(_trace_shared, job, tasks, workers, check)
        results = {}
        for task, value in done:
            results[task[0], task[2]] = value  # (light, chunk)
            if check is not None:
                check()
        ordered = (results[task[0], task[2]] for task in tasks)
    else:
        ordered = (_trace_shared(job, task) for task in tasks)
    # Contributions added in chunk order, whoever traced them
    for pixel, radiance, counts in ordered:
        np.add.at(image, pixel, radiance)
        for name in ("photons", "dark", "escaped", "diffuse_hits", "connected", "offscreen", "hidden",
                     "through_pinhole"):
            setattr(report, name, getattr(report, name) + getattr(counts, name))
        if check is not None:
            check()
    return image.reshape(camera.height, camera.width, 3), report


def _trace_shared(job, task):
    """:func:`trace_chunk` of one ``task`` for ``job = (scene, camera, options, max_depth, seed)``
    (module level: spawned workers import it)."""
    scene, camera, options, max_depth, seed = job
    return trace_chunk(scene, camera, options, task, max_depth, seed)


def eye_terms(scene: Scene, hits, directions: NDArray) -> NDArray:
    """(N, 3) what the camera sees directly along primary rays of unit ``directions`` (N, 3) with ``hits``: the
    world where they escape, the emission of what they hit."""
    out = np.zeros((len(hits.t), 3))
    out[~hits.hit] = world_seen(scene, directions[~hits.hit])
    if hits.hit.any():
        out[hits.hit] = surfaces(scene, hits.subset(hits.hit)).emission
    return out


def write_report(image_path, report: dict):
    """Write ``report`` beside the image at ``image_path`` as ``IMAGE.photons.json``
    (atomically); returns its path."""
    import json
    from pathlib import Path

    from .io.atomic import atomic_open

    path = Path(f"{image_path}.photons.json")
    with atomic_open(path, "w", encoding="utf-8") as f:
        json.dump(report, f, indent=1)
        f.write("\n")
    return path
