"""The accuracy presets of ``numerics.preset`` and the integrators they are tuned for.

Pure data (no imports beyond typing): :mod:`femcell.config.schema` fills a scene's numerics
from these tables.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "BDF2_PRESETS",
    "DEFAULT_INTEGRATOR",
    "DT_UNCAPPED",
    "INTEGRATORS",
    "PRESETS",
    "PRESET_TABLES",
]

#: Time integrators (``numerics.integrator``, :mod:`femcell.physics.integrator`).
INTEGRATORS = ("be", "bdf2")
#: Accuracy presets (``numerics.preset``): the numerics keys each sets; keys given explicitly
#: in the scene or on the command line override them. "default" is the plain defaults. The
#: measured error and time of each are in the README ("Speed and accuracy") and
#: benchmarks/speed_accuracy.py.
PRESETS: dict[str, dict[str, Any]] = {
    "fast": dict(h_surface=0.2, step_tol=2e-2, dt_max=0.5),
    "default": {},
    "accurate": dict(step_tol=1e-3),  # the time step dominates the error (README)
}
#: dt_max of a BDF2 run: longer than any run, i.e. no cap; the step is bounded by its error
#: estimate (and t_end) alone. The events need none: choke and escape shorten the step that
#: crosses them onto the threshold, and the steady test looks at the rate over one step.
DT_UNCAPPED = 1e6
#: The presets of ``numerics.integrator = "bdf2"`` (same keys; the README's speed-accuracy
#: table shows what each reaches).
BDF2_PRESETS: dict[str, dict[str, Any]] = {
    "fast": dict(h_surface=0.2, step_tol=2e-2, dt_max=DT_UNCAPPED),
    "default": dict(step_tol=5e-3, dt_max=DT_UNCAPPED),
    "accurate": dict(step_tol=1e-3, dt_max=DT_UNCAPPED),
}
#: The integrator of a scene that names none: BDF2 reaches backward Euler's accuracy in far
#: fewer steps (README "Speed and accuracy"); ``numerics.integrator = "be"`` keeps BE.
DEFAULT_INTEGRATOR = "bdf2"
PRESET_TABLES = {"be": PRESETS, "bdf2": BDF2_PRESETS}
