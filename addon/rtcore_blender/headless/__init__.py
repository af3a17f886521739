"""rtcore's headless tools for .blend files: ``rtcore render/export/compare X.blend``.

One job per module:

``blendfile``  Blender itself: silencing its C output, opening a .blend with
               scripts off, the scene camera, resolution, frame, pass indices.
``bridge``     the add-on's exporter (the code F12 uses) and rtcore's render of
               the exported scene; what each exported object is.
``cycles``     Cycles set to the exact recipe of docs/cycles-facts.md, rendered,
               its EXR read back through :mod:`rtcore.passes`.
``metrics``    rtcore's passes against Cycles' (no bpy).
``picture``    the ``rtcore | Cycles | differences`` PNG (no bpy).
``summary``    the human-readable table and the one-line JSON (no bpy).
``compare``    the whole check: open, render with both, compare.
``cli``        the ``render``, ``export`` and ``compare`` commands (entry points
               of ``rtcore.commands`` and ``rtcore.renderers``).

Everything touching ``bpy`` imports it lazily, so that ``metrics``, ``picture``
and ``summary`` work (and are testable) without Blender, and ``rtcore --help``
never loads Blender. The user's .blend is never saved.
"""

from rtcore.commandline import CommandError


class BlendError(CommandError):
    """A user-facing error of a .blend run: one line, no traceback (a missing
    file, a corrupt .blend, no camera, an engine mismatch)."""
