"""``rtcore explain --plot OUT.png``: the pixel's rays drawn over the scene (matplotlib, Agg).

Two views: from above (world ``x, y``) and from the side, along the camera's
``Right`` axis (horizontal: along ``Dir``, vertical: along ``Up``). Drawn: the
camera's ``Loc`` and projection plane, the primary ray up to its hit, the
traced tree's secondary rays (reflected, refracted, shadow rays; blocked ones
dashed), the hit points, and every object tested, coloured by its outcome
(spheres as circles, meshes as their triangles, other shapes as the outline of
their box; planes as their line in the side view).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..io.images import check_image
from ..shapes.mesh import Mesh
from ..shapes.plane import Plane
from ..shapes.sphere import Sphere

#: Outcome -> colour of an object's outline.
COLOURS = {"hit": "tab:green", "missed_box": "0.7", "not_tested": "0.7"}
OTHER = "tab:orange"
#: Triangles of a mesh drawn one by one at most (beyond: its box).
MAX_TRIANGLES = 4000
#: How far a ray that hits nothing is drawn, in units of the scene's size.
ESCAPE_LENGTH = 0.6


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (K, 2) of 2D points (N, 2), counter-clockwise (monotone chain)."""
    pts = sorted(set(map(tuple, np.round(points, 12))))
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and np.cross(np.subtract(out[-1], out[-2]), np.subtract(p, out[-2])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


class View:
    """A projection of world points to 2D: from above, or along the camera's ``Right``."""

    def __init__(self, name: str, camera: dict):
        self.name = name
        self.Loc = np.asarray(camera["Loc"])
        self.Dir = np.asarray(camera["Dir"])
        self.Up = np.asarray(camera["Up"])

    def __call__(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self.name == "above":
            return p[:, :2]
        rel = p - self.Loc
        return np.stack((rel @ self.Dir, rel @ self.Up), axis=-1)

    @property
    def labels(self) -> tuple[str, str]:
        return ("x", "y") if self.name == "above" else ("along Dir", "along Up")


def _box_corners(lo, hi) -> np.ndarray:
    return np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(3, -1).T


def _draw_object(ax, view: View, obj, entry: dict, extent: float) -> None:
    import matplotlib.patches as mpatches

    colour = COLOURS.get(entry["outcome"], OTHER)
    shape = obj.shape
    label = f"{obj.name}: {entry['outcome']}"
    if isinstance(shape, Sphere):
        ax.add_patch(mpatches.Circle(view(shape.center)[0], shape.radius, fill=False, color=colour, label=label))
    elif isinstance(shape, Plane):
        if view.name == "side":  # the plane's line in the view's plane: N·(Loc + a·Dir + b·Up) + D = 0
            a = np.linspace(-extent, 2 * extent, 2)
            nd, nu = shape.N @ view.Dir, shape.N @ view.Up
            if abs(nu) > 1e-12:
                b = -(shape.N @ view.Loc + shape.D + a * nd) / nu
                ax.plot(a, b, color=colour, label=label)
    elif isinstance(shape, Mesh) and len(shape.faces) <= MAX_TRIANGLES:
        from matplotlib.collections import PolyCollection

        tri = view(np.take(shape.vertices, shape.faces.reshape(-1), axis=0)).reshape(-1, 3, 2)
        ax.add_collection(PolyCollection(tri, facecolors="none", edgecolors=colour, linewidths=0.2, label=label))
    else:
        lo, hi = shape.bounds()
        if np.isfinite(lo).all() and np.isfinite(hi).all():
            hull = _hull(view(_box_corners(lo, hi)))
            ax.add_patch(mpatches.Polygon(hull, closed=True, fill=False, color=colour, linestyle="--", label=label))


def _segments(result: dict, extent: float):
    """``(start, end, style)`` of every ray to draw: the primary ray and the traced tree's."""
    ray = result["ray"]
    hit = result["hit"]
    far = lambda o, d: np.asarray(o) + np.asarray(d) * ESCAPE_LENGTH * extent  # noqa: E731
    end = hit["point"] if hit else far(ray["origin"], ray["direction"])
    yield ray["origin"], end, dict(color="tab:blue", linewidth=1.5, label="primary ray")
    stack = [result["tree"]["root"]] if "tree" in result else []
    while stack:
        node = stack.pop()
        for light in node["lights"]:
            if not light.get("faces_away"):
                tip = np.asarray(light["origin"]) + np.asarray(light["direction"]) * light["tmax"]
                yield light["origin"], tip, dict(color="gold", linestyle="-" if light["visible"] else ":",
                                                 linewidth=0.8, label="shadow ray (dotted: blocked)")
        for child in node["children"]:
            tip = child["hit"]["point"] if child["hit"] else far(child["origin"], child["direction"])
            colour = "tab:purple" if child["kind"] == "reflected" else "tab:cyan"
            yield child["origin"], tip, dict(color=colour, linewidth=1.0, label=f"{child['kind']} ray")
            stack.append(child)


def plot_explanation(scene, result: dict, path) -> Path:
    """Draw ``result`` (:func:`rtcore.explain.explain`) over ``scene`` into ``path`` (PNG, atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    camera = result["camera"]
    points = [camera["Loc"], result["ray"]["origin"]] + ([result["hit"]["point"]] if result["hit"] else [])
    boxes = [o.shape.bounds() for o in scene.objects]
    finite = [b for b in boxes if np.isfinite(b).all()]
    if finite:
        points += [np.min([b[0] for b in finite], axis=0), np.max([b[1] for b in finite], axis=0)]
    span = np.ptp(np.asarray(points, dtype=np.float64), axis=0)
    extent = float(max(span.max(), 1e-9))
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, view in zip(axes, (View("above", camera), View("side", camera))):
        for obj, entry in zip(scene.objects, result["objects"]):
            _draw_object(ax, view, obj, entry, extent)
        for start, end, style in _segments(result, extent):
            xy = view([start, end])
            ax.plot(xy[:, 0], xy[:, 1], **style)
        # The camera and its projection plane through the pixel's point
        loc, plane = view(camera["Loc"])[0], view(camera["plane_point"])[0]
        ax.plot(*loc, "k^", label="Loc")
        ax.plot(*plane, "k.", label="pixel on the projection plane")
        if result["hit"]:
            ax.plot(*view(result["hit"]["point"])[0], "r*", markersize=10, label=f"hit: {result['hit']['name']}")
        ax.set_xlabel(view.labels[0])
        ax.set_ylabel(view.labels[1])
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"pixel {tuple(result['pixel'])}: from {'above' if view.name == 'above' else 'the side'}")
    handles, labels = axes[1].get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    fig.legend(unique.values(), unique.keys(), loc="lower center", ncol=4, fontsize=7)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    with atomic_path(path, verify=lambda tmp: check_image(tmp, target=path)) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    return Path(path)
