"""Where camera rays cross a volume rtcore does not draw: compare's stochastic pixels behind it.

:func:`volume_triangles` reads the volumes of the evaluated depsgraph (bpy) as world triangles;
:func:`behind_volumes` traces the camera's rays against them (NumPy) to find the pixels whose ray
crosses a volume before the surface rtcore sees (:mod:`.metrics`' *scattered* pixels).
"""

from __future__ import annotations

import numpy as np

from ..material.volume import is_volume_material

#: The cube of a Volume object's bounding box: Blender's ``bound_box`` corner order, 12 triangles.
BOX_FACES = np.array([[0, 1, 2], [0, 2, 3], [4, 7, 6], [4, 6, 5], [0, 4, 5], [0, 5, 1],
                      [1, 5, 6], [1, 6, 2], [2, 6, 7], [2, 7, 3], [3, 7, 4], [3, 4, 0]], dtype=np.int64)


def volume_triangles(depsgraph) -> list[tuple[str, np.ndarray]]:
    """The volumes camera rays may cross in ``depsgraph``, as world triangles.

    A Volume object is its bounding box (its grids are inside it); a mesh is its faces whose
    material is a volume (:func:`is_volume_material`). Objects hidden from renders or from camera
    rays are left out, as Cycles leaves them.

    Returns
    -------
    list of (str, (T, 3, 3) float)
        Per instance of a volume: its name (``parent/object`` for an instance) and its
        triangles' corners in world coordinates.
    """
    found = []
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in ("VOLUME", "MESH") or obj.hide_render or not getattr(obj, "visible_camera", True):
            continue
        if obj.type == "VOLUME":
            corners, faces = np.array([tuple(c) for c in obj.bound_box], dtype=np.float64), BOX_FACES
        else:
            mesh = _volume_faces(obj)
            if mesh is None:
                continue
            corners, faces = mesh
        matrix = np.array(inst.matrix_world, dtype=np.float64)
        world = corners @ matrix[:3, :3].T + matrix[:3, 3]
        name = obj.name if not inst.is_instance or inst.parent is None else f"{inst.parent.name}/{obj.name}"
        found.append((name, world[faces]))
    return found


def _volume_faces(obj):
    """``(vertices (V, 3), triangles (T, 3))`` of the mesh's faces whose material is a volume, or None."""
    volume = [is_volume_material(slot.material) for slot in obj.material_slots]
    if not any(volume):
        return None
    mesh = obj.data
    mesh.calc_loop_triangles()
    n, t = len(mesh.vertices), len(mesh.loop_triangles)
    if not t:
        return None
    co = np.zeros(3 * n)
    mesh.vertices.foreach_get("co", co)
    tri = np.zeros(3 * t, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tri)
    slot = np.zeros(t, dtype=np.int64)
    mesh.loop_triangles.foreach_get("material_index", slot)
    # Faces past the last slot use the last, as Blender does
    chosen = np.asarray(volume)[np.clip(slot, 0, len(volume) - 1)]
    return co.reshape(n, 3), tri.reshape(t, 3)[chosen]


def behind_volumes(camera, volumes, depth, options, everywhere: bool = False) -> np.ndarray:
    """(H, W) bool: the pixels whose camera ray crosses a volume before the surface rtcore sees
    there (``depth`` (H, W), planar, inf for the background): the ray meets one of ``volumes``
    (:func:`volume_triangles`) nearer, or starts inside one's bounding box. ``everywhere`` (a
    world volume): every pixel."""
    from rtcore import Mesh, Scene

    if everywhere:
        return np.ones(depth.shape, dtype=bool)
    triangles = [t[np.isfinite(t).all(axis=(1, 2))] for _, t in volumes]  # a NaN corner crosses nothing
    triangles = [t for t in triangles if len(t)]
    if not triangles:
        return np.zeros(depth.shape, dtype=bool)
    corners = np.concatenate(triangles).reshape(-1, 3)
    scene = Scene()
    scene.add(Mesh(corners, np.arange(len(corners)).reshape(-1, 3)), name="volumes", index=1)
    rays = camera.rays()
    hits = scene.intersect(rays, options)
    entry = np.where(hits.hit, camera.planar_depth(rays, np.where(hits.hit, hits.t, 0.0)), np.inf)
    # A ray starting inside a volume's box crosses it first, whatever it meets
    inside = np.zeros(len(entry), dtype=bool)
    for t in triangles:
        corners = t.reshape(-1, 3)
        inside |= ((rays.origins >= corners.min(axis=0)) & (rays.origins <= corners.max(axis=0))).all(axis=1)
    return ((entry < depth.reshape(-1)) | inside).reshape(depth.shape)
