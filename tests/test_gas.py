"""Injection laws: exact derivatives, limits, discrete gas conservation and the pressure guard."""

from __future__ import annotations

import math
import random

import pytest

from femcell.config.toml_io import load_scene
from femcell.physics.gas import Bottle, ImposedFlux, InjectionLaw, Step, Syringe, injection_law

LAWS = [
    ImposedFlux(20.0),
    ImposedFlux(7.0, name="single-phase"),
    Syringe(20.0, 10.0, 200.0),
    Syringe(3.0, 1000.0, 0.5),
    Bottle(20.0, 10.0, 0.125),
    Bottle(3.0, 1000.0, 7.0),
]
STEPS = [Step(0.0, 1e-3, 0.0), Step(2.5, 0.1, 4.0), Step(10.0, 0.7, -3.0)]


@pytest.mark.parametrize("law", LAWS, ids=repr)
@pytest.mark.parametrize("step", STEPS, ids=repr)
@pytest.mark.parametrize("Q, p_b", [(0.0, 0.0), (18.0, 5.0), (25.0, -2.0), (1.0, 40.0)])
def test_residual_derivatives_match_central_differences(law, step, Q, p_b):
    G, dG_dQ, dG_dp = law.residual(Q, p_b, step)
    # Steps large enough that rounding in G (which can be ~1e5) stays below 1e-6 relative.
    hQ, hp = 1e-3 * max(1.0, abs(Q), abs(G)), 1e-4 * max(1.0, abs(p_b))
    fd_Q = (law.residual(Q + hQ, p_b, step)[0] - law.residual(Q - hQ, p_b, step)[0]) / (2 * hQ)
    fd_p = (law.residual(Q, p_b + hp, step)[0] - law.residual(Q, p_b - hp, step)[0]) / (2 * hp)
    assert dG_dQ == pytest.approx(fd_Q, rel=1e-6)
    assert dG_dp == pytest.approx(fd_p, rel=1e-6, abs=1e-9 * max(1.0, abs(dG_dp)))


@pytest.mark.parametrize("law", LAWS, ids=repr)
def test_outflow_solves_the_residual(law):
    step = Step(1.0, 0.05, 2.0)
    Q = law.outflow(3.0, step)
    assert law.residual(Q, 3.0, step)[0] == pytest.approx(0.0, abs=1e-12 * max(1.0, abs(Q)))


def test_imposed_flux_ignores_pressure_and_has_no_atmosphere():
    law = ImposedFlux(20.0)
    assert law.residual(21.0, -1e30, Step(0.0, 1.0, -1e30)) == (1.0, 1.0, 0.0)
    assert not hasattr(law, "p_a") and law.compressed_volume(5.0, 1.0) is None
    assert not law.compressible and law.name == "incompressible"


@pytest.mark.parametrize("cls", [Syringe, Bottle])
def test_compressible_laws_at_constant_pressure_reduce_to_Q0_for_large_p_a(cls):
    # Syringe: exactly Q0 when p_b does not change. Bottle: Q0 / (1 + p_b/p_a) -> Q0.
    for p_a in (1e2, 1e4, 1e8, 1e12):
        law = cls(20.0, p_a, 200.0)
        Q = law.outflow(5.0, Step(3.0, 0.01, 5.0))
        assert Q == pytest.approx(20.0, rel=10 * 5.0 / p_a)
    assert Syringe(20.0, 10.0, 200.0).outflow(5.0, Step(3.0, 0.01, 5.0)) == 20.0


@pytest.mark.parametrize("cls", [Syringe, Bottle])
def test_compressible_laws_converge_to_the_continuous_law(cls):
    # With p_b(t) = 5 + 3 sin t, the backward-Euler Q tends to the ODE value as dt -> 0
    # (first order), and the ODE value itself tends to Q0 as p_a -> infinity.
    Q0, V0, t = 20.0, 50.0, 1.3
    p, dp = (lambda t: 5 + 3 * math.sin(t)), (lambda t: 3 * math.cos(t))

    def exact(p_a: float) -> float:
        s = 1 + p(t) / p_a
        Vu = V0 + (Q0 * t if cls is Bottle else 0.0)
        return (Q0 if cls is Syringe else Q0 / s) - Vu * dp(t) / (p_a * s**2)

    for p_a in (10.0, 1e3):
        law = cls(Q0, p_a, V0)
        errors = [
            abs(law.outflow(p(t), Step(t - dt, dt, p(t - dt))) - exact(p_a)) for dt in (1e-2, 1e-3)
        ]
        assert errors[1] < errors[0] / 5 and errors[1] < 1e-2 * abs(exact(p_a) - Q0) + 1e-12
    assert abs(exact(1e9) - Q0) < 1e-6 * Q0


def _march(law: InjectionLaw, seed: int) -> tuple[float, float, float, float]:
    """Random steps and pressures; returns (sum Q dt, final time, first and last p_b)."""
    rng = random.Random(seed)
    t, p_prev, total = 0.0, rng.uniform(-2.0, 30.0), 0.0
    p0 = p_prev
    for _ in range(200):
        step = Step(t, rng.uniform(1e-4, 0.2), p_prev)
        p_b = rng.uniform(-2.0, 30.0)
        total += law.outflow(p_b, step) * step.dt
        t, p_prev = step.t, p_b
    return total, t, p0, p_prev


@pytest.mark.parametrize("seed", range(3))
def test_syringe_conserves_gas_exactly(seed):
    law = Syringe(20.0, 10.0, 200.0)
    total, t, p0, pN = _march(law, seed)
    expected = 20.0 * t + 200.0 / (1 + pN / 10.0) - 200.0 / (1 + p0 / 10.0)
    assert total == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(
        20.0 * t + law.compressed_volume(pN, t) - law.compressed_volume(p0, 0.0), rel=1e-14
    )


@pytest.mark.parametrize("seed", range(3))
def test_bottle_conserves_gas_exactly(seed):
    law = Bottle(20.0, 10.0, 0.125)
    total, t, p0, pN = _march(law, seed)
    expected = (0.125 + 20.0 * t) / (1 + pN / 10.0) - 0.125 / (1 + p0 / 10.0)
    assert total == pytest.approx(expected, rel=1e-12)
    assert law.compressed_volume(pN, t) - law.compressed_volume(p0, 0.0) == pytest.approx(
        expected, rel=1e-14
    )


@pytest.mark.parametrize("cls", [Syringe, Bottle])
def test_guard_against_non_positive_absolute_pressure(cls):
    law = cls(20.0, 10.0, 1.0)
    for p_b in (-10.0, -11.0, -math.inf):
        with pytest.raises(ValueError, match="zero or negative absolute pressure"):
            law.residual(1.0, p_b, Step(0.0, 0.1, 0.0))
    with pytest.raises(ValueError, match="absolute pressure"):
        law.residual(1.0, 0.0, Step(0.0, 0.1, -10.0))
    with pytest.raises(ValueError, match="absolute pressure"):
        law.compressed_volume(-10.0, 0.0)
    law.residual(1.0, -9.999, Step(0.0, 0.1, 0.0))


def test_parameters_and_steps_are_validated():
    with pytest.raises(ValueError, match="step.dt = 0.0"):
        Step(0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="injection.Q0 = -1.0"):
        ImposedFlux(-1.0)
    with pytest.raises(ValueError, match="injection.p_a = inf"):
        Syringe(1.0, math.inf, 1.0)
    with pytest.raises(ValueError, match="injection.V0 = 0.0"):
        Bottle(1.0, 10.0, 0.0)


@pytest.mark.parametrize(
    "scene, cls, name, V0",
    [
        ("single-phase", ImposedFlux, "single-phase", None),
        ("two-phase", ImposedFlux, "incompressible", None),
        ("choke", ImposedFlux, "incompressible", None),
        ("syringe", Syringe, "syringe", 200.0),
        ("bottle", Bottle, "bottle", 0.125),
    ],
)
def test_factory_builds_the_scene_law(scene, cls, name, V0):
    s = load_scene(scene)
    law = injection_law(s.injection, s.V0)
    assert type(law) is cls and law.name == name and law.Q0 == s.injection.Q0
    assert law.compressible == s.compressible
    assert getattr(law, "V0", None) == V0 and getattr(law, "p_a", 10.0) == 10.0
    assert law.two_phase == s.two_phase  # the law owns what the ledger and events read
