"""Studies built on the solver, each returning a typed result with ``to_json()``.

* :mod:`.threshold`: the single-phase choking threshold (:func:`choking_threshold`,
  :class:`ThresholdResult`);
* :mod:`.quasisteady`: quasi-steady solutions and the largest flux (:func:`max_flux`,
  :class:`MaxFlux`, :func:`quasi_steady_branch`, :class:`QuasiSteadyBranch`);
* :mod:`.travelling`: the travelling-wave front (:func:`travelling_wave`, :class:`WaveResult`,
  :func:`wave_branch`, :class:`WaveBranch`);
* :mod:`.sweep`: a scene over the values of one parameter on an mpi4py.futures pool
  (:func:`sweep`, :class:`SweepResult`);
* :mod:`.phase`: the outcome over a grid of two parameters and its boundary
  (:func:`phase_diagram`, :class:`PhaseResult`);
* :mod:`.reduced`: the reduced model on travelling-wave tables.

The names are imported from their modules (this package imports none of them itself, so that
``import femcell.studies.sweep`` does not load dolfinx).
"""
