"""Which faces of each exported surface Cycles' data passes see (``rtcore.SceneObject.data_faces``).

Cycles' data passes (Depth, IndexOB, Normal, ...) stop at the first surface whose opacity reaches
the view layer's alpha threshold, while Combined and the colour passes draw every surface along
the camera ray, each by its opacity (``rtcore.see_through``). The exporter cuts a surface of
textured or vertex opacity where it reaches the threshold (:mod:`.cutout`); here are the other
parts: the rest below the threshold (all of a surface whose opacity never reaches it, but is not
0), exported for Combined only (``"none"``), and a single-sided material's surface, whose other
side the data passes see through (``"front"``, ``"back"``). Each such shape is registered in the
shape cache (``ShapeCache.data_faces``, a shape of its own, never one shared with other users),
and :func:`mark` sets the scene objects made of them.
"""

from __future__ import annotations

import numpy as np

from .core import rtcore
from .cutout import SEEN_THROUGH
from .material import AlphaMask, Invisible, OneSided
from .mesh_shapes import cutout_shape, primitive_from_arrays


def seen_through(cache, shape, faces: str = "none"):
    """``shape``, registered in ``cache`` as one whose faces ``faces`` alone the data passes see
    (``"none"``: only Combined and the colour passes see it)."""
    cache.data_faces[id(shape)] = (shape, faces)
    return shape


def mark(scene, cache) -> None:
    """Set ``data_faces`` of ``scene``'s objects made of the shapes ``cache`` registered."""
    faces = cache.data_faces
    if not faces:
        return
    for obj in scene.objects:
        found = {faces[id(s)][1] for s in rtcore.scene.walk(obj.shape) if id(s) in faces}
        if found:
            obj.data_faces = found.pop() if len(found) == 1 else "none"


def one_sided(exporter, key, users, kind, shape, faces: str):
    """``shape`` as a shape of its own whose faces ``faces`` alone the data passes see (cached under
    ``key`` for the object names ``users``)."""
    def make(notes):
        return kind, seen_through(exporter.cache, rtcore.Instance(shape, np.eye(4)), faces)

    return exporter.placement.cached(key + ("faces", faces), users, make)[1]


def sided(mask, report, name: str) -> tuple:
    """``(mask, faces)``: a material's alpha mask and the faces the data passes see (``"both"``, or a
    :class:`.OneSided`'s side, reported for the object ``name``)."""
    if not isinstance(mask, OneSided):
        return mask, "both"
    report.add(name, "approximated", mask.reason)
    return mask.mask, mask.faces


def below_threshold(exporter, users, name: str, obj, mask, meshed: bool):
    """The part of ``obj``'s surface where its ``mask``'s opacity stays below the alpha threshold,
    which Combined draws and the data passes see through (all of it for an :class:`.Invisible`
    drawn, reported for the object ``name``; None when there is none; a cut-out's only when the
    object is ``meshed``, traced as its triangles), cached for the object names ``users`` and registered."""
    if mask is None or not isinstance(mask, Invisible) and not meshed:
        return None
    key = exporter.geometry_key(obj) + ("below",) + mask.key
    shape = exporter.placement.cached(key, users, lambda notes: below_shape(exporter, obj, notes, mask))[1]
    if shape is None:
        return None
    if isinstance(mask, Invisible):
        exporter.report.add(name, "approximated", f"{mask.reason}; {SEEN_THROUGH}")
    return seen_through(exporter.cache, shape)


def below_shape(exporter, obj, notes: list[str], mask):
    """``(kind, shape)`` of :func:`below_threshold` (``(reason, None)``: none)."""
    if isinstance(mask, Invisible):  # the whole surface, a shape of its own (not shared with opaque users)
        kind, shape = exporter.object_shape(obj, notes)
        return kind, None if shape is None else rtcore.Instance(shape, np.eye(4))
    arrays = exporter.object_arrays(obj, [], mask)
    if arrays is None or not len(arrays["faces"]):
        return "the evaluated mesh has no faces", None
    found = cutout_shape(arrays, mask, [], exporter.cache, below=True)
    return found if found is not None else ("nothing below the alpha threshold", None)


def slot_shapes(exporter, part: dict, mask, slot: int, notes: list[str]) -> list:
    """The shapes of one material slot's triangles ``part`` (mesh arrays) under its alpha ``mask``:
    the cut-out the data passes see (all of it without a mask), the rest below the threshold for
    Combined only, each registered when the data passes do not see all its faces."""
    faces = "both"
    if isinstance(mask, OneSided):  # the data passes see one side (as mask says), and through the other
        notes.append(f"faces of slot {slot + 1}: {mask.reason}")
        mask, faces = mask.mask, mask.faces

    def seen(shape, faces=faces):
        return shape if faces == "both" else seen_through(exporter.cache, shape, faces)

    if isinstance(mask, Invisible):
        notes.append(f"faces of slot {slot + 1} " + (f"{SEEN_THROUGH}: {mask.reason}" if mask.drawn else
                                                     f"left out: {mask.reason}"))
        return [seen(primitive_from_arrays(part, "MESH", None)[1], "none")] if mask.drawn else []
    shapes = []
    if mask is not None:
        below = cutout_shape(part, mask, [], exporter.cache, below=True)  # for Combined only
        shapes += [] if below is None else [seen(below[1], "none")]
        found = cutout_shape(part, mask, notes, exporter.cache)
        if found is not None:
            return shapes + ([] if found[1] is None else [seen(found[1])])
    exporter.cache.built += 1
    return shapes + [seen(primitive_from_arrays(part, "MESH", None)[1])]


def image_mask(masks):
    """The first :class:`.AlphaMask` of the slots' ``masks`` (a single-sided material's own), or None."""
    own = [m.mask if isinstance(m, OneSided) else m for m in masks]
    return next((m for m in own if isinstance(m, AlphaMask)), None)
