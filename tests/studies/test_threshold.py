"""The single-phase choking threshold: the bisection logic, and (slow) the physical value."""

from __future__ import annotations

import pytest

import femcell.studies.threshold as threshold
from femcell.config.toml_io import load_scene


def test_bisection_brackets_a_known_threshold(monkeypatch):
    """With outcomes from a known threshold the search must bracket it to rtol, widening an
    initial bracket that misses it on either side."""
    calls = []

    def fake_outcome(scene, Q0, slab=None, comm=None, extensions=3):
        calls.append(Q0)
        outcome = "choked" if Q0 > 31.7 else "steady"
        return threshold.Trial(Q0, outcome, 1.0, 0.5, 10, 0.0), slab

    monkeypatch.setattr(threshold, "single_phase_outcome", fake_outcome)
    scene = load_scene("single-phase")
    result = threshold.choking_threshold(scene, lo=10.0, hi=20.0, rtol=1e-3)
    lo, hi = result.bracket
    assert lo <= 31.7 < hi and (hi - lo) / hi <= 1e-3
    assert result.Q0_crit == pytest.approx(31.7, rel=1e-3)
    assert len(result.trials) == len(calls) < 25
    result = threshold.choking_threshold(scene, lo=40.0, hi=50.0, rtol=1e-3)
    assert result.Q0_crit == pytest.approx(31.7, rel=1e-3)


def test_threshold_refuses_two_phase_scenes():
    with pytest.raises(ValueError, match="single-phase"):
        threshold.choking_threshold(load_scene("two-phase"))


@pytest.mark.slow
def test_single_phase_threshold_near_the_paper_value():
    """Q0_crit / Rout ~ 1.4 at Rout = 20 (Box et al. 2020, quoted in the paper section 3);
    femcell finds 1.365 at h_surface = 0.2 and 0.1."""
    scene = load_scene("single-phase", ["numerics.h_surface=0.2"])
    result = threshold.choking_threshold(scene, lo=26.0, hi=28.0, rtol=5e-3)
    assert 1.33 < result.Q0_crit / 20.0 < 1.42
    assert all(t.outcome in ("choked", "steady") for t in result.trials)


def test_the_result_and_the_command_print_the_same_json(monkeypatch, capsys):
    """ThresholdResult.to_json is what `femcell threshold` prints: the keys in this order,
    the trials only with --trials, the resolution from the scene's numerics."""
    import json

    from femcell.cli import main

    def fake_outcome(scene, Q0, slab=None, comm=None, extensions=3):
        outcome = "choked" if Q0 > 31.7 else "steady"
        return threshold.Trial(Q0, outcome, 1.0, 0.5, 10, 0.0), slab

    monkeypatch.setattr(threshold, "single_phase_outcome", fake_outcome)
    scene = load_scene("single-phase", ["numerics.h_surface=0.2"])
    result = threshold.choking_threshold(scene, lo=20.0, hi=40.0, rtol=1e-2)
    full = json.loads(result.to_json())
    assert list(full) == [
        "Rout", "Q0_crit", "Q0_crit_over_Rout", "bracket", "method", "trials", "h_surface",
        "step_tol",
    ]  # fmt: skip
    assert full["Q0_crit_over_Rout"] == result.Q0_crit / 20.0 == result.Q0_crit_over_Rout
    assert full["bracket"] == list(result.bracket) and len(full["trials"]) == len(result.trials)
    assert full["trials"][0] == dict(Q0=20.0, outcome="steady", t=1.0, b_min=0.5, steps=10,
                                     wall_s=0.0)  # fmt: skip
    assert (full["h_surface"], full["step_tol"]) == (0.2, scene.numerics.step_tol)
    args = ["threshold", "--Rout", "20", "--lo", "20", "--hi", "40", "--rtol", "1e-2"]
    assert main([*args, "--set", "numerics.h_surface=0.2", "--quiet", "--trials"]) == 0
    assert capsys.readouterr().out == result.to_json() + "\n"
    assert main([*args, "--set", "numerics.h_surface=0.2", "--quiet", "--compact"]) == 0
    printed = capsys.readouterr().out
    assert printed == result.to_json(trials=False, indent=None) + "\n"
    assert "trials" not in json.loads(printed) and len(printed.splitlines()) == 1
