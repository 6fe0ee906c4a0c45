"""The coupled unknowns by name, and the one place that knows how they are laid out.

Besides the film pressure p at the N bottom P2 nodes, every scene carries the same named scalar
unknowns (:class:`Scalars`); what a scene models decides which closure equations hold them (see
:mod:`femcell.physics.front`). The film's Newton vector is y = (p, scalars) in the order of the
fields of :class:`Scalars`; :class:`StateLayout` alone turns names into positions in y, so
adding an unknown means adding a field to :class:`Scalars` (and the closure equation that holds
it), nothing else.

:class:`CoupledState` is the whole coupled state at one time: the film pressure, the scalars and
the slab's surface trace w_h (the slab itself has no memory, it is solved from the load).
"""

from __future__ import annotations

from dataclasses import astuple, dataclass, fields, replace

import numpy as np

__all__ = ["Scalars", "CoupledState", "StateLayout", "SCALAR_NAMES", "scalar_index"]


@dataclass(frozen=True)
class Scalars:
    """The scalar unknowns: front position R and speed Rdot, bubble (or inlet) pressure p_b,
    the liquid outflow Q (= rate of change of gas volume) and the pressure jump dp at the
    front."""

    R: float = 0.0
    Rdot: float = 0.0
    p_b: float = 0.0
    Q: float = 0.0
    dp: float = 0.0

    def to_array(self) -> np.ndarray:
        return np.array(astuple(self), dtype=float)

    @classmethod
    def from_array(cls, values) -> Scalars:
        values = np.asarray(values, dtype=float).ravel()
        if values.size != len(SCALAR_NAMES):
            raise ValueError(f"scalars: {values.size} values, expected {len(SCALAR_NAMES)}")
        return cls(*(float(v) for v in values))

    def replace(self, **changes) -> Scalars:
        return replace(self, **changes)


SCALAR_NAMES: tuple[str, ...] = tuple(f.name for f in fields(Scalars))
_SCALAR_INDEX = {name: k for k, name in enumerate(SCALAR_NAMES)}


def scalar_index(name: str) -> int:
    """Position of a scalar among the scalars (the closure's columns)."""
    return _SCALAR_INDEX[name]


@dataclass(frozen=True)
class CoupledState:
    """The coupled state at time t: film pressure p, the scalars and the slab trace w_h."""

    t: float
    p: np.ndarray
    scalars: Scalars
    w: np.ndarray  # finite-element part of the surface deflection at the bottom nodes

    @property
    def R(self) -> float:
        return self.scalars.R

    @property
    def Rdot(self) -> float:
        return self.scalars.Rdot

    @property
    def p_b(self) -> float:
        return self.scalars.p_b

    @property
    def Q(self) -> float:
        return self.scalars.Q

    @property
    def dp(self) -> float:
        return self.scalars.dp


class StateLayout:
    """Where the film unknowns sit in y = (p at the N nodes, scalars in :data:`SCALAR_NAMES`
    order)."""

    def __init__(self, num_nodes: int):
        self.N = int(num_nodes)
        self.num_scalars = len(SCALAR_NAMES)
        self.size = self.N + self.num_scalars
        self.pressure_slice = slice(0, self.N)
        self.scalar_slice = slice(self.N, self.size)

    def index(self, name: str) -> int:
        """Position of scalar ``name`` in y."""
        return self.N + _SCALAR_INDEX[name]

    def pressure(self, y: np.ndarray) -> np.ndarray:
        return y[self.pressure_slice]

    def scalars(self, y: np.ndarray) -> Scalars:
        return Scalars.from_array(y[self.scalar_slice])

    def value(self, y: np.ndarray, name: str) -> float:
        return float(y[self.index(name)])

    def pack(self, p: np.ndarray, scalars: Scalars) -> np.ndarray:
        """y from its parts."""
        return np.concatenate([np.asarray(p, dtype=float), scalars.to_array()])

    def vector(self, state: CoupledState) -> np.ndarray:
        return self.pack(state.p, state.scalars)

    def state(self, y: np.ndarray, t: float, w: np.ndarray) -> CoupledState:
        """The coupled state holding y (copied) and the trace w at time t."""
        return CoupledState(t=t, p=self.pressure(y).copy(), scalars=self.scalars(y), w=w)
