"""The scene's items as the item buffer takes them: batches of mesh triangles, and other objects.

Every scene object whose shape is a mesh, or a chain of instances over a mesh, joins the
:class:`MeshBatch` of its (mesh, chain depth), as :func:`rtcore.shapes.instances.plan` groups them:
a thousand instances of one tree part are one batch, projected with one matrix product per
chunk of members, never a Python call per instance. Any other object (the analytic shapes,
point clouds, curves, CSG, instances of them) is an :class:`ObjectItem`: its screen bounds
choose its pixels and its own ``intersect`` answers for them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..shapes import instances
from ..shapes.instance import affine_inverse
from ..shapes.mesh import Mesh


@dataclass
class MeshBatch:
    """Scene objects that are one mesh under instance chains of one depth (0: the mesh itself).

    Attributes
    ----------
    mesh : Mesh
    objects : (G,) int64
        The members' scene object ids, ascending.
    object_from_world : (D, G, 3, 4) float64
        Each member's chain of ``object_from_world`` matrices, level 0 the outermost
        (:class:`rtcore.shapes.instances.Group`'s layout; ``D = 0`` for a plain mesh).
    world_from_object : (G, 3, 4) float64
        The chain's product: the mesh's points to the world.
    condition : (G,) float64
        Condition number of each member's linear part (1 for a plain mesh): scales the
        rounding bounds of the triangles it places.
    rows : (G,) int64
        Each member's row in its object's instance array (what its hits name,
        :attr:`rtcore.rays.Hits.instance`), ``-1`` for a member that is no array's row.
    """

    mesh: Mesh
    objects: NDArray
    object_from_world: NDArray
    world_from_object: NDArray
    condition: NDArray
    rows: NDArray

    @property
    def radius(self) -> float:
        """The largest distance of a vertex of the mesh from its origin."""
        if not hasattr(self, "_radius"):
            v = self.mesh.vertices
            self._radius = float(np.sqrt((v[:, 0] ** 2 + v[:, 1] ** 2 + v[:, 2] ** 2).max()))
        return self._radius

    @property
    def depth(self) -> int:
        return len(self.object_from_world)


@dataclass
class ObjectItem:
    """A scene object traced by its own test over the pixels of its screen bounds."""

    object: int


def gather(objects) -> tuple[list[MeshBatch], list[ObjectItem]]:
    """The item buffer's items of ``objects`` (a scene's :class:`~rtcore.scene.SceneObject` list).

    Objects that can never be hit (an empty mesh, a singular instance) are left out; so are the
    singular rows of an :class:`~rtcore.shapes.instances.InstanceArray`, whose other rows join the
    batch of their mesh as members (all of them that object's: the batch's ``objects`` repeats it).

    Returns
    -------
    batches : list of MeshBatch
    others : list of ObjectItem
    """
    members: dict[tuple[int, int], list[tuple]] = {}
    leaves, others = {}, []
    for k, obj in enumerate(objects):
        placed = _placements(k, obj.shape)
        if placed is None:
            others.append(ObjectItem(k))
            continue
        leaf, part = placed
        if part is None or len(leaf.faces) == 0:
            continue  # never hit, by the traversal either
        key = (id(leaf), len(part[1]))
        members.setdefault(key, []).append(part)
        leaves[key] = leaf
    return [_batch(leaves[key], parts) for key, parts in members.items()], others


def _placements(k: int, shape):
    """``(mesh, (objects (G,), object_from_world (D, G, 3, 4), world_from_object (G, 4, 4), rows (G,)))``
    of object ``k`` whose shape places a mesh (``part`` None: nothing of it can be hit), or None for
    any other object. An instance array's rows are level 0 of its members' chains (``rows`` their
    numbers in the array, else ``-1``)."""
    rows = None
    if isinstance(shape, instances.InstanceArray):
        live = np.flatnonzero(~shape.singular)
        rows = (shape.object_from_world[live, :3], shape.world_from_object[live], live)
        shape = shape.shape
    leaf, chain = instances.chain(shape)
    if not isinstance(leaf, Mesh):
        return None
    if any(inst.singular for inst in chain):
        return leaf, None
    levels = [inst.object_from_world[:3][None] for inst in chain]  # (1, 3, 4) each
    # The chain's product, outermost first: world_from_object = M0 · M1 · ...
    world = np.eye(4)
    for inst in chain:
        world = world @ inst.world_from_object
    if rows is None:
        return leaf, (np.array([k]), np.array(levels).reshape(len(chain), 1, 3, 4), world[None], np.array([-1]))
    g = len(rows[0])
    chains = [np.broadcast_to(level, (g, 3, 4)) for level in levels]
    return leaf, (np.full(g, k), np.array([rows[0], *chains]).reshape(len(chain) + 1, g, 3, 4), rows[1] @ world,
                  rows[2])


def _batch(mesh: Mesh, parts: list) -> MeshBatch:
    """One :class:`MeshBatch` of the placements ``parts`` (see :func:`_placements`) of one mesh at one depth."""
    objects = np.concatenate([p[0] for p in parts]).astype(np.int64)
    object_from_world = np.concatenate([p[1] for p in parts], axis=1)
    world = np.concatenate([p[2] for p in parts])
    rows = np.concatenate([p[3] for p in parts]).astype(np.int64)
    if not len(object_from_world):  # a plain mesh: the identity
        return MeshBatch(mesh, objects, object_from_world, np.ascontiguousarray(world[:, :3]), np.ones(len(objects)),
                         rows)
    condition = affine_inverse(world)[1]  # (an upper bound of the 2-norm condition number)
    return MeshBatch(mesh, objects, np.ascontiguousarray(object_from_world), np.ascontiguousarray(world[:, :3]),
                     np.where(np.isfinite(condition), condition, np.inf), rows)
