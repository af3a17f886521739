"""rtcore as a Blender render engine (extension package).

bpy is imported only inside :func:`register` and :func:`unregister` (and by the
modules they load), so the bpy-free modules of this package (``recognize``,
``report``, ``viewport.plan_updates``) import in plain Python for testing.
"""

_unregister_classes = None


def register():
    global _unregister_classes
    import bpy

    from . import engine, props, ui

    classes = props.CLASSES + engine.CLASSES + ui.CLASSES
    register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)
    register_classes()
    props.register_properties()
    ui.add_compat_engines()


def unregister():
    global _unregister_classes
    from . import props, ui

    ui.remove_compat_engines()
    props.unregister_properties()
    if _unregister_classes is not None:
        _unregister_classes()
        _unregister_classes = None
