"""The single-phase choking threshold, by bisection on full time-dependent runs.

For a given Rout, runs of the single-phase scene at flux Q0 either choke (b_min < b_choke) or
settle to a steady state (max |db/dt| < steady_tol over several steps). Near the threshold both
take long (critical slowing down), so "no choke" is decided from a settled steady state, never
from reaching t_end: a run that ends at t_end undecided is rerun with t_end doubled (a few
times), and a run that stays undecided stops the search with an error.

Every run reuses the same factored slab (the slab does not depend on Q0).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass

from mpi4py import MPI

from ..config.scene import Scene
from ..coupling.model import Model
from ..stepping.engine import Stepper

__all__ = ["Trial", "ThresholdResult", "single_phase_outcome", "choking_threshold"]


@dataclass(frozen=True)
class Trial:
    """One run of the search: its flux, how it ended, when, its last b_min, its cost."""

    Q0: float
    outcome: str  # "choked" or "steady"
    t: float
    b_min: float
    steps: int
    wall_s: float


@dataclass(frozen=True)
class ThresholdResult:
    """The critical flux Q0_crit of one cell and the runs that bracketed it.

    Attributes:
        Rout: the cell's outer radius.
        Q0_crit: the middle of the final bracket.
        bracket: (a steady Q0, a choking Q0), (hi - lo) / hi < rtol.
        trials: every run, in the order run.
        h_surface, step_tol: the resolution of the runs (the scene's numerics).
        method: how the threshold was found.
    """

    Rout: float
    Q0_crit: float
    bracket: tuple[float, float]
    trials: tuple[Trial, ...] = ()
    h_surface: float | None = None
    step_tol: float | None = None
    method: str = "bisection on time-dependent runs (choked vs settled steady state)"

    @property
    def Q0_crit_over_Rout(self) -> float:
        return self.Q0_crit / self.Rout

    def to_dict(self, trials: bool = True) -> dict:
        """The numbers, JSON-ready (``trials``: with every run)."""
        out = dict(
            Rout=self.Rout,
            Q0_crit=self.Q0_crit,
            Q0_crit_over_Rout=self.Q0_crit_over_Rout,
            bracket=list(self.bracket),
            method=self.method,
            trials=[asdict(t) for t in self.trials],
            h_surface=self.h_surface,
            step_tol=self.step_tol,
        )
        if not trials:
            del out["trials"]
        return out

    def to_json(self, trials: bool = True, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON (what ``femcell threshold`` prints; ``indent`` None: one
        line)."""
        return json.dumps(self.to_dict(trials), indent=indent)


def single_phase_outcome(
    scene: Scene, Q0: float, slab=None, comm=MPI.COMM_WORLD, extensions: int = 3
) -> tuple[Trial, object]:
    """Run the single-phase scene at Q0 until it chokes or settles; returns (trial, slab)."""
    t0 = time.perf_counter()
    sc = scene.replace({"injection.Q0": Q0})
    for _ in range(extensions + 1):
        model = Model.from_scene(sc, comm, slab=slab)
        slab = model.slab
        stepper = Stepper(model)
        stepper.start()
        result = stepper.run()
        if result.outcome in ("choked", "steady"):
            break
        if result.outcome == "failed":
            raise RuntimeError(f"single-phase run at Q0 = {Q0:g} failed: {result.message}")
        sc = sc.replace({"stopping.t_end": 2 * sc.stopping.t_end})
    else:
        raise RuntimeError(f"Q0 = {Q0:g}: neither choked nor steady by t = {sc.stopping.t_end:g}")
    b_min = float(result.series["b_min"][-1])
    return Trial(Q0, result.outcome, result.t, b_min, result.steps, time.perf_counter() - t0), slab


def choking_threshold(
    scene: Scene,
    lo: float | None = None,
    hi: float | None = None,
    rtol: float = 2e-3,
    comm=MPI.COMM_WORLD,
    verbose: bool = False,
) -> ThresholdResult:
    """Bisect Q0 between a steady (lo) and a choking (hi) flux until (hi - lo)/hi < rtol.

    Args:
        scene: a single-phase scene (its Q0 is ignored); numerics set the resolution.
        lo, hi: initial bracket; default 1.0 and 2.0 times Rout (widened if needed).
        rtol: relative width of the final bracket.
    """
    if scene.two_phase:
        raise ValueError(f"injection.law = {scene.injection.law!r}: the threshold is single-phase")
    Rout = scene.cell.Rout
    lo = 1.0 * Rout if lo is None else lo
    hi = 2.0 * Rout if hi is None else hi
    trials: list[Trial] = []
    slab = None

    def trial(Q0):
        nonlocal slab
        tr, slab = single_phase_outcome(scene, Q0, slab, comm)
        trials.append(tr)
        if verbose and comm.rank == 0:
            print(
                f"  Q0 = {Q0:.6g} ({Q0 / Rout:.4f} Rout): {tr.outcome} at t = {tr.t:.3g}"
                f" (b_min {tr.b_min:.3f}, {tr.steps} steps, {tr.wall_s:.1f} s)",
                file=sys.stderr,
                flush=True,
            )
        return tr.outcome == "choked"

    while trial(lo):  # widen downwards until steady
        hi, lo = lo, lo / 1.5
    while not trial(hi):  # widen upwards until choked
        lo, hi = hi, hi * 1.5
    while (hi - lo) / hi > rtol:
        mid = 0.5 * (lo + hi)
        if trial(mid):
            hi = mid
        else:
            lo = mid
    numerics = scene.numerics
    return ThresholdResult(
        Rout, 0.5 * (lo + hi), (lo, hi), tuple(trials), numerics.h_surface, numerics.step_tol
    )
