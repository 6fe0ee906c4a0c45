"""The local error estimate of a backward-Euler step (Milne-style).

The difference between the new solution and the linear extrapolation of the two previous steps
is, for a smooth solution, the step's second-order term; scaled by dt / (dt + dt_prev) it
estimates backward Euler's local error. It is measured, each relative to its own scale, on

* the finite-element deflection w_h in a mean square over the cell (the singular part at the
  front is analytic and moves exactly with R);
* the minimum gap relative to itself (so a closing gap shrinks the step);
* the continuous pressure p_h on the liquid side only (the physical pressure jumps at the
  front, and every node the front passes would look like an O(1) error);
* the scalars R, p_b and Q.

The largest of these over ``numerics.step_tol`` is the error the step control acts on.
"""

from __future__ import annotations

import numpy as np

from ..coupling.model import Model
from ..coupling.predictor import deviation
from ..physics.state import CoupledState

__all__ = ["local_error"]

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
    r = model.film.line.r
    dr = np.gradient(r) / model.film.line.Rout

    def rms(x, mask=slice(None)):
        return float(np.sqrt(np.sum((dr * x * x)[mask])))

    parts = [rms(deviation(state.w, s1.w, s0.w, ratio))]
    bmin, bmin1, bmin0 = (model.gap(s).min() for s in (state, s1, s0))
    parts.append(abs(deviation(bmin, bmin1, bmin0, ratio)) / bmin)
    liquid = r >= max(state.R, s1.R, s0.R)
    p_scale = max(np.max(np.abs(state.p)), _UNIT)
    parts.append(rms(deviation(state.p, s1.p, s0.p, ratio), liquid) / p_scale)
    for name in _ERROR_SCALARS:
        x, x1, x0 = (getattr(s.scalars, name) for s in (state, s1, s0))
        parts.append(abs(deviation(x, x1, x0, ratio)) / max(abs(x), _UNIT))
    return dt / (dt + dt_prev) * max(parts) / step_tol
