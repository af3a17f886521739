"""The neighbouring frames for the Vector pass: every object's and instance's transform, deformed meshes' vertices, the camera.

:func:`add_motion` runs after an export of the current frame, on the same render
depsgraph: it evaluates the frame before and the frame after once each
(``RenderEngine.frame_set``, as Cycles does for motion blur), reads the world
matrix of every instance of the depsgraph (keyed by parent, object and
``persistent_id``, stable across frames) and the evaluated vertices of meshes,
exports the camera of each frame, and restores the current frame. Each scene
object gets a :class:`rtcore.motion.Motion`: its rigid move, and for a mesh
whose vertex count is unchanged but whose vertices moved (shape keys,
deforming modifiers) the triangle corners at each frame.
"""

from __future__ import annotations

import numpy as np

from .core import rtcore
from .meshes import read


def instance_key(inst) -> tuple:
    """What names one depsgraph instance across frames: (parent, object, persistent id)."""
    if inst.is_instance and inst.parent is not None:
        return inst.parent.name, inst.object.name, tuple(inst.persistent_id)
    return "", inst.object.name, ()


def track(exporter, inst) -> None:
    """``exporter.add_instance(inst)``, noting in ``exporter.motion_keys`` which instance (and
    world matrix) each scene object it adds is, for :func:`add_motion`."""
    added = len(exporter.scene.objects)
    exporter.add_instance(inst)
    tracked = (instance_key(inst), np.array(inst.matrix_world, dtype=np.float64), _mesh_key(inst.object))
    for k in range(added, len(exporter.scene.objects)):
        exporter.motion_keys[k] = tracked


def _mesh_key(obj):
    """What names an evaluated mesh across frames: (object, mesh) names; None for other types.
    (A geometry-nodes instance's object is its instancer; its mesh names the instanced geometry.)"""
    return (obj.name, obj.data.name) if obj.type == "MESH" and obj.data is not None else None


def _read_frame(depsgraph) -> tuple[dict, dict]:
    """Instance key -> (4, 4) world matrix; mesh key -> (V, 3) object-space vertices."""
    matrices, vertices = {}, {}
    for inst in depsgraph.object_instances:
        matrices[instance_key(inst)] = np.array(inst.matrix_world, dtype=np.float64)
        key = _mesh_key(inst.object)
        if key is not None and key not in vertices:
            mesh = inst.object.data
            n = len(mesh.vertices)
            vertices[key] = read(mesh.vertices, "co", n * 3, np.float32).reshape(n, 3).astype(np.float64)
    return matrices, vertices


def _mesh_of(shape):
    """The triangle mesh of a scene object's shape and its object-to-shape matrix, or (None, None)."""
    matrix = np.eye(4)
    if isinstance(shape, rtcore.Instance):
        matrix, shape = shape.matrix, shape.shape
    return (shape, matrix) if getattr(shape, "kind", None) == "mesh" else (None, None)


def _object_motion(obj, key, matrix, mesh_key, frames) -> object:
    """One scene object's Motion from the neighbouring frames' reads (None: it stays still)."""
    try:
        now_inverse = np.linalg.inv(matrix)
    except np.linalg.LinAlgError:  # a zero scale has no inverse
        now_inverse = np.linalg.pinv(matrix)
    moves = np.stack([f[0].get(key, matrix) @ now_inverse for f in frames])
    mesh, shape_matrix = _mesh_of(obj.shape)
    corners = None
    if mesh is not None:
        here = mesh.vertices @ shape_matrix[:3, :3].T + shape_matrix[:3, 3]  # world now
        neighbours = [f[1].get(mesh_key) for f in frames]
        if all(v is not None and len(v) == len(mesh.vertices) for v in neighbours):
            # Deformation: each frame's vertices, in that frame's world, at the mesh's triangles
            worlds = [v @ f[0].get(key, matrix)[:3, :3].T + f[0].get(key, matrix)[:3, 3]
                      for v, f in zip(neighbours, frames)]
            rigid = [here @ m[:3, :3].T + m[:3, 3] for m in moves]
            if any(not np.allclose(w, r, rtol=0, atol=1e-9) for w, r in zip(worlds, rigid)):
                corners = np.stack([w[mesh.faces] for w in worlds])
    if corners is None and np.array_equal(moves, np.broadcast_to(np.eye(4), moves.shape)):
        return None
    return rtcore.Motion(moves, corners)


def add_motion(engine, depsgraph, scene, keys, camera_object, resolution=None, report=None) -> None:
    """Give ``scene``'s objects their motion and ``scene.cameras`` the neighbouring frames' cameras.

    Parameters
    ----------
    engine : bpy.types.RenderEngine
        The engine rendering ``depsgraph`` (its ``frame_set`` re-evaluates it).
    scene : rtcore.Scene
        The current frame's export.
    keys : dict
        Scene object position -> (instance key, (4, 4) world matrix, mesh key), as the
        exporter placed it (:func:`track`); objects not in it (hair, zero-scale ones) stay still.
    camera_object : bpy.types.Object
    report : ExportReport, optional
        Told of meshes whose vertex count changes between frames (their deformation is not captured).
    """
    from .camera import export_camera

    blender_scene = depsgraph.scene
    frame, subframe = blender_scene.frame_current, blender_scene.frame_subframe
    frames, cameras = [], []
    now = _read_frame(depsgraph)[1]
    try:
        for step in (-1, 1):
            engine.frame_set(frame + step, 0.0)
            frames.append(_read_frame(depsgraph))
            cameras.append(export_camera(camera_object.evaluated_get(depsgraph), depsgraph.scene_eval.render,
                                         resolution))
    finally:
        engine.frame_set(frame, subframe)
    scene.cameras = tuple(cameras)
    for k, (key, matrix, mesh_key) in keys.items():
        scene.objects[k].motion = _object_motion(scene.objects[k], key, matrix, mesh_key, frames)
        counts = {len(v[mesh_key]) for v in [now] + [f[1] for f in frames] if mesh_key in v}
        if report is not None and len(counts) > 1:
            report.add(mesh_key[0], "approximated", "Vector pass: its vertex count changes between frames "
                       f"({', '.join(map(str, sorted(counts)))}): only its object motion is in Vector")


__all__ = ["instance_key", "track", "add_motion"]
