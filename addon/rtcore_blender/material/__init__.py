"""Blender materials, read once: the one place the add-on reads shader node trees.

:class:`Materials` reads each material datablock of an export once (keyed by the
datablock itself, not its name: names repeat across linked libraries) into a
:class:`MaterialRead`, in one walk of its node tree (:mod:`.reader`): its rtcore
shader graph (:mod:`.graph`), the cut-out mask Cycles' data passes see
(:mod:`.opacity`), its Holdout weight and the notes for the export report. Beside it: the node table and Cycles' rules for following
links (:mod:`.nodes`), the images and the colour-space rule (:mod:`.images`),
the UV map and colour attributes a material reads (:mod:`.attributes`), and the
world's and lights' node trees (:mod:`.world`).
"""

from __future__ import annotations

from .attributes import corner_colors, default_color_name, uv_layer
from ..camera import blender_version
from .default import DEFAULT_SURFACE, default_surface_graph
from .opacity import AlphaMask, Invisible, OneSided, VertexAlphaMask
from .reader import MaterialRead, read_material
from .world import export_world, light_emission

__all__ = ["AlphaMask", "Invisible", "MaterialRead", "OneSided", "Materials", "VertexAlphaMask", "corner_colors",
           "default_color_name", "export_world", "first_material", "light_emission", "read_material", "uv_layer"]


class Materials:
    """The materials of one export, each read once (see :func:`read_material`), and their notes
    written to ``report`` once.

    ``threshold`` is a function giving the view layer's ``pass_alpha_threshold`` (asked
    when the first material is read).
    """

    def __init__(self, report, threshold):
        self.report = report
        self.threshold = threshold
        self.reads: dict = {}  # material datablock -> MaterialRead
        self.names: set[str] = set()
        self.images: dict = {}
        #: the render's rtcore camera (a Texture Coordinate's Camera and Window outputs read it), or None
        self.camera = None

    def read(self, material) -> MaterialRead:
        """The :class:`MaterialRead` of ``material`` (read the first time)."""
        if material not in self.reads:
            name = self.unique_name(material)
            found = read_material(material, float(self.threshold()), name, self.images, self.camera)
            for note in found.notes:
                self.report.add(f"material {name}", "approximated", note)
            self.reads[material] = found
        return self.reads[material]

    def default_surface(self) -> MaterialRead | None:
        """The surface of an object without a material (:mod:`.default`), or None where it is
        the core's :data:`rtcore.materials.DEFAULT_MATERIAL` (Blender 4.x)."""
        graph = default_surface_graph(blender_version())
        if graph is None:
            return None
        if DEFAULT_SURFACE not in self.reads:
            self.reads[DEFAULT_SURFACE] = MaterialRead(self.unique_name(None, DEFAULT_SURFACE), graph)
        return self.reads[DEFAULT_SURFACE]

    def unique_name(self, material, name: str | None = None) -> str:
        """The material's name, its library's added when another material has it already
        (``name_full``, then a number)."""
        base = name if material is None else material.name
        for name in (base, getattr(material, "name_full", base)):
            if name not in self.names:
                break
        else:
            name = next(f"{base} ({k})" for k in range(2, len(self.names) + 3) if f"{base} ({k})" not in self.names)
        self.names.add(name)
        return name


def first_material(obj):
    """The material of the object's first filled slot, or None (all its faces use it)."""
    for slot in obj.material_slots:
        if slot.material is not None:
            return slot.material
    return None
