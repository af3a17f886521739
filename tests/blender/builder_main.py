"""The ``__main__`` of the scripts that build a test .blend in their own process
(make_blend.py, make_compare_blend.py, make_robust_blend.py)."""

import os
import sys


def run(build, name: str) -> None:
    """``build(kind, out)`` from the command line's two arguments (or ``--each FOLDER KIND ...``: each
    kind into ``FOLDER/KIND/KIND.blend``, one Blender start-up for all); a failure is one line on stderr
    and status 1. The process ends by ``os._exit`` (bpy's teardown is not waited for)."""
    try:
        if sys.argv[1] == "--each":
            for kind in sys.argv[3:]:
                os.makedirs(os.path.join(sys.argv[2], kind), exist_ok=True)
                build(kind, os.path.join(sys.argv[2], kind, f"{kind}.blend"))
        else:
            build(sys.argv[1], sys.argv[2])
        status = 0
    except Exception as exc:  # the build of a test scene: report it, exit non-zero
        print(f"{name}: {type(exc).__name__}: {exc}", file=sys.stderr)
        status = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
