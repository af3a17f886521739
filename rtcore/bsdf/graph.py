"""A material's shader graph (:mod:`rtcore.materials`) as :class:`~rtcore.bsdf.Closures` at hits.

The graph's nodes give their inputs per hit (:func:`rtcore.materials.value`: constants,
textures, colour attributes); each BSDF node becomes its closures here, Mix and Add Shaders
combine them as Cycles does. Inputs a graph node does not carry take Blender's defaults.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import materials, normal_map
from . import closures as c
from .principled import PrincipledInputs, principled

#: Principled inputs read from the graph node as they are: (attribute, width) (the emission is its colour
#: times its strength)
_PRINCIPLED = {k: w for k, w in materials.PRINCIPLED_WIDTHS.items() if k not in ("emission", "emission_strength")}


def _input(node, name, ctx, width, default=None):
    """(N,) or (N, 3) the node's input ``name`` at the hits, ``default`` if the node has none."""
    source = getattr(node, name, None)
    if source is None:
        return default
    v = materials.value(source, ctx, width)
    return v[:, 0] if width == 1 else v


#: The lobes that shade with their BSDF's normal itself (Cycles' diffuse closures and the Velvet); the
#: others, reflection and glass lobes, with its valid reflection normal
OWN_NORMAL_LOBES = ("diffuse", "translucent", "sheen", "velvet")


def _lobe_normals(found: c.Closures, shader, ctx) -> None:
    """Give each lobe of a BSDF node's ``found`` closures its normal (``params["normal"]``, (N, 3) world,
    the viewer's side), as Cycles sets ``sc->N``: the node's Normal input (the shading normal without
    one) for :data:`OWN_NORMAL_LOBES`, its valid reflection normal for the specular lobes, and for a
    Principled's coat the valid reflection normal of its Coat Normal (unlinked: the Normal's) and for
    its sheen ``normalize(mix(N, coat normal, coat weight))``."""
    if ctx.normal is None or ctx.incoming is None:
        return
    Ns, Ng, I = ctx.geometry("Normal"), ctx.geometry("True Normal"), ctx.incoming
    N = normal_map.bsdf_normal(None if shader.normal is None else materials.value(shader.normal, ctx, 3), Ns)
    coat_source = getattr(shader, "coat_normal", None)
    coat = N if coat_source is None else normal_map.bsdf_normal(materials.value(coat_source, ctx, 3), Ns)
    valid, coat_valid = normal_map.valid_reflection(Ng, I, N), normal_map.valid_reflection(Ng, I, coat)
    sheen = N
    if coat_source is not None:
        w = np.clip(_input(shader, "coat_weight", ctx, 1), 0.0, 1.0)[:, None]
        sheen = normal_map.bsdf_normal(N + (coat - N) * w, Ns)
    for lobe in found.lobes:
        if lobe.params.get("layer") == "coat":
            lobe.params["normal"] = coat_valid
        elif lobe.kind in OWN_NORMAL_LOBES:
            lobe.params["normal"] = sheen if lobe.kind == "sheen" and isinstance(shader, materials.Principled) else N
        else:
            lobe.params["normal"] = valid


def _coat_view_cosine(shader, ctx, mu: NDArray) -> NDArray:
    """(N,) the view cosine a Principled's coat is set up at: that of its Coat Normal's valid reflection
    normal where it has one, else ``mu``."""
    if getattr(shader, "coat_normal", None) is None or ctx.incoming is None:
        return mu
    coat = normal_map.bsdf_normal(materials.value(shader.coat_normal, ctx, 3), ctx.geometry("Normal"))
    valid = normal_map.valid_reflection(ctx.geometry("True Normal"), ctx.incoming, coat)
    return np.clip(np.einsum("ij,ij->i", valid, ctx.incoming), 1e-6, 1.0)


def _own_view_cosine(shader, ctx, mu: NDArray) -> NDArray:
    """(N,) the view cosine a BSDF's lobes are set up at: ``mu`` (the shading normal's), or where the
    node has a Normal input (:mod:`rtcore.normal_map`) that of its valid reflection normal, as Cycles."""
    if getattr(shader, "normal", None) is None or ctx.incoming is None:
        return mu
    N = normal_map.bsdf_normal(materials.value(shader.normal, ctx, 3), ctx.geometry("Normal"))
    valid = normal_map.valid_reflection(ctx.geometry("True Normal"), ctx.incoming, N)
    return np.clip(np.einsum("ij,ij->i", valid, ctx.incoming), 1e-6, 1.0)


def closures(shader, ctx, mu: NDArray, backfacing: NDArray | None = None) -> c.Closures:
    """The closures of graph ``shader`` at ``ctx.n`` hits seen at view cosines ``mu`` (N,)."""
    n = ctx.n
    backfacing = np.zeros(n, bool) if backfacing is None else backfacing
    if shader is None:
        return c.Closures(n)
    if isinstance(shader, materials.Mix):
        f = _input(shader, "factor", ctx, 1)
        return c.mix(f, closures(shader.a, ctx, mu, backfacing), closures(shader.b, ctx, mu, backfacing))
    if isinstance(shader, materials.Add):
        return c.add(closures(shader.a, ctx, mu, backfacing), closures(shader.b, ctx, mu, backfacing))
    found = _leaf(shader, ctx, mu, backfacing)
    if isinstance(shader, materials.NORMAL_SHADERS):
        _lobe_normals(found, shader, ctx)
    return found


def _leaf(shader, ctx, mu: NDArray, backfacing: NDArray) -> c.Closures:
    """The closures of one BSDF (or Emission, Transparent) node (:func:`closures`)."""
    n = ctx.n
    distribution = getattr(shader, "distribution", None)
    mu = _own_view_cosine(shader, ctx, mu)
    if isinstance(shader, materials.Principled):
        values = {k: v for k, w in _PRINCIPLED.items() if (v := _input(shader, k, ctx, w)) is not None}
        emission = _input(shader, "emission", ctx, 3) * _input(shader, "emission_strength", ctx, 1)[:, None]
        p = PrincipledInputs(n, emission=emission, distribution=distribution or "MULTI_GGX", **values)
        return principled(p, mu, backfacing, _coat_view_cosine(shader, ctx, mu))
    if isinstance(shader, materials.Diffuse):
        return c.diffuse(_input(shader, "color", ctx, 3))
    if isinstance(shader, materials.Glossy):
        rough = _input(shader, "roughness", ctx, 1, np.full(n, 0.5))
        return c.glossy(_input(shader, "color", ctx, 3), rough, mu, distribution or "MULTI_GGX")
    if isinstance(shader, materials.Glass):
        rough = _input(shader, "roughness", ctx, 1, np.zeros(n))
        return c.glass(_input(shader, "color", ctx, 3), rough, _input(shader, "ior", ctx, 1), mu, backfacing,
                       distribution or "MULTI_GGX_GLASS")
    if isinstance(shader, materials.Transparent):
        return c.transparent(_input(shader, "color", ctx, 3))
    if isinstance(shader, materials.Emission):
        return c.emission(_input(shader, "color", ctx, 3) * _input(shader, "strength", ctx, 1)[:, None])
    if isinstance(shader, materials.Translucent):
        return c.translucent(_input(shader, "color", ctx, 3))
    if isinstance(shader, materials.Sheen):
        return c.sheen(_input(shader, "color", ctx, 3), _input(shader, "roughness", ctx, 1), mu, shader.distribution)
    raise TypeError(f"material: unsupported shader node {type(shader).__name__}")
