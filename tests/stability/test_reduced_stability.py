"""The reduced front-law stability: closed form, its rigid limit, well-posedness, the laws."""

from __future__ import annotations

import numpy as np
import pytest

from femcell.physics.front import film_factor, pressure_factor
from femcell.stability.reduced import FrontLaws, front_laws, reduced_growth_rate, well_posed
from femcell.stability.rigid import rigid_growth_rate


@pytest.mark.parametrize("C", [0.0, 0.1])
def test_rigid_front_laws_give_the_rigid_cell(C):
    """With q_front = (1 - f1) V and dp_front = 2 Gamma (1 + f2) (the rigid cell's front
    conditions) the reduced formula is the rigid one."""
    Gamma, H, R, V, Rout = 1.0, 0.0785, 6.0, 3.0, 20.0
    f1, df1 = film_factor(C * V)
    _, df2 = pressure_factor(C * V)
    q0, dq, ddp = (1 - f1) * V, 1 - f1 - V * C * df1, 2 * Gamma * C * df2
    n = np.arange(1, 13)
    got = reduced_growth_rate(n, R, Rout, q0, dq, ddp, H)
    assert np.allclose(got, rigid_growth_rate(n, R, V, Rout, Gamma, C, H), rtol=1e-14)


def test_a_falling_pressure_drop_makes_the_laws_ill_posed():
    """dp_front' < 0: D_n = q' + K_n dp' falls with n and vanishes at n* ~ R q' / |dp'|; sigma
    grows without bound as n approaches n* from below, and is None (ill-posed) beyond."""
    R, Rout, q0, dq, ddp = 10.0, 1e9, 2.0, 1.0, -1.4
    n = np.arange(1, 12)
    ok, critical = well_posed(n, R, Rout, dq, ddp)
    assert critical == pytest.approx(R / 1.4)
    assert list(ok) == [k < critical for k in n]
    sigma = reduced_growth_rate(n, R, Rout, q0, dq, ddp)
    below = [s for s in sigma if s is not None]
    assert all(s is None for s in sigma[len(below) :]) and len(below) == 7
    assert np.all(np.diff(below) > 0) and below[-1] > 10 * below[-2] - 9 * below[-3]
    assert well_posed(n, R, Rout, dq, 0.3)[1] == np.inf  # a rising drop: always well posed


def test_front_law_splines_invert_and_differentiate():
    V = np.linspace(0.5, 4.0, 15)
    laws = FrontLaws(0.0, 0.0, V, 0.9 * V + 0.02 * V**2, -0.3 * V**2)
    v = laws.speed(0.9 * 2.2 + 0.02 * 2.2**2)
    q, dq, ddp = laws.slopes(v)
    assert v == pytest.approx(2.2, abs=1e-10)
    assert dq == pytest.approx(0.9 + 0.04 * 2.2, abs=1e-8)
    assert ddp == pytest.approx(-0.6 * 2.2, abs=1e-8)


def test_travelling_wave_laws_without_films():
    """femcell's own travelling waves (coarse strip): q_front = V exactly without films, and
    the pressure drop falls with the speed (the destabilising sign)."""
    laws = front_laws(0.0, 0.0, [1.5, 3.0], refine=0.25)
    assert np.max(np.abs(laws.q - laws.V)) < 1e-9 * laws.V.max()
    for v in (1.5, 3.0):
        q, dq, ddp = laws.slopes(v)
        assert abs(dq - 1.0) < 1e-6 and ddp < 0


@pytest.mark.slow
def test_the_full_model_approaches_the_front_laws_at_long_waves():
    """A wide cell (front far from the rim): |sigma_full - sigma_reduced| / sigma_reduced falls
    as the wavelength 2 pi R / n grows (benchmarks/stability_longwave.py at full resolution)."""
    from femcell.config.toml_io import load_scene
    from femcell.stability.api import stability

    scene = load_scene("two-phase", ["cell.Rout=30", "injection.Q0=15", "numerics.h_surface=0.2"])
    modes = [3, 5, 8]
    full = stability(scene, modes, R=[15.0])
    reduced = stability(scene, modes, R=[15.0], model="reduced", refine=0.25)
    gap = [abs(f - r) / r for f, r in zip(full.sigma[0], reduced.sigma[0])]
    assert gap[0] < gap[1] < gap[2] and gap[0] < 0.05
