"""The lecture as pictures: one per section of docs/lecture/, rendered by rtcore.

    python docs/lecture/gallery.py [--width W] [--out DIR] [NAME ...]   (make gallery)

Each picture is a function ``name(width) -> (panels, facts)`` (:data:`PICTURES`): ``panels`` a
list of ``(title, (H, W, 3) uint8 image)`` drawn side by side, ``facts`` the
numbers the picture shows (self-hits counted, rays through cracks, ...), which
tests/test_gallery.py checks at a small width. :func:`write_picture` draws the
panels with matplotlib (Agg) and writes ``DIR/NAME.png`` atomically. The
:data:`FIGURES` draw themselves (``rtcore explain --plot``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from rtcore import itembuffer
from rtcore.camera import Camera
from rtcore.shapes.csg import CSG
from rtcore.shapes.instance import Instance
from rtcore.io.atomic import atomic_path
from rtcore.io.images import heatmap_pixels, png_pixels
from rtcore.accel import available as accelerators
from rtcore.rays import TraceOptions
from rtcore.render import render
from rtcore.scene import Light, Material, Scene
from rtcore.shapes.box import Box
from rtcore.shapes.mesh import Mesh
from rtcore.shapes.plane import Plane, Rectangle
from rtcore.shapes.quadric import Quadric
from rtcore.shapes.sphere import Sphere

HERE = Path(__file__).resolve().parent
DEFAULT_WIDTH = 240


def _rgb(combined) -> np.ndarray:
    return png_pixels(combined)[..., :3]


def _mask(mask: np.ndarray, colour=(220, 40, 40)) -> np.ndarray:
    out = np.full(mask.shape + (3,), 235, dtype=np.uint8)
    out[mask] = colour
    return out


def _light(position, energy, kind="point") -> Light:
    M = np.eye(4)
    M[:3, 3] = position
    return Light(kind, name=f"{kind}@{tuple(position)}", energy=energy, matrix=M)


def lecture_scene(offset=(0.0, 0.0, 0.0)):
    """A floor, a red ball, a mirror ball, a glass ball and a blue box; two point lights."""
    o = np.asarray(offset, dtype=np.float64)
    scene = Scene()
    scene.materials.update(red=Material(base_color=(0.8, 0.25, 0.2)), blue=Material(base_color=(0.2, 0.4, 0.8)),
                           white=Material(base_color=(0.8, 0.8, 0.8)),
                           mirror=Material(base_color=(0.9, 0.9, 0.9), metallic=1.0),
                           glass=Material(transmission=1.0, ior=1.5))
    scene.add(Plane((0, 0, 1), -o[2]), name="floor", index=1, material="white")
    scene.add(Sphere(o + (-1.3, 0.2, 0.8), 0.8), name="red", index=2, material="red")
    scene.add(Sphere(o + (0.4, 1.0, 1.0), 1.0), name="mirror", index=3, material="mirror")
    scene.add(Sphere(o + (0.9, -1.1, 0.5), 0.5), name="glass", index=4, material="glass")
    scene.add(Box(o + (1.6, 0.0, 0.0), o + (2.6, 1.0, 1.0)), name="box", index=5, material="blue")
    scene.lights += [_light(o + (3.0, -3.0, 5.0), 900.0), _light(o + (-3.0, -2.0, 3.5), 400.0)]
    return scene


def lecture_camera(width: int, offset=(0.0, 0.0, 0.0), **kwargs) -> Camera:
    o = np.asarray(offset, dtype=np.float64)
    return Camera.look_at(o + (0.0, -6.5, 3.2), o + (0.3, 0.0, 0.6), fov_deg=kwargs.pop("fov_deg", 55.0),
                          width=width, height=max(1, width * 3 // 4), **kwargs)


# -- one function per section -------------------------------------------------------------------


def s01_cast_trace_forward(width):
    """§1: ray casting (first hit, headlight), ray tracing (backward), forward tracing (from the lights)."""
    scene, camera = lecture_scene(), lecture_camera(width)
    cast = render(scene, camera, ("combined",), mode="cast")["combined"]
    trace = render(scene, camera, ("combined",), mode="trace")["combined"]
    report = {}
    photons = max(20_000, 60 * width * width)
    forward = render(scene, camera, ("combined",), mode="forward", photons=photons, report=report)["combined"]
    panels = [("ray casting", _rgb(cast)), ("ray tracing (backward)", _rgb(trace)),
              (f"forward, {photons} photons", _rgb(forward))]
    return panels, {"photons": photons, "through_pinhole": report["through_pinhole"],
                    "connected": report["connected"]}


def s02_ray(width):
    """§2: P(t) = O + D·t; the t of every primary ray's hit (the distance pass)."""
    scene, camera = lecture_scene(), lecture_camera(width)
    out = render(scene, camera, ("distance", "object"))
    t = np.where(np.isfinite(out["distance"]), out["distance"], 0.0)
    return [("t of the first hit", heatmap_pixels(t)[..., :3])], {"t_max": float(t.max())}


def s03_camera(width):
    """§3: the camera: the same scene through ProjDist/Wp giving 30°, 55° and 90°."""
    scene = lecture_scene()
    panels = []
    for fov in (30.0, 55.0, 90.0):
        camera = lecture_camera(width, fov_deg=fov)
        panels.append((f"Wp = 2·ProjDist·tan({fov / 2:g}°)", _rgb(render(scene, camera, ("combined",))["combined"])))
    return panels, {"fovs": 3}


def s04_implicit(width):
    """§4: every surface F(O + D·t) = 0 solved for t: the normals of the first hits."""
    scene, camera = lecture_scene(), lecture_camera(width)
    normal = render(scene, camera, ("normal",))["normal"]
    return [("normal of the first hit", np.uint8(np.clip((normal * 0.5 + 0.5) * 255, 0, 255)))], {}


def s05_threshold(width):
    """§5: the threshold: the scene moved 1e10 from the origin (one ulp of a coordinate is
    2e-6 there), its shadow rays started at P + R·Threshold (self-hits: acne) or by the scaled rule."""
    offset = (1e10, 1e10, 1e10)
    camera = lecture_camera(width, offset)
    near = render(lecture_scene(), lecture_camera(width), ("combined",), mode="trace")["combined"]
    panels, facts = [], {}
    for rule in ("lecture", "scaled"):
        image = render(lecture_scene(offset), camera, ("combined",), mode="trace",
                       options=TraceOptions(spawn=rule))["combined"]
        dark = (image[..., :3].sum(axis=-1) < 0.5 * near[..., :3].sum(axis=-1)) & (near[..., 3] > 0)
        facts[f"{rule}_darker_pixels"] = int(dark.sum())
        panels.append((f"spawn rule {rule!r}: {int(dark.sum())} pixels darker", _rgb(image)))
    return panels, facts


def s06_plane(width):
    """§6: the plane N·P + D = 0 to the horizon; rays within Threshold of parallel miss."""
    scene = Scene()
    scene.add(Plane((0, 0, 1), 0.0), name="floor", index=1)
    scene.add(Rectangle((-1, 0, 0.01), (2, 0, 0), (0, 0, 1.5)), name="sign", index=2)
    camera = Camera.look_at((0, -6, 1.0), (0, 0, 0.5), fov_deg=70, width=width, height=max(1, width * 3 // 4))
    out = render(scene, camera, ("combined", "depth"))
    depth = np.where(np.isfinite(out["depth"]), np.log1p(out["depth"]), 0.0)
    return [("headlight", _rgb(out["combined"])), ("log depth", heatmap_pixels(depth)[..., :3])], {}


def s07_s08_sphere(width):
    """§7 against §8: the algebraic and geometric sphere tests, and where their t differ (ulps)."""
    scene, camera = lecture_scene(), lecture_camera(width)
    a = render(scene, camera, ("depth", "combined"), options=TraceOptions(sphere="algebraic"))
    g = render(scene, camera, ("depth",), options=TraceOptions(sphere="geometric"))
    hit = np.isfinite(a["depth"])
    ulps = np.where(hit, np.abs(a["depth"] - g["depth"]) / np.spacing(np.where(hit, a["depth"], 1.0)), 0.0)
    return ([("§7 algebraic", _rgb(a["combined"])), ("|t§7 - t§8| in ulps", heatmap_pixels(ulps)[..., :3])],
            {"max_ulps": float(ulps.max()), "same_objects": bool(np.array_equal(hit, np.isfinite(g["depth"])))})


def s09_quadrics(width):
    """§9: quadrics: ellipsoid, cylinder, cone, paraboloid and hyperboloid (clipped by boxes)."""
    scene = Scene()
    scene.materials["q"] = Material(base_color=(0.9, 0.7, 0.3))
    box = lambda c: [np.subtract(c, 0.8), np.add(c, 0.8)]  # noqa: E731
    shapes = [Quadric.ellipsoid((-3.2, 0, 0.8), (0.7, 0.5, 0.8)),
              Quadric.cylinder(0.5, center=(-1.6, 0, 0.8), clip=box((-1.6, 0, 0.8))),
              Quadric.cone(0.5, apex=(0, 0, 0.8), clip=box((0, 0, 0.8))),
              Quadric.paraboloid(1.5, apex=(1.6, 0, 0.0), clip=box((1.6, 0, 0.8))),
              Quadric.hyperboloid(0.3, 0.6, center=(3.2, 0, 0.8), clip=box((3.2, 0, 0.8)))]
    for k, shape in enumerate(shapes):
        scene.add(shape, name=f"q{k}", index=k + 1, material="q")
    camera = Camera.look_at((0, -8, 3), (0, 0, 0.7), fov_deg=50, width=width, height=max(1, width // 2))
    return [("headlight", _rgb(render(scene, camera, ("combined",))["combined"]))], {}


def s10_box(width):
    """§10: boxes by the slab method: the face (tnear's axis) gives the normal."""
    scene = Scene()
    for k, (lo, hi) in enumerate((((-2, -0.5, 0), (-0.8, 0.7, 1.2)), ((-0.4, -1, 0), (0.6, 1, 0.6)),
                                  ((1, -0.3, 0), (2.2, 0.4, 2.0)))):
        scene.add(Box(lo, hi), name=f"box{k}", index=k + 1)
    camera = Camera.look_at((2.5, -5, 3.5), (0, 0, 0.5), fov_deg=50, width=width, height=max(1, width * 3 // 4))
    normal = render(scene, camera, ("normal",))["normal"]
    return [("normal (the slab that gave tnear)", np.uint8(np.clip((normal * 0.5 + 0.5) * 255, 0, 255)))], {}


def crack_scene(width):
    """A jittered height field seen from above by an orthographic camera whose rays
    pass exactly through the grid's vertices and edges."""
    rng = np.random.default_rng(11)
    cells = max(4, width // 8 + 2)
    grid = Mesh.grid_plane(cells, cells, size=2.0)
    vertices = grid.vertices.copy()
    vertices[:, 2] = rng.uniform(0.0, 0.05, len(vertices))
    scene = Scene()
    scene.add(Mesh(vertices, grid.faces), name="terrain", index=1)
    # Pixel corners on the grid's lines, 8 per cell, the border cells (whose outer edges no
    # neighbour shares) left out
    n, side = (cells - 2) * 8, 2.0 - 4.0 / cells
    camera = Camera((0, 0, 5), (0, 0, -1), (1, 0, 0), (0, 1, 0), 1.0, side, side, n, n, orthographic=True,
                    sample_offset=(0.0, 0.0))
    return scene, camera


def s11_triangle_cracks(width):
    """§11: the lecture's triangle test lets rays through shared edges and vertices (cracks);
    the watertight test (Woop, Benthin, Wald 2013) does not."""
    scene, camera = crack_scene(width)
    panels, facts = [], {}
    for test in ("lecture", "watertight"):
        obj = render(scene, camera, ("object",), options=TraceOptions(triangle=test, accel="none"))["object"]
        facts[f"{test}_cracks"] = int((obj < 0).sum())
        panels.append((f"{test}: {int((obj < 0).sum())} rays through", _mask(obj < 0)))
    return panels, facts


def s12_barycentric(width):
    """§12: barycentric (w, u, v) of the hit triangle as colour, and the interpolated normal."""
    mesh = Mesh.icosphere(2, smooth=True)
    scene = Scene()
    scene.add(mesh, name="ico", index=1)
    camera = Camera.look_at((0, -3.2, 1.2), (0, 0, 0), fov_deg=45, width=width, height=max(1, width * 3 // 4))
    rays = camera.rays()
    hits = scene.intersect(rays)
    w = 1 - hits.uv[:, 0] - hits.uv[:, 1]
    wuv = np.where(hits.hit[:, None], np.stack((w, hits.uv[:, 0], hits.uv[:, 1]), axis=-1), 0.0)
    image = np.uint8(np.clip(wuv * 255, 0, 255)).reshape(camera.height, camera.width, 3)
    normal = render(scene, camera, ("normal",))["normal"]
    return ([("(w, u, v) as RGB", image),
             ("interpolated normal", np.uint8(np.clip((normal * 0.5 + 0.5) * 255, 0, 255)))],
            {"sum_is_one": bool(np.allclose((w + hits.uv[:, 0] + hits.uv[:, 1])[hits.hit], 1.0))})


def s13_transformed(width):
    """§13: a unit sphere under a rotation and non-uniform scale (the rays move by M⁻¹),
    against the ellipsoid quadric of the same shape."""
    angle = np.radians(30)
    R = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    M = np.eye(4)
    M[:3, :3] = R @ np.diag([1.6, 0.6, 0.9])
    M[:3, 3] = (0, 0, 1)
    Q = np.linalg.inv(M)
    quadric = Quadric.from_matrix(Q.T @ np.diag([1.0, 1.0, 1.0, -1.0]) @ Q)
    camera = Camera.look_at((0, -5, 2.5), (0, 0, 1), fov_deg=45, width=width, height=max(1, width * 3 // 4))
    panels, depths = [], []
    for name, shape in (("Instance(Sphere, M)", Instance(Sphere((0, 0, 0), 1.0), M)), ("the quadric", quadric)):
        scene = Scene()
        scene.add(shape, name=name, index=1)
        out = render(scene, camera, ("combined", "depth"))
        panels.append((name, _rgb(out["combined"])))
        depths.append(out["depth"])
    hit = np.isfinite(depths[0]) & np.isfinite(depths[1])
    return panels, {"max_depth_difference": float(np.abs(depths[0][hit] - depths[1][hit]).max(initial=0.0)),
                    "same_silhouette_pixels": int((np.isfinite(depths[0]) == np.isfinite(depths[1])).sum())}


def s14_csg(width):
    """§14: CSG of a box and a sphere: union, intersection, difference."""
    camera = Camera.look_at((2.6, -4.2, 3.2), (0, 0, 0), fov_deg=40, width=width, height=max(1, width * 3 // 4))
    panels = []
    for op in ("union", "intersection", "difference"):
        scene = Scene()
        scene.materials["m"] = Material(base_color=(0.3, 0.7, 0.4))
        scene.add(CSG(op, Box((-1, -1, -1), (1, 1, 1)), Sphere((0.4, -0.4, 0.6), 1.2)), name=op, index=1,
                  material="m")
        scene.lights.append(_light((3, -4, 5), 900.0))
        panels.append((op, _rgb(render(scene, camera, ("combined",), mode="trace")["combined"])))
    return panels, {}


def s15_heatmaps(width):
    """§15: ray-primitive tests per pixel with each structure (the tests pass), on a mesh scene."""
    scene = Scene()
    for k in range(6):
        scene.add(Mesh.icosphere(2, 0.6, ((k % 3) * 1.5 - 1.5, (k // 3) * 1.5, 0.6)), name=f"ico{k}", index=k + 1)
    scene.add(Plane((0, 0, 1), 0.0), name="floor", index=7)
    camera = Camera.look_at((0, -5, 3.5), (0, 0.7, 0.3), fov_deg=55, width=width, height=max(1, width * 3 // 4))
    panels, facts = [], {}
    counts = {accel: render(scene, camera, ("tests",), options=TraceOptions(accel=accel))["tests"] for accel in accelerators()}
    vmax = max(float(c.max()) for c in counts.values())
    for accel, tests in counts.items():
        facts[f"{accel}_mean_tests"] = float(tests.mean())
        panels.append((f"{accel}: {tests.mean():.0f} tests/pixel", heatmap_pixels(tests, vmax=vmax)[..., :3]))
    # The item buffer (camera rays only): the pairs it re-tests per pixel, on the same scale
    pairs = itembuffer.frame_hits(scene, camera, TraceOptions()).pairs
    facts["item_buffer_mean_pairs"] = float(pairs.mean())
    panels.append((f"item buffer: {pairs.mean():.1f} pairs/pixel", heatmap_pixels(pairs, vmax=vmax)[..., :3]))
    return panels, facts


def s02_explain_plot(width, path: Path) -> dict:
    """§2 and §1: one pixel on the mirror ball, explained in trace mode and drawn from above and
    from the side (``rtcore explain --plot``): its ray, the reflected ray, the shadow rays."""
    from rtcore.explain import explain
    from rtcore.explain.plot import plot_explanation

    scene, camera = lecture_scene(), lecture_camera(width)
    objects = render(scene, camera, ("object",))["object"]
    ys, xs = np.nonzero(objects == 2)  # the mirror ball
    x, y = int(xs[len(xs) // 2]), int(ys[len(ys) // 2])
    result = explain(scene, camera, x, y, mode="trace")
    plot_explanation(scene, result, path)
    return {"pixel": (x, y), "hit": result["hit"]["name"], "children": len(result["tree"]["root"]["children"])}


#: Pictures drawn by explain's plot rather than as panels: ``name(width, path) -> facts``.
FIGURES = {f.__name__: f for f in (s02_explain_plot,)}

PICTURES = {f.__name__: f for f in (
    s01_cast_trace_forward, s02_ray, s03_camera, s04_implicit, s05_threshold, s06_plane, s07_s08_sphere,
    s09_quadrics, s10_box, s11_triangle_cracks, s12_barycentric, s13_transformed, s14_csg, s15_heatmaps)}


def write_picture(path: Path, panels) -> Path:
    """Draw ``panels`` side by side with their titles into ``path`` (PNG, atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3.0), squeeze=False)
    for ax, (title, image) in zip(axes[0], panels):
        ax.imshow(image, interpolation="nearest")
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"pictures to make (default all: {', '.join(PICTURES)})")
    parser.add_argument("--width", type=int, default=DEFAULT_WIDTH, help="width of each panel in pixels")
    parser.add_argument("--out", type=Path, default=HERE / "img", help="directory of the PNGs")
    args = parser.parse_args(argv)
    known = {**PICTURES, **FIGURES}
    unknown = sorted(set(args.names) - set(known))
    if unknown:
        parser.error(f"unknown pictures {', '.join(unknown)} (expected some of {', '.join(known)})")
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.names or known:
        path = args.out / f"{name}.png"
        if name in FIGURES:
            facts = FIGURES[name](args.width, path)
        else:
            panels, facts = PICTURES[name](args.width)
            write_picture(path, panels)
        print(f"{path}: {facts}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
