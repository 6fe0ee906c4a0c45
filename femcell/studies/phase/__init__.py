"""Phase diagrams: the outcome of a scene over a grid of two parameters, and its boundary.

``femcell phase-diagram SCENE --x KEY=a:b:n --y KEY=a:b:n --out DIR`` runs the scene at every
point of the n_x x n_y grid (``np.linspace(a, b, n)`` on each axis), each point a run directory
``DIR/<x>=<value>_<y>=<value>/``, and then refines the boundary between outcomes: every grid
edge whose two ends finished with different outcomes (choked and escaped, say) is bisected
``refine`` times, one run at its midpoint per level, keeping the half whose ends still
disagree. A refined edge gives one boundary point (the midpoint of its last bracket, within
half the bracket's width), so the extra runs are at most ``refine`` times the number of
disagreeing edges. A requested line between grid lines (``lines``: ``--report-at
injection.Q0=29`` on a grid of Q0 = 26, 28, ...) is run at the other key's grid values and each
change on it bisected ``refine`` times the same way (runs of kind ``line``), so the boundary
there is measured rather than read off the straight links between the grid rows' points.
Finally, with ``confirm_step_tol``, the runs that place the boundary are repeated at that tighter
step tolerance and the brackets moved where an outcome changed (:mod:`.confirm`).

Resumable: a point whose directory holds a finished run of the same scene (its summary.json has
a final outcome, :data:`femcell.io.rundir.FINISHED`) is read, not run again; an interrupted,
running or failed one is run again (resumed from its checkpoint where the worker can,
:func:`run_point`). A directory holding a run of another scene is refused before anything runs.

The modules, in the order the data flows:

* :mod:`.grid`: the axes and which grid points are valid scenes;
* :mod:`.boundary`: a bracket of the boundary on one grid edge (:class:`Boundary`);
* :mod:`.links`, :mod:`.lines`: the boundary as a polyline, and where it crosses a line;
* :mod:`.result`: :class:`PhaseResult`, every run's row and the brackets, and its summary;
* :mod:`.points`, :mod:`.runner`: one point's scene, directory and row; who runs the points
  (:class:`PoolRunner`: the sweep engine's mpi4py.futures pool; tests inject a fake);
* :mod:`.confirm`: the confirmation at a tighter step tolerance;
* :mod:`.study`: :func:`phase_diagram`, the grid, the bisection and the requested lines;
* :mod:`.tables`, :mod:`.plot`: phase.csv, boundary.csv, phase_summary.json and phase.png;
* :mod:`.quasisteady`: the quasi-steady choking boundary drawn on (Rinit, Q0) diagrams.
"""

from __future__ import annotations

from .boundary import Boundary
from .confirm import CONFIRM_STEP_TOL, confirm_tolerance, confirmation_line, why_not_confirmed
from .grid import (
    INVALID,
    Axis,
    check_axes,
    grid_errors,
    grid_points,
    invalid_lines,
    parse_axis,
    scene_errors,
)
from .lines import describe, parse_report_at
from .links import boundary_links, boundary_segments
from .plot import OUTCOME_COLOURS, draw_diagram, plot_phase
from .points import point_dir, point_scene, read_point, refuse_other_runs
from .quasisteady import (
    QS_COLUMNS,
    max_flux_point,
    quasisteady_applies,
    quasisteady_gaps,
    quasisteady_points,
    read_quasisteady,
    submit_quasisteady,
    write_quasisteady,
)
from .result import PhaseResult, boundary_report, changes_along, scene_errors_lines
from .runner import PoolRunner, Runner, run_point
from .study import phase_diagram
from .tables import BOUNDARY_COLUMNS, PHASE_COLUMNS, write_summary, write_tables

__all__ = [
    "phase_diagram",
    "PhaseResult",
    "Axis",
    "Boundary",
    "parse_axis",
    "check_axes",
    "grid_points",
    "INVALID",
    "PHASE_COLUMNS",
    "BOUNDARY_COLUMNS",
    "CONFIRM_STEP_TOL",
    "Runner",
    "PoolRunner",
    "run_point",
    "read_point",
    "point_dir",
    "point_scene",
    "refuse_other_runs",
    "scene_errors",
    "grid_errors",
    "invalid_lines",
    "scene_errors_lines",
    "why_not_confirmed",
    "confirm_tolerance",
    "confirmation_line",
    "changes_along",
    "boundary_report",
    "describe",
    "parse_report_at",
    "write_tables",
    "write_summary",
    "plot_phase",
    "draw_diagram",
    "boundary_links",
    "boundary_segments",
    "OUTCOME_COLOURS",
    "quasisteady_applies",
    "quasisteady_gaps",
    "max_flux_point",
    "submit_quasisteady",
    "quasisteady_points",
    "QS_COLUMNS",
    "read_quasisteady",
    "write_quasisteady",
]
