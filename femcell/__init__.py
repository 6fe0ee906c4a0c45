"""femcell: finite-element solver for gas or liquid injection into soft-walled Hele-Shaw cells.

The public API, imported lazily so that ``import femcell`` stays instant (dolfinx and PETSc load
on first use):

* scenes: :class:`Scene`, :func:`load_scene`, :func:`scene_from_physical`,
  :class:`PhysicalParameters`, :class:`SceneError` (bad input, raised before any solver starts)
* running: :class:`Simulation` (a time-dependent run, in memory or into a run directory:
  ``.run()``, or ``.step()`` / ``.advance(t)`` to drive it; pass :class:`RunObserver`
  subclasses to watch or stop it, told each :class:`AcceptedStep`), :func:`run`
  (``Simulation(scene, out, **kw).run()``), :func:`choking_threshold` (single-phase critical
  flux), :func:`compressibility_number` (C = 4 Q0 V0 / (Rout^2 p_a) of a compressible scene)
* results: :class:`RunResult` (scene, outcome, summary, series, diagnostics, profiles, slab
  fields, plots, export) from a run or from a run directory, :func:`load`;
  :func:`save_run_plots`
* the slab alone: :func:`surface_deflection`, :class:`Slab`, :class:`MeshParams`,
  :func:`create_mesh`
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "Scene": "config.scene",
    "SceneError": "config.validation",
    "PhysicalParameters": "config.units",
    "load_scene": "config.toml_io",
    "scene_from_physical": "config.scene",
    "bundled_scenes": "config.toml_io",
    "Simulation": "simulation",
    "StepReport": "simulation",
    "run": "simulation",
    "RunObserver": "stepping.observers",
    "AcceptedStep": "stepping.observers",
    "RunResult": "io.run_result",
    "Profiles": "io.run_result",
    "load": "io.run_result",
    "choking_threshold": "studies.threshold",
    "compressibility_number": "physics.compressibility",
    "save_run_plots": "io.plotting",
    "surface_deflection": "fem.slab",
    "Slab": "fem.slab",
    "MeshParams": "fem.mesh",
    "create_mesh": "fem.mesh",
    "Model": "coupling.model",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'femcell' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
