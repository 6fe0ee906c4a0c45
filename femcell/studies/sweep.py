"""Parameter sweeps: the variants of a scene run on an mpi4py.futures pool.

``femcell sweep SCENE --param section.key --values v1,v2,... --out DIR`` runs one variant per
value, each serially on its own worker (MPI.COMM_SELF), in ``DIR/<key>=<value>/``, and writes
``DIR/sweep.csv`` (one row per variant: outcome, final time, b_min at the end and its minimum
over the run, final R, steps, wall time) as the variants finish. The pool is mpi4py.futures,
which scales past one machine under ``mpirun``; started from a plain shell the command
relaunches itself as ``mpirun -n WORKERS+1 python -m mpi4py.futures femcell/__main__.py sweep``.
:func:`sweep` returns a :class:`SweepResult`: the rows of sweep.csv, in the order of the values.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "SweepResult",
    "run_variant",
    "run_on_pool",
    "sweep",
    "in_pool",
    "relaunch_under_mpirun",
    "SWEEP_COLUMNS",
]

SWEEP_COLUMNS = (
    "value",
    "outcome",
    "t_final",
    "b_min_final",
    "b_min_min",
    "R_final",
    "steps",
    "wall_s",
    "dir",
)
_POOL_ENV = "FEMCELL_IN_MPI_POOL"


@dataclass(frozen=True)
class SweepResult:
    """The variants of one sweep: the swept key, its values, one row per variant.

    Attributes:
        param: the swept ``section.key``.
        values: its values, in the order given.
        rows: one dict per value (in that order): :data:`SWEEP_COLUMNS`, ``param`` and the
            run's ``message`` (empty unless it failed).
        table: sweep.csv.
    """

    param: str
    values: tuple
    rows: tuple[dict, ...]
    table: Path

    def column(self, name: str) -> list:
        """One column of the rows (``outcome``, ``t_final``, ``b_min_min``, ...)."""
        return [row[name] for row in self.rows]

    def to_dict(self) -> dict:
        """``param``, ``table`` and ``rows``, JSON-ready."""
        return dict(param=self.param, table=str(self.table), rows=[dict(r) for r in self.rows])

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)


def run_variant(scene_dict: dict, out_dir: str, resume: bool = False) -> dict:
    """Run one variant serially (on a pool worker); returns its sweep row.

    ``resume``: continue the run in ``out_dir`` from its checkpoint (see
    :func:`femcell.simulation.run`).
    """
    import petsc4py
    from mpi4py import MPI

    # PETSc's initialisation is collective over its world: a pool worker must not wait for the
    # master and the other workers, so each initialises PETSc on itself.
    if "petsc4py.PETSc" not in sys.modules:
        petsc4py.init(comm=MPI.COMM_SELF)

    from ..config.scene import Scene
    from ..io.progress import quiet_compilers
    from ..simulation import run

    quiet_compilers()  # a worker never runs the command line's main(): keep its JIT log quiet
    t0 = time.perf_counter()
    scene = Scene.from_dict(scene_dict)
    result = run(scene, out_dir, comm=MPI.COMM_SELF, progress=False, resume=resume)
    summary, s = result.summary, result.series
    return dict(
        outcome=summary["outcome"],
        t_final=summary["t_final"],
        b_min_final=float(s["b_min"][-1]) if s["b_min"].size else float("nan"),
        b_min_min=float(s["b_min"].min()) if s["b_min"].size else float("nan"),
        R_final=float(s["R"][-1]) if s["R"].size else float("nan"),
        steps=summary["steps"],
        wall_s=time.perf_counter() - t0,
        message=summary.get("message", ""),
    )


def run_on_pool(pool, jobs, worker=run_variant):
    """Submit ``worker(*job)`` for each job to an open MPIPoolExecutor; yields (job index,
    result) as the jobs finish (the order in which they finish)."""
    from concurrent.futures import as_completed

    futures = {pool.submit(worker, *job): i for i, job in enumerate(jobs)}
    for fut in as_completed(futures):
        yield futures[fut], fut.result()


def _label(key: str, value) -> str:
    return f"{key.split('.')[-1]}={value}"


def sweep(
    scene, key: str, values, out_dir, workers: int | None = None, log=sys.stderr
) -> SweepResult:
    """Run ``scene`` with ``key`` set to each of ``values``, each variant in
    ``out_dir/<key>=<value>/``, the rows in ``out_dir/sweep.csv`` as they finish.

    Must be called where mpi4py.futures can provide workers (see the module docstring).

    Args:
        scene: the scene the variants change.
        key: the swept ``section.key``.
        values: its values (every variant is validated before anything runs).
        out_dir: the sweep directory.
        workers: pool workers (None: what mpi4py.futures offers).
        log: where each finished variant is said.
    """
    from mpi4py.futures import MPIPoolExecutor

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    variants = []
    for v in values:  # validate every variant before anything runs
        variant = scene.replace({key: v, "name": f"{scene.name}:{_label(key, v)}"})
        variants.append((v, variant, out / _label(key, v)))
    rows = {}
    table = out / "sweep.csv"
    with open(table, "w", newline="") as fh, MPIPoolExecutor(max_workers=workers) as pool:
        writer = csv.DictWriter(fh, fieldnames=("param", *SWEEP_COLUMNS), extrasaction="ignore")
        writer.writeheader()
        jobs = [(sc.to_dict(), str(d)) for _, sc, d in variants]
        for i, result in run_on_pool(pool, jobs):
            v, _, d = variants[i]
            row = dict(result, param=key, value=v, dir=str(d))
            rows[v] = row
            writer.writerow(row)
            fh.flush()
            print(
                f"  {_label(key, v)}: {row['outcome']} at t = {row['t_final']:.4g}, "
                f"b_min {row['b_min_final']:.3f} (min {row['b_min_min']:.3f}), "
                f"{row['wall_s']:.0f} s",
                file=log,
                flush=True,
            )
    return SweepResult(key, tuple(values), tuple(rows[v] for v in values), table)


def in_pool() -> bool:
    """Whether this process is the master of an mpi4py.futures pool we started."""
    return os.environ.get(_POOL_ENV) == "1"


def relaunch_under_mpirun(argv: list[str], workers: int) -> int:
    """Run the command (``femcell sweep``, ``femcell phase-diagram``) again as the master of an
    mpi4py.futures pool of ``workers``."""
    env = dict(os.environ)
    env.update(
        {
            _POOL_ENV: "1",
            "OMP_NUM_THREADS": "1",
            "OPENBLAS_NUM_THREADS": "1",
            "OMPI_ALLOW_RUN_AS_ROOT": "1",
            "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
        }
    )
    cmd = ["mpirun", "--oversubscribe", "-n", str(workers + 1)]
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    main_script = Path(__file__).resolve().parents[1] / "__main__.py"
    cmd += [sys.executable, "-m", "mpi4py.futures", str(main_script), *argv]
    return subprocess.call(cmd, env=env)
