"""Quasi-steady solutions: rigid limit, the maximum flux, agreement with the time-dependent
code (single-phase threshold, Rinit = 11 profiles), planar cell."""

from __future__ import annotations

import numpy as np
import pytest

from femcell.cli import main
from femcell.config.toml_io import load_scene
from femcell.coupling.model import Model
from femcell.stepping.engine import Stepper
from femcell.studies.quasisteady import (
    BoundaryGap,
    FluxStudy,
    max_flux,
    pressure_branch,
    quasi_steady_branch,
    quasi_steady_model,
)

COARSE = ["numerics.h_surface=0.2"]


@pytest.fixture(scope="module")
def study():
    return FluxStudy(load_scene("two-phase", COARSE))


@pytest.fixture(scope="module")
def gap6(study):
    return study.max_flux(6.0)


def test_small_bubble_pressure_gives_the_rigid_flux(gap6):
    """p_b -> 0: the cell barely deforms and Q = p_b / ln(Rout / R)."""
    branch = gap6.branch
    assert branch.Q[0] == pytest.approx(branch.p_b[0] / np.log(20.0 / 14.0), rel=0.02)


def test_flux_saturates_as_the_gap_closes(gap6):
    """Q rises with p_b to a maximum and then stays near it while b_min -> 0 (paper Fig. 8a,b),
    and the maximum for a front 6 from the rim is Q/Rout ~ 1.45 (the paper's boundary for the
    Q0 = 1.45 Rout runs lies near Rout - R ~ 6; femcell finds 6.04)."""
    a = gap6.branch.arrays()
    assert gap6.stop.startswith("b_min <") and a["b_min"][-1] < 0.03
    # b_min falls steadily while the bulge is resolved (below ~0.05 the minimum sits within
    # 0.01 of the clamped corner and this coarse mesh only roughly resolves it)
    resolved = a["b_min"] > 0.1
    assert np.all(np.diff(a["b_min"][resolved]) < 0)
    assert a["Q"][-1] > 0.97 * gap6.Q_max and gap6.Q_max >= a["Q"].max()
    assert 0.25 < gap6.b_min_at_max < 0.45
    assert gap6.Q_max_over_Rout == pytest.approx(1.45, abs=0.01)


def test_nearer_the_rim_sustains_more_flux(study, gap6):
    near = study.max_flux(3.0).Q_max_over_Rout
    far = study.max_flux(12.0).Q_max_over_Rout
    assert near > gap6.Q_max_over_Rout > far > 1.36


def test_far_from_the_rim_the_maximum_is_the_single_phase_threshold():
    """Two independent codes: the quasi-steady maximum on the single-phase geometry (front at
    the needle) against time-dependent single-phase runs 1% either side of it: below it the
    cell settles, above it the cell chokes (the bisection of `femcell threshold` gives
    Q0_crit/Rout = 1.3652 here; the quasi-steady maximum is 1.3657)."""
    scene = load_scene("single-phase", COARSE)
    study = FluxStudy(scene)
    res = study.max_flux(20.0 - scene.cell.r_inlet)
    Q_max = res.Q_max
    assert Q_max / 20.0 == pytest.approx(1.366, abs=0.003)
    outcomes = []
    for factor in (0.99, 1.01):
        sc = scene.replace({"injection.Q0": factor * Q_max})
        model = Model.from_scene(sc, slab=study.slab)
        stepper = Stepper(model)
        stepper.start()
        outcomes.append(stepper.run().outcome)
    assert outcomes == ["steady", "choked"]


def test_quasi_steady_profiles_match_the_time_dependent_run():
    """Paper Fig. 7c: in the relaxing phase of the Rinit = 11 run (Q0 = 29) the gap near the
    rim is the quasi-steady one with the same R and p_b (measured: max |db| ~ 0.02). Under
    backward Euler, as demos/fig7_rinit_sweep.py: Rinit = 11 sits on the choke/escape edge
    within the time-step error, and the default BDF2 steps choke it at R = 14.67
    (docs/verification/paper.md, "The choking scenes"), before any relaxing phase."""
    scene = load_scene("choke", [*COARSE, "bubble.Rinit=11", "numerics.integrator='be'"])
    model = Model.from_scene(scene)
    stepper = Stepper(model)
    stepper.start()
    checked = []
    targets = [16.0, 18.0]
    while targets:
        state, _ = stepper.advance()
        R = state.R
        if R >= targets[0]:
            targets.pop(0)
            p_b = state.p_b
            qs = quasi_steady_model(scene, R, slab=model.slab)
            branch = pressure_branch(qs, p_b_max=p_b, b_stop=0.0, keep_profiles=True)
            assert branch.p_b[-1] == pytest.approx(p_b)
            r = model.film.line.r
            rim = r > 17.0
            diff = np.abs(branch.profiles[-1][1][rim] - model.gap(state)[rim]).max()
            checked.append(diff)
    assert max(checked) < 0.04


def test_planar_cell_agrees_near_the_rim(gap6):
    planar = max_flux(load_scene("two-phase", [*COARSE, "cell.geometry='planar'"]), 6.0)
    assert planar.Q_max_over_Rout == pytest.approx(gap6.Q_max_over_Rout, rel=0.03)


def test_quasisteady_command_prints_json(capsys):
    assert (
        main(["quasisteady", "--Rout", "20", "--gap", "6", "--set", "numerics.h_surface=0.2"]) == 0
    )
    import json

    out = json.loads(capsys.readouterr().out)
    for key in ("Rout", "gap", "Q_max", "Q_max_over_Rout", "p_b_at_max"):
        assert key in out
    assert out["Q_max_over_Rout"] == pytest.approx(1.452, abs=0.002)


def test_the_results_as_json(gap6):
    """MaxFlux.to_json: its numbers without the branch; the branch's own to_json: R, stop
    and the columns; quasi_steady_branch(scene, gap) is the branch max_flux continued."""
    import json

    out = json.loads(gap6.to_json())
    assert out == json.loads(json.dumps(gap6.to_dict())) and "branch" not in out
    assert (
        out["R"] == 14.0 and out["Q_max"] == gap6.Q_max and out["solutions"] == len(gap6.branch.Q)
    )
    branch = json.loads(gap6.branch.to_json())
    assert list(branch) == ["R", "stop", "p_b", "Q", "b_min", "r_bmin"]
    assert branch["Q"] == list(gap6.branch.Q) and branch["stop"] == gap6.stop
    again = quasi_steady_branch(load_scene("two-phase", COARSE), 6.0)
    assert again.R == 14.0 and again.stop == gap6.branch.stop
    assert np.allclose(again.Q, gap6.branch.Q, rtol=1e-12, atol=0)


def test_boundary_gap_json():
    gap = BoundaryGap(Rout=20.0, Q_over_Rout=1.45, gap=6.0, bracket=(5.9, 6.1), geometry="planar")
    assert gap.to_json(indent=None) == (
        '{"Rout": 20.0, "Q_over_Rout": 1.45, "gap": 6.0, "bracket": [5.9, 6.1],'
        ' "geometry": "planar"}'
    )
