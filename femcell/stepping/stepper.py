"""Time stepping: backward Euler with an adaptive step, events, retries and checkpoints.

Each step solves the whole coupled system by Newton (:mod:`femcell.coupling.problem`). The
step size is controlled by the difference between the backward-Euler solution and a linear
extrapolation of the two previous steps (an estimate of the local error, Milne-style), measured
on the gap b
relative to its local value (so a closing gap shrinks the step), on R, p_b, Q and the pressure
profile; the target is ``numerics.step_tol``. A step Newton cannot solve is cut by 4 and retried,
up to ``numerics.max_retries`` times in a row; below ``numerics.dt_min`` the run fails with the
PETSc reason. Results are written step by step, so a failed run keeps what it computed.

Events end a run: the gap closes (b_min < b_choke: "choked"), the bubble reaches the rim
(Rout - R < escape_gap: "escaped"), the film stops changing (max |db/dt| < steady_tol over
several steps: "steady"), or t_end.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mpi4py import MPI

from ..config.scene import Scene
from ..coupling.model import Model
from ..coupling.problem import ConvergenceFailure
from ..io.output import Profile, RunWriter, StepRecord, load_checkpoint
from ..physics.state import CoupledState, Scalars

__all__ = ["run", "Stepper", "RunResult"]

_STEADY_STEPS = 5  # consecutive steps below steady_tol that make a run "steady"


@dataclass
class RunResult:
    outcome: str
    t: float
    steps: int
    message: str = ""
    series: dict = field(default_factory=dict)


class Stepper:
    """Advances a model in time; see the module docstring.

    Args:
        model: the scene's coupled model.
        writer: where results go (None: keep the series in memory only).
        progress: print a progress line every few seconds (rank 0, stderr).
    """

    def __init__(self, model: Model, writer: RunWriter | None = None, progress: bool = False):
        self.model, self.writer, self.progress = model, writer, progress
        self.scene: Scene = model.scene
        self.comm = model.problem.comm
        self.X = model.problem.create_vector()
        self.X_prev = model.problem.create_vector()  # previous accepted step, for the predictor
        self.X_try = model.problem.create_vector()
        self.history: list[CoupledState] = []
        self.series: dict[str, list] = {
            k: [] for k in ("t", "R", "Rdot", "p_b", "Q", "b_min", "r_bmin", "dt", "its")
        }
        self.m_nodes = np.zeros(model.film.N)  # residual films left behind the front (profiles)
        self.film_volume = 0.0  # their volume, accumulated exactly as the front condition does
        self.gas_volume0 = None
        self.injected = 0.0
        self.steps = 0
        self._steady_count = 0
        self._last_print = 0.0

    # -- state bookkeeping ------------------------------------------------------------------
    def start(self, state: CoupledState | None = None, dt: float | None = None):
        model = self.model
        state = model.initial_state() if state is None else state
        model.problem.vector_from(state, self.X)
        self.X.copy(self.X_prev)
        self.history = [state]
        self.dt = self.scene.numerics.dt_initial if dt is None else dt
        if self.scene.two_phase and self.gas_volume0 is None:
            self.gas_volume0 = self._gas_volume(state)

    def _gas_volume(self, state: CoupledState) -> float:
        R = state.R
        return self.model.enclosed_gap_volume(state, R) - self.film_volume

    # -- one step ---------------------------------------------------------------------------
    def _guess(self, dt: float) -> None:
        """Newton's start: the linear extrapolation of the last two steps, unless that would
        close the gap (then the last step itself)."""
        self.X.copy(self.X_try)
        if len(self.history) < 2:
            return
        s1, s0 = self.history[-1], self.history[-2]
        ratio = dt / (s1.t - s0.t)
        b1, b0 = self.model.gap(s1), self.model.gap(s0)
        if np.min(b1 + ratio * (b1 - b0)) < 0.5 * np.min(b1):
            return
        self.X_try.axpy(ratio, self.X)
        self.X_try.axpy(-ratio, self.X_prev)

    def _try_step(self, dt: float) -> tuple[CoupledState, int]:
        prev = self.history[-1]
        self._guess(dt)
        info = self.model.problem.solve(prev, dt, self.X_try)
        state = self.model.problem.state_from(self.X_try, prev.t + dt)
        if not (np.all(np.isfinite(state.p)) and np.all(np.isfinite(state.w))):
            raise ConvergenceFailure("DIVERGED_FNORM_NAN", info.iterations, "non-finite state")
        return state, info.iterations

    def _error(self, state: CoupledState, dt: float) -> float:
        """Local error estimate over step_tol (<= 1: accept).

        The difference between the backward-Euler solution and the linear extrapolation of the
        two previous steps, scaled by dt/(dt + dt_prev), for: the smooth fields the scheme
        solves for, in a mean square over the cell, i.e. the finite-element deflection w_h (the
        singular part at the front is analytic and moves exactly with R) and the continuous
        pressure p_h on the liquid side (the physical pressure jumps at the front, and every
        node the front passes would look like an O(1) error); the minimum gap relative to
        itself (so a closing gap shrinks the step); and R, p_b, Q.
        """
        if len(self.history) < 2:
            return 0.0
        s1, s0 = self.history[-1], self.history[-2]
        dt_prev = s1.t - s0.t
        ratio = dt / dt_prev
        model = self.model
        r = model.film.line.r
        dr = np.gradient(r) / model.film.line.Rout

        def rms(x, mask=slice(None)):
            return float(np.sqrt(np.sum((dr * x * x)[mask])))

        w, w1, w0 = state.w, s1.w, s0.w
        parts = [rms(w - w1 - ratio * (w1 - w0))]
        bmin, bmin1, bmin0 = (model.gap(s).min() for s in (state, s1, s0))
        parts.append(abs(bmin - bmin1 - ratio * (bmin1 - bmin0)) / bmin)
        liquid = r >= max(state.R, s1.R, s0.R)
        p, p1, p0 = state.p, s1.p, s0.p
        parts.append(rms(p - p1 - ratio * (p1 - p0), liquid) / max(np.max(np.abs(p)), 1.0))
        for name in ("R", "p_b", "Q"):
            x, x1, x0 = (getattr(s.scalars, name) for s in (state, s1, s0))
            parts.append(abs(x - x1 - ratio * (x1 - x0)) / max(abs(x), 1.0))
        return dt / (dt + dt_prev) * max(parts) / self.scene.numerics.step_tol

    def advance(self) -> tuple[CoupledState, int]:
        """Take one accepted step (retrying with smaller steps); returns (state, iterations)."""
        num = self.scene.numerics
        t = self.history[-1].t
        dt = min(self.dt, num.dt_max, self.scene.stopping.t_end - t)
        retries = 0
        while True:
            try:
                state, its = self._try_step(dt)
                err = self._error(state, dt)
                if err > 2.0 and dt > num.dt_min:
                    raise _Reject(err)
            except (ConvergenceFailure, _Reject, ValueError, FloatingPointError) as exc:
                retries += 1
                cut = 0.25 if not isinstance(exc, _Reject) else max(0.2, 0.9 / math.sqrt(exc.err))
                if retries > num.max_retries or dt * cut < num.dt_min:
                    raise StepFailure(
                        f"step at t = {t:.6g} failed after {retries} tries "
                        f"(last dt = {dt:.3g}): {exc}"
                    ) from exc
                dt *= cut
                continue
            break
        grow = 2.0 if err == 0.0 else min(2.0, max(0.3, 0.9 / math.sqrt(max(err, 1e-12))))
        if retries:
            grow = min(grow, 1.0)
        if its >= num.snes_max_it - 2:
            grow = min(grow, 0.7)
        self.dt = dt * grow
        self._deposit_film(state)
        self.X.copy(self.X_prev)
        self.X_try.copy(self.X)
        self.history = [self.history[-1], state]
        self.steps += 1
        return state, its

    def _deposit_film(self, state: CoupledState):
        """Films of thickness m = f1(C Rdot) b(R) stay on the walls the front swept this step."""
        if not self.scene.two_phase:
            return
        R0, R1 = self.history[-1].R, state.R
        if R1 <= R0:
            return
        m = self.model.deposited_film(state)
        film = self.model.film
        self.film_volume += m * (film.enclosed_area(R1) - film.enclosed_area(R0))
        r = film.line.r
        self.m_nodes[(r > R0) & (r <= R1)] = m

    # -- the run ----------------------------------------------------------------------------
    def record(self, state: CoupledState, dt: float, its: int) -> StepRecord:
        model = self.model
        b = model.gap(state)
        i = int(np.argmin(b))
        s = state.scalars
        two = self.scene.two_phase
        Q_out = model.outflow(state)
        if two:
            self.injected += s.Q * dt
            gas = self._gas_volume(state)
            vol_err = (gas - self.gas_volume0 - self.injected) / max(gas, 1e-300)
        else:
            prev = self.history[0]
            dV = (
                model.enclosed_gap_volume(state, model.film.line.Rout)
                - model.enclosed_gap_volume(prev, model.film.line.Rout)
            ) / dt
            vol_err = (self.scene.injection.Q0 - Q_out - dV) / max(self.scene.injection.Q0, 1e-300)
        rec = StepRecord(
            t=state.t,
            R=s.R if two else 0.0,
            Rdot=s.Rdot if two else 0.0,
            p_b=s.p_b,
            Q=s.Q,
            b_min=float(b[i]),
            r_bmin=float(model.film.line.r[i]),
            dt=dt,
            newton_its=its,
            volume_error=float(vol_err),
            Q_out=Q_out,
            extra={"volume_defect": self._volume_defect(state)},
        )
        for k, v in (
            ("t", rec.t),
            ("R", rec.R),
            ("Rdot", rec.Rdot),
            ("p_b", rec.p_b),
            ("Q", rec.Q),
            ("b_min", rec.b_min),
            ("r_bmin", rec.r_bmin),
            ("dt", dt),
            ("its", its),
        ):
            self.series[k].append(v)
        return rec

    def _volume_defect(self, state: CoupledState) -> float:
        """The change of the whole gap's volume, int_0^Rout w omega dr: zero for the confined
        incompressible slab, so its discrete value is slab discretisation error (the quadrature
        of the singular forcing); the gas-volume error of a two-phase run equals it."""
        Rout = self.model.film.line.Rout
        return float(
            self.model.enclosed_gap_volume(state, Rout) - self.model.film.enclosed_area(Rout)
        )

    def event(self, state: CoupledState, dt: float) -> str | None:
        st = self.scene.stopping
        b = self.model.gap(state)
        if b.min() < st.b_choke:
            return "choked"
        if self.scene.two_phase and self.scene.cell.Rout - state.R < st.escape_gap:
            return "escaped"
        # a steady state needs a fixed front: a moving bubble with tiny deformation is not steady
        if st.steady_tol > 0 and not self.scene.two_phase and len(self.history) == 2:
            rate = np.max(np.abs(b - self.model.gap(self.history[0]))) / dt
            self._steady_count = self._steady_count + 1 if rate < st.steady_tol else 0
            if self._steady_count >= _STEADY_STEPS:
                return "steady"
        if state.t >= st.t_end * (1 - 1e-12):
            return "t_end"
        return None

    def _due(self, kind: str) -> bool:
        every = getattr(self.scene.output, f"{kind}_every")
        return every > 0 and self.steps % every == 0

    def output(self, state: CoupledState, rec: StepRecord, final: bool = False):
        w = self.writer
        if w is None:
            return
        w.write_step(rec)
        model = self.model
        if self._due("profiles") or final:
            kw = {}
            if self.scene.two_phase:
                kw = dict(R=state.R, m=self.m_nodes.copy())
            w.write_profile(
                Profile(
                    t=state.t,
                    b=model.gap(state),
                    p=model.pressure(state),
                    w=model.gap(state) - 1.0,
                    **kw,
                )
            )
        if self._due("fields") and not final:
            w.write_fields(state.t, *model.slab_fields(self.X))
        if self._due("checkpoint") or final:
            w.checkpoint(self.checkpoint_state())
        if final:
            u, p = model.slab_fields(self.X)
            w.write_fields(state.t, u, p)
            w.write_final_fields(u, p, state.t)

    def checkpoint_state(self) -> dict:
        cur, old = self.history[-1], self.history[0]
        return dict(
            t=cur.t,
            p=cur.p,
            scalars=cur.scalars.to_array(),
            w=cur.w,
            t_prev=old.t,
            p_prev=old.p,
            scalars_prev=old.scalars.to_array(),
            w_prev=old.w,
            dt=self.dt,
            steps=self.steps,
            m_nodes=self.m_nodes,
            injected=self.injected,
            film_volume=self.film_volume,
            gas_volume0=-1.0 if self.gas_volume0 is None else self.gas_volume0,
        )

    def restore(self, ck: dict):
        self.history = [
            CoupledState(
                t=float(ck["t_prev"]),
                p=ck["p_prev"],
                scalars=Scalars.from_array(ck["scalars_prev"]),
                w=ck["w_prev"],
            ),
            CoupledState(
                t=float(ck["t"]), p=ck["p"], scalars=Scalars.from_array(ck["scalars"]), w=ck["w"]
            ),
        ]
        if self.history[0].t == self.history[1].t:
            self.history = self.history[1:]
        self.model.problem.vector_from(self.history[-1], self.X)
        self.model.problem.vector_from(self.history[0], self.X_prev)
        self.dt, self.steps = float(ck["dt"]), int(ck["steps"])
        self.m_nodes, self.injected = np.array(ck["m_nodes"]), float(ck["injected"])
        self.film_volume = float(ck.get("film_volume", 0.0))
        self.gas_volume0 = None if ck["gas_volume0"] < 0 else float(ck["gas_volume0"])

    def _print(self, state, rec, force=False):
        if not self.progress or self.comm.rank != 0:
            return
        now = time.perf_counter()
        if force or now - self._last_print > 2.0:
            self._last_print = now
            front = f" R={rec.R:.4g}" if self.scene.two_phase else ""
            print(
                f"  step {self.steps:5d}  t={state.t:.5g}  dt={rec.dt:.2e}  b_min={rec.b_min:.4f}"
                f"{front}  p_b={rec.p_b:.5g}  Q={rec.Q:.4g}  newton={rec.newton_its}",
                file=sys.stderr,
                flush=True,
            )

    def run(self) -> RunResult:
        """Step until an event; returns the outcome (results are in the writer)."""
        state = self.history[-1]
        outcome, message = None, ""
        rec = None
        try:
            while outcome is None:
                state, its = self.advance()
                dt = state.t - self.history[0].t
                rec = self.record(state, dt, its)
                outcome = self.event(state, dt)
                self.output(state, rec, final=outcome is not None)
                self._print(state, rec, force=outcome is not None)
        except StepFailure as exc:
            outcome, message = "failed", str(exc)
            if self.writer is not None and rec is not None:
                self.writer.checkpoint(self.checkpoint_state())
        return RunResult(
            outcome,
            self.history[-1].t,
            self.steps,
            message,
            {k: np.array(v) for k, v in self.series.items()},
        )


class _Reject(Exception):
    def __init__(self, err):
        self.err = err
        super().__init__(f"local error {err:.3g} x step_tol")


class StepFailure(RuntimeError):
    """No step size within bounds let Newton converge."""


def run(
    scene: Scene,
    out_dir: str | Path | None,
    comm: MPI.Comm = MPI.COMM_WORLD,
    progress: bool = True,
    resume: bool = False,
    cache_dir=None,
) -> dict:
    """Run a scene and write its results into ``out_dir``; returns the summary dict.

    Args:
        scene: the validated scene.
        out_dir: result directory (None: nothing written, the series is returned).
        comm: MPI communicator.
        progress: print progress lines on stderr.
        resume: continue from ``out_dir/checkpoint.npz``.
        cache_dir: mesh cache (default: the repository's meshes/).
    """
    from ..fem.mesh import DEFAULT_CACHE

    t0 = time.perf_counter()
    model = Model.from_scene(
        scene, comm, cache_dir=DEFAULT_CACHE if cache_dir is None else cache_dir
    )
    setup = time.perf_counter() - t0
    writer = None
    if out_dir is not None:
        writer = RunWriter(
            out_dir,
            comm,
            scene.to_dict(),
            model.film.line.r,
            scene.two_phase,
            diagnostics_extra=("volume_defect",),
            resume=resume,
        )
    stepper = Stepper(model, writer, progress=progress)
    stepper.start()
    if resume:
        stepper.restore(load_checkpoint(out_dir))
    if progress and comm.rank == 0:
        print(
            f"femcell: {scene.name or 'scene'}: {model.slab.num_dofs} slab dofs, "
            f"{model.film.N} film nodes, set-up {setup:.2f} s",
            file=sys.stderr,
            flush=True,
        )
    result = stepper.run()
    summary = dict(
        outcome=result.outcome,
        t_final=result.t,
        steps=result.steps,
        message=result.message,
        slab_dofs=model.slab.num_dofs,
        film_nodes=model.film.N,
        setup_s=model.setup_s,
        solver=scene.numerics.solver,
        nprocs=comm.size,
        b_min_final=float(result.series["b_min"][-1]) if result.steps else None,
    )
    if writer is not None:
        writer.finish(summary)
    summary["series"] = result.series
    return summary
