"""How a Newton solve of one step ends: its report, or the failure the stepper retries.

Kept apart from :mod:`femcell.coupling.problem` (which builds on the finite-element slab) so
that a model without a slab (:mod:`femcell.coupling.rigid`) and the stepper that catches the
failure import no finite-element code.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ConvergenceFailure", "SolveInfo"]


class ConvergenceFailure(RuntimeError):
    """Newton did not converge; ``reason`` is the PETSc converged reason name."""

    def __init__(self, reason: str, iterations: int, detail: str = ""):
        self.reason, self.iterations = reason, iterations
        super().__init__(
            f"SNES {reason} after {iterations} iterations{': ' + detail if detail else ''}"
        )


@dataclass
class SolveInfo:
    iterations: int
    reason: str
    residual_norm: float
