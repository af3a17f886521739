"""Random seeded scenes with every kind of object, for tests that compare two code paths.

:func:`random_scene` puts one of every primitive (plane, sphere, box,
rectangle, a quadric, a clipped quadric), a mesh, two instances (of a sphere
and of the mesh) and a CSG node in a scene with random placements, materials
(diffuse, mirror, glass), a hard and a soft point light and an area light, and a camera
looking at it.
"""

from __future__ import annotations

import numpy as np

from rtcore.camera import Camera
from rtcore.shapes.csg import CSG, OPERATIONS
from rtcore.shapes.instance import Instance
from rtcore.scene import Light, Material, Scene
from rtcore.shapes.box import Box
from rtcore.shapes.mesh import Mesh
from rtcore.shapes.plane import Plane, Rectangle
from rtcore.shapes.quadric import Quadric
from rtcore.shapes.sphere import Sphere

MATERIALS = {
    "diffuse": Material(base_color=(0.7, 0.5, 0.3)),
    "white": Material(base_color=(0.8, 0.8, 0.8)),
    "mirror": Material(base_color=(0.9, 0.9, 0.9), metallic=1.0),
    "glass": Material(base_color=(1.0, 1.0, 1.0), transmission=1.0, ior=1.5),
}


def _rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _matrix(rng, centre) -> np.ndarray:
    M = np.eye(4)
    M[:3, :3] = _rotation(rng) @ np.diag(rng.uniform(0.4, 1.3, 3))
    M[:3, 3] = centre
    return M


def random_scene(seed: int, width: int = 40, height: int = 30):
    """``(scene, camera)``: ten objects of every kind around the origin, seeded."""
    rng = np.random.default_rng(seed)
    scene = Scene()
    scene.materials.update(MATERIALS)
    spots = rng.permutation(np.stack(np.meshgrid([-3.0, 0.0, 3.0], [-2.0, 1.0, 4.0]), -1).reshape(-1, 2))
    spots = np.concatenate((spots, rng.uniform(0.8, 1.6, (len(spots), 1))), axis=1)
    spots[:, :2] += rng.uniform(-0.5, 0.5, (len(spots), 2))

    def mat():
        return str(rng.choice(list(MATERIALS), p=[0.4, 0.3, 0.15, 0.15]))

    mesh = Mesh.icosphere(2, radius=0.8, smooth=bool(rng.integers(2)))
    shapes = [
        ("sphere", Sphere(spots[0], rng.uniform(0.5, 1.0))),
        ("box", Box(spots[1] - rng.uniform(0.3, 0.8, 3), spots[1] + rng.uniform(0.3, 0.8, 3))),
        ("rectangle", Rectangle(spots[2] - (0.8, 0, 0.8), (1.6, rng.uniform(-0.5, 0.5), 0), (0, 0.3, 1.6))),
        ("ellipsoid", Quadric.ellipsoid(spots[3], rng.uniform(0.4, 1.0, 3))),
        ("cylinder", Quadric.cylinder(rng.uniform(0.3, 0.6), center=spots[4], axis=rng.normal(size=3),
                                      clip=[spots[4] - 0.8, spots[4] + 0.8])),
        ("mesh", Instance(mesh, _matrix(rng, spots[5]))),
        ("instanced-sphere", Instance(Sphere((0, 0, 0), 0.7), _matrix(rng, spots[6]))),
        ("csg", CSG(str(rng.choice(list(OPERATIONS))), Box(spots[7] - 0.7, spots[7] + 0.7),
                    Sphere(spots[7] + rng.uniform(-0.4, 0.4, 3), 0.85))),
        ("raw-mesh", Mesh.cube(rng.uniform(0.8, 1.4), center=spots[8])),
    ]
    scene.add(Plane((0, 0, 1), 0.0), name="floor", index=1, material="white")
    for k, (name, shape) in enumerate(shapes):
        scene.add(shape, name=name, index=k + 2, material=mat())
    # A hard point light, a soft one (radius 0.4: its samples depend on the tile's random numbers),
    # and a square area light facing down
    for k, (kind, size) in enumerate((("point", 0.0), ("point", 0.4), ("area", 1.5))):
        M = np.eye(4)
        M[:3, 3] = (rng.uniform(-5, 5), rng.uniform(-6, 0), rng.uniform(4, 8))
        scene.lights.append(Light(kind, name=f"lamp{k}", energy=float(rng.uniform(500, 1500)), matrix=M,
                                  size=size))
    eye = (rng.uniform(-4, 4), rng.uniform(-12, -9), rng.uniform(3, 7))
    camera = Camera.look_at(eye, (0, 1, 0.8), fov_deg=float(rng.uniform(50, 70)), width=width, height=height)
    return scene, camera
