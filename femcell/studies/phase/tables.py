"""The files of a phase diagram: phase.csv, boundary.csv and phase_summary.json.

``phase.csv`` has one row per run (grid, bisection, lines, confirmation), sorted by y then x;
``boundary.csv`` one row per boundary bracket; ``phase_summary.json`` is
:meth:`femcell.studies.phase.PhaseResult.to_json`. Written after every batch of runs, so the
tables of an interrupted diagram hold what had finished.
"""

from __future__ import annotations

import csv
from pathlib import Path

from .result import PhaseResult

__all__ = ["PHASE_COLUMNS", "BOUNDARY_COLUMNS", "boundary_rows", "write_tables", "write_summary"]

#: Columns of phase.csv after the two keys (one row per point, grid and refinement; ``reason``
#: says why an ``invalid`` point's scene failed validation, empty otherwise).
PHASE_COLUMNS = (
    "outcome", "t_final", "b_min_min", "kind", "level", "step_tol", "wall_s", "dir", "reason"
)  # fmt: skip
#: Columns of boundary.csv after the two keys.
BOUNDARY_COLUMNS = (
    "along", "lo", "hi", "outcome_lo", "outcome_hi", "runs", "source", "step_tol", "confirm"
)  # fmt: skip


def boundary_rows(result: PhaseResult) -> list[dict]:
    """One row per boundary point: (x, y) at the bracket's midpoint, the bracket, outcomes,
    its source (a grid edge, or a requested line run between grid lines), the step tolerance
    of its ends' runs and what the confirmation did to it."""
    rows = []
    sources = [(e, "grid") for e in result.boundaries]
    for e, source in [*sources, *((e, "line") for e in result.line_boundaries)]:
        xv, yv = e.point(e.mid)
        keys = ("along", "lo", "hi", "outcome_lo", "outcome_hi", "runs", "confirm")
        rows.append(
            {result.x.key: xv, result.y.key: yv, **{k: getattr(e, k) for k in keys}}
            | dict(source=source, step_tol="" if e.step_tol is None else e.step_tol)
        )
    return rows


def write_tables(result: PhaseResult, out: Path) -> tuple[Path, Path]:
    """``phase.csv`` (every run, sorted by y then x) and ``boundary.csv``; returns both."""
    keys = (result.x.key, result.y.key)
    phase, boundary = Path(out) / "phase.csv", Path(out) / "boundary.csv"
    with open(phase, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=(*keys, *PHASE_COLUMNS), extrasaction="ignore")
        w.writeheader()
        runs = [*result.rows.items(), *result.confirm_rows.items()]
        for (xv, yv), row in sorted(runs, key=lambda kv: (*kv[0][::-1], -kv[1]["step_tol"])):
            w.writerow({keys[0]: xv, keys[1]: yv, **row})
    with open(boundary, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=(*keys, *BOUNDARY_COLUMNS))
        w.writeheader()
        w.writerows(boundary_rows(result))
    return phase, boundary


def write_summary(
    result: PhaseResult, out: Path, requested: dict[str, list[float]] | None = None
) -> Path:
    """``phase_summary.json`` next to phase.csv: :meth:`PhaseResult.to_json` (``requested``:
    the lines to report, ``key: values``; default the lines the diagram was asked for)."""
    path = Path(out) / "phase_summary.json"
    path.write_text(result.to_json(requested) + "\n")
    return path
