"""Code structure of the package, checked on its syntax tree (no import, no timing).

* no function or method in ``femcell/`` is longer than :data:`MAX_FUNCTION_LINES` lines;
* no module uses another module's leading-underscore names: neither ``from m import _name``
  nor ``m._name`` on an imported femcell module (what two modules share is public);
* no module is longer than :data:`MAX_MODULE_LINES` lines;
* no two modules import each other, directly or around a longer loop: the graph of every import
  statement (at module level, inside functions and under ``if TYPE_CHECKING``, absolute or
  relative, and ``importlib.import_module`` of a literal name) has no cycle. Data flow one way;
  an import deferred into a function hides a cycle from Python, not from the design.

Each test lists every offender in one message, so one run shows all that is left to do.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "femcell"
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 500


def modules() -> list[tuple[Path, ast.Module]]:
    """Every module of the package with its syntax tree."""
    return [(p, ast.parse(p.read_text(), filename=str(p))) for p in sorted(PACKAGE.rglob("*.py"))]


def is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def function_length(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines from the first decorator (or the ``def``) to the last line of the body."""
    first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
    return node.end_lineno - first + 1


def long_functions() -> list[str]:
    found = []
    for path, tree in modules():
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = function_length(node)
                if n > MAX_FUNCTION_LINES:
                    found.append(
                        f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name} ({n})"
                    )
    return found


def resolve(path: Path, module: str | None, level: int) -> str:
    """The absolute dotted name of ``from <level dots><module> import ...`` in ``path``."""
    if level == 0:
        return module or ""
    package = path.relative_to(PACKAGE.parent).parent.parts  # __init__.py: its own package
    base = list(package[: len(package) - (level - 1)])
    return ".".join([*base, module] if module else base)


def is_femcell_module(dotted: str) -> bool:
    """Whether ``dotted`` names a module (not a function or class) of the package."""
    if dotted != "femcell" and not dotted.startswith("femcell."):
        return False
    rel = Path(*dotted.split(".")[1:])
    return (PACKAGE / rel).with_suffix(".py").is_file() or (PACKAGE / rel / "__init__.py").is_file()


def module_aliases(path: Path, tree: ast.Module) -> dict[str, str]:
    """Local names bound to femcell modules by this module's imports."""
    aliases = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.asname and is_femcell_module(a.name):
                    aliases[a.asname] = a.name
        elif isinstance(node, ast.ImportFrom):
            source = resolve(path, node.module, node.level)
            for a in node.names:
                if is_femcell_module(f"{source}.{a.name}"):
                    aliases[a.asname or a.name] = f"{source}.{a.name}"
    return aliases


def private_uses() -> list[str]:
    found = []
    for path, tree in modules():
        where = path.relative_to(PACKAGE.parent)
        aliases = module_aliases(path, tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                source = resolve(path, node.module, node.level)
                found += [
                    f"{where}:{node.lineno} imports {a.name} from {source}"
                    for a in node.names
                    if is_private(a.name)
                ]
            elif isinstance(node, ast.Import):
                found += [
                    f"{where}:{node.lineno} imports {a.name}"
                    for a in node.names
                    if any(is_private(part) for part in a.name.split("."))
                ]
            elif (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and is_private(node.attr)
            ):
                found.append(f"{where}:{node.lineno} uses {aliases[node.value.id]}.{node.attr}")
    return found


def module_name(path: Path) -> str:
    """The dotted name of the module in ``path`` (a package's ``__init__``: the package)."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def nearest_module(dotted: str) -> str | None:
    """The femcell module that importing ``dotted`` names: itself, or the module ``dotted`` is
    an attribute of (``femcell.fem.mesh.MeshParams`` -> ``femcell.fem.mesh``); None outside."""
    while dotted:
        if is_femcell_module(dotted):
            return dotted
        dotted = dotted.rpartition(".")[0]
    return None


def imported_names(path: Path, node: ast.AST) -> list[str]:
    """The dotted names one syntax node imports (empty when it is not an import)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom):
        source = resolve(path, node.module, node.level)
        # ``from pkg import sub`` imports the submodule; ``from mod import name``, the module
        return [
            f"{source}.{a.name}" if is_femcell_module(f"{source}.{a.name}") else source
            for a in node.names
        ]
    if (  # importlib.import_module("femcell.x") or ("..x", package) with a literal name
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr == "import_module"
        and node.args
        and isinstance(node.args[0], ast.Constant)
        and isinstance(node.args[0].value, str)
    ):
        name = node.args[0].value
        level = len(name) - len(name.lstrip("."))
        return [resolve(path, name[level:] or None, level)] if level else [name]
    return []


def import_graph() -> dict[str, dict[str, int]]:
    """Module -> {imported femcell module: line of the first import of it}, for every module."""
    graph = {}
    for path, tree in modules():
        here = module_name(path)
        edges = graph.setdefault(here, {})
        for node in ast.walk(tree):
            for name in imported_names(path, node):
                target = nearest_module(name)
                if target is not None and target != here:
                    edges[target] = min(edges.get(target, node.lineno), node.lineno)
    return graph


def strongly_connected(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The groups of two or more modules that all reach each other (Tarjan, without recursion)."""
    index, low, on_stack, stack, groups = {}, {}, set(), [], []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            for nxt in successors:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph.get(nxt, ())))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    group = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        group.append(member)
                        if member == node:
                            break
                    if len(group) > 1:
                        groups.append(sorted(group))
    return sorted(groups)


def shortest_loop(graph: dict[str, dict[str, int]], group: list[str]) -> list[str]:
    """A shortest import loop from the group's first module back to itself, inside the group."""
    start, members = group[0], set(group)
    came_from, frontier = {start: None}, [start]
    while frontier:
        following = []
        for node in frontier:
            for nxt in sorted(graph[node]):
                if nxt == start:
                    path = [node]
                    while came_from[path[-1]] is not None:
                        path.append(came_from[path[-1]])
                    return [*reversed(path), start]
                if nxt in members and nxt not in came_from:
                    came_from[nxt] = node
                    following.append(nxt)
        frontier = following
    raise AssertionError(f"{group} is not strongly connected")


def import_cycles() -> list[str]:
    """Each cycle of the import graph: its modules, then one loop through them, each step as
    ``module:line`` (the line of that module that imports the next one)."""
    graph = import_graph()
    found = []
    for group in strongly_connected(graph):
        loop = shortest_loop(graph, group)
        steps = [f"{a}:{graph[a][b]}" for a, b in zip(loop, loop[1:])]
        found.append(f"{' <-> '.join(group)}: {' -> '.join([*steps, loop[-1]])}")
    return found


def long_modules() -> list[str]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        n = len(path.read_text().splitlines())
        if n > MAX_MODULE_LINES:
            found.append(f"{path.relative_to(PACKAGE.parent)} ({n})")
    return found


def test_no_function_longer_than_80_lines():
    offenders = long_functions()
    assert not offenders, (
        f"{len(offenders)} function(s) longer than {MAX_FUNCTION_LINES} lines:\n  "
        + "\n  ".join(offenders)
    )


def test_no_module_uses_another_modules_private_names():
    offenders = private_uses()
    assert not offenders, (
        f"{len(offenders)} use(s) of another module's underscore names:\n  "
        + "\n  ".join(offenders)
    )


def test_no_module_longer_than_500_lines():
    offenders = long_modules()
    assert not offenders, (
        f"{len(offenders)} module(s) longer than {MAX_MODULE_LINES} lines:\n  "
        + "\n  ".join(offenders)
    )


def test_no_import_cycle():
    cycles = import_cycles()
    assert not cycles, (
        f"{len(cycles)} import cycle(s) (modules that reach each other, then one loop):\n  "
        + "\n  ".join(cycles)
    )


def test_the_checks_find_what_they_look_for(tmp_path, monkeypatch):
    """The walkers see a long function, a private import and a private module attribute."""
    pkg = tmp_path / "femcell"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "a.py").write_text("_x = 1\n\ndef f():\n" + "    y = 1\n" * 80)
    (pkg / "sub" / "b.py").write_text(
        "from .a import _x\nfrom . import a\nfrom femcell.sub import a as m\n"
        "print(a._x, m._x, a.__name__)\n"
    )
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", pkg)
    assert long_functions() == ["femcell/sub/a.py:3 f (81)"]
    assert sorted(private_uses()) == [
        "femcell/sub/b.py:1 imports _x from femcell.sub.a",
        "femcell/sub/b.py:4 uses femcell.sub.a._x",
        "femcell/sub/b.py:4 uses femcell.sub.a._x",
    ]


def test_the_cycle_and_length_checks_find_what_they_look_for(tmp_path, monkeypatch):
    """A loop of four modules (through a function-level import, a relative import of a name, an
    absolute module import and a two-dot import under TYPE_CHECKING), a pair tied through
    ``importlib.import_module`` and ``from . import``, a one-way import that is no cycle, and a
    501-line module next to a 500-line one."""
    assert "femcell.fem.mesh" in import_graph()["femcell.fem.slab"]  # the real package is read
    pkg = tmp_path / "femcell"
    files = {
        "__init__.py": "",
        "sub/__init__.py": "",
        "sub/a.py": "def f():\n    from femcell.sub import b\n",
        "sub/b.py": "import numpy\nfrom .c import thing\n",
        "sub/c.py": "import femcell.other.d\nthing = 1\n",
        "other/__init__.py": "",
        "other/d.py": (
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..sub.a import f\n"
        ),
        "e.py": "import importlib\n\nimportlib.import_module('femcell.f')\n",
        "f.py": "from . import e\n",
        "g.py": "from femcell.sub.a import f\nfrom femcell import sub\n",
        "long.py": "x = 1\n" * 501,
        "fits.py": "x = 1\n" * 500,
    }
    for name, text in files.items():
        (pkg / name).parent.mkdir(parents=True, exist_ok=True)
        (pkg / name).write_text(text)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", pkg)
    assert import_graph()["femcell.g"] == {"femcell.sub.a": 1, "femcell.sub": 2}
    assert import_cycles() == [
        "femcell.e <-> femcell.f: femcell.e:3 -> femcell.f:1 -> femcell.e",
        "femcell.other.d <-> femcell.sub.a <-> femcell.sub.b <-> femcell.sub.c: "
        "femcell.other.d:3 -> femcell.sub.a:2 -> femcell.sub.b:2 -> femcell.sub.c:1 "
        "-> femcell.other.d",
    ]
    assert long_modules() == ["femcell/long.py (501)"]
