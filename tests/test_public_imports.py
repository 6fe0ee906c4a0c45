"""The demos and benchmarks use only what ``femcell`` exports at the top level (issue 21).

Every import in demos/*.py and benchmarks/*.py is parsed (ast: imports inside functions too);
``import femcell`` and ``from femcell import ...`` (names in ``femcell.__all__``) pass, any
``femcell.<subpackage>`` import fails. The demos are checked strictly. A few benchmarks time an
internal piece on its own (the step engine without the run wiring, one threshold trial, the
reduced ODE without its I/O, the traced CLI path): they may import exactly the internal
modules listed for them in INTERNAL_MICRO_BENCHMARKS, each with the reason; anything else they
import from femcell must be public too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import femcell

ROOT = Path(__file__).resolve().parents[1]

#: benchmark file -> the internal modules it may import (and why it needs them).
INTERNAL_MICRO_BENCHMARKS = {
    # time the step engine itself (no writer, no observers): Stepper is not public
    "bench_newton.py": {"femcell.stepping.engine"},
    "bench_solvers.py": {"femcell.stepping.engine"},
    # (cost_scaling.py and speed_accuracy.py do too, in the driver script each runs in a child
    # interpreter: a string, which this parse does not see)
    # one single-phase trial at a time with the slab's factorisation reused across trials
    "nu_threshold.py": {"femcell.studies.threshold"},
    # the reduced model's ODE alone, without run_reduced's files
    "reduced_cost.py": {"femcell.physics.gas", "femcell.studies.reduced"},
    # traces the modules `femcell run` passes the scene through: the CLI entry itself
    "scene_flow.py": {"femcell.cli"},
    # the serial MPI start-up defaults it times mpi4py's initialisation with and without
    "startup.py": {"femcell.mpi_start"},
    # recomputes the stepper's own error estimate from a run's stored profiles
    "stability_matrix.py": {"femcell.coupling.predictor"},
    # one travelling-wave solver continued along a run's speeds (one factorisation)
    "tw_consistency.py": {"femcell.studies.travelling"},
}


def femcell_imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """(line, module, names) of every femcell import in the file, also inside functions."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "femcell":
                    found.append((node.lineno, alias.name, []))
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] == "femcell":
                found.append((node.lineno, node.module, [a.name for a in node.names]))
    return found


def violations(path: Path, allowed: set[str] = frozenset()) -> list[str]:
    bad = []
    for line, module, names in femcell_imports(path):
        if module == "femcell":
            bad += [
                f"{path.name}:{line}: femcell.{n} is not exported"
                for n in names
                if n not in femcell.__all__
            ]
        elif module not in allowed:
            bad.append(f"{path.name}:{line}: imports {module} (use the top-level femcell names)")
    return bad


DEMOS = sorted((ROOT / "demos").glob("*.py"))
BENCHMARKS = sorted((ROOT / "benchmarks").glob("*.py"))


@pytest.mark.parametrize("path", DEMOS, ids=lambda p: p.name)
def test_every_demo_imports_only_the_top_level(path):
    assert not violations(path)


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.name)
def test_every_benchmark_imports_only_the_top_level_or_its_listed_internals(path):
    assert not violations(path, INTERNAL_MICRO_BENCHMARKS.get(path.name, set()))


def test_the_internal_list_names_only_existing_files_that_still_need_it():
    for name, allowed in INTERNAL_MICRO_BENCHMARKS.items():
        path = ROOT / "benchmarks" / name
        assert path.is_file(), name
        used = {module for _, module, _ in femcell_imports(path)} - {"femcell"}
        assert allowed <= used, f"{name}: no longer imports {allowed - used}; drop it from the list"


def test_the_check_catches_a_deep_import(tmp_path):
    demo = tmp_path / "demo.py"
    demo.write_text("import femcell\n\ndef f():\n    from femcell.io.results import load_run\n")
    assert violations(demo) == [
        "demo.py:4: imports femcell.io.results (use the top-level femcell names)"
    ]
    demo.write_text("from femcell import load, not_a_name\n")
    assert violations(demo) == ["demo.py:1: femcell.not_a_name is not exported"]
