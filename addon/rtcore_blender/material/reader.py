"""The one walk of a material's node tree: its graph, cut-out mask, Holdout weight and notes.

:func:`read_material` follows the surface Cycles renders from the Material
Output once; at each shader node the :class:`Reader` makes what the node and
those behind it amount to (a :class:`Closure`): the rtcore graph
(:class:`.graph.GraphNodes`), the transparency and the Holdout weight Cycles
sums over the closures (the rules of :mod:`.opacity`), and whether there is a
surface closure at all. The transparency becomes the cut-out mask
(:func:`.opacity.alpha_mask`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..core import rtcore
from .graph import GraphNodes, note_untraced
from .nodes import VOLUME_NODES, active_output, input_link, node_tree, skipped_source
from .value_nodes import by_identifier, group_output
from .opacity import (Transparency, add_holdout, add_transparency, alpha_mask, mix_holdout, mix_transparency,
                      own_holdout, own_transparency, too_deep_transparency)

#: How deep the walk follows shader nodes (a cycle or a runaway tree stops there, noted).
MAX_DEPTH = 64


@dataclass
class MaterialRead:
    """What one material is for rtcore.

    Attributes
    ----------
    name : str
        Its name in ``rtcore.Scene.materials`` (unique in the export).
    graph : object
        Its surface as an rtcore shader graph (None: no closure, black and opaque).
    mask : AlphaMask, VertexAlphaMask, Invisible or None
        Where Cycles' data passes see it (None: opaque everywhere).
    holdout : float or None
        The Holdout weight of its surface (1: a holdout wherever hit; None: it varies).
    notes : list of str
        What is approximated, for the export report (under ``material <name>``).
    """

    name: str
    graph: object
    mask: object = None
    holdout: float | None = 0.0
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Closure:
    """What a shader node and the nodes behind it make: its ``graph`` (None: none), its
    ``transparency`` and ``holdout`` weight (None: it varies), and whether it is a ``surface``
    closure at all (False: nothing, volume nodes, or an Add or Mix Shader of those)."""

    graph: object = None
    transparency: Transparency = Transparency()
    holdout: float | None = 0.0
    surface: bool = False


class Reader:
    """One walk over a material's shader nodes (see :class:`Closure`); notes go to ``notes``."""

    def __init__(self, notes: list[str], images: dict, viewport_color=(0.8, 0.8, 0.8), camera=None):
        self.graphs = GraphNodes(notes, images, viewport_color, camera)

    def shader(self, node, depth: int = 0, output=None) -> Closure:
        """The :class:`Closure` of shader node ``node`` (its output socket ``output``) at ``depth``
        below the output. Node groups are walked into as Cycles inlines them."""
        if depth > MAX_DEPTH:
            return Closure(self.graphs.too_deep(node), too_deep_transparency(node), None,
                           node.type not in VOLUME_NODES)
        kind = node.type
        if kind == "REROUTE":
            return self.linked(node, 0, depth)
        if kind in ("MIX_SHADER", "ADD_SHADER"):
            return self.combined(node, depth)
        if kind == "GROUP" and output is not None and group_output(node) is not None:
            return self.inside(node, output, depth)
        if kind == "GROUP_INPUT" and output is not None and self.graphs.groups:
            return self.outside(output, depth)
        return Closure(self.graphs.leaf(node), own_transparency(node, tuple(self.graphs.groups)), own_holdout(node),
                       kind not in VOLUME_NODES)

    def inside(self, group, output, depth: int) -> Closure:
        """The closure of a node group's shader output ``output``: what its Group Output receives."""
        inner = group_output(group)
        at = by_identifier(inner, output.identifier)
        if at is None:
            return Closure()
        self.graphs.groups.append(group)
        try:
            return self.linked(inner, at, depth)
        finally:
            self.graphs.groups.pop()

    def outside(self, output, depth: int) -> Closure:
        """The closure fed into the innermost group's input ``output`` (a Group Input socket)."""
        group = self.graphs.groups.pop()
        try:
            at = by_identifier(group, output.identifier)
            return Closure() if at is None else self.linked(group, at, depth)
        finally:
            self.graphs.groups.append(group)

    def combined(self, node, depth: int) -> Closure:
        """A Mix Shader (its shaders in sockets 1 and 2) or an Add Shader (0 and 1)."""
        if node.type == "ADD_SHADER":
            first, second = self.linked(node, 0, depth), self.linked(node, 1, depth)
            return Closure(self.graphs.add(first.graph, second.graph),
                           add_transparency(node, first.transparency, second.transparency),
                           add_holdout(first.holdout, second.holdout), first.surface or second.surface)
        first, second = self.linked(node, 1, depth), self.linked(node, 2, depth)
        mixed = self.graphs.mix(node, first.graph, second.graph)  # its factor: the Fac's graph value
        return Closure(mixed, mix_transparency(node, first.transparency, second.transparency, mixed.factor,
                                               tuple(self.graphs.groups)),
                       mix_holdout(node, first.holdout, second.holdout, mixed.factor), first.surface or second.surface)

    def linked(self, node, index, depth: int) -> Closure:
        """The closure in shader socket ``index`` of ``node``: none when unlinked, or fed by a node
        Cycles skips (noted)."""
        link = input_link(node, index)
        if link is None:
            self.graphs.skipped(node, index)
            return Closure()
        return self.shader(link.from_node, depth + 1, link.from_socket)


def read_material(material, threshold: float, name: str | None = None, images: dict | None = None,
                  camera=None) -> MaterialRead:
    """Read ``material`` (a ``bpy.types.Material``) at the view layer's alpha ``threshold``, in one
    walk of its node tree.

    As Cycles: a material without a node tree is a Diffuse BSDF of its viewport colour; a
    Surface socket with nothing Cycles evaluates in it (unlinked, a volume node, a node only
    EEVEE evaluates), or a muted Material Output, is no closure, black and opaque. ``images`` caches the textures read
    (keyed by image datablock, interpolation and extension) across materials; ``camera`` is the
    render's rtcore camera, which a Texture Coordinate's Camera and Window outputs read.
    """
    name = name if name is not None else material.name
    images = images if images is not None else {}
    notes: list[str] = []
    viewport = tuple(material.diffuse_color[:3])
    tree = node_tree(material)
    if tree is None:
        m = rtcore.materials
        return MaterialRead(name, m.Diffuse(m.Constant(viewport)), None, 0.0, notes)
    output = active_output(tree, "OUTPUT_MATERIAL")
    if output is not None and getattr(output, "mute", False):  # (Cycles' sync: a muted node passes only its
        notes.append(f"its output {output.name} is muted: Cycles makes no closure (a black, opaque "  # internal links)
                     "surface), and so does rtcore")
        return MaterialRead(name, None, alpha_mask(name, output, None, Transparency(), threshold)[0], 0.0, notes)
    note_untraced(material, output, notes)
    link = input_link(output, "Surface")
    if link is None:
        skipped = skipped_source(output, "Surface")
        if skipped is not None:
            notes.append(f"{skipped.name} ({skipped.bl_idname}) is a node only EEVEE evaluates: Cycles makes no "
                         "closure of it (a black, opaque surface), and so does rtcore")
        mask, _ = alpha_mask(name, output, None, Transparency(), threshold)
        return MaterialRead(name, None, mask, 0.0, notes)
    before = len(notes)
    found = Reader(notes, images, viewport, camera).shader(link.from_node, 0, link.from_socket)
    if not found.surface:
        notes.insert(before, f"its Surface is only volume nodes ({link.from_node.name}): Cycles makes no surface "
                             "closure of them (a black, opaque surface)")
    mask, note = alpha_mask(name, output, link.from_node, found.transparency, threshold)
    if note is not None:
        notes.append(note)
    return MaterialRead(name, found.graph, mask, found.holdout, notes)
