"""Code structure of the package, checked on its syntax tree (no import, no timing).

* no function or method in ``femcell/`` is longer than :data:`MAX_FUNCTION_LINES` lines;
* no module uses another module's leading-underscore names: neither ``from m import _name``
  nor ``m._name`` on an imported femcell module (what two modules share is public).

Each test lists every offender in one message, so one run shows all that is left to do.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "femcell"
MAX_FUNCTION_LINES = 80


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
