"""The quasi-steady choking boundary drawn on a phase diagram of (bubble.Rinit, injection.Q0).

It is the curve Q0 = Q_max(R) of :mod:`femcell.studies.quasisteady` (the largest flux the cell
sustains with the front held at R = Rinit, paper Fig. 8) for an incompressible gas without
surface tension, the case that study computes. Its flux maxima are solved on the diagram's pool
(the first jobs the workers take) and kept in ``quasisteady.csv``, so that a rerun of the
diagram computes none of them again.
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ...config.scene import Scene
from ...io.rundir import scene_hash
from .grid import Axis

__all__ = [
    "QS_KEYS",
    "QS_COLUMNS",
    "quasisteady_applies",
    "quasisteady_gaps",
    "max_flux_point",
    "read_quasisteady",
    "write_quasisteady",
    "submit_quasisteady",
    "quasisteady_points",
]

QS_KEYS = ("injection.Q0", "bubble.Rinit")
#: Columns of quasisteady.csv (one row per gap; ``error`` set when the solve failed).
QS_COLUMNS = ("gap", "R", "Q_max", "stop", "wall_s", "error", "scene_hash")


def quasisteady_applies(scene: Scene, x: Axis, y: Axis) -> str | None:
    """Why the quasi-steady choking boundary does not apply to this diagram (None: it does):
    the keys must be Q0 and Rinit, the gas incompressible, the bubble without surface tension.
    """
    if sorted((x.key, y.key)) != sorted(QS_KEYS):
        return f"the keys are not {QS_KEYS[0]} and {QS_KEYS[1]}"
    if scene.injection.law != "incompressible":
        return f"injection.law = {scene.injection.law!r}, not 'incompressible'"
    b = scene.bubble
    if b.Gamma != 0 or b.H != 0 or b.C != 0:
        return "the bubble has surface tension (bubble.Gamma, H or C not 0)"
    return None


def quasisteady_gaps(scene: Scene, axis: Axis, n: int = 8) -> list[float]:
    """Gaps Rout - R for the front positions R across the Rinit axis (inside the cell)."""
    Rout = scene.cell.Rout
    R = np.linspace(axis.lo, axis.hi, n)
    return [float(Rout - r) for r in R if 0.02 * Rout < Rout - r < Rout]


def max_flux_point(scene_dict: dict, gap: float) -> dict:
    """On a pool worker: Q_max at the gap (:func:`femcell.studies.quasisteady.max_flux`, as
    ``femcell quasisteady --gap`` computes it), or the error that stopped it."""
    import petsc4py
    from mpi4py import MPI

    if "petsc4py.PETSc" not in sys.modules:  # as in sweep.run_variant: PETSc on this worker
        petsc4py.init(comm=MPI.COMM_SELF)
    from ...io.progress import quiet_compilers
    from ..quasisteady import max_flux

    quiet_compilers()
    scene = Scene.from_dict(scene_dict)
    try:
        res = max_flux(scene, gap, comm=MPI.COMM_SELF)
    except Exception as exc:  # the diagram is drawn without this point
        return dict(gap=gap, R=scene.cell.Rout - gap, error=f"{type(exc).__name__}: {exc}")
    return dict(gap=gap, R=res.R, Q_max=res.Q_max, stop=res.stop, wall_s=res.wall_s)


def read_quasisteady(path: Path, scene: Scene) -> dict[float, dict]:
    """The flux maxima of an earlier call for this scene (gap -> row; failed ones left out, so
    that they are tried again): a rerun of the diagram computes none of them again."""
    if not Path(path).is_file():
        return {}
    want, rows = scene_hash(scene), {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            if row.get("scene_hash") == want and not row.get("error"):
                rows[float(row["gap"])] = dict(
                    gap=float(row["gap"]),
                    R=float(row["R"]),
                    Q_max=float(row["Q_max"]),
                    stop=row["stop"],
                    wall_s=float(row["wall_s"]),
                )
    return rows


def write_quasisteady(path: Path, scene: Scene, rows: Sequence[dict]) -> None:
    """``quasisteady.csv``: one row per gap (:data:`QS_COLUMNS`), with the scene's hash."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=QS_COLUMNS, restval="")
        w.writeheader()
        w.writerows(dict(r, scene_hash=scene_hash(scene)) for r in rows)


def submit_quasisteady(pool, scene: Scene, x: Axis, y: Axis, out: Path, why: str | None, log):
    """The quasi-steady flux maxima (``why``: the reason not to compute them, or None): rows
    of an earlier call for the same scene (``out/quasisteady.csv``), futures on the pool for
    the rest (submitted first, so the first jobs the workers take)."""
    if why is not None:
        print(f"quasi-steady boundary not drawn: {why}", file=log, flush=True)
        return []
    gaps = quasisteady_gaps(scene, x if x.key == "bubble.Rinit" else y)
    done = read_quasisteady(Path(out) / "quasisteady.csv", scene)
    todo = [g for g in gaps if g not in done]
    print(
        f"quasi-steady boundary: Q_max at {len(gaps)} gaps, {len(todo)} on the pool",
        file=log,
        flush=True,
    )
    return [done[g] if g in done else pool.submit(max_flux_point, scene.to_dict(), g) for g in gaps]


def quasisteady_points(items, x: Axis, log) -> tuple[list | None, list]:
    """(x, y) of the quasi-steady boundary (Rinit = R, Q0 = Q_max(R); None if none) and the
    rows of quasisteady.csv, from :func:`submit_quasisteady`'s rows and futures."""
    points, rows = [], []
    for item in items:
        res = item if isinstance(item, dict) else item.result()
        rows.append(res)
        if "error" in res:
            print(f"  quasi-steady at gap {res['gap']:.4g}: {res['error']}", file=log)
            continue
        xy = (res["R"], res["Q_max"])
        points.append(xy if x.key == "bubble.Rinit" else xy[::-1])
    return points or None, rows
