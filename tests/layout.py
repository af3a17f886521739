"""Static checks of the code's layout, read with :mod:`ast` (nothing is imported or run).

The rules of docs/architecture.md that a machine can check:

- no import cycle between the modules of ``rtcore`` and of the add-on
  (``rtcore_blender``), lazy imports inside functions included: a cycle that is
  only broken by importing late is still a cycle for a reader;
- ``rtcore/`` holds no reference to the add-on (no import, no module name in a
  string, no ``sys.path`` edit);
- no private name (``_x``, module or attribute) is imported or read across
  packages: ``rtcore.render`` may not use ``rtcore.accel._tree``;
- no function is longer than :data:`MAX_FUNCTION_LINES`, no class longer than
  :data:`MAX_CLASS_LINES`;
- no command-line option is declared twice: each flag appears in one
  ``add_argument`` call (or one ``Option`` of :mod:`rtcore.options`) in the
  whole tree, so that every command takes it through the same door;
- every module is in the architecture map (docs/architecture.md, see
  :func:`unmapped_modules`);
- no add-on module reads a Blender node tree (:data:`NODE_TREE_WORDS`) but those of
  its material package (``rtcore_blender.material``: one reader of materials).

:func:`check_tree` returns every violation as a one-line string, so that a test
prints them all at once.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

#: A function longer than this (``def`` to its last line, docstring included) is split into named steps.
MAX_FUNCTION_LINES = 100
#: A class longer than this (``class`` to its last line) holds more than one concern: give them modules.
MAX_CLASS_LINES = 250
#: The classes over :data:`MAX_CLASS_LINES` when the rule came (issue 19), with their lengths then: each
#: may shrink, never grow; take it off the list once split. (Mesh and Quadric left it: their constructors,
#: surface data and explanations have modules of their own; _Stream: the K-wide push and pop are
#: functions of their own.)
CLASS_DEBT: dict[str, int] = {}

#: Besides the other roots' names, words that name the add-on or Blender; none may appear in the core
#: outside prose.
ADDON_WORDS = ("addon.", "bpy")


@dataclass
class Module:
    """One source file: its dotted name, package, path and syntax tree."""

    name: str
    path: Path
    tree: ast.Module
    is_package: bool

    @property
    def package(self) -> str:
        return self.name if self.is_package else self.name.rpartition(".")[0]


@dataclass
class Layout:
    """Every module under the given roots, by dotted name."""

    modules: dict[str, Module] = field(default_factory=dict)

    @classmethod
    def read(cls, roots: dict[str, Path]) -> "Layout":
        """``roots`` maps a top-level package name to its folder."""
        layout = cls()
        for top, folder in roots.items():
            for path in sorted(folder.rglob("*.py")):
                parts = path.relative_to(folder).with_suffix("").parts
                is_package = parts[-1] == "__init__"
                if is_package:
                    parts = parts[:-1]
                name = ".".join((top, *parts))
                tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
                layout.modules[name] = Module(name, path, tree, is_package)
        return layout

    # -- imports ------------------------------------------------------------------------

    def absolute(self, module: Module, node: ast.ImportFrom) -> str:
        if not node.level:
            return node.module or ""
        base = module.package.split(".")
        base = base[: len(base) - (node.level - 1)]
        return ".".join(base + ([node.module] if node.module else []))

    def imports(self, module: Module):
        """Yield ``(line, target module, imported name or None)`` for every import of
        an internal module in ``module``, function-level imports included."""
        for node in ast.walk(module.tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in self.modules:
                        yield node.lineno, alias.name, None
            elif isinstance(node, ast.ImportFrom):
                source = self.absolute(module, node)
                for alias in node.names:
                    submodule = f"{source}.{alias.name}"
                    if submodule in self.modules:
                        yield node.lineno, submodule, None
                    elif source in self.modules and (not self.modules[source].is_package
                                                     or alias.name in self.defined(source)):
                        yield node.lineno, source, alias.name

    def defined(self, name: str) -> set[str]:
        """Names a module binds (a name a package lacks is a submodule absent from the
        tree, such as the rtcore the add-on's build vendors)."""
        names = {"*"}
        for node in ast.walk(self.modules[name].tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                names.update((a.asname or a.name).split(".")[0] for a in node.names)
        return names

    def graph(self) -> dict[str, set[str]]:
        """Module -> the internal modules it imports (explicit targets only, not their parents)."""
        return {name: {target for _, target, _ in self.imports(m) if target != name}
                for name, m in self.modules.items()}


# -- the checks -----------------------------------------------------------------------------


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _private_module(name: str) -> bool:
    return any(_is_private(part) for part in name.split("."))


def _beyond(name: str, package: str) -> str:
    """The part of the dotted ``name`` below its common prefix with ``package``."""
    a, b = name.split("."), package.split(".")
    common = 0
    while common < min(len(a), len(b)) and a[common] == b[common]:
        common += 1
    return ".".join(a[common:])


def private_uses(layout: Layout) -> list[str]:
    """Private names imported, or read as attributes of an imported module, across packages."""
    found = []
    for module in layout.modules.values():
        bound = {}  # local name -> internal module it is bound to
        for line, target, name in layout.imports(module):
            if layout.modules[target].package == module.package:
                continue
            where = f"{module.path}:{line}"
            if _private_module(_beyond(target, module.package)):
                found.append(f"{where}: {module.name} imports the private module {target}")
            elif name is not None and _is_private(name):
                found.append(f"{where}: {module.name} imports the private name {target}.{name}")
        for node in ast.walk(module.tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in layout.modules and alias.asname:
                        bound[alias.asname] = alias.name
            elif isinstance(node, ast.ImportFrom):
                for alias in node.names:
                    full = f"{layout.absolute(module, node)}.{alias.name}"
                    if full in layout.modules:
                        bound[alias.asname or alias.name] = full
        for node in ast.walk(module.tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in bound and _is_private(node.attr)):
                target = layout.modules[bound[node.value.id]]
                if target.package != module.package and target.name != module.package:
                    found.append(f"{module.path}:{node.lineno}: {module.name} reads the private "
                                 f"{target.name}.{node.attr}")
    return sorted(set(found))


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the string constants that are docstrings."""
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = getattr(node, "body", [])
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                ids.add(id(body[0].value))
    return ids


def core_reaches_up(layout: Layout, core: str = "rtcore") -> list[str]:
    """References from the core package to the add-on: imports, module names in strings, ``sys.path``."""
    above = {name.split(".")[0] for name in layout.modules} - {core}
    words = (*sorted(above), *ADDON_WORDS)
    found = []
    for module in layout.modules.values():
        if module.name.split(".")[0] != core:
            continue
        prose = _docstrings(module.tree)
        for node in ast.walk(module.tree):
            where = f"{module.path}:{getattr(node, 'lineno', 0)}"
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""] if not node.level else []
            else:
                names = []
            for name in names:
                if name.split(".")[0] in (*above, "addon", "bpy"):
                    found.append(f"{where}: {module.name} imports {name}")
            if (isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in prose
                    and any(word in node.value for word in words)):
                found.append(f"{where}: {module.name} names the add-on in the string {node.value!r}")
            if (isinstance(node, ast.Attribute) and node.attr == "path"
                    and isinstance(node.value, ast.Name) and node.value.id == "sys"):
                found.append(f"{where}: {module.name} touches sys.path")
    return found


def long_functions(layout: Layout, limit: int = MAX_FUNCTION_LINES) -> list[str]:
    """Functions (methods and nested ones included) longer than ``limit`` lines."""
    found = []
    for module in layout.modules.values():
        for node in ast.walk(module.tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > limit:
                    found.append(f"{module.path}:{node.lineno}: {module.name}.{node.name} has {length} lines")
    return found


def long_classes(layout: Layout, limit: int = MAX_CLASS_LINES, debt: dict | None = None) -> list[str]:
    """Classes longer than ``limit`` lines (one of :data:`CLASS_DEBT`: longer than it was)."""
    debt = CLASS_DEBT if debt is None else debt
    found = []
    for module in layout.modules.values():
        for node in ast.walk(module.tree):
            if isinstance(node, ast.ClassDef):
                length = node.end_lineno - node.lineno + 1
                if length > debt.get(f"{module.name}.{node.name}", limit):
                    found.append(f"{module.path}:{node.lineno}: class {module.name}.{node.name} has {length} lines")
    return found


def _declared_flags(node: ast.AST) -> list[str]:
    """The option flags (``"--accel"``, ``"-o"``) a call declares: ``add_argument("-o", "--output", ...)``,
    or ``Option("--accel", ...)`` (the table of :mod:`rtcore.options`)."""
    if not isinstance(node, ast.Call):
        return []
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
    if name not in ("add_argument", "Option"):
        return []
    return [a.value for a in node.args
            if isinstance(a, ast.Constant) and isinstance(a.value, str) and a.value.startswith("-")]


def options_declared_twice(layout: Layout) -> list[str]:
    """Command-line flags declared in more than one place (every parser of every root counts)."""
    places: dict[str, list[str]] = {}
    for module in layout.modules.values():
        for node in ast.walk(module.tree):
            for flag in _declared_flags(node):
                places.setdefault(flag, []).append(f"{module.path}:{node.lineno}")
    return [f"option {flag} is declared {len(where)} times: {', '.join(where)}"
            for flag, where in sorted(places.items()) if len(where) > 1]


def module_doc_line(module: Module) -> str:
    """The first line of a module's docstring ("" for none)."""
    doc = ast.get_docstring(module.tree) or ""
    return doc.strip().splitlines()[0].strip() if doc.strip() else ""


#: The markers around the generated module table in docs/architecture.md.
MAP_BEGIN = "<!-- modules: generated by docs/make_map.py from each module's first docstring line -->"
MAP_END = "<!-- /modules -->"


def module_map(layout: Layout) -> str:
    """The map's module table: one row per module, ``| `name` | first docstring line |``,
    a table per top-level package, in name order."""
    lines = []
    for top in sorted({name.split(".")[0] for name in layout.modules}):
        lines += ["", f"#### `{top}`", "", "| module | job |", "|---|---|"]
        for name in sorted(n for n in layout.modules if n.split(".")[0] == top):
            job = module_doc_line(layout.modules[name]).replace("|", "\\|")
            lines.append(f"| `{name}` | {job} |")
    return "\n".join(lines[1:]) + "\n"


def map_section(text: str) -> str | None:
    """The generated part of docs/architecture.md (between :data:`MAP_BEGIN` and :data:`MAP_END`)."""
    if MAP_BEGIN not in text or MAP_END not in text:
        return None
    return text.split(MAP_BEGIN, 1)[1].split(MAP_END, 1)[0].strip("\n") + "\n"


def unmapped_modules(layout: Layout, map_text: str) -> list[str]:
    """Modules without a docstring, or whose name is not in the map (``map_text``,
    docs/architecture.md: each module named as ``rtcore.render`` in backquotes)."""
    found = []
    for module in layout.modules.values():
        if not module_doc_line(module):
            found.append(f"{module.path}: {module.name} has no docstring (its first line is its job in the map)")
        elif f"`{module.name}`" not in map_text:
            found.append(f"{module.path}: {module.name} is not in the architecture map (run docs/make_map.py)")
    return found


#: Attributes that read a Blender node tree (its nodes' links and outputs).
NODE_TREE_WORDS = ("node_tree", "from_node", "from_socket", "is_linked", "links", "internal_links", "use_nodes",
                   "is_active_output")


def node_tree_readers(layout: Layout, core: str = "rtcore") -> list[str]:
    """Modules outside the core that read a node tree, but those of their root's ``material`` package."""
    found = []
    for module in layout.modules.values():
        root = module.name.split(".")[0]
        allowed = f"{root}.material"
        if root == core or module.name == allowed or module.name.startswith(allowed + "."):
            continue
        for node in ast.walk(module.tree):
            if isinstance(node, ast.Attribute) and node.attr in NODE_TREE_WORDS:
                found.append(f"{module.path}:{node.lineno}: {module.name} reads a node tree (.{node.attr}): "
                             f"only {allowed} does")
                break
    return found


def check_tree(roots: dict[str, Path], core: str = "rtcore") -> list[str]:
    """Every layout violation under ``roots``, one line each."""
    layout = Layout.read(roots)
    problems = [f"import cycle: {' <-> '.join(c)}" for c in import_cycles(layout.graph())]
    problems += core_reaches_up(layout, core)
    problems += private_uses(layout)
    problems += long_functions(layout)
    problems += long_classes(layout)
    problems += options_declared_twice(layout)
    problems += node_tree_readers(layout, core)
    return problems
