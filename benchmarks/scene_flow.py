"""Where the scene goes during ``femcell run``: the femcell functions that receive it.

Runs ``femcell run two-phase --set stopping.t_end=0.05 --out DIR --quiet`` in-process under
``sys.setprofile`` and records every call of a femcell function that receives, as an argument,
the scene in any of its forms:

* a ``Scene`` object (``run``: an argument other than ``self``/``cls``; ``with_methods``: also
  the Scene's own methods and properties, whose ``self`` is the scene);
* a dict made from it (a mapping with the sections ``cell``, ``injection`` and ``numerics``);
* its TOML text (a string holding a ``[cell]`` table).

The flow is the list of the distinct functions ("places") in the order of their first call
(a function called every step counts once). Its modules, with consecutive repeats merged, are
the path of the scene through the code; a *climb back* is an entry of that path whose module
was already visited and left before. Besides, every call (not only the first) of the
conversions is counted: dict -> Scene (``Scene.from_dict``), Scene -> dict (``Scene.to_dict``),
Scene -> TOML (``scene_to_toml``) and the resume check (``check_resume``, traced on a second
``--resume`` run that extends ``t_end``).

Measure a tree by putting it first on the path (the tracer itself imports no femcell code
before the run)::

    PYTHONPATH=/work/base .venv/bin/python benchmarks/scene_flow.py --json before.json
    PYTHONPATH=. .venv/bin/python benchmarks/scene_flow.py --json after.json

Only public tools: sys.setprofile, inspect.
"""

from __future__ import annotations

import argparse
import inspect
import json
import subprocess
import sys
import tempfile
from collections import Counter
from collections.abc import Mapping
from pathlib import Path

SECTIONS = {"cell", "injection", "numerics"}
CONVERSIONS = ("from_dict", "to_dict", "scene_to_toml", "check_resume")


def scene_form(value) -> str | None:
    """'Scene', 'dict' or 'toml' if ``value`` is the scene in that form, else None."""
    kind = type(value)
    if kind.__name__ == "Scene" and kind.__module__.startswith("femcell."):
        return "Scene"
    if isinstance(value, Mapping) and SECTIONS <= set(value):
        return "dict"
    if isinstance(value, str) and "\n[cell]\n" in value:
        return "toml"
    return None


class Tracer:
    """The sys.setprofile hook: the first call of each function receiving the scene."""

    def __init__(self, package: Path, methods: bool = False):
        self.prefix = str(package) + "/"
        self.package, self.methods = package, methods
        self.first: dict[tuple[str, str], str] = {}  # (module, function) -> forms, call order
        self.conversions: Counter = Counter()

    def module(self, filename: str) -> str:
        return str(Path(filename).relative_to(self.package.parent))

    def __call__(self, frame, event, arg):
        if event != "call" or not frame.f_code.co_filename.startswith(self.prefix):
            return
        name = frame.f_code.co_name
        if name in CONVERSIONS:
            self.conversions[name] += 1
        info = inspect.getargvalues(frame)
        skip = () if self.methods else ("self", "cls")
        values = [info.locals[a] for a in info.args if a not in skip]
        if info.varargs:
            values += list(info.locals[info.varargs])
        if info.keywords:
            values += list(info.locals[info.keywords].values())
        forms = sorted({f for f in map(scene_form, values) if f is not None})
        if not forms:
            return
        key = (self.module(frame.f_code.co_filename), frame.f_code.co_qualname)
        self.first.setdefault(key, "+".join(forms))

    def report(self) -> dict:
        path: list[str] = []
        for module, _ in self.first:
            if not path or path[-1] != module:
                path.append(module)
        climbs = sum(1 for i, m in enumerate(path) if m in path[:i])
        return dict(
            places=len(self.first),
            modules=len(set(path)),
            climbs_back=climbs,
            path=path,
            flow=[f"{m}:{f} ({forms})" for (m, f), forms in self.first.items()],
            conversions={name: self.conversions[name] for name in CONVERSIONS},
        )


def trace(argv: list[str], methods: bool = False) -> dict:
    import femcell
    from femcell.cli import main

    tracer = Tracer(Path(femcell.__file__).resolve().parent, methods)
    sys.setprofile(tracer)
    try:
        code = main(argv)
    finally:
        sys.setprofile(None)
    return dict(exit_status=code, **tracer.report())


def _git(*args: str) -> str:
    import femcell

    root = Path(femcell.__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True)
        return out.stdout.strip()
    except OSError:
        return ""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", type=Path, help="also write the report here")
    args = p.parse_args()
    import platform

    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "run")
        base = ["run", "two-phase", "--set", "stopping.t_end=0.05", "--out", out, "--quiet"]
        first = trace(base)
        resume = ["run", "--out", out, "--resume", "--set", "stopping.t_end=0.08", "--quiet"]
        resumed = trace(resume)
        base[5] = str(Path(tmp) / "again")
        methods = trace(base, methods=True)
    report = dict(
        command="femcell " + " ".join(base[:4]),
        commit=_git("rev-parse", "--short", "HEAD"),
        machine=platform.node(),
        run=first,
        with_methods={k: methods[k] for k in ("places", "modules", "climbs_back", "path")},
        resume=dict(
            exit_status=resumed["exit_status"],
            places=resumed["places"],
            modules=resumed["modules"],
            climbs_back=resumed["climbs_back"],
            conversions=resumed["conversions"],
        ),
    )
    text = json.dumps(report, indent=2)
    if args.json:
        args.json.write_text(text + "\n")
    r = first
    print(
        f"femcell run: {r['places']} places in {r['modules']} modules,"
        f" {r['climbs_back']} climbs back (with the Scene's own methods: {methods['places']},"
        f" {methods['modules']}, {methods['climbs_back']}); conversions {r['conversions']};"
        f" resume: check_resume x{resumed['conversions']['check_resume']}",
        file=sys.stderr,
    )
    print(text)


if __name__ == "__main__":
    main()
