"""Injection laws: the one scalar equation G(Q, p_b) = 0 that closes the coupled system per step.

Q is the rate of change of gas volume in the cell (the injected flux) and p_b the bubble's gauge
pressure. Both phases being incompressible, Q is the liquid outflow at the rim plus the growth
rate of the whole gap's volume; that growth is zero for the incompressible slab, and the film
(:mod:`femcell.physics.film`) adds it for a compressible one (``cell.nu`` < 1/2). The laws are
paper eqs. (flowrate_incomp) and (flowrate_comp), non-dimensional, discretised by backward Euler
over one step from ``t_prev`` to ``t = t_prev + dt``:

=============  ==============================================================================
law            G(Q, p_b)
=============  ==============================================================================
imposed flux   Q - Q0                                          (single-phase, incompressible)
syringe        Q - Q0 - [V0 / s - V0 / s_prev] / dt
bottle         Q - [(V0 + Q0 t) / s - (V0 + Q0 t_prev) / s_prev] / dt
=============  ==============================================================================

with ``s = 1 + p_b / p_a`` the absolute pressure over atmospheric. Being differences of one
compressed volume ``V_u(t) / s``, the discrete laws conserve gas exactly: summing ``Q dt`` over
steps telescopes to the change of that volume (plus ``Q0 t`` for the syringe).

With an older state in the :class:`Step` (``numerics.integrator = "bdf2"``) the difference
quotient becomes the variable-step BDF2 derivative of the same compressed volume,
``[V_u/s - sum_k c_k (V_u/s)_k] / dt_eff`` (:mod:`femcell.physics.integrator`). What is then
conserved exactly is the gas volume integrated with the same stencil: the volume
``Y_{n+1} = sum_k c_k Y_k + dt_eff (Q - Q0)`` (``Q`` for the bottle) delivered into the cell
always equals the change of ``V_u/s`` (tests/test_bdf2.py). The plain sum of ``Q dt`` no longer
telescopes; it is a second-order quadrature of the same integral.

Pure Python (no numpy, dolfinx or PETSc), so it imports instantly.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .integrator import Stencil, stencil_for

if TYPE_CHECKING:
    from femcell.config.schema import Injection

__all__ = ["Bottle", "ImposedFlux", "InjectionLaw", "Step", "Syringe", "injection_law"]


@dataclass(frozen=True)
class Step:
    """The time step a residual is evaluated for.

    Attributes:
        t_prev: Time at the start of the step.
        dt: Step length (> 0).
        p_b_prev: Bubble pressure at ``t_prev`` (converged value of the previous step).
        t_older, p_b_older: Time and bubble pressure of the state before ``t_prev``: given,
            the laws use the BDF2 stencil; None (the default), backward Euler.
    """

    t_prev: float
    dt: float
    p_b_prev: float
    t_older: float | None = None
    p_b_older: float | None = None

    def __post_init__(self) -> None:
        if not self.dt > 0 or not math.isfinite(self.dt):
            raise ValueError(f"step.dt = {self.dt!r}: must be > 0 and finite")
        if (self.t_older is None) != (self.p_b_older is None):
            raise ValueError("step.t_older and step.p_b_older: give both or neither")

    @property
    def stencil(self) -> Stencil:
        """The time stencil of the step (BDF2 with an older state, else backward Euler)."""
        return stencil_for(self.dt, self.t_prev, self.t_older)

    def history(self) -> tuple[tuple[float, float], ...]:
        """(t_k, p_b_k) of the previous states, newest first."""
        if self.t_older is None:
            return ((self.t_prev, self.p_b_prev),)
        return ((self.t_prev, self.p_b_prev), (self.t_older, self.p_b_older))

    @property
    def t(self) -> float:
        """Time at the end of the step."""
        return self.t_prev + self.dt


class InjectionLaw(ABC):
    """One injection law: its residual G(Q, p_b) and, if compressible, the gas volume.

    The law owns the injection's parameters (``Q0``; ``p_a`` and ``V0`` if compressible): the
    coupled model builds it once from the scene (:func:`injection_law`) and hands it to whatever
    needs them (the volume ledger, the events, the choke criteria).
    """

    name: str
    Q0: float
    compressible: bool = False

    @property
    def two_phase(self) -> bool:
        """Whether gas displaces the liquid (every law except single-phase)."""
        return self.name != "single-phase"

    @abstractmethod
    def residual(self, Q: float, p_b: float, step: Step) -> tuple[float, float, float]:
        """Backward-Euler residual of the law over ``step``.

        Args:
            Q: Rate of change of the gas volume in the cell (liquid outflow) at the step's end.
            p_b: Bubble gauge pressure at the step's end.
            step: The step (start time, length and previous bubble pressure).

        Returns:
            ``(G, dG/dQ, dG/dp_b)``, the derivatives exact.

        Raises:
            ValueError: If the gas would be at zero or negative absolute pressure.
        """

    def compressed_volume(self, p_b: float, t: float) -> float | None:
        """Volume V_u(t) / (1 + p_b/p_a) of the sealed gas at gauge pressure ``p_b``.

        None for incompressible laws, which have no gas reservoir to speak of.
        """
        return None

    def outflow(self, p_b: float, step: Step) -> float:
        """The Q that solves G(Q, p_b) = 0 (every law is linear in Q with dG/dQ = 1)."""
        return -self.residual(0.0, p_b, step)[0]


@dataclass(frozen=True)
class ImposedFlux(InjectionLaw):
    """Q = Q0: single-phase injection or incompressible gas. Never looks at p_a.

    Attributes:
        Q0: Imposed flux (>= 0).
        name: ``"single-phase"`` or ``"incompressible"`` (the latter has a front:
            :attr:`InjectionLaw.two_phase`).
    """

    Q0: float
    name: str = "incompressible"

    def __post_init__(self) -> None:
        _check_Q0(self.Q0)

    def residual(self, Q: float, p_b: float, step: Step) -> tuple[float, float, float]:
        return Q - self.Q0, 1.0, 0.0


@dataclass(frozen=True)
class _Compressible(InjectionLaw):
    """Isothermal gas sealed from the atmosphere: shared parameters and checks."""

    Q0: float
    p_a: float
    V0: float
    compressible = True

    def __post_init__(self) -> None:
        _check_Q0(self.Q0)
        if not (self.p_a > 0 and math.isfinite(self.p_a)):
            raise ValueError(f"injection.p_a = {self.p_a!r}: must be > 0 and finite")
        if not (self.V0 > 0 and math.isfinite(self.V0)):
            raise ValueError(f"injection.V0 = {self.V0!r}: must be > 0 and finite")

    def _s(self, p_b: float) -> float:
        """Absolute pressure over atmospheric, 1 + p_b/p_a, guarded to be positive."""
        s = 1.0 + p_b / self.p_a
        if not s > 0:
            raise ValueError(
                f"{self.name}: bubble pressure p_b = {p_b!r} <= -p_a = {-self.p_a!r} puts the gas"
                " at zero or negative absolute pressure (cut the step)"
            )
        return s

    def uncompressed_volume(self, t: float) -> float:
        """V_u(t): the gas volume at atmospheric pressure."""
        raise NotImplementedError

    def compressed_volume(self, p_b: float, t: float) -> float:
        return self.uncompressed_volume(t) / self._s(p_b)

    def _bdf2_residual(self, Q: float, p_b: float, step: Step) -> tuple[float, float, float]:
        """Q - Q_imposed - [V/s - sum_k c_k V_k/s_k] / dt_eff (Q_imposed = Q0 for the syringe,
        0 for the bottle, whose V_u grows instead), each V/s - V_k/s_k in product form."""
        st, s = step.stencil, self._s(p_b)
        change = [
            self.Q_u * (step.t - tk) / s
            + self.uncompressed_volume(tk) * (pk - p_b) / (self.p_a * s * self._s(pk))
            for tk, pk in step.history()
        ]
        dV_over_dt = st.combine(change) / st.dt_eff
        V = self.uncompressed_volume(step.t)
        return Q - self._imposed_flux() - dV_over_dt, 1.0, V / (self.p_a * s * s * st.dt_eff)

    @property
    def Q_u(self) -> float:
        """dV_u/dt: the growth of the uncompressed volume (0 syringe, Q0 bottle)."""
        return 0.0

    def _imposed_flux(self) -> float:
        """The flux Q has besides the change of the compressed volume (Q0 syringe, 0 bottle)."""
        return 0.0


@dataclass(frozen=True)
class Syringe(_Compressible):
    """Syringe pump (paper eq. flowrate_syringe): Q = Q0 + d/dt[V0 / (1 + p_b/p_a)].

    Attributes:
        Q0: Nominal flux. p_a: Atmospheric pressure. V0: Sealed gas volume at p_a (pump
        chamber, tubing and bubble).
    """

    name = "syringe"

    def uncompressed_volume(self, t: float) -> float:
        return self.V0

    def _imposed_flux(self) -> float:
        return self.Q0

    def residual(self, Q: float, p_b: float, step: Step) -> tuple[float, float, float]:
        if step.t_older is not None:
            return self._bdf2_residual(Q, p_b, step)
        s, s_prev = self._s(p_b), self._s(step.p_b_prev)
        # V0/s - V0/s_prev in product form: no cancellation when p_a >> p_b.
        dV = self.V0 * (step.p_b_prev - p_b) / (self.p_a * s * s_prev)
        return Q - self.Q0 - dV / step.dt, 1.0, self.V0 / (self.p_a * s * s * step.dt)


@dataclass(frozen=True)
class Bottle(_Compressible):
    """Pressurised bottle (paper eq. flowrate_bottle): Q = d/dt[(V0 + Q0 t) / (1 + p_b/p_a)].

    Attributes:
        Q0: Nominal flux of atmospheric-pressure gas through the needle resistor.
        p_a: Atmospheric pressure. V0: Initial gas volume at p_a (bubble and tubing).
    """

    name = "bottle"

    def uncompressed_volume(self, t: float) -> float:
        return self.V0 + self.Q0 * t

    @property
    def Q_u(self) -> float:
        return self.Q0

    def residual(self, Q: float, p_b: float, step: Step) -> tuple[float, float, float]:
        if step.t_older is not None:
            return self._bdf2_residual(Q, p_b, step)
        s, s_prev = self._s(p_b), self._s(step.p_b_prev)
        V_prev, V = self.uncompressed_volume(step.t_prev), self.uncompressed_volume(step.t)
        # V/s - V_prev/s_prev = Q0 dt / s + V_prev (1/s - 1/s_prev): the dt cancels in the
        # first term and the second has no cancellation when p_a >> p_b.
        dV_over_dt = self.Q0 / s + V_prev * (step.p_b_prev - p_b) / (
            self.p_a * s * s_prev * step.dt
        )
        return Q - dV_over_dt, 1.0, V / (self.p_a * s * s * step.dt)


def _check_Q0(Q0: float) -> None:
    if not (Q0 >= 0 and math.isfinite(Q0)):
        raise ValueError(f"injection.Q0 = {Q0!r}: must be >= 0 and finite")


def injection_law(injection: Injection, V0: float | None = None) -> InjectionLaw:
    """The injection law a scene's ``[injection]`` section asks for.

    Args:
        injection: The section (``scene.injection``).
        V0: The resolved sealed gas volume of a compressible law (``scene.V0``: the section's,
            else the cell's or the initial bubble's volume); the incompressible laws ignore it.

    Returns:
        :class:`ImposedFlux` (single-phase, incompressible), :class:`Syringe` or :class:`Bottle`.
    """
    inj = injection
    if inj.law in ("single-phase", "incompressible"):
        return ImposedFlux(inj.Q0, name=inj.law)
    if inj.law == "syringe":
        return Syringe(inj.Q0, inj.p_a, V0)
    if inj.law == "bottle":
        return Bottle(inj.Q0, inj.p_a, V0)
    raise ValueError(f"injection.law = {inj.law!r}: no injection law of that name")
