"""The local error estimate of a backward-Euler step (Milne-style).

The difference between the new solution and the linear extrapolation of the two previous steps
is, for a smooth solution, the step's second-order term; scaled by dt / (dt + dt_prev) it
estimates backward Euler's local error. It is measured, each relative to its own scale, on

* the finite-element deflection w_h in a mean square over the cell (the singular part at the
  front is analytic and moves exactly with R);
* the minimum gap relative to itself (so a closing gap shrinks the step), except for
  compressible gas below ``stopping.b_choke``, where the collapse watch judges it
  (:func:`femcell.stepping.choke.watched_by_collapse`);
* the continuous pressure p_h on the liquid side only (the physical pressure jumps at the
  front, and every node the front passes would look like an O(1) error);
* the scalars R, p_b and Q.

The largest of these over ``numerics.step_tol`` is the error the step control acts on; while a
threshold choke approaches, so is the step's fall of ln b at the closing node over its cap
(:func:`femcell.stepping.choke.choke_fall_error`).

A second-order (BDF2) step is measured the same way with the quadratic predictor through the
last three steps (:func:`bdf2_error`). Taylor expansion about the new time (y3 the third time
derivative, h the step, h1 and h2 the two before it, w = h / h1) gives

    BDF2 solution - exact       ~ K_C y3,   K_C = h^3 (1 + w)^2 / (6 w (1 + 2 w)),
    exact - quadratic predictor ~ K_P y3,   K_P = h (h + h1) (h + h1 + h2) / 6,

so the local error is K_C / (K_C + K_P) times the solution's deviation from the predictor
(2/11 of it at constant steps), third order in h: the step control then scales the step by
err^(-1/3) (:mod:`femcell.stepping.control`). The estimate needs three previous states; the
first BDF2 step (two available) is measured as a backward-Euler step would be, which
over-estimates its error (that estimate falls only like h^2) and so errs on the safe side.
"""

from __future__ import annotations

import math

import numpy as np

from ..coupling.model import Model
from ..coupling.predictor import deviation, quadratic_deviation
from ..physics.state import CoupledState
from .choke import approaching_choke, choke_fall_error, watched_by_collapse

__all__ = ["bdf2_error", "local_error"]

_ERROR_SCALARS = ("R", "p_b", "Q")
_UNIT = 1.0  # the scale of a quantity that is smaller than 1 in magnitude


def local_error(
    model: Model,
    state: CoupledState,
    s1: CoupledState,
    s0: CoupledState,
    dt: float,
    step_tol: float,
) -> float:
    """Error of the step of size dt from s1 to state (s0 the state before s1) over
    ``step_tol``; <= 1 is on target. See the module docstring."""
    dt_prev = s1.t - s0.t
    ratio = dt / dt_prev

    def dev(x, x1, x0):
        return deviation(x, x1, x0, ratio)

    factor = dt / (dt + dt_prev)
    err = factor * _largest_deviation(model, state, (s1, s0), dev) / step_tol
    return max(err, _choke_part(model, state, (s1, s0), step_tol, order=1))


def bdf2_error(
    model: Model,
    state: CoupledState,
    s1: CoupledState,
    s0: CoupledState,
    sm: CoupledState,
    dt: float,
    step_tol: float,
) -> float:
    """Error of the BDF2 step of size dt from s1 to state (s0, sm the two states before s1)
    over ``step_tol``, from the quadratic predictor (module docstring)."""
    h1, h2 = s1.t - s0.t, s0.t - sm.t
    w = dt / h1
    k_corrector = dt**3 * (1 + w) ** 2 / (6 * w * (1 + 2 * w))
    k_predictor = dt * (dt + h1) * (dt + h1 + h2) / 6

    def dev(x, x1, x0, xm):
        return quadratic_deviation(x, x1, x0, xm, dt, h1, h2)

    factor = k_corrector / (k_corrector + k_predictor)
    err = factor * _largest_deviation(model, state, (s1, s0, sm), dev) / step_tol
    return max(err, _choke_part(model, state, (s1, s0, sm), step_tol, order=2))


def _choke_part(model: Model, state: CoupledState, previous, step_tol: float, order: int):
    """The step's fall of ln b at the node of the smallest gap over its cap while a choke
    approaches (0 when none does)."""
    b = model.gap(state)
    i = int(np.argmin(b))
    b_node, b_before = float(b[i]), float(model.gap(previous[0])[i])
    if not approaching_choke(model.law, model.scene.stopping.b_choke, b_node, b_before):
        return 0.0
    return choke_fall_error(math.log(b_before / b_node), step_tol, order)


def _largest_deviation(model: Model, state: CoupledState, previous, dev) -> float:
    """The largest scaled deviation of the measured quantities (module docstring) of state
    from the prediction ``dev`` makes of them from the previous states (newest first)."""
    r = model.film.line.r
    dr = np.gradient(r) / model.film.line.Rout

    def rms(x, mask=slice(None)):
        return float(np.sqrt(np.sum((dr * x * x)[mask])))

    parts = [rms(dev(state.w, *(s.w for s in previous)))]
    bmin, *bmin_prev = (model.gap(s).min() for s in (state, *previous))
    if not watched_by_collapse(model.law, model.scene.stopping.b_choke, bmin):
        parts.append(abs(dev(bmin, *bmin_prev)) / bmin)
    liquid = r >= max(s.R for s in (state, *previous))
    p_scale = max(np.max(np.abs(state.p)), _UNIT)
    parts.append(rms(dev(state.p, *(s.p for s in previous)), liquid) / p_scale)
    for name in _ERROR_SCALARS:
        x, *x_prev = (getattr(s.scalars, name) for s in (state, *previous))
        parts.append(abs(dev(x, *x_prev)) / max(abs(x), _UNIT))
    return max(parts)
