"""The values one evaluation of the film is made of (shared by the film's residual, its
Jacobian blocks and the coupled solvers)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..fem.line import BottomLine
from .closure import FrontValues

__all__ = ["FilmEvaluation", "FluxWeight", "FrontPoint", "QuadratureFields", "SingularPart"]


@dataclass(frozen=True)
class FluxWeight:
    """omega(r) = scale * weight(r), the weight of the film flux sigma, with the line's
    geometric weight r (axisymmetric) or 1 (planar).

    scale is 1 axisymmetric and Rout planar: the planar sigma and Q are Rout times the flux
    per unit width, which makes the planar cell's Q comparable with the axisymmetric Q near
    the rim (omega = r ~ Rout there).
    """

    line: BottomLine

    @property
    def scale(self) -> float:
        return self.line.Rout if self.line.planar else 1.0

    def __call__(self, r) -> np.ndarray:
        return self.scale * self.line.weight(r)

    @property
    def slope(self) -> float:
        """d omega / dr."""
        return 0.0 if self.line.planar else 1.0

    def area(self, R: float) -> float:
        """int_0^R omega dr: the undeformed gap volume inside R (R^2/2, or Rout R planar)."""
        return self.line.Rout * R if self.line.planar else 0.5 * R * R


@dataclass(frozen=True)
class SingularPart:
    """The subtracted singular deflection dp g(r - R) at the film quadrature points."""

    x: np.ndarray  # r_q - R
    rho_c: float
    drho: float  # d rho_c / d R
    g: np.ndarray  # g(r_q - R)
    S: np.ndarray  # int_{r_q}^Rout g(s - R) omega ds


@dataclass(frozen=True)
class QuadratureFields:
    """Gap b and flux sigma at the film quadrature points (E, nq) of one iterate."""

    b: np.ndarray
    sigma: np.ndarray
    singular: SingularPart | None


@dataclass(frozen=True)
class FrontPoint:
    """The front values with what the chain rule needs: the cut element ec, its nodes, the P2
    basis at R, int_R^{r_ec+1} phi omega, and d sigma(R) / d psi(R) (1/dt, or 0)."""

    ec: int
    nodes: np.ndarray
    phi: np.ndarray
    part: np.ndarray
    dsigma_dpsi: float
    values: FrontValues


@dataclass
class FilmEvaluation:
    """Residual and derivatives of the film equations at one iterate.

    Residual rows: N node rows (ODE / gas copy / outlet) then one closure row per scalar.
    ``Jw`` is d(residual)/d(w_h) as ``Jw_sparse + diag(suffix_coef) SM[suffix_start]`` where
    SM[k] @ w = the part of psi at vertex k that the elements k, k+1, ... contribute; ``D`` is
    d(residual)/d(y), y = (p, scalars) laid out by :class:`StateLayout`. ``load`` are the nodal
    loads of the continuous pressure on the slab, ``dload`` their derivative with respect to y
    (N x layout.size).
    """

    residual: np.ndarray
    load: np.ndarray
    Jw_sparse: sp.csr_matrix | None = None
    suffix_rows: np.ndarray | None = None
    suffix_start: np.ndarray | None = None
    suffix_coef: np.ndarray | None = None
    D: np.ndarray | None = None
    dload: sp.csr_matrix | None = None
