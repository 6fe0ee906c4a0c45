"""Numbers derived from a scene that say what it will do (``femcell show`` prints them).

Pure Python (no dolfinx, PETSc or numpy), so that ``femcell show`` answers instantly.
"""

from __future__ import annotations

from typing import Any

from .scene import Scene
from .units import DERIVED_KEYS, PhysicalParameters

__all__ = ["CHOKING_Q_OVER_ROUT", "compressibility_number", "derived_numbers", "si_numbers"]

# The single-phase choking threshold Q0/Rout measured by femcell (README, "Verification": h = 0.1
# and 0.05 by bisection on time-dependent runs at Rout = 20; the paper quotes about 1.4).
CHOKING_Q_OVER_ROUT = 1.3656
# The non-dimensional numbers of an SI scene, in the order `femcell show` prints them.
_SI_NUMBERS = ("Rout", "Q0", "Gamma", "C", "H", "p_a", "V0", "Rinit", "t_end")


def compressibility_number(scene: Scene) -> float | None:
    """C = 4 Q0 V0 / (Rout^2 p_a) = 2 Q0 V0 / (V_cell p_a) of a compressible scene (None
    otherwise): the relative gas compression per unit bubble pressure over the time the bubble
    takes to fill the cell, measuring how far the injected flux departs from Q0. The second
    form is computed, so a planar cell (V_cell = Rout^2) means the same; see
    :mod:`femcell.physics.compressibility`."""
    if not scene.compressible:
        return None
    i = scene.injection
    return 2.0 * i.Q0 * scene.V0 / (scene.cell_volume * i.p_a)


def si_numbers(scene: Scene) -> dict[str, float | None]:
    """The non-dimensional values a scene's ``[physical]`` table converts to, as the scene
    holds them: ``V0`` resolved (the law's default unless given; None for the incompressible
    laws), ``Rinit`` and ``t_end`` as given in SI or else the scene's. ``C`` is the film's
    capillary-number factor (``bubble.C``), not the compressibility number."""
    values = {}
    for dotted, name in DERIVED_KEYS.items():
        section, key = dotted.split(".")
        values[name] = (
            scene.V0 if dotted == "injection.V0" else getattr(getattr(scene, section), key)
        )
    return {name: values[name] for name in _SI_NUMBERS}


def derived_numbers(scene: Scene) -> dict[str, Any]:
    """The numbers that say what a scene will do, beyond its inputs.

    Returns:
        ``Q0_over_Rout`` and the single-phase threshold it compares with; for compressible
        scenes ``V0`` and the compressibility number ``compressibility``; for SI scenes the
        time, pressure and flux scales, ``t_end_s`` and ``nondimensional`` (:func:`si_numbers`).
    """
    out: dict[str, Any] = {
        "Q0_over_Rout": scene.injection.Q0 / scene.cell.Rout,
        "choking_threshold_Q0_over_Rout": CHOKING_Q_OVER_ROUT,
    }
    if scene.compressible:
        out.update(V0=scene.V0, compressibility=compressibility_number(scene))
    physical = getattr(scene, "physical", None)
    if isinstance(physical, PhysicalParameters):
        scales = physical.scales()
        out.update(
            time_scale_s=scales["time_s"],
            pressure_scale_Pa=scales["pressure_Pa"],
            flux_scale_ml_per_min=scales["flux_m3_per_s"] * 6e7,
            t_end_s=scene.stopping.t_end * scales["time_s"],
            nondimensional=si_numbers(scene),
        )
    return out
