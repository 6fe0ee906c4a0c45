"""When a run writes what, counted in accepted steps (the scene's ``[output]`` section).

Profiles and checkpoints are written every n-th step and at the end; slab fields every n-th
step, and the final fields once at the end (``fields_every = 0``: only those).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..config.schema import Output

__all__ = ["OutputSchedule"]


def _every(n: int, step: int) -> bool:
    return n > 0 and step % n == 0


@dataclass(frozen=True)
class OutputSchedule:
    """What is due after accepted step number ``step`` (``final``: the run's last step)."""

    output: Output

    def profile(self, step: int, final: bool) -> bool:
        return final or _every(self.output.profiles_every, step)

    def fields(self, step: int, final: bool) -> bool:
        """Intermediate fields (the final ones are written apart, always)."""
        return not final and _every(self.output.fields_every, step)

    def checkpoint(self, step: int, final: bool) -> bool:
        return final or _every(self.output.checkpoint_every, step)
