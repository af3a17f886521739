"""rtcore: the lecture "Ray tracing. Introduction" as a pure-NumPy ray tracer.

>>> from rtcore import Scene, Camera, Sphere, render
>>> scene = Scene()
>>> scene.add(Sphere(center=(0, 0, 1), radius=1), name="ball", index=1)
>>> cam = Camera.look_at(eye=(0, -6, 2), target=(0, 0, 1), up=(0, 0, 1), fov_deg=40, width=32, height=24)
>>> out = render(scene, cam, passes=("depth", "index"))
"""

from . import entry as _entry

_entry.install()  # the rtcore command's SIGINT, SIGTERM and SIGHUP, before anything else is imported

import sys  # noqa: E402
import types  # noqa: E402

#: Where each public name lives: imported on first use, so that `import rtcore` (and the
#: command line's entry point, rtcore.cli) costs nothing before its signal handling is in place.
_EXPORTS = {
    "CYCLES_SAMPLE_OFFSET": ".camera",
    "Camera": ".camera",
    "PanoramicCamera": ".camera",
    "CSG": ".shapes.csg",
    "Instance": ".shapes.instance",
    "InstanceArray": ".shapes.instances",
    "Motion": ".motion",
    "PASSES": ".passes",
    "Events": ".rays",
    "Hits": ".rays",
    "Rays": ".rays",
    "TraceOptions": ".rays",
    "Cancelled": ".render",
    "render": ".render",
    "Light": ".scene",
    "Material": ".scene",
    "Scene": ".scene",
    "SceneObject": ".scene",
    "World": ".scene",
    "Box": ".shapes.box",
    "Curves": ".shapes.curves",
    "Mesh": ".shapes.mesh",
    "Plane": ".shapes.plane",
    "Rectangle": ".shapes.plane",
    "Quadric": ".shapes.quadric",
    "Sphere": ".shapes.sphere",
    "Spheres": ".shapes.spheres",
}

__version__ = "0.1.0"

__all__ = [
    "Box", "CSG", "Curves", "CYCLES_SAMPLE_OFFSET", "Camera", "Cancelled", "Events", "Hits", "Instance",
    "InstanceArray", "Light", "Material", "Mesh", "Motion", "PanoramicCamera", "PASSES", "Plane", "Quadric", "Rays", "Rectangle", "Scene",
    "SceneObject", "Sphere", "Spheres", "TraceOptions", "World", "render",
]


def __getattr__(name: str):
    """``rtcore.Camera`` and the other public names, imported when first asked for."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


class _Package(types.ModuleType):
    """The package, whose ``render`` stays the function when the submodule ``rtcore.render`` is
    imported (the import system sets the package's attribute to the submodule)."""

    def __setattr__(self, name, value):
        if name == "render" and isinstance(value, types.ModuleType) and hasattr(value, "render"):
            value = value.render
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
