"""The first code a spawned worker runs (:func:`rtcore.workers.spawned_map`), stdlib only.

multiprocessing runs this file by path (``runpy.run_path``), not as a module of
rtcore, because rtcore may live under its parent's name: inside Blender it is
a copy vendored inside an add-on package (``bl_ext.<repo>.<add-on>.rtcore``), and importing
that package the usual way would run the add-on (and import bpy, which a plain
Python has not). :func:`import_package` loads rtcore alone under that same
name, so that the scene pickled in the parent finds its classes; then
:func:`rtcore.workers.serve_shared` maps the scene and serves tiles.
"""

import importlib
import importlib.util
import os
import signal
import sys
import types


def import_package(name: str, directory: str):
    """Import the package ``name`` from ``directory``; its parent packages (the add-on)
    become empty stand-ins, so none of their code runs."""
    if "." not in name:
        return importlib.import_module(name)
    parts = name.split(".")
    for k in range(1, len(parts)):
        parent = ".".join(parts[:k])
        if parent not in sys.modules:
            stand_in = types.ModuleType(parent)
            stand_in.__path__ = []  # a package with nothing in it but what is set below
            sys.modules[parent] = stand_in
    spec = importlib.util.spec_from_file_location(name, os.path.join(directory, "__init__.py"),
                                                  submodule_search_locations=[directory])
    package = importlib.util.module_from_spec(spec)
    sys.modules[name] = package
    spec.loader.exec_module(package)
    return package


def main(package: str, directory: str, connection, parent: int | None = None) -> None:
    """Serve the parent's tiles; the process ends here (no interpreter teardown: the
    scene's arrays are views of the shared block until the end)."""
    # The parent stops its workers; a Ctrl-C to the process group is the parent's to handle
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import_package(package, directory)
    workers = importlib.import_module(f"{package}.workers")
    if parent is not None:
        workers.die_with_parent(parent)
    workers.serve_shared(connection)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__rtcore_worker__":  # run by rtcore.workers.spawned_map, never on import
    main(**WORKER)  # noqa: F821 (WORKER is given by runpy.run_path's init_globals)
