"""femcell: finite-element solver for gas or liquid injection into soft-walled Hele-Shaw cells.

The public API, imported lazily so that ``import femcell`` stays instant (dolfinx and PETSc load
on first use). Everything a user script, a demo or a benchmark needs is here; deeper modules
(``femcell.io.fields``, ``femcell.coupling``, ...) are the implementation.

* scenes: :class:`Scene`, :func:`load_scene`, :func:`save_scene`, :func:`bundled_scenes`,
  :func:`scene_from_physical`, :class:`PhysicalParameters`, :class:`SceneError` (bad input,
  raised before any solver starts), :func:`compressibility_number`
* running: :class:`Simulation` (a time-dependent run, in memory or into a run directory:
  ``.run()``, or ``.step()`` -> :class:`StepReport` / ``.advance(t)`` to drive it; pass
  :class:`RunObserver` subclasses to watch or stop it, told each :class:`AcceptedStep`),
  :func:`run` (``Simulation(scene, out, **kw).run()``), :func:`quiet_compilers` (keep the JIT's
  compiler chatter out of a script's log)
* results: :class:`RunResult` (scene, outcome, summary, series, diagnostics, :class:`Profiles`,
  slab fields, plots, export) from a run or from a run directory, :func:`load`;
  :func:`plot_profiles` and :func:`plot_series` draw one or several runs into your own axes
* studies, each returning a typed result with ``to_json()``: :func:`choking_threshold` ->
  :class:`ThresholdResult`; :func:`max_flux` -> :class:`MaxFlux` (:class:`FluxStudy` for many
  gaps on one mesh) and :func:`quasi_steady_branch` -> :class:`QuasiSteadyBranch`;
  :func:`travelling_wave` -> :class:`WaveResult` (of :class:`WaveParams`) and
  :func:`wave_branch` -> :class:`WaveBranch` (on a strip from :func:`strip_for`);
  :func:`phase_diagram` -> :class:`PhaseResult`; :func:`sweep` -> :class:`SweepResult`
* the reduced model on travelling-wave tables: :func:`front_table` -> :class:`FrontTable`,
  :func:`bulge_table` -> :class:`BulgeTable`, :func:`run_reduced` (R(t) of a scene),
  :func:`infer_flux` (the flux Q(t) read back from a measured R(t))
* closed forms the paper compares with: :func:`rigid_pressure`, :func:`rigid_bubble_radius`
  (the rigid cell), :func:`film_factor` (the residual film fraction f1(Ca))
* the slab alone: :func:`surface_deflection`, :class:`Slab`, :class:`MeshParams`,
  :func:`create_mesh`, :class:`Model`
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

# name -> the module (below femcell) that defines it. The stability helper's branch adds
# "stability" and "StabilityResult" (femcell.stability, issue 23); the coordinator merges them.
_EXPORTS = {
    # scenes
    "Scene": "config.scene",
    "SceneError": "config.validation",
    "PhysicalParameters": "config.units",
    "load_scene": "config.toml_io",
    "save_scene": "config.toml_io",
    "scene_from_physical": "config.scene",
    "bundled_scenes": "config.toml_io",
    "compressibility_number": "physics.compressibility",
    # running
    "Simulation": "simulation",
    "StepReport": "simulation",
    "run": "simulation",
    "RunObserver": "stepping.observers",
    "AcceptedStep": "stepping.observers",
    "quiet_compilers": "io.progress",
    # results
    "RunResult": "io.run_result",
    "Profiles": "io.run_result",
    "load": "io.run_result",
    "plot_profiles": "io.plotting",
    "plot_series": "io.plotting",
    # studies
    "choking_threshold": "studies.threshold",
    "ThresholdResult": "studies.threshold",
    "max_flux": "studies.quasisteady",
    "MaxFlux": "studies.quasisteady",
    "FluxStudy": "studies.quasisteady",
    "quasi_steady_branch": "studies.quasisteady",
    "QuasiSteadyBranch": "studies.quasisteady",
    "travelling_wave": "studies.travelling",
    "wave_branch": "studies.travelling",
    "strip_for": "studies.travelling",
    "WaveResult": "studies.travelling",
    "WaveBranch": "studies.travelling",
    "WaveParams": "studies.travelling",
    "phase_diagram": "studies.phase",
    "PhaseResult": "studies.phase",
    "sweep": "studies.sweep",
    "SweepResult": "studies.sweep",
    # the reduced model
    "front_table": "studies.reduced",
    "FrontTable": "studies.reduced",
    "bulge_table": "studies.reduced",
    "BulgeTable": "studies.reduced",
    "run_reduced": "studies.reduced",
    "infer_flux": "studies.reduced",
    # closed forms
    "rigid_pressure": "fem.analytic",
    "rigid_bubble_radius": "fem.analytic",
    "film_factor": "physics.front",
    # the slab alone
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
