"""Time stencils of the coupled problem: backward Euler and variable-step BDF2.

Every time derivative femcell discretises is that of a quantity q which is a linear functional
of one state (psi at a point, the front position R, the compressed gas volume, the gap volume
the front sweeps). Both methods write the derivative at the new time t_{n+1} as

    dq/dt  ~  (q_{n+1} - q*) / dt_eff,      q* = sum_k c_k q_k,   sum_k c_k = 1,

a combination q* of the same functional at the previous states (newest first):

* backward Euler: c = (1,), dt_eff = dt (first order);
* BDF2 with the step ratio w = dt / dt_prev (Gresho & Sani's variable-step form):
  c = ((1 + w)^2, -w^2) / (1 + 2 w), dt_eff = (1 + w) dt / (1 + 2 w) (second order; zero-stable
  for w < 1 + sqrt 2, which the step control's growth limit of 2 keeps).

So a BDF2 residual is the backward-Euler residual with the previous state's functionals replaced
by their combination and dt by dt_eff: the film, the front conditions and the gas laws apply one
rule (:meth:`Stencil.combine`) and need no method-specific code. With a single previous state
:meth:`combine` returns it unchanged, so backward Euler's numbers are bit-identical to the
plain (q - q_n) / dt.

What BDF2 conserves: a linear invariant c . y of the ODE system (c . f = 0) is kept exactly, as
under backward Euler, when the stored quantity is integrated with the same stencil:
Y_{n+1} = sum_k c_k Y_k + dt_eff f_{n+1}. The plain sum of f dt is only second-order accurate
under BDF2 (it telescopes under backward Euler alone); see :mod:`femcell.physics.gas`.

Pure Python (no numpy), so it imports instantly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Stencil", "backward_euler", "bdf2", "stencil_for"]


@dataclass(frozen=True)
class Stencil:
    """dq/dt ~ (q - sum_k weights[k] q_k) / dt_eff over a step of length dt.

    Attributes:
        dt: The step (t_{n+1} - t_n).
        dt_eff: 1 / (the stencil's coefficient of q_{n+1}).
        weights: c_k of the previous states, newest first (they sum to 1).
    """

    dt: float
    dt_eff: float
    weights: tuple[float, ...]

    @property
    def order(self) -> int:
        """Order of accuracy in dt (1 backward Euler, 2 BDF2)."""
        return len(self.weights)

    def combine(self, values: Sequence[Any]) -> Any:
        """sum_k weights[k] values[k] (floats or numpy arrays); values[0] itself for one."""
        if len(values) != len(self.weights):
            raise ValueError(f"{len(values)} previous values for a {self.order}-state stencil")
        if len(values) == 1:
            return values[0]
        out = self.weights[0] * values[0]
        for c, v in zip(self.weights[1:], values[1:]):
            out = out + c * v
        return out


def _check_step(name: str, dt: float) -> None:
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"{name} = {dt!r}: must be > 0 and finite")


def backward_euler(dt: float) -> Stencil:
    _check_step("dt", dt)
    return Stencil(dt=dt, dt_eff=dt, weights=(1.0,))


def bdf2(dt: float, dt_prev: float) -> Stencil:
    """Variable-step BDF2 over dt after a step dt_prev (see the module docstring)."""
    _check_step("dt", dt)
    _check_step("dt_prev", dt_prev)
    w = dt / dt_prev
    d = 1.0 + 2.0 * w
    return Stencil(dt=dt, dt_eff=(1.0 + w) * dt / d, weights=((1.0 + w) ** 2 / d, -(w * w) / d))


def stencil_for(dt: float, t_prev: float, t_older: float | None) -> Stencil:
    """BDF2 when an older state (at t_older) is given, else backward Euler."""
    return backward_euler(dt) if t_older is None else bdf2(dt, t_prev - t_older)
