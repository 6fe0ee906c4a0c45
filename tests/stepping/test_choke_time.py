"""The step control near a threshold choke (femcell.stepping.choke: approaching_choke,
max_log_fall, choke_fall_error) and the choke time it gives at the default step_tol."""

from __future__ import annotations

import math

import pytest

import femcell
from femcell.physics.gas import ImposedFlux, Syringe
from femcell.stepping.choke import (
    APPROACH_FACTOR,
    approaching_choke,
    choke_fall_error,
    max_log_fall,
)
from femcell.stepping.control import StepControl

B_CHOKE = 0.05
IMPOSED = ImposedFlux(29.0, "single-phase")


def test_the_cap_applies_only_to_a_falling_gap_below_the_watch_level():
    below = 0.9 * APPROACH_FACTOR * B_CHOKE
    assert approaching_choke(IMPOSED, B_CHOKE, below, below * 1.01)
    assert not approaching_choke(IMPOSED, B_CHOKE, below, below * 0.99)  # rising
    above = 1.1 * APPROACH_FACTOR * B_CHOKE
    assert not approaching_choke(IMPOSED, B_CHOKE, above, above * 1.01)
    # compressible gas chokes by the collapse watch's trend, not by crossing b_choke
    syringe = Syringe(Q0=3.0, p_a=10.0, V0=100.0)
    assert not approaching_choke(syringe, B_CHOKE, below, below * 1.01)


def test_the_cap_scales_with_the_cube_root_of_step_tol():
    assert max_log_fall(5e-3) == pytest.approx(0.035)
    assert max_log_fall(5e-4) / max_log_fall(5e-3) == pytest.approx(0.1 ** (1 / 3))


@pytest.mark.parametrize("order", [1, 2])
def test_the_step_control_scales_a_capped_step_onto_the_cap(order):
    """The error is the fall over the cap to the power order + 1, so the control's
    (order+1)-th root gives back the fall's ratio: the next step lands on the cap (times the
    control's safety factor), and a fall of three caps is retried."""
    tol = 5e-3
    cap = max_log_fall(tol)
    assert choke_fall_error(cap, tol, order) == pytest.approx(1.0)
    assert choke_fall_error(-0.1, tol, order) == 0.0  # not falling
    control = StepControl(dt_min=1e-7, dt_max=1.0, max_retries=5, snes_max_it=50)
    err = choke_fall_error(0.5 * cap, tol, order)
    dt_next = control.next_dt(0.1, err, retries=0, newton_its=3, order=order)
    assert dt_next == pytest.approx(0.1 * min(control.MAX_GROWTH, control.SAFETY * 2.0))
    assert control.rejects(choke_fall_error(3 * cap, tol, order), 0.1)


def _choke_time(*overrides: str) -> float:
    scene = femcell.load_scene(
        "single-phase", ("injection.Q0=29", "numerics.h_surface=0.2", *overrides)
    )
    result = femcell.run(scene, None, progress=False)
    assert result.outcome == "choked"
    return float(result.series["t"][-1])


def test_the_default_choke_time_is_within_one_percent_of_a_tight_run():
    """single-phase at Q0 = 29 on the coarse mesh: the default step_tol (5e-3) against 10x
    tighter (within 0.2% of the converged choke time on this mesh). Without the cap the default
    choked 2.8% early at the default mesh."""
    default = _choke_time()
    tight = _choke_time("numerics.step_tol=5e-4")
    assert math.isfinite(default) and abs(default - tight) / tight < 0.01, (default, tight)
