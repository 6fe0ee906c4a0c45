"""Numerical stability at the extremes: strong gas compression, huge and tiny capillary
numbers, a bubble starting at the rim (near choking: see test_stepping, test_quasisteady)."""

from __future__ import annotations

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.physics.front import film_factor
from femcell.simulation import run

COARSE = ["numerics.h_surface=0.2"]


def series(name, *overrides):
    result = run(load_scene(name, [*COARSE, *overrides]), None, progress=False)
    assert result.outcome != "failed", result.summary["message"]
    return result.summary, result.series


def _rate(y: np.ndarray, t: np.ndarray, integrator: str) -> np.ndarray:
    """dy/dt at t[1:] as the integrator differences it: backward Euler, or variable-step BDF2
    (y_{n+1} - c0 y_n - c1 y_{n-1}) / dt_eff, c = ((1+w)^2, -w^2)/(1+2w), dt_eff =
    (1+w) dt/(1+2w), w = dt/dt_prev, whose first step is backward Euler."""
    dt = np.diff(t)
    rate = np.diff(y) / dt
    if integrator == "bdf2":
        w = dt[1:] / dt[:-1]
        d = 1 + 2 * w
        rest = y[2:] - (1 + w) ** 2 / d * y[1:-1] + w * w / d * y[:-2]
        rate[1:] = rest / ((1 + w) * dt[1:] / d)
    return rate


@pytest.mark.parametrize("integrator", ["be", "bdf2"])
@pytest.mark.parametrize("law", ["syringe", "bottle"])
def test_strong_compression_obeys_the_gas_law(law, integrator):
    """p_a = 1: the gas pressure is comparable to p_a, Q starts far below Q0; the series obeys
    the gas law, differenced as the integrator does, step by step (syringe: Q = Q0 +
    d/dt[V0/(1 + p_b/p_a)]; bottle: Q = d/dt[(V0 + Q0 t)/(1 + p_b/p_a)])."""
    overrides = ("injection.p_a=1.0", "stopping.t_end=0.5", f"numerics.integrator='{integrator}'")
    summary, s = series(law, *overrides)
    assert summary["integrator"] == integrator
    t, Q, pb = s["t"], s["Q"], s["p_b"]
    V0 = 200.0 if law == "syringe" else 0.125
    t_all, pb_all = np.concatenate([[0.0], t]), np.concatenate([[0.0], pb])
    if law == "syringe":
        expected = 20.0 + _rate(V0 / (1 + pb_all), t_all, integrator)
    else:
        expected = _rate((V0 + 20.0 * t_all) / (1 + pb_all), t_all, integrator)
    assert np.allclose(Q, expected, rtol=1e-8, atol=1e-8)
    assert Q[0] < 0.5 * 20.0 and np.all(pb > 0)


def test_huge_capillary_number_leaves_thick_films():
    """C = 10 (Ca ~ 10-100): f1 -> 1/2.16, the films take almost half the gap."""
    summary, s = series("two-phase-st", "bubble.C=10", "stopping.t_end=0.05")
    f1, _ = film_factor(10 * s["Rdot"][-1])
    assert 0.4 < f1 < 1 / 2.16 and s["Rdot"][-1] > 1.0


def test_tiny_capillary_number_is_the_film_free_limit():
    _, tiny = series("two-phase-st", "bubble.C=1e-9", "stopping.t_end=0.05")
    _, none = series("two-phase-st", "bubble.C=0", "stopping.t_end=0.05")
    assert tiny["t"].size == none["t"].size
    assert np.allclose(tiny["R"], none["R"], rtol=1e-5)


@pytest.mark.parametrize("st", [False, True], ids=["no-ST", "ST"])
def test_bubble_starting_at_the_rim_escapes(st):
    extra = ["bubble.Gamma=1", "bubble.H=0.0785", "bubble.C=0.0083"] if st else []
    summary, s = series("two-phase", "bubble.Rinit=19.6", *extra)
    assert summary["outcome"] == "escaped"
    assert np.all(s["b_min"] > 0.5)
