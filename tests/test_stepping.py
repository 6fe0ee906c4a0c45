"""Time-dependent single-phase runs: steady state, volume balance, choking, failures, MPI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from femcell.config.scene import load_scene
from femcell.coupling.model import Model
from femcell.io.results import load_run
from femcell.stepping.stepper import Stepper, run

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
    for solver in ("schur", "lu"):
        scene = load_scene(
            "two-phase-st", [*COARSE, "stopping.t_end=0.004", f"numerics.solver='{solver}'"]
        )
        series[solver] = advance_to_end(scene)[2].series
    for key in ("t", "R", "p_b", "Q", "b_min"):
        assert np.allclose(series["schur"][key], series["lu"][key], rtol=1e-9, atol=1e-12)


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
    summary = run(scene, tmp_path, progress=False)
    assert summary["outcome"] == "failed"
    assert "DIVERGED_MAX_IT" in summary["message"]
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["outcome"] == "failed" and "DIVERGED_MAX_IT" in saved["message"]
    data = load_run(tmp_path)
    assert all(np.all(np.isfinite(v)) for v in data.series.values())


def test_run_writes_the_output_contract(tmp_path):
    scene = load_scene("single-phase", [*COARSE, "stopping.t_end=0.05"])
    summary = run(scene, tmp_path, progress=False)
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
    assert resumed["outcome"] == "t_end"
    t = load_run(tmp_path).series["t"]
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(0.2)
    assert load_run(tmp_path).series["p_b"][-1] == pytest.approx(
        full["series"]["p_b"][-1], rel=1e-3
    )
