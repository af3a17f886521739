"""rtcore: the lecture "Ray tracing. Introduction" as a pure-NumPy ray tracer.

>>> from rtcore import Scene, Camera, Sphere, render
>>> scene = Scene()
>>> scene.add(Sphere(center=(0, 0, 1), radius=1), name="ball", index=1)
>>> cam = Camera.look_at(eye=(0, -6, 2), target=(0, 0, 1), up=(0, 0, 1), fov_deg=40, width=32, height=24)
>>> out = render(scene, cam, passes=("depth", "index"))
"""

from . import accel, options
from .camera import CYCLES_SAMPLE_OFFSET, Camera, PanoramicCamera
from .csg import CSG
from .instance import Instance
from .passes import PASSES
from .rays import Events, Hits, Rays, TraceOptions
from .render import Cancelled, render
from .scene import Light, Material, Scene, SceneObject, World
from .shapes.box import Box
from .shapes.curves import Curves
from .shapes.mesh import Mesh
from .shapes.plane import Plane, Rectangle
from .shapes.quadric import Quadric
from .shapes.sphere import Sphere
from .shapes.spheres import Spheres

__version__ = "0.1.0"

__all__ = [
    "Box", "CSG", "Curves", "CYCLES_SAMPLE_OFFSET", "Camera", "Cancelled", "Events", "Hits", "Instance",
    "Light", "Material", "Mesh", "PanoramicCamera", "PASSES", "Plane", "Quadric", "Rays", "Rectangle", "Scene",
    "SceneObject", "Sphere", "Spheres", "TraceOptions", "World", "render",
]
