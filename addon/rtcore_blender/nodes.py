"""Reading shader node trees: the tree an ID renders with, its output, what feeds a socket.

Shared by the material and world export (:mod:`.exporter`) and the alpha masks
(:mod:`.cutout`). Only reads; never changes a tree.
"""

from __future__ import annotations


def node_tree(idblock):
    """The node tree an ID (material, world, light) renders with, or None.

    ``use_nodes`` decides while Blender honours it; where reading it warns that it
    is deprecated, the ID always renders with its nodes (materials and worlds from
    Blender 5.0, lights later: measured, a 5.0 light still has ``use_nodes`` off by
    default and no tree, a 5.3 light's is deprecated).
    """
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        use_nodes = getattr(idblock, "use_nodes", True)
    deprecated = any(issubclass(w.category, DeprecationWarning) for w in caught)
    if not (use_nodes or deprecated):
        return None
    return idblock.node_tree


def active_output(tree, node_type):
    """The active output node of ``node_type`` (``"OUTPUT_MATERIAL"``), else the first, else None."""
    outputs = [n for n in tree.nodes if n.type == node_type]
    for node in outputs:
        if getattr(node, "is_active_output", False):
            return node
    return outputs[0] if outputs else None


def input_link(node, socket):
    """The link into ``node``'s input ``socket`` (a name or an index), or None."""
    if node is None:
        return None
    if isinstance(socket, int):
        sockets = node.inputs[socket] if socket < len(node.inputs) else None
    else:
        sockets = node.inputs.get(socket)
    if sockets is None or not sockets.is_linked:
        return None
    return sockets.links[0]


def linked_node(node, socket):
    """The node feeding ``node``'s input ``socket`` (a name or an index), or None."""
    link = input_link(node, socket)
    return None if link is None else link.from_node
