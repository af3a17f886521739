"""Shading normals from the material graph: the Normal Map node, as Cycles' SVM evaluates it.

A BSDF's Normal input (``normal`` of :class:`rtcore.materials.Principled`, :class:`~rtcore.materials.Diffuse`,
...) is a value graph; the node that usually feeds it is the :class:`NormalMap` (a glTF file's
default graph: Image Texture (Non-Color) -> Normal Map (Tangent Space) -> Principled Normal).
:func:`evaluate` is Cycles' ``svm_node_normal_map`` (``kernel/svm/tex_coord.h``):

- the colour becomes a vector ``c = 2 (colour - 0.5)``;
- tangent space: with the mesh's per-corner MikkTSpace tangent ``T`` and bitangent sign ``s`` of
  the UV map (interpolated with the barycentrics, *not* normalised) and the interpolated
  (unnormalised) smooth normal ``n`` (the face normal when flat), all in object space,
  ``B = s (n × T)`` and ``N = normalize(c.x T + c.y B + c.z n)``, then to world space;
  without tangents (no such UV map, not a mesh) the shading normal is kept;
- object space: ``c`` to world space by the object's normal transform; world space:
  ``normalize(c)``; the Blender variants flip ``c.y`` and ``c.z`` first;
- on a back face ``N = -N``; the Strength ``s`` scales a tangent-space ``c`` (``c.xy s``,
  ``c.z`` mixed from 1 by ``s`` clamped to [0, 1]: Strength 0 is the smooth normal); in object
  and world space ``s != 1`` gives ``normalize(Ns + (N - Ns) max(s, 0))`` with ``Ns`` the
  shading normal on the viewer's side (Cycles 4.2 to 5.x); a zero vector gives ``Ns``.

A BSDF then normalises its Normal input (falling back to ``Ns``), and its specular layers
use :func:`valid_reflection` of it (Cycles' ``ensure_valid_specular_reflection``: a normal
whose mirror direction would fall below the surface is tilted towards the geometric normal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .rays import cross, dot, normalize

#: The Normal Map node's spaces (Blender's names)
SPACES = ("TANGENT", "OBJECT", "WORLD", "BLENDER_OBJECT", "BLENDER_WORLD")


@dataclass(frozen=True)
class NormalMap:
    """Normal Map node: ``color`` (a value graph, the node's Color input), ``strength`` (its
    Strength), ``space`` one of :data:`SPACES`, ``uv_map`` the UV map whose tangents a tangent
    space map reads ('': the mesh's default, render, UV map)."""

    color: object
    strength: object
    space: str = "TANGENT"
    uv_map: str = ""


def evaluate(node: NormalMap, ctx, read) -> NDArray:
    """(N, 3) unit world normals on the viewer's side at ``ctx.n`` hits (a
    :class:`rtcore.materials.HitContext`); ``read(input, width)`` gives an input's (N, width) value."""
    Ns = ctx.geometry("Normal")
    c = 2.0 * (read(node.color, 3) - 0.5)
    back = (np.zeros(ctx.n, bool) if ctx.backfacing is None else np.asarray(ctx.backfacing, bool))
    if node.space == "TANGENT":
        frame = ctx.tangent_frame(node.uv_map) if ctx.tangent_frame is not None else None
        if frame is None:  # Cycles: no tangent attribute (or not a triangle): the unperturbed normal
            return Ns
        T, sign, n, to_world = frame
        # Strength in tangent space, then the vector on the object-space frame, then to world space
        strength = read(node.strength, 1)
        c = np.concatenate((c[:, :2] * strength, 1.0 + (c[:, 2:3] - 1.0) * np.clip(strength, 0.0, 1.0)), axis=1)
        B = sign[:, None] * cross(n, T)
        N = to_world(normalize(c[:, :1] * T + c[:, 1:2] * B + c[:, 2:3] * n))
    else:
        if node.space.startswith("BLENDER_"):  # "strange blender convention" (Cycles' comment)
            c = c * np.array([1.0, -1.0, -1.0])
        if node.space.endswith("OBJECT") and ctx.to_world is not None:
            N = ctx.to_world(c)
        else:
            N = normalize(c)
    N = np.where(back[:, None], -N, N)
    # Strength in object and world space: a blend towards the shading normal
    strength = read(node.strength, 1)[:, 0]
    blend = (strength != 1.0) & (node.space != "TANGENT")
    if blend.any():
        s = np.maximum(strength, 0.0)[:, None]
        N = np.where(blend[:, None], normalize(Ns + (N - Ns) * s), N)
    zero = ~(np.abs(N) > 0).any(axis=1)
    return np.where(zero[:, None], Ns, N)


@dataclass(frozen=True)
class Bump:
    """Bump node: ``height`` (a value graph), ``strength``, ``distance`` and ``invert`` as Blender's;
    ``normal`` its Normal input (None: the shading normal)."""

    height: object
    strength: object
    distance: object
    invert: bool = False
    normal: object = None


#: The barycentric step of the Bump node's height differences (Cycles steps a tenth of the pixel's
#: footprint along the ray differentials: the same surface gradient wherever the height is smooth
#: at that scale)
BUMP_STEP = 1e-4


def bump(node: Bump, ctx, read, read_at) -> NDArray:
    """(N, 3) the Bump node's unit normal at ``ctx.n`` hits (viewer's side), Cycles' ``svm_node_set_bump``:
    the height at the hit and at two points a step along the triangle's edges (``ctx.moved``,
    world offsets ``dx``, ``dy``), ``Rx = dy × N``, ``Ry = N × dx``, ``det = dx · Rx``, the surface
    gradient ``(h_x − h_c) Rx + (h_y − h_c) Ry``, ``normalize(|det| N − distance sign(det) surfgrad)``
    (distance negated by Invert), mixed with ``N`` by the Strength (at least 0). ``read_at(ctx,
    input, width)`` reads an input at another context. Without triangles (``ctx.moved`` None) the
    input normal is kept, as Cycles without ray differentials."""
    Ns = ctx.geometry("Normal")
    N = Ns if node.normal is None else bsdf_normal(read(node.normal, 3), Ns)
    if ctx.moved is None:
        return N
    h_c = read(node.height, 1)[:, 0]
    (at_x, dx), (at_y, dy) = ctx.moved(BUMP_STEP, 0.0), ctx.moved(0.0, BUMP_STEP)
    seen = (ctx.normal, ctx.true_normal, ctx.incoming, ctx.backfacing, ctx.ray_length)
    h_x = read_at(at_x.seen(*seen), node.height, 1)[:, 0]
    h_y = read_at(at_y.seen(*seen), node.height, 1)[:, 0]
    # The surface gradient of the height, and the perturbed normal
    Rx, Ry = cross(dy, N), cross(N, dx)
    det = dot(dx, Rx)
    surfgrad = (h_x - h_c)[:, None] * Rx + (h_y - h_c)[:, None] * Ry
    scale = read(node.distance, 1)[:, 0] * (-1.0 if node.invert else 1.0)
    out = normalize(np.abs(det)[:, None] * N - (scale * np.sign(det))[:, None] * surfgrad)
    strength = np.maximum(read(node.strength, 1)[:, 0], 0.0)[:, None]
    mixed = normalize(strength * out + (1.0 - strength) * N)
    return np.where((np.abs(out) > 0).any(axis=1)[:, None], mixed, N)


def bsdf_normal(N: NDArray | None, Ns: NDArray) -> NDArray:
    """(N, 3) a BSDF's normal: its Normal input ``N`` normalised (``Ns``, the shading normal, where it is
    zero or there is no input), as Cycles' ``safe_normalize_fallback``."""
    if N is None:
        return Ns
    length = np.sqrt(dot(N, N))
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = N / length[:, None]
    return np.where((length > 0)[:, None], unit, Ns)


def valid_reflection(Ng: NDArray, I: NDArray, N: NDArray) -> NDArray:
    """(N, 3) Cycles' ``ensure_valid_specular_reflection``: ``N`` where the mirror direction of the
    viewer ``I`` (unit, towards the viewer) about it stays above the geometric normal ``Ng``
    (viewer's side) by ``min(0.9 Ng·I, 0.01)``; else the normal in the plane of ``Ng`` and ``N``
    whose reflection just reaches that height."""
    R = 2.0 * dot(N, I)[:, None] * N - I
    Iz = dot(I, Ng)
    threshold = np.minimum(0.9 * Iz, 0.01)
    bad = dot(Ng, R) < threshold
    if not bad.any():
        return N
    # The frame with Ng as z and N in the x-z plane
    X = N - dot(N, Ng)[:, None] * Ng
    X = np.where((dot(X, X) > 0)[:, None], normalize(X), N)
    Ix = dot(I, X)
    a = Ix**2 + Iz**2
    b = 2.0 * (a + Iz * threshold)
    c = (threshold + Iz) ** 2
    root = np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        Nz2 = np.where(Ix < 0, 0.25 * (b + root) / a, 0.25 * (b - root) / a)
    Nz2 = np.nan_to_num(Nz2, nan=1.0)
    tilted = np.sqrt(np.maximum(1.0 - Nz2, 0.0))[:, None] * X + np.sqrt(np.maximum(Nz2, 0.0))[:, None] * Ng
    return np.where(bad[:, None], tilted, N)


def tangent_maps(graph) -> set[str]:
    """The UV map names whose tangents the graph's tangent-space Normal Maps read ('' : the default map)."""
    import dataclasses

    found, stack = set(), [graph]
    while stack:
        node = stack.pop()
        if node is None or not dataclasses.is_dataclass(node) or isinstance(node, type):
            continue
        if isinstance(node, NormalMap) and node.space == "TANGENT":
            found.add(node.uv_map)
        stack.extend(getattr(node, f.name) for f in dataclasses.fields(node))
    return found
