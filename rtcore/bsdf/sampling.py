"""Evaluating and sampling closures for the path mode: every lobe of a set of hits in one flat table.

The hits' closures (:class:`~rtcore.bsdf.Closures`, one set per object) become one
:class:`LobeTable`, a row per lobe with the hit it belongs to, so that every hit's
lobes are evaluated (:func:`evaluate`) and one of them drawn (:func:`sample`) without a
loop over hits. Directions are in each hit's shading frame (z = the normal on the
viewer's side), pointing away from the surface; values include the cosine of ``wo``.

- ``diffuse``: Lambert, ``weight · cos / π``, sampled cosine-weighted (pdf ``cos / π``);
  ``translucent`` the same on the far side;
- ``reflection``: single-scattering GGX (:func:`rtcore.bsdf.ggx.eval_reflection`) times
  its Fresnel model, times its energy scale (``1 / E`` of the table albedo at the roughness it
  was made with: Multiscatter GGX's energy preservation, the weight carrying the Kulla-Conty
  darkening; 1 for plain GGX), sampled from the
  visible normals (Heitz 2018; pdf ``G1(wi) D(H) / (4 cos_i)``);
- ``glass``: GGX reflection or refraction chosen by the dielectric Fresnel of the sampled
  facet; *singular* (sampled, never evaluated: no light sampling through it);
- ``velvet``: the Sheen BSDF node's Ashikhmin (Velvet) lobe of width ``sigma`` (kept in ``alpha``),
  Cycles' ``bsdf_ashikhmin_velvet_eval`` (``D G / (4 cos_i)``), sampled uniformly over the
  hemisphere (pdf ``1 / 2π``); a glossy closure for the passes, a diffuse bounce for the counters.

Where a Normal Map or Bump tilts the normal, every value is times Cycles' bump shadowing
(:func:`bump_shadowing`). Approximated: the ``sheen`` lobe is a Lambert lobe of its weight (its albedo is Cycles'; the
shape of Cycles' LTC lobe, whose fitted transform rtcore has not, is not). Not handled:
anisotropy's tangent (the frame is arbitrary about the normal), refraction through rough glass
with light sampling.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import fresnel, ggx

#: Lobe kinds by their number in :attr:`LobeTable.kind`
KINDS = ("diffuse", "translucent", "reflection", "glass", "velvet")
#: Fresnel models by their number in :attr:`LobeTable.model`
MODELS = ("none", "dielectric", "schlick_ior", "f82")
#: Cycles' ``BSDF_ROUGHNESS_SQ_THRESH``: a microfacet lobe whose alpha² is at most this is a
#: perfect mirror or window, sampled only (``bsdf_microfacet_eval_flag``)
ROUGHNESS_SQ_THRESH = 2e-10
#: Which bounce counter each kind's scattering adds to (:mod:`rtcore.path`; Cycles' ``path_state_next``
#: by the sampled label: a translucent lobe transmits, so it spends the transmission counter, and a
#: glass lobe's reflection the glossy one)
COUNTER = {"diffuse": "diffuse", "translucent": "transmission", "reflection": "glossy", "glass": "transmission",
           "velvet": "diffuse"}  # (bsdf_ashikhmin_velvet_sample's label: LABEL_REFLECT | LABEL_DIFFUSE)


@dataclass
class LobeTable:
    """``L`` lobes of ``n`` hits: ``row`` (L,) the hit, ``kind`` and ``model`` (L,) numbers of
    :data:`KINDS` and :data:`MODELS`, ``weight``, ``f0``, ``b``, ``tint_r``, ``tint_t`` (L, 3),
    ``alpha``, ``ior``, ``f90``, ``scale`` (L,: a reflection's energy scale,
    :func:`rtcore.bsdf.energy.energy_scale`)."""

    n: int
    row: NDArray
    kind: NDArray
    model: NDArray
    weight: NDArray
    f0: NDArray
    b: NDArray
    tint_r: NDArray
    tint_t: NDArray
    alpha: NDArray
    ior: NDArray
    f90: NDArray
    scale: NDArray
    pick: NDArray | None = None  # (L,) Cycles' sample weights (:func:`selection`)
    #: (n, 3) each hit's smoothed normal (Cycles' ``sd->N``, before a Normal Map or Bump) in its local
    #: frame, for Cycles' bump shadowing (:func:`bump_shadowing`); None: the hits' normals themselves
    smooth: NDArray | None = None
    #: (L, 3) each lobe's own normal (Cycles' ``sc->N``: a BSDF's Normal input, a specular lobe's valid
    #: reflection normal, the coat's Coat Normal), world space as made, in the hit's local frame after
    #: :meth:`in_frame`; a zero row, or None, is the hit's normal
    normal: NDArray | None = None
    #: (n, 3) each hit's geometric normal (viewer's side) in its local frame: a sample that reflects
    #: below it or refracts above it is dropped, as Cycles' samplers drop it; None: not checked
    geometric: NDArray | None = None

    def in_frame(self, T: NDArray, B: NDArray, N: NDArray, Ns: NDArray, Ng: NDArray | None = None) -> "LobeTable":
        """The table with its lobes' normals, the hits' smoothed normals ``Ns`` and geometric normals
        ``Ng`` (n, 3) put in the hits' local frames ``(T, B, N)`` (n, 3 each), in place."""
        def local(v, rows):
            return np.stack([np.sum(v * T[rows], axis=1), np.sum(v * B[rows], axis=1), np.sum(v * N[rows], axis=1)], 1)

        self.smooth = local(Ns, slice(None))
        self.geometric = None if Ng is None else local(Ng, slice(None))
        if self.normal is not None:
            found = local(self.normal, self.row)
            length = np.linalg.norm(found, axis=1, keepdims=True)
            with np.errstate(invalid="ignore", divide="ignore"):
                self.normal = np.where(length > 0, found / length, [0.0, 0.0, 1.0])
        return self

    @classmethod
    def of(cls, n: int, parts: list) -> "LobeTable":
        """The table of ``parts``: ``(rows, closures)`` pairs, the hits (k,) and their closures."""
        columns = {name: [] for name in ("row", "kind", "model", "weight", "f0", "b", "tint_r", "tint_t",
                                         "alpha", "ior", "f90", "scale", "pick", "normal")}
        for rows, found in parts:
            k = len(rows)
            for lobe in found.lobes:
                kind = "diffuse" if lobe.kind == "sheen" else lobe.kind  # its albedo, a Lambert shape
                if kind not in KINDS:
                    continue
                p = lobe.params

                def get(name, default, width=None):
                    shape = (k,) if width is None else (k, 3)
                    value = np.asarray(p.get(name, default), dtype=np.float64)
                    if width is not None and value.ndim == 1 and value.shape[0] == k:
                        value = value[:, None]
                    return np.broadcast_to(value, shape).astype(np.float64)

                columns["row"].append(rows)
                columns["kind"].append(np.full(k, KINDS.index(kind)))
                columns["model"].append(np.full(k, MODELS.index(p.get("fresnel", "none"))))
                columns["weight"].append(np.broadcast_to(lobe.weight, (k, 3)).astype(np.float64))
                drawn = lobe.weight.mean(axis=-1) if lobe.sample_weight is None else lobe.sample_weight
                columns["pick"].append(np.broadcast_to(drawn, (k,)).astype(np.float64))
                alpha = np.sqrt(get("alpha_x", 0.0) * get("alpha_y", 0.0))  # isotropic: the frame has no tangent
                for name, value in (("f0", get("f0", 0.0, 3)), ("b", get("b", 0.0, 3)),
                                    ("tint_r", get("reflection_tint", 1.0, 3)),
                                    ("tint_t", get("transmission_tint", 1.0, 3)), ("alpha", alpha),
                                    ("ior", get("ior", 1.5)), ("f90", get("f90", 1.0)),
                                    ("scale", get("energy_scale", 1.0)), ("normal", get("normal", 0.0, 3))):
                    columns[name].append(value)
        empty = {"row": (0,), "kind": (0,), "model": (0,), "alpha": (0,), "ior": (0,), "f90": (0,), "scale": (0,), "pick": (0,)}
        arrays = {name: (np.concatenate(v) if v else np.zeros(empty.get(name, (0, 3))))
                  for name, v in columns.items()}
        arrays["row"] = arrays["row"].astype(np.int64)
        arrays["kind"] = arrays["kind"].astype(np.int64)
        arrays["model"] = arrays["model"].astype(np.int64)
        return cls(n, **arrays)

    def singular(self) -> NDArray:
        """(L,) bool: lobes that are sampled only, never evaluated: glass smoother than Cycles'
        threshold (:data:`ROUGHNESS_SQ_THRESH`; rough glass is evaluated, so light sampling
        and MIS reach through it)."""
        return (self.kind == KINDS.index("glass")) & (self.alpha * self.alpha <= ROUGHNESS_SQ_THRESH)


def fresnel_of(t: LobeTable, cos_h: NDArray) -> NDArray:
    """(L, 3) each reflection lobe's Fresnel at the facet cosines ``cos_h`` (L,)."""
    F = np.ones((len(cos_h), 3))
    for m, name in enumerate(MODELS):
        rows = np.flatnonzero(t.model == m)
        if name == "none" or not len(rows):
            continue
        c = cos_h[rows]
        if name == "dielectric":
            F[rows] = fresnel.dielectric(c, t.ior[rows])[0][:, None]
        elif name == "schlick_ior":
            s = fresnel.schlick_ior_factor(c, t.ior[rows])[:, None]
            F[rows] = (t.f0[rows] + (t.f90[rows, None] - t.f0[rows]) * s) * t.tint_r[rows]
        else:
            F[rows] = fresnel.f82(c, t.f0[rows], t.b[rows])
    return F


def evaluate(t: LobeTable, wi: NDArray, wo: NDArray, usable: NDArray | None = None,
             only_usable: bool = False, drawn: NDArray | None = None) -> tuple[NDArray, NDArray]:
    """Every hit's non-singular lobes at directions ``wi``, ``wo`` (n, 3) (local frames).

    Returns
    -------
    value : (n, 3) the BSDF times ``cos(wo)`` summed over the lobes (the ``usable`` ones if ``only_usable``)
    pdf : (n,) the density of drawing ``wo`` by :func:`sample` among the lobes ``usable``
        (L,) bool (default all), per unit solid angle
    """
    usable = np.ones(len(t.row), bool) if usable is None else usable
    v, p = lobe_values(t, wi, wo, drawn)
    value = np.zeros((t.n, 3))
    keep = ~t.singular()
    counted = keep & usable if only_usable else keep
    np.add.at(value, t.row[counted], v[counted])
    return value, mixture_pdf(t, p, usable)


def lobe_values(t: LobeTable, wi: NDArray, wo: NDArray, drawn: NDArray | None = None) -> tuple[NDArray, NDArray]:
    """Each lobe's value (L, 3) (the BSDF times ``cos(wo)``) and own sampling density (L,) at its
    hit's directions ``wi``, ``wo`` (n, 3); singular lobes' are not meaningful (:func:`evaluate`)."""
    hit_wo = wo[t.row]
    a, b = to_lobe(wi[t.row], t.normal), to_lobe(hit_wo, t.normal)  # (each lobe in its own normal's frame)
    v, p = np.zeros((len(t.row), 3)), np.zeros(len(t.row))
    # Lambert on the viewer's side (diffuse) or the far side (translucent)
    for kind, sign in (("diffuse", 1.0), ("translucent", -1.0)):
        rows = np.flatnonzero(t.kind == KINDS.index(kind))
        cos_o = np.maximum(sign * b[rows, 2], 0.0)
        v[rows] = t.weight[rows] * (cos_o / np.pi)[:, None]
        p[rows] = cos_o / np.pi
    # GGX reflection: D G2 F / (4 cos_i) over E; pdf of the visible normals G1 D / (4 cos_i)
    rows = np.flatnonzero(t.kind == KINDS.index("reflection"))
    if len(rows):
        al, ai, ao = t.alpha[rows], a[rows], b[rows]
        al = np.maximum(al, 1e-4)
        H = ai + ao
        H = H / np.maximum(np.linalg.norm(H, axis=1, keepdims=True), 1e-300)
        F = fresnel_of(_subset(t, rows), np.sum(ai * H, axis=1))
        f = ggx.eval_reflection(al, al, ai, ao) * t.scale[rows]
        v[rows] = t.weight[rows] * F * f[:, None]
        ok = (ai[:, 2] > 0) & (ao[:, 2] > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            pr = ggx.D(al, al, H) / (1.0 + ggx.lambda_(al, al, ai)) / (4.0 * ai[:, 2])
        p[rows] = np.where(ok, pr, 0.0)
    # Velvet (Ashikhmin): D G / (4 cos_i) on the viewer's side, uniform over the hemisphere
    rows = np.flatnonzero(t.kind == KINDS.index("velvet"))
    if len(rows):
        v[rows] = t.weight[rows] * velvet(t.alpha[rows], a[rows], b[rows])[:, None]
        p[rows] = np.where(b[rows, 2] > 0, 0.5 / np.pi, 0.0)
    # Rough glass: reflection and refraction (singular glass is never evaluated)
    rows = np.flatnonzero((t.kind == KINDS.index("glass")) & ~t.singular())
    if len(rows):
        v[rows], p[rows] = _glass_values(t, rows, a[rows], b[rows])
    return v * bump_shadowing(t, hit_wo, drawn)[:, None], p


#: The lobe kinds Cycles counts as diffuse closures (``CLOSURE_IS_BSDF_DIFFUSE``: the sheen is a diffuse here)
DIFFUSE_KINDS = (KINDS.index("diffuse"), KINDS.index("translucent"))


def bump_shadowing(t: LobeTable, wo: NDArray, drawn: NDArray | None = None) -> NDArray:
    """(L,) Cycles' ``bump_shadowing_term`` of each lobe at its direction ``wo`` (L, 3) (local), where
    the hit's normal is not its smoothed one ``t.smooth`` (a Normal Map, a Bump): 0 where ``wo`` and
    the lobe's normal lie on different sides of the smoothed surface (light leaking through
    it), and for diffuse lobes the GGX shadowing ``G1(α², |Ns·wo|)`` of ``α² = min(tan²(Ns, N) / 8, 1)``
    (Conty Estevez et al. 2019: Bump Map Correction, on by default), as ``bsdf_eval`` applies it; the
    lobes ``drawn`` (L,) bool, each hit's sampled one, as ``bsdf_sample`` does: a glossy one spared the
    first test. 1 everywhere without ``t.smooth``."""
    if t.smooth is None or not len(t.row):
        return np.ones(len(t.row))
    Ns = t.smooth[t.row]
    n = np.tile([0.0, 0.0, 1.0], (len(t.row), 1)) if t.normal is None else _lobe_normals(t.normal)
    cos_nsi, cos_nsn, cos_ni = np.sum(Ns * wo, axis=1), np.sum(Ns * n, axis=1), np.sum(n * wo, axis=1)
    same = cos_nsn >= 1.0 - 1e-12  # (the lobe's normal is the smoothed one: Cycles' isequal)
    diffuse = np.isin(t.kind, DIFFUSE_KINDS)
    leaks = (cos_nsi * cos_nsn * cos_ni < 0.0) & (diffuse | (True if drawn is None else ~drawn))
    cos_i, cos_d = np.abs(cos_nsi), np.minimum(np.abs(cos_nsn), 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha2 = np.clip(0.125 * (1.0 / (cos_d * cos_d) - 1.0), 0.0, 1.0)
        lam = 0.5 * (np.sqrt(1.0 + alpha2 * np.maximum(1.0 / (cos_i * cos_i) - 1.0, 0.0)) - 1.0)
        soft = np.where(cos_i >= 1.0, 1.0, np.where(cos_i < 1e-6, 0.0, 1.0 / (1.0 + lam)))
    soft = np.where(diffuse, soft, 1.0)
    return np.where(same, 1.0, np.where(leaks, 0.0, soft))


def velvet(sigma: NDArray, wi: NDArray, wo: NDArray) -> NDArray:
    """(k,) Cycles' Ashikhmin velvet BSDF times ``cos(wo)`` at local directions ``wi``, ``wo`` (k, 3)
    (``bsdf_ashikhmin_velvet_eval``: ``sigma`` (k,) at least 0.01; 0 below either side or at the poles)."""
    inv_sigma2 = 1.0 / np.maximum(sigma, 0.01) ** 2
    cos_i, cos_o = wi[:, 2], wo[:, 2]
    H = wi + wo
    H = H / np.maximum(np.linalg.norm(H, axis=1, keepdims=True), 1e-300)
    cos_nh, cos_hi = H[:, 2], np.abs(np.sum(wi * H, axis=1))
    ok = (cos_i > 0) & (cos_o > 0) & (np.abs(cos_nh) < 1.0 - 1e-5) & (cos_hi > 1e-5)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratio = np.maximum(cos_nh / cos_hi, 1e-5)
        G = np.minimum(1.0, np.minimum(2.0 * np.abs(ratio * cos_i), 2.0 * np.abs(ratio * cos_o)))
        sin2 = 1.0 - cos_nh * cos_nh
        D = np.exp(-(cos_nh * cos_nh) / sin2 * inv_sigma2) * inv_sigma2 / np.pi / (sin2 * sin2)
        out = 0.25 * D * G / cos_i
    return np.where(ok, np.nan_to_num(out), 0.0)


def glass_fresnel(t: LobeTable, rows: NDArray, cos_h: NDArray) -> tuple[NDArray, NDArray]:
    """(m, 3) each glass lobe ``rows``' reflectance and transmittance at facet cosines ``cos_h``
    (m,), tints included (Cycles' ``microfacet_fresnel``: the generalized Schlick on the real
    Fresnel curve, ``1 − F`` through; nothing through under total internal reflection)."""
    c, ior = cos_h, t.ior[rows]
    if not len(rows):
        return np.zeros((0, 3)), np.zeros((0, 3))
    s = fresnel.schlick_ior_factor(c, ior)[:, None]
    F = np.where((t.model[rows] == MODELS.index("schlick_ior"))[:, None],
                 t.f0[rows] + (t.f90[rows, None] - t.f0[rows]) * s, fresnel.dielectric(c, ior)[0][:, None])
    return F * t.tint_r[rows], (1.0 - F) * t.tint_t[rows]


def _glass_values(t: LobeTable, rows: NDArray, ai: NDArray, ao: NDArray) -> tuple[NDArray, NDArray]:
    """The glass lobes ``rows``' values (m, 3, times ``cos(wo)`` and their energy scale) and
    densities (m,) at directions ``ai``, ``ao`` (m, 3), as Cycles' ``bsdf_microfacet_eval``:
    reflection ``R D G2 / (4 cos_i)``, refraction (Walter et al. 2007) ``T D G2 η² |cos_hi cos_ho|
    / (cos_i |η wo + wi|²)``; the density is the visible normals' times the share Cycles draws
    each by (``average(R) / average(R + T)``)."""
    al, eta = np.maximum(t.alpha[rows], 1e-4), t.ior[rows]
    refracts = ao[:, 2] < 0
    H = np.where(refracts[:, None], -(eta[:, None] * ao + ai), ai + ao)
    length = np.maximum(np.linalg.norm(H, axis=1), 1e-300)
    H = H / length[:, None]
    H = H * np.where(H[:, 2] < 0, -1.0, 1.0)[:, None]  # the facet on the normal's side
    cos_hi, cos_ho = np.sum(ai * H, axis=1), np.sum(ao * H, axis=1)
    R, T = glass_fresnel(t, rows, cos_hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = R.mean(axis=1) / (R + T).mean(axis=1)
        common = ggx.D(al, al, H) / ai[:, 2] * np.where(
            refracts, eta * eta * np.abs(cos_hi * cos_ho) / (length * length), 0.25)
        li, lo = ggx.lambda_(al, al, ai), ggx.lambda_(al, al, ao)
        value = np.where(refracts[:, None], T, R) * (common / (1.0 + li + lo) * t.scale[rows])[:, None]
        pdf = common * np.where(refracts, 1.0 - share, share) / (1.0 + li)
    # Valid pairs: seen from above, the facet facing wi, and wo on its far side when refracted
    ok = (ai[:, 2] > 0) & (cos_hi > 0) & np.where(refracts, cos_ho < 0, cos_ho > 0)
    ok &= np.isfinite(pdf) & np.isfinite(value).all(axis=1)
    return np.where(ok[:, None], value, 0.0), np.where(ok, pdf, 0.0)


def mixture_pdf(t: LobeTable, p: NDArray, usable: NDArray) -> NDArray:
    """(n,) the density of :func:`sample` drawing a direction whose lobe densities are ``p`` (L,),
    among the lobes ``usable`` (L,) bool (singular lobes never draw it)."""
    prob = selection(t) * (usable & ~t.singular())
    prob = prob / np.maximum(np.bincount(t.row, prob, t.n)[t.row], 1e-300)
    pdf = np.zeros(t.n)
    np.add.at(pdf, t.row, prob * p)
    return pdf


def _subset(t: LobeTable, rows: NDArray) -> LobeTable:
    return LobeTable(t.n, *(getattr(t, f)[rows] for f in ("row", "kind", "model", "weight", "f0", "b", "tint_r",
                                                          "tint_t", "alpha", "ior", "f90", "scale")),
                     pick=None if t.pick is None else t.pick[rows], smooth=t.smooth,
                     normal=None if t.normal is None else t.normal[rows], geometric=t.geometric)


def lobe_basis(n: NDArray) -> tuple[NDArray, NDArray]:
    """(k, 3) twice: two unit tangents completing the unit normals ``n`` (k, 3) to right-handed frames
    (Duff et al. 2017); ``(1, 0, 0), (0, 1, 0)`` for ``(0, 0, 1)``."""
    sign = np.where(n[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t1 = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    t2 = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return t1, t2


def _lobe_normals(n: NDArray) -> NDArray:
    """``n`` (k, 3) with its zero rows (a lobe on the hit's own normal, before :meth:`LobeTable.in_frame`
    puts them in the local frame) as ``(0, 0, 1)``."""
    return np.where((np.abs(n).max(axis=1) > 0)[:, None], n, [0.0, 0.0, 1.0])


def to_lobe(v: NDArray, n: NDArray | None) -> NDArray:
    """(k, 3) local directions ``v`` in the frames of the lobe normals ``n`` (k, 3) (None: as they are)."""
    if n is None:
        return v
    n = _lobe_normals(n)
    t1, t2 = lobe_basis(n)
    return np.stack([np.sum(v * t1, axis=1), np.sum(v * t2, axis=1), np.sum(v * n, axis=1)], axis=1)


def from_lobe(v: NDArray, n: NDArray | None) -> NDArray:
    """The inverse of :func:`to_lobe`."""
    if n is None:
        return v
    n = _lobe_normals(n)
    t1, t2 = lobe_basis(n)
    return t1 * v[:, :1] + t2 * v[:, 1:2] + n * v[:, 2:]


def selection(t: LobeTable) -> NDArray:
    """(L,) how likely each lobe is drawn, unnormalised: Cycles' sample weight, which the
    closures set (:func:`rtcore.bsdf.energy.sample_weight`: for a microfacet lobe its weight's
    mean times its albedo estimate at the view cosine), else its weight's mean. Which lobe a
    bounce draws decides the bounce counter it spends (``path_state_next``), so this, not
    only the noise, is Cycles' picture where the bounce limits bind."""
    return np.maximum(t.weight.mean(axis=1) if t.pick is None else t.pick, 0.0)


def choose(t: LobeTable, usable: NDArray, u: NDArray) -> tuple[NDArray, NDArray]:
    """One lobe per hit among ``usable`` (L,) ones, with probability proportional to
    :func:`selection`, for uniform ``u`` (n,): ``(lobe (n,) int, -1 where none; its probability (n,))``."""
    prob = selection(t) * usable
    total = np.bincount(t.row, prob, t.n)
    order = np.argsort(t.row, kind="stable")
    C = np.cumsum(prob[order])
    # Per hit: its lobes' span in the sorted order and the cumulative sum before it
    start = np.searchsorted(t.row[order], np.arange(t.n), side="left")
    end = np.searchsorted(t.row[order], np.arange(t.n), side="right")
    base = np.where(start > 0, C[np.maximum(start - 1, 0)] if len(C) else 0.0, 0.0)
    k = np.searchsorted(C, base + u * total, side="right") if len(C) else np.zeros(t.n, np.int64)
    k = np.clip(k, start, np.maximum(end - 1, start))
    ok = (total > 0) & (end > start)
    lobe = np.where(ok, order[np.minimum(k, max(len(order) - 1, 0))] if len(order) else -1, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(ok, prob[np.maximum(lobe, 0)] / total, 0.0) if len(prob) else np.zeros(t.n)
    return lobe, p


def sample(t: LobeTable, wi: NDArray, usable: NDArray, u: NDArray):
    """A direction per hit from one of its ``usable`` (L,) lobes, for uniform ``u`` (n, 4).

    Returns
    -------
    wo : (n, 3) local directions
    weight : (n, 3) the BSDF times the cosine over the pdf (0 where no lobe could be drawn)
    pdf : (n,) the mixture's density of ``wo`` (:func:`evaluate`; ``inf`` after a singular lobe)
    lobe : (n,) the drawn lobe's row in ``t``, -1 for none
    """
    n = t.n
    lobe, p_lobe = choose(t, usable, u[:, 0])
    drawn = lobe >= 0
    L = np.maximum(lobe, 0)
    kind = np.where(drawn, t.kind[L] if len(t.kind) else -1, -1)
    own = None if t.normal is None or not len(t.kind) else t.normal[L]  # (the drawn lobe's frame)
    wi_hit, wi = wi, to_lobe(wi, own)
    wo = np.zeros((n, 3))
    wo[:, 2] = 1.0
    # Cosine-weighted about the normal, or about its opposite (translucent)
    x, y = _disk(u[:, 1], u[:, 2])
    z = np.sqrt(np.maximum(0.0, 1.0 - x * x - y * y))
    lambert = (kind == 0) | (kind == 1)
    wo[lambert] = np.stack([x, y, np.where(kind == 1, -z, z)], axis=1)[lambert]
    # Uniform over the hemisphere (velvet: Cycles' sample_uniform_hemisphere)
    uniform = kind == KINDS.index("velvet")
    zu, phi = u[:, 1], 2.0 * np.pi * u[:, 2]
    ru = np.sqrt(np.maximum(0.0, 1.0 - zu * zu))
    wo[uniform] = np.stack([ru * np.cos(phi), ru * np.sin(phi), zu], axis=1)[uniform]
    # GGX: a visible normal, mirrored (reflection) or mirrored/refracted by its Fresnel (glass)
    micro = (kind == 2) | (kind == 3)
    glass_w = np.zeros((n, 3))
    # A drawn lobe's sample that leaves on the wrong side is dropped whole, as Cycles drops it
    # (LABEL_NONE: a reflection below the surface, a refraction above), not evaluated as the other kind
    kept = np.ones(n, bool)
    transmits = kind == KINDS.index("translucent")
    if micro.any():
        rows = np.flatnonzero(micro)
        al = np.maximum(t.alpha[L[rows]], 1e-4)
        H = ggx.sample_vndf(wi[rows], al, al, u[rows, 1], u[rows, 2])
        R = ggx.reflect(wi[rows], H)
        wo[rows] = R
        kept[rows] = R[:, 2] > 0
        glass = np.flatnonzero(kind[rows] == 3)
        if len(glass):
            # Reflect or refract by the share of the facet's tinted reflectance (Cycles' pdf_reflect)
            g, lg = rows[glass], L[rows[glass]]
            Hg = H[glass]
            cos_h = np.sum(wi[g] * Hg, axis=1)
            _, cos_t = fresnel.dielectric(cos_h, t.ior[lg])
            Rf, Tf = glass_fresnel(t, lg, cos_h)
            with np.errstate(divide="ignore", invalid="ignore"):
                share = np.nan_to_num(Rf.mean(axis=1) / (Rf + Tf).mean(axis=1), nan=1.0)
            refracts = u[g, 3] >= share
            transmits[g] = refracts
            wo[g] = np.where(refracts[:, None], ggx.refract(wi[g], Hg, cos_t, t.ior[lg]), R[glass])
            ok = np.where(refracts, wo[g, 2] < 0, wo[g, 2] > 0)
            kept[g] = ok
            with np.errstate(divide="ignore", invalid="ignore"):
                chosen = np.where(refracts[:, None], Tf / (1.0 - share)[:, None], Rf / share[:, None])
            glass_w[g] = t.weight[lg] * np.nan_to_num(chosen) * (ok * t.scale[lg])[:, None]
    wo = from_lobe(wo, own)
    if t.geometric is not None:  # (Cycles' samplers: a reflection below Ng, a refraction above it, is none)
        side = np.sum(wo * t.geometric, axis=1)
        kept &= np.where(transmits, side < 0.0, side > 0.0)
    chosen = np.zeros(len(t.row), bool)
    chosen[L[drawn]] = True
    value, pdf = evaluate(t, wi_hit, wo, usable, only_usable=True, drawn=chosen)
    singular = (kind == 3) & (t.singular()[L] if len(t.kind) else False)
    with np.errstate(divide="ignore", invalid="ignore"):
        weight = np.where(singular[:, None], glass_w / np.maximum(p_lobe, 1e-300)[:, None],
                          np.where((pdf > 0)[:, None], value / pdf[:, None], 0.0))
    weight = np.where((drawn & kept)[:, None] & np.isfinite(weight), weight, 0.0)
    return wo, weight, np.where(singular, np.inf, pdf), lobe


def _disk(u1: NDArray, u2: NDArray) -> tuple[NDArray, NDArray]:
    r, phi = np.sqrt(u1), 2.0 * np.pi * u2
    return r * np.cos(phi), r * np.sin(phi)


def blurred(table: LobeTable, min_pdf: NDArray, blur_glossy: float) -> LobeTable:
    """``table`` with its glossy and glass lobes made at least as rough as Cycles' Filter Glossy
    makes them after bounces of least density ``min_pdf`` (n,) (``blur_glossy`` the file's
    ``scene.cycles.blur_glossy``; 0: off).

    Cycles (``kernel/integrator/surface_shader.h``, ``surface_shader_prepare_closures``, with
    ``filter_glossy = 1 / blur_glossy`` from ``scene/integrator.cpp``): where
    ``blur_pdf = min_ray_pdf / blur_glossy < 1`` every BSDF's GGX alpha becomes at least
    ``sqrt(1 − blur_pdf) / 2`` (``bsdf_blur``); camera rays (``min_ray_pdf`` infinite) are not blurred."""
    if blur_glossy <= 0 or not len(table.row):
        return table
    blur_pdf = min_pdf[table.row] / blur_glossy
    rough = np.where(blur_pdf < 1.0, np.sqrt(np.maximum(1.0 - blur_pdf, 0.0)) * 0.5, 0.0)
    glossy = np.isin(table.kind, (KINDS.index("reflection"), KINDS.index("glass")))
    table.alpha = np.where(glossy, np.maximum(table.alpha, rough), table.alpha)
    return table
