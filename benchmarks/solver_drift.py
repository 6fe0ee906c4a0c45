"""How far a linear solver moves the golden series (tests/golden/), column by column.

The golden series were made with ``numerics.solver = "schur"`` at h_surface 0.2
(``tests/golden/make_golden.py``); ``tests/test_golden.py`` compares them at 1e-8 relative
(dt 1e-7, the near-choke pair ten times both) with the step count and outcome exact. This
reruns every golden scene and integrator with each ``--solver`` and records, per column, the
largest difference relative to the stored column's largest magnitude (the test's measure), the
step counts and outcomes, and whether the test's tolerances would hold. Each run is one
in-memory ``femcell.run``; CPU seconds are the process's (``time.process_time``).

    python benchmarks/solver_drift.py --solver condensed --solver schur-kept [--scene choke]
        [--set numerics.snes_rtol=1e-13]

(``--set`` applies to every run: with a tight Newton tolerance the difference is what the
golden series' own Newton tolerance leaves, not the solver's.)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests" / "golden"))

from meta import ROOT, Result  # noqa: E402

import femcell  # noqa: E402

RTOL, DT_RTOL, NEAR_CHOKE_SCALE = 1e-8, 1e-7, 10  # as tests/test_golden.py
COLUMNS = ("t", "R", "Rdot", "p_b", "Q", "b_min", "r_bmin", "dt", "its")
FOLDERS = {"be": ROOT / "tests" / "golden", "bdf2": ROOT / "tests" / "golden" / "bdf2"}


def series_of(result) -> dict:
    """The series of a run's result (the summary dict, or a RunResult)."""
    series = result["series"] if isinstance(result, dict) else result.series
    return {k: np.asarray(series[k], dtype=float) for k in COLUMNS}


def drift(name: str, integrator: str, solver: str, sets: tuple[str, ...] = ()) -> dict:
    path = FOLDERS[integrator] / f"{name}.csv"
    stored = np.loadtxt(path, delimiter=",", ndmin=2)
    overrides = ("numerics.h_surface=0.2", f"numerics.solver='{solver}'", *sets)
    scene = femcell.load_scene(name, (*overrides, f"numerics.integrator='{integrator}'"))
    c0 = time.process_time()
    result = femcell.run(scene, None, progress=False)
    cpu = time.process_time() - c0
    new = series_of(result)
    outcome = path.read_text().splitlines()[0].rsplit("outcome=", 1)[1]
    row = dict(scene=name, integrator=integrator, solver=solver, sets=list(sets))
    row.update(cpu_s=round(cpu, 3))
    row.update(steps=int(new["t"].size), golden_steps=int(stored.shape[0]))
    got = result["outcome"] if isinstance(result, dict) else result.outcome
    row.update(outcome=got, golden_outcome=outcome)
    scale = NEAR_CHOKE_SCALE if name.startswith("near-choke") else 1
    holds = row["steps"] == row["golden_steps"] and got == outcome
    columns = {}
    for j, key in enumerate(COLUMNS):
        if new[key].size != stored.shape[0]:
            columns[key] = None
            continue
        if key == "its":
            diff = np.abs(new[key] - stored[:, j])
            columns[key] = int(np.sum(diff > 0))
            holds &= diff.max() <= 1 and np.mean(diff > 0) <= 0.05
            continue
        err = float(np.abs(new[key] - stored[:, j]).max() / max(np.abs(stored[:, j]).max(), 1e-300))
        columns[key] = err
        holds &= err <= (DT_RTOL if key == "dt" else RTOL) * scale
    row.update({f"{k} diff" if k != "its" else "its differ": v for k, v in columns.items()})
    row["within golden tolerance"] = bool(holds)
    return row


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solver", action="append", default=[])
    ap.add_argument("--scene", action="append", default=[])
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--out", type=Path, default=None, help="result file (default: results/)")
    args = ap.parse_args(argv)
    result = Result("solver_drift", {"tree": ROOT}, argv)
    cases = [
        (path.stem, integrator)
        for integrator, folder in FOLDERS.items()
        for path in sorted(folder.glob("*.csv"))
        if not args.scene or path.stem in args.scene
    ]
    rows = []
    for solver in args.solver or ["condensed"]:
        for name, integrator in cases:
            row = drift(name, integrator, solver, tuple(args.set))
            rows.append(row)
            diffs = [row[f"{k} diff"] for k in COLUMNS if k != "its"]
            worst = max((v for v in diffs if v), default=0)
            print(
                f"{solver:10s} {name:18s} {integrator:4s} steps {row['steps']:4d}/"
                f"{row['golden_steps']:<4d} worst {worst:.1e} its differ {row['its differ']}"
                f" {'ok' if row['within golden tolerance'] else 'OUTSIDE'}",
                flush=True,
            )
    title = "How far each solver moves the golden series (largest difference / column scale)"
    notes = (
        "The golden series (tests/golden, solver 'schur', h_surface 0.2) rerun with each"
        " solver; 'its differ': steps whose Newton count differs. tests/test_golden.py allows"
        " 1e-8 (dt 1e-7; near-choke scenes ten times both), the step count and outcome exact"
        " and Newton counts differing by one on 5 % of the steps."
    )
    print(result.write(args.out, title, rows, notes=notes))
    return rows


if __name__ == "__main__":
    main()
