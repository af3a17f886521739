"""BSDFs as Cycles evaluates them: GGX lobes with energy preservation and the Principled BSDF.

- :mod:`rtcore.bsdf.fresnel`: dielectric, generalized Schlick and F82-Tint Fresnel terms.
- :mod:`rtcore.bsdf.ggx`: the GGX distribution, Smith masking and visible-normal sampling.
- :mod:`rtcore.bsdf.tables`: the albedo tables, integrated here (``python -m rtcore.bsdf.tables``).
- :mod:`rtcore.bsdf.energy`: multiscatter energy preservation and the albedo estimates.
- :mod:`rtcore.bsdf.closures`: closures per hit, the plain BSDF nodes, Mix and Add.
- :mod:`rtcore.bsdf.principled`: the Principled BSDF's layers.

The DiffCol pass of a hit is ``Closures.diffuse_color``, GlossCol ``Closures.glossy_color``.
"""

from .closures import Closures, Lobe, add, diffuse, emission, glass, glossy, mix, translucent, transparent
from .principled import PrincipledInputs, principled

__all__ = ["Closures", "Lobe", "PrincipledInputs", "add", "diffuse", "emission", "glass", "glossy", "mix",
           "principled", "translucent", "transparent"]
