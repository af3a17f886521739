"""The rtcore package the add-on renders with.

``addon/build.py`` vendors ``rtcore/`` into the extension as the subpackage
``rtcore_blender.rtcore``, imported relatively here; a development checkout
(``addon/`` on ``sys.path``, rtcore installed) falls back to the installed
``rtcore``. Every other module of the add-on imports rtcore from here.
"""

import importlib.util

if importlib.util.find_spec(f"{__package__}.rtcore") is not None:
    from . import rtcore
else:  # development checkout: the rtcore on sys.path
    import rtcore

#: The submodules the add-on reads as ``rtcore.<module>.<name>``: rtcore imports its names lazily, so
#: a submodule is an attribute of the package only once imported (props.py reads rtcore.rays at import).
SUBMODULES = ("accel", "camera", "options", "passes", "rays", "scene", "shapes.curves", "shapes.quadric", "shapes.spheres", "textures", "world", "path", "material_nodes", "normal_map")
for _name in SUBMODULES:
    importlib.import_module(f"{rtcore.__name__}.{_name}")

__all__ = ["rtcore"]
