"""Export a run's slab fields to other formats (meshio), optionally in SI units.

The run's ``fields.xdmf`` time series (P2 nodes, 6-node triangles) is read from its
``fields.h5`` (:meth:`femcell.io.fields.FieldSeries.grids`: each time on its own mesh, as a
run with a moving front band stores them; meshio's time-series reader knows one mesh only) and
written

* as one XDMF time series (``--format xdmf``) in the layout of ``fields.xdmf`` (one grid per
  time, no XInclude: meshio's own time-series writer puts the mesh in a grid of its own, which
  VTK's readers then show as a second block, and an XInclude of the 2003 namespace), or
* as one file per stored time in any meshio format that takes quadratic triangles and point
  data (``vtu``, ``vtk``, ``gmsh``, ``med``), with a ParaView ``.pvd`` collection
  beside ``vtu`` files so the times stay attached.

With ``si`` the coordinates are in metres (scale d), the displacement in metres (scale b0, the
gap scale: the paper scales deflections with b0, not d) and the solid pressure in pascals
(scale G b0/d); ``series_si.csv`` gets the run's series in SI units (columns named with their
unit, e.g. ``t_s``, ``p_b_Pa``). ``si`` needs a run of a scene given in SI units.

:func:`export_run` reads a run directory; :func:`export_fields` writes any stored fields (an
in-memory run's final ones, :meth:`femcell.io.run_result.RunResult.export`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from femcell.config.units import PhysicalParameters, si_series
from femcell.config.validation import SceneError

if TYPE_CHECKING:  # numpy, h5py (femcell.io.fields) load when a command exports, not for --help
    import numpy as np

    from femcell.io.fields import FieldGrid

__all__ = ["FORMATS", "export_fields", "export_run"]

# meshio format name -> file extension (formats that store triangle6 with point data).
FORMATS = {
    "xdmf": ".xdmf",
    "vtu": ".vtu",
    "vtk": ".vtk",
    "gmsh": ".msh",
    "med": ".med",
}  # not ply: meshio writes no triangle6 cells and no vector field there (the fields are lost)


def _physical(scene: Mapping, where: str) -> PhysicalParameters:
    physical = scene.get("physical")
    if not physical:
        raise SceneError(
            f"{where}: --si needs a run of a scene with a [physical] table (SI inputs)"
        )
    return PhysicalParameters(**{k: v for k, v in physical.items() if v is not None})


def _read_series(xdmf: Path) -> list[tuple[float, FieldGrid]]:
    from femcell.io.fields import FieldSeries

    try:
        return FieldSeries(xdmf).grids()
    except (OSError, KeyError, ValueError) as err:
        raise SceneError(f"{xdmf}: not one grid per time with both fields ({err})") from None


def _to_si(grid: FieldGrid, phys: PhysicalParameters | None) -> FieldGrid:
    if phys is None:
        return grid
    from femcell.io.fields import FieldGrid

    return FieldGrid(
        grid.points * phys.length_scale,
        grid.cells,
        grid.displacement * phys.gap_scale,
        grid.solid_pressure * phys.pressure_scale,
    )


def _write_pvd(path: Path, entries: list[tuple[float, str]]) -> None:
    rows = "".join(f'<DataSet timestep="{t!r}" part="0" file="{name}"/>\n' for t, name in entries)
    path.write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="1.0">\n<Collection>\n'
        f"{rows}</Collection>\n</VTKFile>\n"
    )


def _write_fields(
    steps: Sequence[tuple[float, FieldGrid]], fmt: str, out: Path, phys
) -> list[Path]:
    import meshio

    from femcell.io.fields import FieldSeries

    time_scale = 1.0 if phys is None else phys.time_scale
    if fmt == "xdmf":  # femcell's own layout: one grid per time, one mesh per band (io/fields.py)
        path = out / "fields.xdmf"
        for name in (path, path.with_suffix(".h5")):
            name.unlink(missing_ok=True)
        series = FieldSeries(path)
        for t, grid in steps:
            series.append(t * time_scale, _to_si(grid, phys))
        return [path, path.with_suffix(".h5")]
    written, entries = [], []
    for k, (t, grid) in enumerate(steps):
        path = out / f"fields_{k:06d}{FORMATS[fmt]}"
        grid = _to_si(grid, phys)
        mesh = meshio.Mesh(grid.points, [("triangle6", grid.cells)], point_data=grid.point_data())
        meshio.write(path, mesh, file_format=fmt)
        written.append(path)
        entries.append((t * time_scale, path.name))
    if fmt == "vtu":
        _write_pvd(out / "fields.pvd", entries)
        written.append(out / "fields.pvd")
    return written


def _export_series(columns: Mapping[str, np.ndarray], out: Path, phys: PhysicalParameters) -> Path:
    import numpy as np

    converted = si_series(phys.si(), columns)
    path = out / "series_si.csv"
    names = [converted[name][0] for name in columns]
    data = np.column_stack([converted[name][1] for name in columns])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    return path


def export_run(
    run_dir: str | Path, fmt: str, out_dir: str | Path | None = None, si: bool = False
) -> list[Path]:
    """Write a run's fields in another format (see the module docstring).

    Args:
        run_dir: The run directory.
        fmt: One of ``FORMATS``.
        out_dir: Where to write (default ``RUN/export-FMT`` or ``RUN/export-FMT-si``).
        si: Convert to SI units and also write ``series_si.csv``.

    Returns:
        The paths written.
    """
    from femcell.io.results import load_summary, read_csv

    run_dir = Path(run_dir)
    _check_format(fmt)
    scene = load_summary(run_dir).get("scene", {}) if si else {}
    phys = _physical(scene, str(run_dir)) if si else None
    out = Path(out_dir) if out_dir is not None else run_dir / f"export-{fmt}{'-si' if si else ''}"
    out.mkdir(parents=True, exist_ok=True)
    source = run_dir / "fields.xdmf"
    if not source.is_file():
        raise SceneError(f"{source} is missing (a run writes it every few steps)")
    written = _write_fields(_read_series(source), fmt, out, phys)
    if phys is not None:
        written.append(_export_series(read_csv(run_dir / "series.csv"), out, phys))
    return written


def export_fields(
    steps: Sequence[tuple[float, FieldGrid]],
    fmt: str,
    out_dir: str | Path,
    *,
    scene: Mapping | None = None,
    series: Mapping[str, np.ndarray] | None = None,
    si: bool = False,
) -> list[Path]:
    """Write stored fields, (t, grid) pairs, in another format (see the module docstring).

    Args:
        steps: The fields, e.g. an in-memory run's final ones.
        fmt: One of ``FORMATS``.
        out_dir: Where to write.
        scene: The run's scene dict (``Scene.to_dict()``); needed with ``si``.
        series: The run's series; with ``si`` also written as ``series_si.csv``.
        si: Convert to SI units.

    Returns:
        The paths written.
    """
    _check_format(fmt)
    phys = _physical(scene or {}, "the run") if si else None
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = _write_fields(steps, fmt, out, phys)
    if phys is not None and series is not None:
        written.append(_export_series(series, out, phys))
    return written


def _check_format(fmt: str) -> None:
    if fmt not in FORMATS:
        raise SceneError(f"--format {fmt!r}: must be one of {', '.join(FORMATS)}")
