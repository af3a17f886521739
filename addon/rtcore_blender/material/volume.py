"""Volumes for Cycles' camera rays: which materials and worlds are volumes, and the report's words.

Cycles' data passes never show a volume (a Volume object; a mesh whose material has a Volume
shader and no Surface): IndexOB and Depth are written where the camera ray's first sample stops
on a surface, and a path that scatters in a volume before it reaches one writes nothing there, so
behind a volume Cycles shows what is behind on some pixels and the background on the rest
(docs/addon.md, measured). rtcore is deterministic: it leaves the volume out and draws what is
behind it on every pixel. A material with both a Surface and a Volume is its surface.
"""

from __future__ import annotations

from .nodes import active_output, input_link, node_tree

#: The export report's reason for a volume (an object of type Volume, or a volume-only material).
NOT_DRAWN = ("a volume: not drawn (Cycles' data passes never show a volume; what is behind it is drawn, "
             "which Cycles' one sample shows only where its path crosses the volume without scattering)")
#: The export report's note for a world with a Volume shader (every camera ray travels through it).
WORLD_NOT_DRAWN = ("its volume is not drawn: rtcore draws every surface, which Cycles' one sample shows only "
                   "where its path reaches it without scattering in the world's volume")


def is_volume_material(material) -> bool:
    """Whether ``material`` is a volume for Cycles' camera rays: its output's Volume is linked and
    its Surface is not (so no surface stops the ray where the volume begins)."""
    tree = node_tree(material) if material is not None else None
    output = active_output(tree, "OUTPUT_MATERIAL") if tree is not None else None
    return output is not None and input_link(output, "Volume") is not None and input_link(output, "Surface") is None


def world_volume(world) -> bool:
    """Whether the world has a volume shader (every camera ray then travels through it)."""
    tree = node_tree(world) if world is not None else None
    output = active_output(tree, "OUTPUT_WORLD") if tree is not None else None
    return output is not None and input_link(output, "Volume") is not None
