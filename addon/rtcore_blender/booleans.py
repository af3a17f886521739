"""Booleans as CSG: an object whose modifiers are all Booleans of analytic solids, traced exactly.

An object whose enabled modifiers are all Booleans, whose base mesh is an
analytic solid (under its "rtcore primitive" setting) and whose operands are
too, becomes an :class:`rtcore.CSG` tree in the object's space; anything else is
traced as its evaluated mesh, with a report line saying why.
"""

from __future__ import annotations

import numpy as np

from .core import rtcore
from .mesh_shapes import analytic_from_mesh, primitive_settings
from .placement import flattening

BOOLEAN_OPS = {"DIFFERENCE": "difference", "UNION": "union", "INTERSECT": "intersection"}


def modifier_enabled(modifier, mode: str) -> bool:
    """Whether ``modifier`` is on for a depsgraph of ``mode`` (``"RENDER"`` or ``"VIEWPORT"``)."""
    return modifier.show_render if mode == "RENDER" else modifier.show_viewport


def boolean_shape(obj, depsgraph, report, visiting: frozenset = frozenset()):
    """The CSG tree of an object whose modifiers are all Booleans with analytic
    operands (in the object's space), or None (then the evaluated mesh is traced)."""
    modifiers = [m for m in obj.modifiers if modifier_enabled(m, depsgraph.mode)]
    if not modifiers or any(m.type != "BOOLEAN" for m in modifiers):
        return None
    if flattening(obj.matrix_world):
        report.add(obj.name, "mesh", "Boolean object with a zero scale: evaluated mesh traced")
        return None
    primitive, quadric = primitive_settings(obj)
    # The base is the mesh before the modifiers, read (not changed) from the original
    base = analytic_from_mesh(obj.original.data, primitive, quadric) if obj.type == "MESH" else None
    if base is None or base.kind == "rectangle":
        report.add(obj.name, "mesh", "Boolean base is not an analytic solid: evaluated mesh traced")
        return None
    visiting = visiting | {obj.name}
    object_from_world = np.linalg.inv(np.array(obj.matrix_world, dtype=np.float64))
    shape = base
    for modifier in modifiers:
        if modifier.operand_type == "OBJECT":
            operands = [modifier.object] if modifier.object is not None else []
        else:
            operands = list(modifier.collection.all_objects) if modifier.collection is not None else []
        for operand in operands:
            if operand.name in visiting or operand.type != "MESH":
                report.add(obj.name, "mesh", f"Boolean operand {operand.name} is not a mesh: evaluated mesh traced")
                return None
            operand_eval = operand.evaluated_get(depsgraph)
            sub = boolean_shape(operand_eval, depsgraph, report, visiting)
            if sub is None:
                prim, quad = primitive_settings(operand_eval)
                sub = analytic_from_mesh(operand_eval.data, prim, quad)
            if sub is None or sub.kind == "rectangle":
                report.add(
                    obj.name, "mesh", f"Boolean operand {operand.name} is not an analytic solid: evaluated mesh traced"
                )
                return None
            relative = object_from_world @ np.array(operand_eval.matrix_world, dtype=np.float64)
            relative[3] = (0.0, 0.0, 0.0, 1.0)
            shape = rtcore.CSG(BOOLEAN_OPS[modifier.operation], shape, rtcore.Instance(sub, relative))
    return shape

