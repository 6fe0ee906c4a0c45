"""The volume ledger of a run: where the injected fluid went, checked at every step.

Two-phase: the front leaves films of thickness m = f1(C Rdot) b(R) on the walls it sweeps; the
gas volume is the gap volume inside R less those films, and it must grow by what was injected,
int (Q + d Psi/dt) dt, where Psi = int_0^Rout w omega dr is the change of the whole gap's volume
(booked by the injection law for a compressible slab, nu < 1/2; zero for the incompressible one,
where its discrete value is the ``volume_defect``). Single-phase: the liquid injected, Q0,
leaves at the rim (Q_out) or stays in the gap (its volume grows by dV/dt). The relative
imbalance is each step's ``volume_error``; the films' thickness profile (``m_nodes``) is written
with the film profiles.
"""

from __future__ import annotations

import numpy as np

from ..coupling.model import Model
from ..physics.state import CoupledState

__all__ = ["VolumeLedger"]

_TINY = 1e-300  # keeps the relative errors finite for an empty bubble or no injection


class VolumeLedger:
    """Films deposited, gas volume and volume balance of one run (restartable)."""

    def __init__(self, model: Model):
        self.model = model
        self.scene = model.scene
        self.m_nodes = np.zeros(model.film.N)  # residual films left behind the front
        self.film_volume = 0.0  # their volume, accumulated exactly as the front condition does
        self.gas_volume0: float | None = None
        self.injected = 0.0

    def start(self, state: CoupledState) -> None:
        """Take the initial gas volume (two-phase; kept when restarting)."""
        if self.scene.two_phase and self.gas_volume0 is None:
            self.gas_volume0 = self.gas_volume(state)

    def gas_volume(self, state: CoupledState) -> float:
        R = state.R
        return self.model.enclosed_gap_volume(state, R) - self.film_volume

    def deposit(self, prev: CoupledState, state: CoupledState) -> None:
        """Films of thickness m stay on the walls the front swept from prev to state."""
        if not self.scene.two_phase:
            return
        R0, R1 = prev.R, state.R
        if R1 <= R0:
            return
        m = self.model.deposited_film(state)
        film = self.model.film
        self.film_volume += m * (film.enclosed_area(R1) - film.enclosed_area(R0))
        r = film.line.r
        self.m_nodes[(r > R0) & (r <= R1)] = m

    def balance(self, prev: CoupledState, state: CoupledState, dt: float, Q_out: float) -> float:
        """The relative volume error of the step prev -> state (two-phase: books the gas
        injected over the step, so call it once per accepted step)."""
        model = self.model
        if self.scene.two_phase:
            self.injected += state.Q * dt
            if model.film.book_gap_volume:  # the injection law's flux is Q + d Psi/dt
                self.injected += self.volume_defect(state) - self.volume_defect(prev)
            gas = self.gas_volume(state)
            return (gas - self.gas_volume0 - self.injected) / max(gas, _TINY)
        Rout = model.film.line.Rout
        dV = (model.enclosed_gap_volume(state, Rout) - model.enclosed_gap_volume(prev, Rout)) / dt
        Q0 = self.scene.injection.Q0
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
            gas_volume0=-1.0 if self.gas_volume0 is None else self.gas_volume0,
        )

    def restore(self, ck: dict) -> None:
        self.m_nodes, self.injected = np.array(ck["m_nodes"]), float(ck["injected"])
        self.film_volume = float(ck.get("film_volume", 0.0))
        self.gas_volume0 = None if ck["gas_volume0"] < 0 else float(ck["gas_volume0"])
