"""The surface of an object without a material, which Blender 5 changed.

Blender 4.x's Cycles shades it with its own default surface, a grey Diffuse BSDF
(``ShaderManager::add_default``: rtcore's :data:`rtcore.materials.DEFAULT_MATERIAL`).
Blender 5's Cycles shades it as Blender's default surface material, a Principled
BSDF of the node's defaults: measured on bpy 5.3.1 and 5.0, the DiffCol and
GlossCol of a sphere without a material equal those of a sphere with a new
material to 3e-6 (tests/blender/test_default_surface.py), while 4.5's DiffCol is
the flat 0.8 of a Diffuse.
"""

from __future__ import annotations

from ..core import rtcore

#: The key of the default surface among the materials read (no datablock has it)
DEFAULT_SURFACE = "(no material)"


def default_surface_graph(version: tuple):
    """The rtcore graph of an object without a material under Blender ``version``, or None
    where it is the core's default (a grey Diffuse, Blender before 5.0)."""
    if version < (5, 0, 0):
        return None
    # Blender's default Principled BSDF node (rtcore.materials.Principled owns its defaults: base 0.8,
    # roughness 0.5, IOR 1.5, Specular IOR Level 0.5, the rest off)
    return rtcore.materials.Principled()
