"""Who runs a phase diagram's points: a *runner*, here the sweep engine's mpi4py.futures pool.

A runner is a callable taking a list of (scene, run directory) jobs and yielding each job's
index as it finishes, having written the run directory. :class:`PoolRunner` runs them on an
open pool (:mod:`femcell.studies.sweep`), one job per worker, each through :func:`run_point`;
the tests inject a fake runner that writes the files directly.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from ...config.scene import Scene
from ...io.rundir import RunDirError, check_resume, clear_run_dir
from ..sweep import run_on_pool, run_variant

__all__ = ["Runner", "run_point", "PoolRunner"]

Runner = Callable[[Sequence[tuple[Scene, Path]]], Iterable[int]]


def run_point(scene_dict: dict, out_dir: str) -> dict:
    """Run one point on a pool worker: resume its interrupted run where the checkpoint allows,
    else start afresh (what a run writes is removed first, nothing else)."""
    scene = Scene.from_dict(scene_dict)
    resume = False
    if (Path(out_dir) / "checkpoint.npz").is_file():
        try:
            check_resume(Path(out_dir), scene)
            resume = True
        except RunDirError:
            pass
    if not resume:
        clear_run_dir(Path(out_dir))
    try:
        return run_variant(scene_dict, out_dir, resume=resume)
    except Exception as exc:  # one bad point must not end the diagram: it shows as failed
        return dict(outcome="failed", message=f"{type(exc).__name__}: {exc}")


class PoolRunner:
    """A runner on an open mpi4py.futures pool (the sweep engine's), one job per worker."""

    def __init__(self, pool):
        self.pool = pool

    def __call__(self, jobs: Sequence[tuple[Scene, Path]]) -> Iterable[int]:
        work = [(scene.to_dict(), str(d)) for scene, d in jobs]
        for i, _ in run_on_pool(self.pool, work, worker=run_point):
            yield i
