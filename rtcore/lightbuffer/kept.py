"""Light buffers and sun grids kept between queries of one scene (a frame's tiles, animation)."""

from __future__ import annotations

import weakref

import numpy as np


def kept(store: dict, scene, key, stray: float, make, least: float = 0.0):
    """The structure of ``scene`` for ``key`` (a light's point or direction, (3,)) and rays straying
    up to ``stray``: the one in ``store`` (id(scene) -> (weak reference, {key: (objects' shapes,
    stray it was made for, structure)})) when the objects' shapes are the same ones and it was made
    for as much stray, else ``make(s)`` for ``s = max(2·stray, least)``, kept there."""
    made = max(2.0 * stray, least)
    ref, per = store.get(id(scene), (None, None))
    if ref is None or ref() is not scene:
        per = {}
        try:
            store[id(scene)] = (weakref.ref(scene, lambda _, k=id(scene): store.pop(k, None)), per)
        except TypeError:  # (a scene without weak references: made every time)
            return make(made)
    shapes = tuple(id(o.shape) for o in scene.objects)
    name = tuple(float(x) for x in np.asarray(key, dtype=np.float64))
    found = per.get(name)
    if found is None or found[0] != shapes or found[1] < stray:
        found = per[name] = (shapes, made, make(made))
    return found[2]


#: The scene's items (:func:`rtcore.itembuffer.items.gather`) kept between queries, as :func:`kept` keeps.
_ITEMS: dict = {}


def gathered(scene):
    """``(batches, others)`` of ``scene``'s objects, gathered once for the same objects' shapes
    (trace mode asks for every tile and light)."""
    from ..itembuffer import items

    return kept(_ITEMS, scene, np.zeros(3), 0.0, lambda _: items.gather(scene.objects))
