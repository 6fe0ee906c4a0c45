"""The volume ledger of a run: where the injected fluid went, checked at every step.

Two-phase: the front leaves films of thickness m = f1(C Rdot) b(R) on the walls it sweeps; the
gas volume is the gap volume inside R less those films, and it must grow by what was injected,
int (Q + d Psi/dt) dt, where Psi = int_0^Rout w omega dr is the change of the whole gap's volume
(booked by the injection law for a compressible slab, nu < 1/2; zero for the incompressible one,
where its discrete value is the ``volume_defect``). Single-phase: the liquid injected, Q0,
leaves at the rim (Q_out) or stays in the gap (its volume grows by dV/dt). The relative
imbalance is each step's ``volume_error``; the films' thickness profile (``m_nodes``) is written
with the film profiles.

Under BDF2 (``numerics.integrator = "bdf2"``) the injected volume, the films' volume and dV/dt
are integrated with the step's own stencil (:mod:`femcell.physics.integrator`), the quadrature
the discrete equations conserve exactly; ``int Q dt`` summed plainly would show the method's
quadrature error (17% on ``syringe``) instead of the balance. With backward Euler (no stencil
given) every number is as before.
"""

from __future__ import annotations

import numpy as np

from ..coupling.model import Model
from ..physics.integrator import Stencil
from ..physics.state import CoupledState

__all__ = ["VolumeLedger"]

_TINY = 1e-300  # keeps the relative errors finite for an empty bubble or no injection


class VolumeLedger:
    """Films deposited, gas volume and volume balance of one run (restartable)."""

    def __init__(self, model: Model):
        self.model = model
        self.law = model.law  # the injection's parameters (two-phase or not, Q0)
        self.m_nodes = np.zeros(model.film.N)  # residual films left behind the front
        self.film_volume = 0.0  # their volume, accumulated exactly as the front condition does
        self.gas_volume0: float | None = None
        self.injected = 0.0
        # the values one step back, for a BDF2 stencil's combination
        self.injected_prev, self.film_volume_prev = 0.0, 0.0

    def start(self, state: CoupledState) -> None:
        """Take the initial gas volume (two-phase; kept when restarting)."""
        if self.law.two_phase and self.gas_volume0 is None:
            self.gas_volume0 = self.gas_volume(state)

    def gas_volume(self, state: CoupledState) -> float:
        R = state.R
        return self.model.enclosed_gap_volume(state, R) - self.film_volume

    def deposit(
        self,
        prev: CoupledState,
        state: CoupledState,
        stencil: Stencil | None = None,
        older: CoupledState | None = None,
    ) -> None:
        """Films of thickness m stay on the walls the front swept from prev to state (a BDF2
        ``stencil`` with the state before prev, ``older``: as the front condition books them)."""
        if not self.law.two_phase:
            return
        R0, R1 = prev.R, state.R
        film = self.model.film
        if stencil is not None and stencil.order == 2:
            self.film_volume_prev, self.film_volume = (
                self.film_volume,
                self._bdf2_films(stencil, state, (prev, older)),
            )
        if R1 <= R0:
            return
        m = self.model.deposited_film(state)
        if stencil is None or stencil.order == 1:
            self.film_volume_prev = self.film_volume
            self.film_volume += m * (film.enclosed_area(R1) - film.enclosed_area(R0))
        r = film.line.r
        self.m_nodes[(r > R0) & (r <= R1)] = m

    def _bdf2_films(self, stencil: Stencil, state: CoupledState, previous) -> float:
        """F = sum c_k F_k + m (A(R) - sum c_k A(R_k)) with A the enclosed area: the films'
        volume the BDF2 front condition deposits (m only while the front advances)."""
        area = self.model.film.enclosed_area
        swept = area(state.R) - stencil.combine([area(s.R) for s in previous])
        m = self.model.deposited_film(state)  # f1 = 0 unless the front advances
        return stencil.combine([self.film_volume, self.film_volume_prev]) + m * swept

    def balance(
        self,
        prev: CoupledState,
        state: CoupledState,
        dt: float,
        Q_out: float,
        stencil: Stencil | None = None,
        older: CoupledState | None = None,
    ) -> float:
        """The relative volume error of the step prev -> state (two-phase: books the gas
        injected over the step, so call it once per accepted step; a BDF2 ``stencil`` with the
        state before prev, ``older``, integrates as the step did)."""
        model = self.model
        bdf2 = stencil is not None and stencil.order == 2
        if self.law.two_phase:
            book = model.film.book_gap_volume  # the injection law's flux is Q + d Psi/dt
            if bdf2:
                injected = stencil.combine([self.injected, self.injected_prev])
                self.injected_prev = self.injected
                self.injected = injected + stencil.dt_eff * state.Q
                if book:
                    psi_prev = stencil.combine(
                        [self.volume_defect(prev), self.volume_defect(older)]
                    )
                    self.injected += self.volume_defect(state) - psi_prev
            else:
                self.injected_prev = self.injected
                self.injected += state.Q * dt
                if book:
                    self.injected += self.volume_defect(state) - self.volume_defect(prev)
            gas = self.gas_volume(state)
            return (gas - self.gas_volume0 - self.injected) / max(gas, _TINY)
        Rout = model.film.line.Rout
        if bdf2:
            volumes = [model.enclosed_gap_volume(s, Rout) for s in (prev, older)]
            dV = (
                model.enclosed_gap_volume(state, Rout) - stencil.combine(volumes)
            ) / stencil.dt_eff
        else:
            dV = (
                model.enclosed_gap_volume(state, Rout) - model.enclosed_gap_volume(prev, Rout)
            ) / dt
        Q0 = self.law.Q0
        return (Q0 - Q_out - dV) / max(Q0, _TINY)

    def volume_defect(self, state: CoupledState) -> float:
        """The change of the whole gap's volume, Psi = int_0^Rout w omega dr: zero for the
        confined incompressible slab, so its discrete value is slab discretisation error (the
        quadrature of the singular forcing); the gas-volume error of a two-phase run equals it.
        For a compressible slab (nu < 1/2) it is physical, and booked in the injected volume."""
        Rout = self.model.film.line.Rout
        return float(
            self.model.enclosed_gap_volume(state, Rout) - self.model.film.enclosed_area(Rout)
        )

    def checkpoint(self) -> dict:
        return dict(
            m_nodes=self.m_nodes,
            injected=self.injected,
            film_volume=self.film_volume,
            injected_prev=self.injected_prev,
            film_volume_prev=self.film_volume_prev,
            gas_volume0=-1.0 if self.gas_volume0 is None else self.gas_volume0,
        )

    def restore(self, ck: dict) -> None:
        self.m_nodes, self.injected = np.array(ck["m_nodes"]), float(ck["injected"])
        self.film_volume = float(ck.get("film_volume", 0.0))
        self.injected_prev = float(ck.get("injected_prev", self.injected))
        self.film_volume_prev = float(ck.get("film_volume_prev", self.film_volume))
        self.gas_volume0 = None if ck["gas_volume0"] < 0 else float(ck["gas_volume0"])
