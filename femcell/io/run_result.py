"""A run's results as one object: :class:`RunResult`, from a run in memory or from its directory.

``femcell.run(scene)`` and :meth:`femcell.simulation.Simulation.run` return one;
:func:`load` gives the same object back from a run directory (also while the run is going)::

    result = femcell.run(femcell.load_scene("two-phase"))      # in memory: nothing written
    result.series["R"], result.outcome, result.profiles(t=1.0).b
    result = femcell.load("out/two-phase")                     # a run directory

What a run directory holds is read by :mod:`femcell.io.results` (series, diagnostics, summary,
profiles) and :mod:`femcell.io.fields` (slab fields); an in-memory run keeps the same series,
diagnostics and profiles (the numbers the writer would write) and its final slab fields. The
profiles of a run directory are read when first asked for.

Light: numpy and h5py, no MPI or dolfinx (pyvista, matplotlib and meshio load only to plot or
export).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config.scene import Scene
from .fields import FieldGrid, FieldSeries
from .jsonio import to_json
from .results import RunData, load_profiles, load_summary, read_csv

__all__ = ["Profiles", "RunResult", "load", "read_result"]


@dataclass(frozen=True)
class Profiles:
    """Film profiles on the bottom nodes: at one stored time, or at all of them.

    Attributes:
        r: (N,) radii of the film nodes.
        t: The time (one profile) or the (n,) times.
        b, p, w: Gap, film pressure and surface deflection: (N,) or (n, N).
        R: The front (two-phase): a number or (n,); None single-phase.
        m: The films deposited behind the front (two-phase): (N,) or (n, N); None single-phase.
    """

    r: np.ndarray
    t: float | np.ndarray
    b: np.ndarray
    p: np.ndarray
    w: np.ndarray
    R: float | np.ndarray | None = None
    m: np.ndarray | None = None


class RunResult:
    """What a run computed: its scene, outcome, summary, series, profiles and slab fields.

    Args:
        scene: The scene as run (every default resolved; None if a directory has none).
        summary: The summary (``summary.json``): outcome, t_final, steps, message, ...
        series: ``series.csv`` by column (t, R, Rdot, p_b, Q, b_min, r_bmin).
        diagnostics: ``diagnostics.csv`` by column (t, dt, newton_its, volume_error, Q_out,
            volume_defect).
        profiles: The datasets of ``profiles.h5`` (r, t, b, p, w and, two-phase, R, m); None:
            read from ``run_dir`` when first asked for.
        final_fields: (t, FieldGrid) of an in-memory run's final state (None elsewhere, and on
            the ranks other than 0).
        run_dir: The run directory; None for an in-memory run.
    """

    def __init__(
        self,
        scene: Scene | None,
        summary: Mapping[str, Any],
        series: Mapping[str, np.ndarray],
        diagnostics: Mapping[str, np.ndarray],
        *,
        profiles: Mapping[str, np.ndarray] | None = None,
        final_fields: tuple[float, FieldGrid | None] | None = None,
        run_dir: str | Path | None = None,
    ):
        self.scene = scene
        self.summary = dict(summary)
        self.series = dict(series)
        self.diagnostics = dict(diagnostics)
        self.run_dir = None if run_dir is None else Path(run_dir)
        self._profiles = None if profiles is None else dict(profiles)
        self._final_fields = final_fields
        if self._profiles is None and self.run_dir is None:
            self._profiles = {}

    @property
    def outcome(self) -> str:
        """How the run ended ("t_end", "escaped", "choked", ..., "failed"; "running" while it
        goes on)."""
        return self.summary.get("outcome") or "running"

    def __repr__(self) -> str:
        where = f", run_dir={str(self.run_dir)!r}" if self.run_dir is not None else ""
        name = self.scene.name if self.scene is not None and self.scene.name else "run"
        t, steps = self.summary.get("t_final"), self.summary.get("steps")
        at = f" at t = {t:.6g}" if isinstance(t, float | int) else ""
        return f"<RunResult {name}: {self.outcome}{at} after {steps} steps{where}>"

    # -- profiles and fields ------------------------------------------------------------------
    def _profile_data(self) -> dict[str, np.ndarray]:
        if self._profiles is None:
            self._profiles = load_profiles(self.run_dir)[0]
        return self._profiles

    def profiles(self, t: float | None = None) -> Profiles:
        """The film profiles at the stored time nearest ``t``, or at every stored time.

        Raises:
            ValueError: The run stored no profiles.
        """
        data = self._profile_data()
        if not data or data["t"].size == 0:
            raise ValueError(f"{self._label()}: no profiles stored")
        names = ("t", "b", "p", "w", "R", "m")
        if t is None:
            return Profiles(data["r"], **{k: data[k] for k in names if k in data})
        i = int(np.argmin(np.abs(data["t"] - t)))
        picked = {k: data[k][i] for k in names if k in data}
        for k in ("t", "R"):
            if k in picked:
                picked[k] = float(picked[k])
        return Profiles(data["r"], **picked)

    def fields(self) -> list[tuple[float, FieldGrid]]:
        """The stored slab fields, (t, FieldGrid) sorted by time: a run directory's
        ``fields.xdmf`` series (:class:`femcell.io.fields.FieldSeries`, its final state last),
        an in-memory run's final state only.

        Raises:
            FileNotFoundError: The run directory holds no field series (yet).
            ValueError: A rigid cell's run (``cell.rigid``: no slab, so no fields), or an
                in-memory run that kept none (not finished, or an MPI rank other than 0: the
                fields are gathered there).
        """
        if self.scene is not None and self.scene.cell.rigid:
            raise ValueError(
                f"{self._label()}: a rigid cell (cell.rigid = true) has no slab fields"
            )
        if self.run_dir is not None:
            source = self.run_dir / "fields.xdmf"
            if not source.is_file():
                raise FileNotFoundError(f"{source} is missing (the run wrote no fields yet)")
            return FieldSeries(source).grids()
        if self._final_fields is None or self._final_fields[1] is None:
            raise ValueError(
                f"{self._label()}: an in-memory run keeps only its final slab fields, on rank 0,"
                " once it has ended; run with out=DIR for the fields over time"
            )
        return [self._final_fields]

    # -- plots, export, JSON ------------------------------------------------------------------
    def run_data(self) -> RunData:
        """The run as the plotting functions of :mod:`femcell.io.plotting` take it."""
        scene = self.scene.to_dict() if self.scene is not None else {}
        summary = {"scene": scene, **self.summary}
        return RunData(
            self.run_dir or Path(self._label()),
            self.series,
            self.diagnostics,
            self._profile_data(),
            summary,
        )

    def plot(
        self,
        what: str | Sequence[str] = ("series", "profiles", "slab"),
        out: str | Path | None = None,
        dpi: int = 150,
    ) -> list[Path]:
        """Write PNGs of the run (:func:`femcell.io.plotting.save_plots`): ``series.png``,
        ``profiles_b.png`` and ``profiles_p.png``, ``slab_displacement.png`` (the final slab,
        where the run has it).

        Args:
            what: Some of "series", "profiles", "slab".
            out: The directory for the pictures (default: the run directory; an in-memory run
                needs one).
            dpi: Resolution of the matplotlib figures.

        Returns:
            The paths written.
        """
        from .plotting import save_plots

        what = (what,) if isinstance(what, str) else tuple(what)
        out = self._out(out, "plot")
        slab = None
        if self.run_dir is not None and (self.run_dir / "fields_final.pvd").is_file():
            slab = self.run_dir
        elif self.run_dir is None and self._final_fields is not None:
            slab = self._final_fields[1]
        return save_plots(self.run_data(), out, what, dpi, slab)

    def export(self, fmt: str, out: str | Path | None = None, si: bool = False) -> list[Path]:
        """Write the slab fields in another format (:mod:`femcell.io.export`): a run
        directory's field series, an in-memory run's final fields.

        Args:
            fmt: One of :data:`femcell.io.export.FORMATS` (xdmf, vtu, vtk, gmsh, med).
            out: Where to write (default ``RUN/export-FMT[-si]``; an in-memory run needs one).
            si: SI units (a scene given in SI units), and ``series_si.csv``.

        Returns:
            The paths written.
        """
        from .export import export_fields, export_run

        if self.run_dir is not None:
            return export_run(self.run_dir, fmt, out, si=si)
        scene = self.scene.to_dict() if self.scene is not None else {}
        steps = self.fields()
        return export_fields(
            steps, fmt, self._out(out, "export"), scene=scene, series=self.series, si=si
        )

    def to_json(self, indent: int | None = 2) -> str:
        """The run as JSON: outcome, run_dir, scene, summary, series and diagnostics (lists);
        infinities as ``1e999`` (:func:`femcell.io.jsonio.to_json`)."""
        summary = {k: v for k, v in self.summary.items() if k != "scene"}
        data = dict(
            outcome=self.outcome,
            run_dir=self.run_dir,
            scene=self.scene.to_dict() if self.scene is not None else None,
            summary=summary,
            series=self.series,
            diagnostics=self.diagnostics,
        )
        return to_json(data, indent=indent)

    def _label(self) -> str:
        if self.run_dir is not None:
            return str(self.run_dir)
        return (self.scene.name if self.scene is not None else "") or "in-memory run"

    def _out(self, out: str | Path | None, what: str) -> Path:
        if out is not None:
            return Path(out)
        if self.run_dir is None:
            raise ValueError(f"{what}: an in-memory run has no directory; give out=DIR")
        return self.run_dir


def _scene_of(run_dir: Path, summary: Mapping[str, Any]) -> Scene | None:
    """The run's scene: ``summary.json``'s, else ``scene.toml``, else None."""
    if summary.get("scene"):
        return Scene.from_dict(summary["scene"])
    path = run_dir / "scene.toml"
    if path.is_file():
        from ..config.toml_io import load_scene

        return load_scene(path)
    return None


def load(run_dir: str | Path) -> RunResult:
    """The :class:`RunResult` of a run directory (also while the run is going: the rows written
    so far; a row cut short by a killed writer is dropped).

    Args:
        run_dir: The run directory; it must hold at least ``series.csv``.

    Raises:
        FileNotFoundError: ``run_dir`` holds no ``series.csv``.
    """
    return read_result(run_dir)


def read_result(run_dir: str | Path, scene: Scene | None = None) -> RunResult:
    """:func:`load`, with the run's scene given by a caller that has it (the run that wrote
    the directory: nothing to rebuild from ``summary.json``)."""
    path = Path(run_dir)
    if not (path / "series.csv").is_file():
        raise FileNotFoundError(f"{path}: not a run directory (no series.csv)")
    summary = load_summary(path)
    diag = path / "diagnostics.csv"
    return RunResult(
        _scene_of(path, summary) if scene is None else scene,
        summary,
        read_csv(path / "series.csv"),
        read_csv(diag) if diag.is_file() else {},
        run_dir=path,
    )
