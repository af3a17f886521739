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
    """

    mesh: Mesh
    objects: NDArray
    object_from_world: NDArray
    world_from_object: NDArray
    condition: NDArray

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

    Objects that can never be hit (an empty mesh, a singular instance) are left out.

    Returns
    -------
    batches : list of MeshBatch
    others : list of ObjectItem
    """
    members: dict[tuple[int, int], list[int]] = {}
    leaves, chains, others = {}, {}, []
    for k, obj in enumerate(objects):
        leaf, chain = instances.chain(obj.shape)
        if not isinstance(leaf, Mesh):
            others.append(ObjectItem(k))
            continue
        if any(inst.singular for inst in chain) or len(leaf.faces) == 0:
            continue  # never hit, by the traversal either
        key = (id(leaf), len(chain))
        members.setdefault(key, []).append(k)
        leaves[key] = leaf
        chains[k] = chain
    batches = [_batch(leaves[key], ks, [chains[k] for k in ks]) for key, ks in members.items()]
    return batches, others


def _batch(mesh: Mesh, ks: list[int], links: list) -> MeshBatch:
    """One :class:`MeshBatch` of objects ``ks`` whose instance chains are ``links``."""
    depth, g = len(links[0]), len(ks)
    if depth == 0:
        identity = np.broadcast_to(np.eye(4)[:3], (g, 3, 4)).copy()
        return MeshBatch(mesh, np.array(ks, dtype=np.int64), np.zeros((0, g, 3, 4)), identity, np.ones(g))
    object_from_world = np.array([[inst.object_from_world[:3] for inst in c] for c in links])  # (G, D, 3, 4)
    # The chain's product, outermost first: world_from_object = M0 · M1 · ...
    world = np.array([c[0].world_from_object for c in links])
    for level in range(1, depth):
        world = world @ np.array([c[level].world_from_object for c in links])
    condition = np.linalg.cond(world[:, :3, :3])
    return MeshBatch(mesh, np.array(ks, dtype=np.int64), np.ascontiguousarray(object_from_world.transpose(1, 0, 2, 3)),
                     np.ascontiguousarray(world[:, :3]), np.where(np.isfinite(condition), condition, np.inf))
