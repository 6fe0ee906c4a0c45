"""One piece of a phase diagram's boundary: a bracket on a grid edge, narrowed by bisection.

A grid edge (or a step of a requested line) whose two ends finished with different outcomes
holds the boundary. Each bisection runs the bracket's midpoint and keeps the half whose ends
still disagree; the boundary point is the midpoint of the last bracket, within half its width.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Boundary"]


@dataclass
class Boundary:
    """A grid edge with different outcomes at its ends, bisected along one key."""

    along: str  # "x" or "y": the key that varies along the edge
    fixed: float  # the other key's value
    lo: float
    hi: float
    outcome_lo: str
    outcome_hi: str
    runs: int = 0
    active: bool = True
    # the grid edge (or the step of a requested line) the bracket lies in: [lo, hi] at the start
    edge_lo: float | None = None
    edge_hi: float | None = None
    # the step tolerance of the runs at the bracket's ends (None: the scene's own) and what the
    # confirmation did to it ("": none; "kept", "moved", "new": studies.phase.confirm)
    step_tol: float | None = None
    confirm: str = ""

    def __post_init__(self):
        self.edge_lo = self.lo if self.edge_lo is None else self.edge_lo
        self.edge_hi = self.hi if self.edge_hi is None else self.edge_hi

    @property
    def edge(self) -> tuple[str, float, float, float]:
        """The grid edge (or line step) it lies in: (along, fixed, lo, hi)."""
        return (self.along, self.fixed, self.edge_lo, self.edge_hi)

    @property
    def mid(self) -> float:
        return 0.5 * (self.lo + self.hi)

    def point(self, v: float) -> tuple[float, float]:
        """(x, y) of the value v along the edge."""
        return (v, self.fixed) if self.along == "x" else (self.fixed, v)

    def as_point(self) -> dict:
        """The boundary point as the picture and the line reports take it: (x, y) at the
        bracket's midpoint, the key bisected, the other key's value, the bracket, the outcomes."""
        x, y = self.point(self.mid)
        keys = ("along", "fixed", "lo", "hi", "outcome_lo", "outcome_hi")
        return dict(x=x, y=y, **{k: getattr(self, k) for k in keys})

    def narrow(self, outcome: str) -> None:
        """Keep the half whose ends still disagree (stop at a third outcome)."""
        if outcome == self.outcome_lo:
            self.lo = self.mid
        elif outcome == self.outcome_hi:
            self.hi = self.mid
        else:
            self.active = False
