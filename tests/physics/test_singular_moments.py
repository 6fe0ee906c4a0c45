"""The film's tail integrals of the subtracted deflection (femcell.physics.singular_moments)
against adaptive quadrature, and the limits the film relies on."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.integrate import IntegrationWarning, quad

from femcell.physics.singular import surface_shape, surface_shape_drho_c
from femcell.physics.singular_moments import front_moments, linear_tail, tail_moments

SHAPES = {"g": surface_shape, "drho": surface_shape_drho_c}
#: The 12-point graded rule's error relative to the largest moment (measured 2.6e-9 for g,
#: whose x ln x at the front a polynomial rule cannot follow exactly; 1e-15 for d g / d rho_c,
#: which vanishes near the front)
RULE_ERROR = {"g": 5e-9, "drho": 1e-13}


def adaptive(x0: float, rho_c: float, kind: str, n: int) -> float:
    """int_{x0}^{rho_c} x^n f(x) dx by QUADPACK, split at the front and the cut-off's joints."""
    f = SHAPES[kind]
    lo = min(max(x0, -rho_c), rho_c)
    cuts = [c for c in (-0.5 * rho_c, 0.0, 0.5 * rho_c) if lo < c < rho_c]
    edges = [lo, *cuts, rho_c]
    total = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationWarning)  # at its round-off floor
        for a, b in zip(edges[:-1], edges[1:]):
            integrand = lambda x: x**n * f(np.array([x]), rho_c)[0]  # noqa: E731
            total += quad(integrand, a, b, epsabs=1e-16, epsrel=1e-14, limit=200)[0]
    return total


@pytest.mark.parametrize("kind", ["g", "drho"])
@pytest.mark.parametrize("rho_c", [0.5, 0.2, 0.01])
def test_moments_match_adaptive_quadrature(kind, rho_c):
    x0 = rho_c * np.array([-1.3, -1.0, -0.7, -0.5, -0.3, -1e-5, 0.0, 1e-5, 0.2, 0.5, 0.9, 1.0, 2])
    I0, I1 = tail_moments(x0, rho_c, kind)
    for n, got in enumerate((I0, I1)):
        ref = np.array([adaptive(x, rho_c, kind, n) for x in x0])
        scale = np.abs(ref).max()
        assert scale > 0
        assert np.abs(got - ref).max() <= RULE_ERROR[kind] * scale, (n, got - ref)


@pytest.mark.parametrize("kind", ["g", "drho"])
def test_tails_beyond_the_cut_off_and_the_odd_shape(kind):
    """Above the cut-off a tail is 0, below it the whole; g (and d g / d rho_c) is odd in x,
    so its whole zeroth moment vanishes and the first is twice the half beyond the front."""
    rho_c = 0.4
    I0, I1 = tail_moments(np.array([-5.0, -rho_c, rho_c, 7.0, 0.0]), rho_c, kind)
    assert I0[0] == I0[1] and I1[0] == I1[1]
    assert I0[2] == I0[3] == I1[2] == I1[3] == 0.0
    assert abs(I0[0]) <= 1e-15 * abs(I1[0])
    assert I1[0] == pytest.approx(2 * I1[4], rel=1e-13)


def test_linear_tail_and_the_front():
    rho_c, a, b = 0.5, 3.0, 1.0
    x0 = np.linspace(-0.6, 0.6, 7).reshape(7, 1)
    I0, I1 = tail_moments(x0, rho_c)
    assert I0.shape == x0.shape
    np.testing.assert_array_equal(linear_tail(x0, rho_c, a, b), a * I0 + b * I1)
    np.testing.assert_array_equal(linear_tail(x0, rho_c, a, 0.0), a * I0)
    front = tail_moments(np.zeros(1), rho_c, "drho")
    assert front_moments(rho_c, "drho") == (front[0][0], front[1][0])
    with pytest.raises(KeyError):
        tail_moments(x0, rho_c, "dR")
