"""Time stepping: single-phase runs (steady state, volume balance, choking, failures, resume)
and the stepper's pieces (step control, events, output schedule, predictor, observers)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from femcell.config.schema import Output
from femcell.config.toml_io import load_scene
from femcell.coupling.model import Model
from femcell.coupling.predictor import deviation, extrapolate
from femcell.io.results import load_run
from femcell.simulation import run
from femcell.stepping.control import StepControl, StepRejected
from femcell.stepping.engine import Stepper
from femcell.stepping.events import EventDetector
from femcell.stepping.observers import RunObserver
from femcell.stepping.schedule import OutputSchedule

COARSE = ["numerics.h_surface=0.2"]


def advance_to_end(scene):
    model = Model.from_scene(scene)
    stepper = Stepper(model)
    stepper.start()
    result = stepper.run()
    return model, stepper, result


@pytest.fixture(scope="module")
def steady_single_phase():
    return advance_to_end(load_scene("single-phase", COARSE))


def test_single_phase_reaches_a_steady_state(steady_single_phase):
    """Q0 = Rout = 20 (paper section 3.1): the cell settles; in the flat middle w ~ 0 and the
    pressure is the rigid profile Q0 ln(Rout/r) plus a positive offset from the rim bulge.

    The middle is 10 < r < 16: the inlet bulge decays like exp(-r^2 / 2 Q0) (linearised steady
    lubrication with the long-wave slab, w = w' p', p' = -Q0/r) and the rim bulge within a few
    thicknesses of the rim.
    """
    model, stepper, result = steady_single_phase
    assert result.outcome == "steady"
    state = stepper.history[-1]
    r = model.film.line.r
    w, p = model.gap(state) - 1.0, model.pressure(state)
    middle = (r > 10) & (r < 16)
    assert np.max(np.abs(w[middle])) < 0.025
    offset = p[middle] - 20.0 * np.log(20.0 / r[middle])
    assert offset.max() - offset.min() < 0.25  # a constant offset...
    assert offset.mean() > 1.0  # ...above the rigid cell: the bulge adds resistance
    # the bulge: the gap narrows next to the rim, widens at the inlet
    assert 0.6 < model.gap(state).min() < 0.8 and r[np.argmin(model.gap(state))] > 19
    assert w[0] > 0.5


def test_single_phase_volume_balance_converges(tmp_path):
    """Q0 - Q_out = d(gap volume)/dt every step, Q_out = -Rout b^3 dp/dr at the rim.

    The confined incompressible slab keeps the gap volume fixed (dV/dt ~ 1e-12: the recorded
    volume defect), so the check is that the outflow computed from the pressure slope at the
    rim carries the injected flux, at every step; its error is discretisation error at the
    clamped corner (measured rate ~h^0.5, the corner singularity), so the test checks it is
    small at every step and shrinks under refinement.
    """
    worst = []
    for h in (0.2, 0.1):
        scene = load_scene("single-phase", [f"numerics.h_surface={h}", "stopping.t_end=0.3"])
        run(scene, tmp_path / str(h), progress=False)
        d = load_run(tmp_path / str(h)).diagnostics
        assert np.max(np.abs(d["volume_defect"])) < 1e-9
        worst.append(np.max(np.abs(d["volume_error"])))
    assert worst[0] < 0.06 and worst[1] < 0.8 * worst[0]


def test_schur_and_monolithic_lu_give_the_same_series():
    series = {}
    for solver in ("schur", "schur-kept", "lu"):
        scene = load_scene(
            "two-phase-st", [*COARSE, "stopping.t_end=0.004", f"numerics.solver='{solver}'"]
        )
        series[solver] = advance_to_end(scene)[2].series
    for key in ("t", "R", "p_b", "Q", "b_min"):
        assert np.allclose(series["schur"][key], series["lu"][key], rtol=1e-9, atol=1e-12)
        assert np.allclose(series["schur-kept"][key], series["lu"][key], rtol=1e-9, atol=1e-12)


def test_planar_cell_has_a_linear_rigid_profile():
    """The 2-D Cartesian cell: flux Q0/Rout per unit width, rigid profile (Q0/Rout)(Rout - r)."""
    scene = load_scene("single-phase", [*COARSE, "cell.geometry='planar'"])
    model, stepper, result = advance_to_end(scene)
    assert result.outcome == "steady"
    state = stepper.history[-1]
    r = model.film.line.r
    middle = (r > 8) & (r < 16)
    offset = model.pressure(state)[middle] - (20.0 / 20.0) * (20.0 - r[middle])
    assert np.max(np.abs(model.gap(state)[middle] - 1)) < 0.01
    assert offset.max() - offset.min() < 0.05 and offset.mean() > 0


def test_choking_is_detected_and_the_step_adapts():
    scene = load_scene("single-phase", [*COARSE, "injection.Q0=40"])
    _, _, result = advance_to_end(scene)
    s = result.series
    assert result.outcome == "choked"
    assert s["b_min"][-1] < 0.05 <= s["b_min"][-2]
    assert 0.4 < result.t < 0.55
    # the step grows while the bulge builds slowly and shrinks as the gap closes fast
    assert s["dt"].max() > 10 * s["dt"][0]
    assert s["dt"][-1] < 0.1 * s["dt"].max()


def test_newton_failure_is_reported_and_no_nan_written(tmp_path):
    scene = load_scene(
        "single-phase", [*COARSE, "numerics.snes_max_it=1", "numerics.max_retries=2"]
    )
    summary = run(scene, tmp_path, progress=False).summary
    assert summary["outcome"] == "failed"
    assert "DIVERGED_MAX_IT" in summary["message"]
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["outcome"] == "failed" and "DIVERGED_MAX_IT" in saved["message"]
    data = load_run(tmp_path)
    assert all(np.all(np.isfinite(v)) for v in data.series.values())


def test_run_writes_the_output_contract(tmp_path):
    scene = load_scene("single-phase", [*COARSE, "stopping.t_end=0.05"])
    summary = run(scene, tmp_path, progress=False).summary
    assert summary["outcome"] == "t_end"
    header = (tmp_path / "series.csv").read_text().splitlines()[0]
    assert header == "t,R,Rdot,p_b,Q,b_min,r_bmin"
    saved = json.loads((tmp_path / "summary.json").read_text())
    for key in ("outcome", "t_final", "steps", "wall_s", "scene"):
        assert key in saved
    assert saved["scene"]["injection"]["Q0"] == 20.0
    data = load_run(tmp_path)
    assert data.profiles["b"].shape == (summary["steps"], data.profiles["r"].size)
    assert (tmp_path / "fields.xdmf").is_file() and (tmp_path / "fields_final.pvd").is_file()
    assert np.all(data.series["R"] == 0) and np.all(data.series["Q"] == 20.0)


def test_resume_continues_the_same_run(tmp_path):
    base = [*COARSE, "output.checkpoint_every=5"]
    full = run(load_scene("single-phase", [*base, "stopping.t_end=0.2"]), None, progress=False)
    run(load_scene("single-phase", [*base, "stopping.t_end=0.1"]), tmp_path, progress=False)
    resumed = run(
        load_scene("single-phase", [*base, "stopping.t_end=0.2"]),
        tmp_path,
        progress=False,
        resume=True,
    )
    assert resumed.outcome == "t_end"
    t = load_run(tmp_path).series["t"]
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(0.2)
    assert load_run(tmp_path).series["p_b"][-1] == pytest.approx(full.series["p_b"][-1], rel=1e-3)


# -- the pieces of the stepper, one by one ---------------------------------------------------


def test_step_control_constants_act_as_documented():
    """The growth bounds, the cuts and the Newton-limit cap, each on an exact case."""
    c = StepControl(dt_min=1e-6, dt_max=0.1, max_retries=3, snes_max_it=12)
    assert c.first_try(0.5, t=1.0, t_end=1.05) == pytest.approx(0.05)  # lands on t_end
    assert c.first_try(0.5, t=0.0, t_end=9.0) == 0.1  # dt_max
    assert c.next_dt(1.0, err=0.0, retries=0, newton_its=3) == c.MAX_GROWTH
    assert c.next_dt(1.0, err=1e-6, retries=0, newton_its=3) == c.MAX_GROWTH
    assert c.next_dt(1.0, err=0.81, retries=0, newton_its=3) == pytest.approx(1.0)  # 0.9/0.9
    assert c.next_dt(1.0, err=1.9, retries=0, newton_its=3) == pytest.approx(0.9 / 1.9**0.5)
    assert c.next_dt(1.0, err=100.0, retries=0, newton_its=3) == c.MIN_GROWTH
    assert c.next_dt(1.0, err=0.0, retries=1, newton_its=3) == c.GROWTH_AFTER_RETRY
    assert c.next_dt(1.0, err=0.0, retries=0, newton_its=9) == c.MAX_GROWTH
    assert c.next_dt(1.0, err=0.0, retries=0, newton_its=10) == c.GROWTH_NEAR_LIMIT
    assert c.rejects(2.01, dt=1e-3) and not c.rejects(2.0, dt=1e-3)
    assert not c.rejects(50.0, dt=1e-6)  # at dt_min a step is kept, whatever its error
    assert c.cut(StepRejected(4.0)) == pytest.approx(0.45)
    assert c.cut(StepRejected(1e4)) == c.MIN_RETRY_FACTOR
    assert c.cut(ValueError("nan")) == c.FAILURE_CUT
    assert c.gives_up(4, 1e-3) and c.gives_up(1, 5e-7) and not c.gives_up(3, 1e-6)


def test_events_in_order_of_precedence():
    scene = load_scene("single-phase", ["stopping.steady_tol=1e-3", "stopping.t_end=1.0"])
    ev = EventDetector.for_scene(scene)
    b = np.ones(4)
    assert ev.detect(0.1, 0.0, b * 0.04, b, 0.1) == "choked"
    assert ev.STEADY_SPAN == 0.5  # below steady_tol over a span of time, not a step count
    for k in range(1, 5):  # steps of 0.1 from t = 0: still 0.1 short of the span at t = 0.4
        assert ev.detect(0.1 * k, 0.0, b, b + 1e-5, 0.1) is None
    assert ev.detect(0.5, 0.0, b, b + 1e-5, 0.1) == "steady"
    long_step = EventDetector.for_scene(scene)  # one step as long as the span (BDF2's steps)
    assert long_step.detect(0.6, 0.0, b, b + 1e-5, 0.5) == "steady"
    assert EventDetector.for_scene(scene).detect(0.6, 0.0, b, b + 1e-5, 0.49) is None
    assert ev.detect(0.6, 0.0, b, b + 1.0, 0.1) is None and ev.steady_count == 0
    assert ev.detect(1.0 - 1e-13, 0.0, b, b + 1.0, 0.1) == "t_end"
    two = EventDetector.for_scene(load_scene("two-phase"))
    assert two.detect(0.1, 19.95, b, b, 0.1) == "escaped"
    assert two.detect(0.1, 10.0, b, b, 0.1) is None  # a moving front is never steady


def test_output_schedule():
    due = OutputSchedule(Output(profiles_every=2, fields_every=0, checkpoint_every=3))
    assert [due.profile(k, False) for k in range(1, 5)] == [False, True, False, True]
    assert due.profile(5, final=True) and due.checkpoint(5, final=True)
    assert not any(due.fields(k, False) for k in range(1, 7)) and not due.fields(6, True)
    assert [due.checkpoint(k, False) for k in (3, 4, 6)] == [True, False, True]


def test_predictor_is_exact_on_a_straight_line():
    x0, x1 = np.array([1.0, -2.0]), np.array([1.5, -1.0])
    assert np.array_equal(extrapolate(x1, x0, 2.0), [2.5, 1.0])
    assert np.array_equal(deviation(np.array([2.5, 1.25]), x1, x0, 2.0), [0.0, 0.25])
    assert extrapolate(3.0, 1.0, 0.5) == 4.0


class StopAfter(RunObserver):
    """Asks the run to stop after n steps; records what it was told."""

    def __init__(self, n):
        self.n, self.steps, self.summary = n, [], None

    def on_step(self, step):
        self.steps.append((step.index, step.final, step.record.t))

    def stop_requested(self):
        return "interrupted" if len(self.steps) + 1 >= self.n else None

    def on_finish(self, summary):
        self.summary = summary


def test_an_observer_sees_every_step_and_can_stop_the_run():
    model = Model.from_scene(load_scene("single-phase", COARSE))
    watcher = StopAfter(3)
    stepper = Stepper(model, [watcher])
    stepper.start()
    result = stepper.run()
    assert result.outcome == "interrupted" and result.steps == 3
    assert [(i, final) for i, final, _ in watcher.steps] == [(1, False), (2, False), (3, True)]
    assert [t for *_, t in watcher.steps] == list(result.series["t"])
    assert watcher.summary["outcome"] == "interrupted" and watcher.summary["steps"] == 3
