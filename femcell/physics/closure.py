"""The contract between the film and the equations that close it at the front.

The film evaluates its fields at r = R+ and hands them to a closure as :class:`FrontValues`;
the closure returns one residual per scalar unknown (:class:`ClosureRows`) with its partial
derivatives with respect to the front values p(R+), b(R), sigma(R) and to the scalars, and the
film applies the chain rule. A closure is anything with the :class:`Closure` protocol; closures
(:mod:`femcell.physics.front`) never import the film.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .state import SCALAR_NAMES, CoupledState, Scalars, scalar_index

__all__ = ["FrontValues", "ClosureRows", "Closure"]


@dataclass(frozen=True)
class FrontValues:
    """The film's fields at the front r = R (liquid side) and their derivatives.

    ``sigma`` is the flux Q + d psi/dt at R (Q alone in a quasi-steady problem), ``omega`` the
    flux weight (r, or Rout planar). ``swept_gap`` is the gap volume the front swept this step
    under the previous step's gap, int_{R_n}^R b_prev omega dr, and ``swept_area`` the same
    without the deflection, int_{R_n}^R omega dr (both zero in a quasi-steady problem). Every
    ``d*_dR`` is a total derivative along R with the nodal unknowns fixed. ``gap_rate`` is the
    rate of change of the whole gap's volume, d/dt int_0^Rout w omega dr: zero for the
    incompressible slab (nu = 1/2), so that the injected flux Q + gap_rate is the outflow Q;
    the film books it for a compressible slab (nu < 1/2) only.
    """

    R: float
    p: float
    dp_dR: float
    b: float
    db_dR: float
    sigma: float
    dsigma_dR: float
    dsigma_ddp: float  # through the subtracted singular part of psi(R)
    omega: float
    domega_dR: float
    swept_gap: float = 0.0
    dswept_gap_dR: float = 0.0
    swept_area: float = 0.0
    dswept_area_dR: float = 0.0
    gap_rate: float = 0.0


@dataclass
class ClosureRows:
    """Residuals of the closure equations (one per scalar) and their partial derivatives;
    ``d_scalars[i, scalar_index(name)]`` is d(row i)/d(scalar ``name``); ``d_gap_rate`` is
    d(row i)/d(``FrontValues.gap_rate``)."""

    residual: np.ndarray
    d_pR: np.ndarray
    d_bR: np.ndarray
    d_sigmaR: np.ndarray
    d_scalars: np.ndarray
    d_gap_rate: np.ndarray = field(default_factory=lambda: np.zeros(len(SCALAR_NAMES)))

    @classmethod
    def empty(cls) -> ClosureRows:
        n = len(SCALAR_NAMES)
        return cls(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, n)))

    def set_partial(self, i: int, name: str, value: float) -> None:
        self.d_scalars[i, scalar_index(name)] = value


class Closure(Protocol):
    """What the film needs of the equations that close it."""

    has_jump: bool  # whether the film pressure jumps at the front (singular subtraction)

    def begin_step(
        self, prev: CoupledState, dt: float | None, older: CoupledState | None = None
    ) -> None:
        """Fix the previous state and the step (dt = None: a quasi-steady problem); with the
        state before it (``older``) the time derivatives use BDF2, else backward Euler
        (:mod:`femcell.physics.integrator`)."""

    def residual(self, s: Scalars, front: FrontValues) -> ClosureRows:
        """The closure rows at the scalars s and the film's front values."""
