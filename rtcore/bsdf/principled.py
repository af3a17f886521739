"""The Principled BSDF as Cycles builds it (``intern/cycles/kernel/svm/closure.h``, Blender 4.x/5.x).

The node is a stack of layers, each taking its share of the weight left by those above it:

1. alpha: a transparent closure of ``1 − alpha``;
2. sheen (weight × tint × its albedo, a diffuse closure): attenuates what is below by that albedo;
3. coat (dielectric GGX of Coat IOR and Roughness): attenuates by its albedo estimate
   (``closure_layering_weight``; from Blender 5 without its energy-preservation darkening),
   then tints what is below by ``coat_tint^(1 / cos_t)``;
4. emission, under sheen and coat;
5. metallic: an F82-Tint conductor of ``f0 = base colour`` and ``F82 = specular tint``,
   then ``weight × (1 − metallic)``;
6. transmission: a GGX glass of the IOR, refraction tinted ``sqrt(base colour)``,
   then ``weight × (1 − transmission)``;
7. the dielectric specular: GGX with the real Fresnel remapped to ``f0 = F0(ior) · 2 ·
   Specular IOR Level · specular tint``; what is below gets ``weight (1 − max(albedo))``;
8. diffuse and subsurface: ``base colour × weight``.

Multiscatter GGX (the node's default) preserves each GGX lobe's energy
(:func:`rtcore.bsdf.energy.darkening`); the coat always does. Every layer's albedo is
Cycles' estimate (:mod:`rtcore.bsdf.energy`), so DiffCol and GlossCol come out as Cycles
writes them. The sheen's albedo comes from a fitted table (Zeltner et al. 2022) that is not
integrated here: sheen is listed as a lobe but does not attenuate the layers below
(:data:`APPROXIMATED`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import NDArray

from .. import materials
from . import energy, fresnel
from .closures import MULTISCATTER, Closures, Lobe

#: Cycles' CLOSURE_WEIGHT_CUTOFF: lighter layers are not made
CUTOFF = 1e-5
#: From this Blender version the coat attenuates the layers under it by its albedo estimate
#: without its energy-preservation darkening (measured: Cycles 5.3 so, 4.5 with it; 5.0 to 5.2
#: not measured, assumed as 5.3)
COAT_LAYERING_UNDARKENED = (5, 0)


#: Inputs of the node that the graph's Principled does not carry yet (numbers, with Blender's defaults).
UNGRAPHED = {"anisotropic": 0.0}

#: The graph's Principled of default inputs: the one owner of the node's defaults (Blender's).
_DEFAULTS = materials.Principled()


@dataclass
class PrincipledInputs:
    """The node's inputs at N hits: floats (N,) and colours (N, 3). An input not given (None)
    takes the node's default, which :class:`rtcore.materials.Principled` owns (widths:
    :data:`rtcore.materials.PRINCIPLED_WIDTHS`); ``emission`` is the colour times the strength."""

    n: int
    base_color: NDArray = None
    metallic: NDArray = None
    roughness: NDArray = None
    ior: NDArray = None
    alpha: NDArray = None
    subsurface_weight: NDArray = None
    specular_ior_level: NDArray = None
    specular_tint: NDArray = None
    anisotropic: NDArray = UNGRAPHED["anisotropic"]
    transmission: NDArray = None
    coat_weight: NDArray = None
    coat_roughness: NDArray = None
    coat_ior: NDArray = None
    coat_tint: NDArray = None
    sheen_weight: NDArray = None
    sheen_tint: NDArray = None
    sheen_roughness: NDArray = None
    emission: NDArray = None
    distribution: str = _DEFAULTS.distribution
    #: the Blender (Cycles) version whose layering to follow (:data:`COAT_LAYERING_UNDARKENED`)
    version: tuple = (5, 3)
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        for f in fields(self):
            if f.name in ("n", "distribution", "version", "extra"):
                continue
            value = getattr(self, f.name)
            value = _default(f.name) if value is None else value
            shape = (self.n, 3) if materials.PRINCIPLED_WIDTHS.get(f.name) == 3 else (self.n,)
            setattr(self, f.name, np.broadcast_to(np.asarray(value, dtype=np.float64), shape).astype(np.float64))


def _default(name: str):
    """The node's default of input ``name`` (a number or a colour)."""
    if name == "emission":
        return np.asarray(_DEFAULTS.emission.value) * _DEFAULTS.emission_strength.value
    return getattr(_DEFAULTS, name).value


def principled(p: PrincipledInputs, mu: NDArray, backfacing: NDArray | None = None,
               coat_mu: NDArray | None = None) -> Closures:
    """The closures of a Principled BSDF at N hits.

    Parameters
    ----------
    p : the inputs at the hits
    mu : (N,) cosine between the shading normal and the direction to the viewer
    backfacing : (N,) bool, hits on the back of the surface (the transmission's IOR inverts)
    coat_mu : (N,) the same cosine for the coat's normal (its Coat Normal; None: ``mu``)
    """
    n = p.n
    mu = np.clip(mu, 1e-6, 1.0)
    backfacing = np.zeros(n, bool) if backfacing is None else backfacing
    multi = p.distribution in MULTISCATTER
    out = Closures(n)
    weight = np.ones((n, 3))
    base = np.maximum(p.base_color, 0.0)
    clamped = np.minimum(base, 1.0)
    roughness = np.clip(p.roughness, 0.0, 1.0)
    metallic, transmission = np.clip(p.metallic, 0, 1), np.clip(p.transmission, 0, 1)
    alpha_x, alpha_y = _anisotropic_alpha(roughness, np.clip(p.anisotropic, 0, 1))

    # 1. Alpha: what is not there passes straight through
    alpha = np.clip(p.alpha, 0.0, 1.0)[:, None]
    out.transparent = weight * (1.0 - alpha)
    weight = weight * alpha
    # 2. Sheen
    weight = _sheen(p, mu, weight, out)
    # 3. Coat
    weight = _coat(p, mu if coat_mu is None else np.clip(coat_mu, 1e-6, 1.0), weight, out)
    # 4. Emission, under sheen and coat
    out.emission = p.emission * weight
    # 5. Metallic: an F82-Tint conductor
    metal = metallic[:, None] * weight
    f0 = clamped
    tint = np.minimum(np.maximum(p.specular_tint, 0.0), 1.0)
    b = np.where((tint == 1.0).all(axis=1, keepdims=True), 0.0, fresnel.f82_tint_B(f0, tint))
    dark = energy.darkening(roughness, mu, fresnel.f82_Fss(f0, b)) if multi else None
    albedo = energy.f82_albedo(roughness, mu, f0)
    drawn = energy.sample_weight(metal, albedo, dark)
    metal = metal if dark is None else metal * dark
    scale = energy.energy_scale(roughness, mu) if multi else 1.0
    _add_glossy(out, Lobe("reflection", metal, {"alpha_x": alpha_x, "alpha_y": alpha_y, "fresnel": "f82",
                                                "f0": f0, "b": b, "energy_scale": scale}, drawn), albedo)
    weight = weight * (1.0 - metallic)[:, None]
    # 6. Transmission: GGX glass, refraction tinted sqrt(base colour)
    weight = _transmission(p, mu, backfacing, weight, transmission, roughness, clamped, multi, out)
    # 7. The dielectric specular layer
    weight = _specular(p, mu, weight, roughness, alpha_x, alpha_y, multi, out)
    # 8. Diffuse and subsurface (both in DiffCol)
    subsurface = np.clip(p.subsurface_weight, 0, 1)[:, None]
    diffuse = base * (1.0 - subsurface) * weight + clamped * subsurface * weight
    out.lobes.append(Lobe("diffuse", diffuse))
    out.diffuse_color = out.diffuse_color + diffuse
    return out


def _sheen(p: PrincipledInputs, mu, weight, out: Closures) -> NDArray:
    """Add the sheen lobe (a diffuse closure: in DiffCol); the weight (N, 3) left under it.

    Cycles (``svm/closure.h``, the Principled's first layer; ``closure/bsdf_sheen.h``): the
    closure's weight is ``weight · sheen · tint`` times the table's albedo at ``(mu,
    roughness)``, and ``closure_layering_weight`` of that albedo darkens what is below."""
    sheen_weight = np.where(p.sheen_weight > CUTOFF, p.sheen_weight, 0.0)
    if not (sheen_weight > 0).any():
        return weight
    rough = np.clip(p.sheen_roughness, energy.SHEEN_ROUGHNESS_MIN, 1.0)
    albedo = energy.sheen_albedo(rough, mu)[:, None]
    lobe = sheen_weight[:, None] * np.maximum(p.sheen_tint, 0.0) * weight * albedo
    out.lobes.append(Lobe("sheen", lobe, {"roughness": rough}))
    out.diffuse_color = out.diffuse_color + lobe
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(weight != 0, lobe / weight, 0.0)
    return energy.layering_weight(ratio, weight)


def _anisotropic_alpha(roughness, anisotropic):
    """alpha_x, alpha_y (N,) of the specular and metallic lobes (Cycles' aspect ``sqrt(1 − 0.9 a)``)."""
    alpha = roughness ** 2
    aspect = np.sqrt(1.0 - 0.9 * anisotropic)
    return alpha / aspect, alpha * aspect


def _add_glossy(out: Closures, lobe: Lobe, albedo: NDArray) -> None:
    """Append a reflective lobe and its reflection albedo (times its weight) to GlossCol."""
    if (lobe.weight > 0).any():
        out.lobes.append(lobe)
        out.glossy_color = out.glossy_color + lobe.weight * albedo


def _coat(p: PrincipledInputs, mu, weight, out: Closures) -> NDArray:
    """Add the coat lobe; the weight (N, 3) left to the layers under it."""
    coat = np.where(p.coat_weight > CUTOFF, p.coat_weight, 0.0)[:, None]
    if not (coat > 0).any():
        return weight
    rough = np.clip(p.coat_roughness, 0, 1)
    ior = np.maximum(p.coat_ior, 1.0)
    # The coat's Fresnel is the plain dielectric; its energy is always preserved
    dark = energy.darkening(rough, mu, np.repeat(fresnel.dielectric_Fss(ior)[:, None], 3, axis=1))
    albedo = energy.dielectric_albedo(rough, mu, ior)[:, None]
    alpha = rough ** 2
    _add_glossy(out, Lobe("reflection", coat * weight * dark,
                          {"alpha_x": alpha, "alpha_y": alpha, "ior": ior, "fresnel": "dielectric",
                           "energy_scale": energy.energy_scale(rough, mu), "layer": "coat"},
                          energy.sample_weight(coat * weight, albedo, dark)), albedo)
    layered = albedo if tuple(p.version) >= COAT_LAYERING_UNDARKENED else dark * albedo
    weight = energy.layering_weight(coat * layered, weight)
    # The coat's tint over an optical depth of 1 / cos of the refracted view ray
    cos_t = np.sqrt(1.0 - (1.0 / ior) ** 2 * (1.0 - mu * mu))
    tinted = np.power(np.maximum(p.coat_tint, 0.0), (1.0 / cos_t)[:, None])
    return weight * (1.0 + (tinted - 1.0) * coat)


def _transmission(p, mu, backfacing, weight, transmission, roughness, clamped, multi, out) -> NDArray:
    """Add the glass lobe of the transmission; the weight left to the layers under it."""
    if not (transmission > 0).any():
        return weight
    ior = np.maximum(p.ior, 1e-5)
    eta = np.where(backfacing, 1.0 / ior, ior)
    f0 = np.minimum(fresnel.F0_from_ior(ior)[:, None] * np.maximum(p.specular_tint, 0.0), 1.0)
    tint = np.sqrt(clamped)
    lobe_weight = transmission[:, None] * weight
    dark = energy.darkening(roughness, mu, tint, glass_ior=eta) if multi else None
    drawn = energy.sample_weight(lobe_weight, energy.schlick_ior_estimate(roughness, mu, eta, f0, 1.0, tint), dark)
    lobe_weight = lobe_weight if dark is None else lobe_weight * dark
    alpha = roughness ** 2
    scale = energy.energy_scale(roughness, mu, eta) if multi else 1.0
    lobe = Lobe("glass", lobe_weight, {"alpha_x": alpha, "alpha_y": alpha, "ior": eta, "fresnel": "schlick_ior",
                                       "f0": f0, "f90": 1.0, "reflection_tint": 1.0, "transmission_tint": tint,
                                       "energy_scale": scale}, drawn)
    _add_glossy(out, lobe, energy.schlick_ior_albedo(roughness, mu, eta, f0))
    F, _ = fresnel.dielectric(mu, eta)
    out.transmission_color = out.transmission_color + lobe_weight * (1.0 - F)[:, None] * tint
    return weight * (1.0 - transmission)[:, None]


def _specular(p, mu, weight, roughness, alpha_x, alpha_y, multi, out) -> NDArray:
    """Add the dielectric specular lobe; the weight left to the diffuse under it."""
    ior = np.maximum(p.ior, 1e-5)
    level = np.maximum(p.specular_ior_level, 0.0)
    # Specular IOR Level scales F0 (0.5 keeps the IOR's own), the IOR follows
    f0 = fresnel.F0_from_ior(ior)
    adjusted = level != 0.5
    f0 = np.where(adjusted, f0 * 2.0 * level, f0)
    eta = np.where(adjusted, fresnel.ior_from_F0(f0), ior)
    eta = np.where(adjusted & (ior < 1.0), 1.0 / eta, eta)
    present = eta != 1.0
    if not present.any():
        return weight
    f0_tinted = np.clip(f0[:, None] * np.maximum(p.specular_tint, 0.0), 0.0, 1.0)
    lobe_weight = weight * present[:, None]
    dark = energy.darkening(roughness, mu, energy.schlick_ior_Fss(eta, f0_tinted)) if multi else None
    albedo = energy.schlick_ior_albedo(roughness, mu, eta, f0_tinted)
    drawn = energy.sample_weight(lobe_weight, albedo, dark)
    lobe_weight = lobe_weight if dark is None else lobe_weight * dark
    scale = energy.energy_scale(roughness, mu) if multi else 1.0
    _add_glossy(out, Lobe("reflection", lobe_weight, {"alpha_x": alpha_x, "alpha_y": alpha_y, "ior": eta,
                                                      "fresnel": "schlick_ior", "f0": f0_tinted, "f90": 1.0,
                                                      "energy_scale": scale}, drawn), albedo)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(weight != 0, lobe_weight * albedo / weight, 0.0)
    return np.where(present[:, None], energy.layering_weight(ratio, weight), weight)
