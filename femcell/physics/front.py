"""The scalar equations that close the film problem, one closure per kind of scene.

The film unknowns include the same named scalars (:class:`femcell.physics.state.Scalars`:
R, Rdot, p_b, Q, dp) in every scene so that the discrete system has one layout; what a scene
models decides which equations hold them:

* :class:`InletClosure` (single-phase): the liquid enters through a needle of radius r_inlet,
  where the pressure is uniform (p_b, the inlet pressure); R = r_inlet, no jump, Q = Q0.
* :class:`BubbleClosure` (two-phase): the paper's front conditions at r = R+,
  (1 - f1) Rdot = -b^2 dp/dr (written as the flux sigma(R) = omega b (1 - f1) Rdot) and
  p - p_b = -(2 Gamma / b)(1 + f2) - H / R, with f1, f2 of Ca = C Rdot; the step's time
  stencil (backward Euler or BDF2, :mod:`femcell.physics.integrator`) for R; the injection
  law for Q (for the injected flux Q + d/dt int_0^Rout w omega dr, which is Q itself for the
  incompressible slab: see :class:`femcell.physics.closure.FrontValues`).
* :class:`QuasiSteadyClosure`: the front fixed at R, the static capillary jump, and either the
  bubble pressure or the flux imposed.

Each closure follows :class:`femcell.physics.closure.Closure`: from the scalars and the film's
:class:`~femcell.physics.closure.FrontValues` it returns its residuals with the partial
derivatives with respect to p(R+), b(R), sigma(R) and to the scalars; the film applies the
chain rule. Closures know nothing of the film's discretisation.
"""

from __future__ import annotations

from .closure import ClosureRows, FrontValues
from .gas import InjectionLaw, Step
from .state import CoupledState, Scalars

__all__ = [
    "InletClosure",
    "BubbleClosure",
    "QuasiSteadyClosure",
    "film_factor",
    "pressure_factor",
]

_CA_SMOOTH = 1e-4  # Ca below which Ca^(2/3) is smoothed (see _ca_power)


def _ca_power(Ca: float) -> tuple[float, float]:
    """(u, du/dCa) with u ~ |Ca|^(2/3) (smoothed at 0) for either sign of Ca.

    Ca^(2/3) has an infinite slope at Ca = 0, where Newton stalls when a front reverses (with
    surface tension the front first recedes, then advances). u = Ca^2 / (Ca^2 + e^2)^(2/3)
    with e = 1e-4 is C1 at 0 and differs from |Ca|^(2/3) by a relative (2/3)(e/Ca)^2: < 1e-4
    for |Ca| >= 0.01.
    """
    s = Ca * Ca + _CA_SMOOTH**2
    u = Ca * Ca / s ** (2 / 3)
    du = 2 * Ca / s ** (2 / 3) - (4 / 3) * Ca**3 / s ** (5 / 3)
    return u, du


def film_factor(Ca: float) -> tuple[float, float]:
    """f1(Ca) = Ca^(2/3) / (0.76 + 2.16 Ca^(2/3)), the residual film fraction, and f1'(Ca).

    Zero for a receding front (Ca < 0): liquid displacing gas lays down no films.
    """
    if Ca <= 0.0:
        return 0.0, 0.0
    u, du = _ca_power(Ca)
    return u / (0.76 + 2.16 * u), 0.76 / (0.76 + 2.16 * u) ** 2 * du


def pressure_factor(Ca: float) -> tuple[float, float]:
    """f2(Ca) = Ca^(2/3) / (0.26 + 1.48 Ca^(2/3)) + 1.59 Ca, the viscous front correction, f2'.

    The paper's fit is for advancing fronts; for a receding one (Ca < 0) femcell extends it as
    an odd function of Ca (the viscous correction to the meniscus pressure reverses with the
    motion), which keeps the front condition smooth when a front stops and turns.
    """
    u, du = _ca_power(Ca)
    sign = 1.0 if Ca >= 0 else -1.0
    return sign * u / (0.26 + 1.48 * u) + 1.59 * Ca, sign * 0.26 / (
        0.26 + 1.48 * u
    ) ** 2 * du + 1.59


class _Closure:
    """What every closure shares: the step it is in and the rows that fix or balance."""

    has_jump = False

    def begin_step(
        self, prev: CoupledState, dt: float | None, older: CoupledState | None = None
    ) -> None:
        self.prev, self.older = prev, older
        self.step = None
        if dt is not None:
            t_older, p_b_older = (None, None) if older is None else (older.t, older.p_b)
            self.step = Step(prev.t, dt, prev.p_b, t_older=t_older, p_b_older=p_b_older)

    def _previous_R(self) -> float:
        """The stencil's combination of the previous front positions (R_n for backward
        Euler)."""
        states = (self.prev,) if self.older is None else (self.prev, self.older)
        return self.step.stencil.combine([s.R for s in states])

    def _law_row(
        self, rows: ClosureRows, i: int, law: InjectionLaw, s: Scalars, front: FrontValues
    ) -> None:
        # the law holds for the injected flux: the outflow Q plus the growth of the whole gap
        # (front.gap_rate, zero for the incompressible slab)
        G, dQ, dpb = law.residual(s.Q + front.gap_rate, s.p_b, self.step)
        rows.residual[i] = G
        rows.set_partial(i, "Q", dQ)
        rows.set_partial(i, "p_b", dpb)
        rows.d_gap_rate[i] = dQ

    @staticmethod
    def _fix(rows: ClosureRows, i: int, name: str, value: float, s: Scalars) -> None:
        rows.residual[i] = getattr(s, name) - value
        rows.set_partial(i, name, 1.0)


class InletClosure(_Closure):
    """Single-phase injection through a needle of radius ``r_inlet`` at flux ``law.Q0``."""

    def __init__(self, r_inlet: float, law: InjectionLaw):
        self.r_inlet, self.law = r_inlet, law

    def residual(self, s: Scalars, front: FrontValues) -> ClosureRows:
        rows = ClosureRows.empty()
        rows.residual[0] = front.p - s.p_b  # the needle pressure continues the film's
        rows.d_pR[0] = 1.0
        rows.set_partial(0, "p_b", -1.0)
        self._fix(rows, 1, "dp", 0.0, s)
        self._fix(rows, 2, "R", self.r_inlet, s)
        self._fix(rows, 3, "Rdot", 0.0, s)
        self._law_row(rows, 4, self.law, s, front)
        return rows


def _jump_rows(rows: ClosureRows, i: int, s, front, Gamma, H, f2, df2_dRdot) -> None:
    """p(R+) - p_b = -dp and dp = 2 Gamma (1 + f2) / b + H / R, in rows i and i+1."""
    bR, R = front.b, s.R
    rows.residual[i] = front.p - s.p_b + s.dp
    rows.d_pR[i] = 1.0
    rows.set_partial(i, "p_b", -1.0)
    rows.set_partial(i, "dp", 1.0)
    j = i + 1
    rows.residual[j] = s.dp - 2 * Gamma * (1 + f2) / bR - H / R
    rows.d_bR[j] = 2 * Gamma * (1 + f2) / bR**2
    rows.set_partial(j, "dp", 1.0)
    rows.set_partial(j, "R", H / R**2)
    rows.set_partial(j, "Rdot", -2 * Gamma * df2_dRdot / bR)


class BubbleClosure(_Closure):
    """A growing gas bubble: the paper's kinematic and dynamic front conditions."""

    def __init__(self, Gamma: float, C: float, H: float, law: InjectionLaw):
        self.Gamma, self.C, self.H, self.law = Gamma, C, H, law
        self.has_jump = Gamma > 0 or H > 0

    def residual(self, s: Scalars, front: FrontValues) -> ClosureRows:
        rows = ClosureRows.empty()
        Rdot = s.Rdot
        f1, df1 = film_factor(self.C * Rdot)
        f2, df2 = pressure_factor(self.C * Rdot)
        _jump_rows(rows, 0, s, front, self.Gamma, self.H, f2, df2 * self.C)
        # kinematic, integrated over the step so that gas volume is conserved exactly:
        #   sigma(R) dt = int_{R_n}^{R} b_prev omega dr - f1 b(R) int_{R_n}^{R} omega dr
        # (-> sigma(R) = omega b (1 - f1) Rdot as dt -> 0, the paper's condition); under BDF2
        # dt is dt_eff and the swept gap and area are the stencil's combinations over R_n and
        # R_{n-1} (femcell.physics.film, Film._swept)
        bR, dt = front.b, self.step.stencil.dt_eff
        gap, area = front.swept_gap, front.swept_area
        rows.residual[2] = front.sigma - (gap - f1 * bR * area) / dt
        rows.d_sigmaR[2] = 1.0
        rows.d_bR[2] = f1 * area / dt
        rows.set_partial(2, "Rdot", df1 * self.C * bR * area / dt)
        rows.set_partial(2, "R", -(front.dswept_gap_dR - f1 * bR * front.dswept_area_dR) / dt)
        # the time stencil (backward Euler or BDF2) for the front position
        rows.residual[3] = Rdot - (s.R - self._previous_R()) / dt
        rows.set_partial(3, "Rdot", 1.0)
        rows.set_partial(3, "R", -1.0 / dt)
        self._law_row(rows, 4, self.law, s, front)
        return rows


class QuasiSteadyClosure(_Closure):
    """Front fixed at ``R``; impose the bubble pressure (``control='p_b'``) or the flux."""

    def __init__(self, R: float, Gamma: float, H: float, control: str = "p_b", value: float = 0.0):
        if control not in ("p_b", "Q"):
            raise ValueError(f"control = {control!r}: must be 'p_b' or 'Q'")
        self.R, self.Gamma, self.H, self.control, self.value = R, Gamma, H, control, value
        self.has_jump = Gamma > 0 or H > 0

    def residual(self, s: Scalars, front: FrontValues) -> ClosureRows:
        rows = ClosureRows.empty()
        _jump_rows(rows, 0, s, front, self.Gamma, self.H, 0.0, 0.0)
        self._fix(rows, 2, "R", self.R, s)
        self._fix(rows, 3, "Rdot", 0.0, s)
        self._fix(rows, 4, self.control, self.value, s)
        return rows
