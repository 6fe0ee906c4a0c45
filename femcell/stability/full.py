"""The full model's frozen-base growth rates: the soft slab in mode n, linearised about states
of a computed run (:mod:`femcell.stability.linearised`).

Per mode n the slab is factored once on the base run's mesh (:class:`ModeSlab`), its
compliance computed once, and the singular forcing's responses computed per front position;
the operator is then assembled at every base state and its rightmost eigenvalue found
(:func:`femcell.stability.eigen.rightmost`, started from the rigid cell's closed form).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..fem.slab_mode import ModeSlab
from ..physics.gas import injection_law
from .base import BaseState
from .eigen import rightmost
from .linearised import ModeOperator, SlabResponse, physical_indices
from .rigid import rigid_growth_rate
from .singular_mode import ModeSingularForcing

__all__ = ["ModeResponses", "frozen_rate", "operator_for"]


@dataclass
class ModeResponses:
    """The mode slabs of one base model, built (factored, compliance) once per n."""

    model: object
    #: the smallest front radius the responses serve: compliance columns for the liquid side
    #: of its cut element on (None: every column)
    R_min: float | None = None
    #: the singular forcing's R-derivative as the nonlinear solver's (see _SingularTraces)
    exact_derivative: bool = False
    responses: dict[int, SlabResponse] = field(default_factory=dict)

    def __call__(self, n: int) -> SlabResponse | None:
        """The slab response of mode n (None for a rigid model: w = 0)."""
        if getattr(self.model.slab, "num_dofs", 0) == 0:
            return None
        if n not in self.responses:
            self.responses[n] = self._build(n)
        return self.responses[n]

    def _build(self, n: int) -> SlabResponse:
        slab, film = self.model.slab, self.model.film
        mode = ModeSlab(slab.mesh, slab.facet_tags, n, mesh_params=slab.mesh_params)
        singular = None
        if film.subtract:
            forcing = ModeSingularForcing(
                mode.W, mode.facet_tags, mode.bcs, film.line.Rout, n, film.rho_max
            )
            singular = _SingularTraces(mode, forcing, self.exact_derivative)
        if self.R_min is None:
            return SlabResponse.of(film, mode.compliance(), singular)
        first = 2 * film.line.locate(self.R_min)
        return SlabResponse.of(film, mode.compliance(first=first), singular, _GasTraces(mode))


class _SingularTraces:
    """R -> (t_s, t_dR): the surface traces of the mode slab's response to the singular
    forcing b_s(R) and to its R-derivative (kept per front position).

    The derivative of the assembled forcing (UFL's, ``exact=True``) is the exact derivative
    of the discrete b_s(R), the one the nonlinear solver's Newton Jacobian uses; but b_s is
    the quadrature of an integrand singular at the front, whose error jitters as the front
    moves past the quadrature points, and its derivative with it: the growth rate with
    surface tension then swings by a factor of two from one radius to the next at
    h_surface 0.2 (20% at 0.1). By default the derivative is the central difference of the
    response over one film element either side of R, which averages that jitter out and
    keeps the slab's true dependence on R (docs/theory/stability.md section 4.3).
    """

    def __init__(self, slab: ModeSlab, forcing: ModeSingularForcing, exact: bool = False):
        self.slab, self.forcing, self.exact, self.cache = slab, forcing, exact, {}

    def response(self, R: float) -> np.ndarray:
        return self.slab.trace(self.slab.solve(self.forcing.forcing(R)))

    def __call__(self, R: float) -> tuple[np.ndarray, np.ndarray]:
        if R not in self.cache:
            t_s = self.response(R)
            if self.exact:
                t_dR = self.slab.trace(self.slab.solve(self.forcing.derivative(R)))
            else:
                line = self.slab.line
                step = float(line.sizes[line.locate(R)])
                t_dR = (self.response(R + step) - self.response(R - step)) / (2 * step)
            self.cache[R] = (t_s, t_dR)
        return self.cache[R]


class _GasTraces:
    """(R, load) -> the surface trace of the mode slab's response to the gas side's load
    vector (kept per front position)."""

    def __init__(self, slab: ModeSlab):
        self.slab, self.cache = slab, {}

    def __call__(self, R: float, load: np.ndarray) -> np.ndarray:
        if R not in self.cache:
            self.cache[R] = self.slab.trace(self.slab.solve(self.slab.rhs(load)))
        return self.cache[R]


def operator_for(scene, film, n: int, response) -> ModeOperator:
    """The mode-n operator of a scene on the base model's film."""
    b = scene.bubble
    return ModeOperator(
        film, n, b.Gamma, b.C, b.H, injection_law(scene.injection, scene.V0), response
    )


def frozen_rate(scene, film, base: BaseState, n: int, response) -> tuple[complex, np.ndarray]:
    """(sigma_n, eigenvector on the physical part) at one base state."""
    op = operator_for(scene, film, n, response)
    K, Nm = op.matrices(base)
    keep = physical_indices(film, film.line.locate(base.R))
    b = scene.bubble
    estimate = float(
        rigid_growth_rate(max(n, 1), base.R, base.Rdot, film.line.Rout, b.Gamma, b.C, b.H)
    )
    sigma, vector = rightmost(K[np.ix_(keep, keep)], -Nm[np.ix_(keep, keep)], estimate)
    return sigma, vector
