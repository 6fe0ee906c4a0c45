"""femcell export: every format meshio writes reads back with every field at every time."""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from femcell.cli import main
from femcell.config.toml_io import load_scene
from femcell.io.fields import FieldSeries, append_run_fields, gather_fields
from femcell.io.output import RunWriter, StepRecord

meshio = pytest.importorskip("meshio")
TIMES = (0.5, 1.0)


@pytest.fixture
def si_run(tmp_path, slab_fields):
    """A run directory of the SI experiment scene with fields at two times (u doubled at the
    second)."""
    r, u, p_s = slab_fields
    u0 = u.x.array.copy()
    scene = load_scene("experiment")
    with RunWriter(tmp_path / "run", MPI.COMM_WORLD, scene, r, True) as w:
        for k, t in enumerate(TIMES):
            w.write_step(StepRecord(t, 1.0 + t, 1.0, 2.0, 7.0, 0.9, 3.0, 0.5, 2, 0.0, 7.0))
            u.x.array[:] = (k + 1) * u0
            w.write_fields(t, u, p_s)
        w.finish({"outcome": "t_end"})
    u.x.array[:] = u0
    return tmp_path / "run", gather_fields(u, p_s)


@pytest.mark.parametrize("fmt", ["vtu", "vtk", "gmsh"])
def test_export_one_file_per_time(si_run, fmt, capsys):
    run, grid = si_run
    assert main(["export", str(run), "--format", fmt]) == 0
    paths = capsys.readouterr().out.split()
    files = [p for p in paths if not p.endswith((".pvd", ".csv"))]
    assert len(files) == len(TIMES)
    for k, path in enumerate(files):
        mesh = meshio.read(path)
        assert np.allclose(mesh.points[:, :2], grid.points[:, :2])
        assert mesh.cells[0].type == "triangle6"
        u = np.asarray(mesh.point_data["displacement"])
        assert np.allclose(u, (k + 1) * grid.displacement, atol=1e-14)
        assert np.allclose(mesh.point_data["solid_pressure"], grid.solid_pressure)


def test_export_si_series_and_fields(si_run, capsys):
    run, grid = si_run
    phys = load_scene("experiment").physical
    assert main(["export", str(run), "--format", "xdmf", "--si"]) == 0
    out = run / "export-xdmf-si"
    with meshio.xdmf.TimeSeriesReader(out / "fields.xdmf") as reader:
        points, _ = reader.read_points_cells()
        assert np.allclose(points[:, :2], grid.points[:, :2] * phys.d)  # metres
        for k, t in enumerate(TIMES):
            t_s, data, _ = reader.read_data(k)
            assert t_s == pytest.approx(t * phys.time_scale, rel=1e-14)  # seconds
            assert np.allclose(data["displacement"], (k + 1) * grid.displacement * phys.b0)
            assert np.allclose(data["solid_pressure"], grid.solid_pressure * phys.pressure_scale)
    assert "include" not in (out / "fields.xdmf").read_text()  # the layout of fields.xdmf
    pv = pytest.importorskip("pyvista")
    reader = pv.get_reader(out / "fields.xdmf")
    reader.set_active_time_value(reader.time_values[-1])
    assert reader.read().n_points == grid.points.shape[0]  # one grid: the mesh once
    header = (out / "series_si.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t_s", "R_m", "Rdot_m_per_s", "p_b_Pa"]
    series = np.loadtxt(out / "series_si.csv", delimiter=",", skiprows=1)
    assert np.allclose(series[:, 0], np.array(TIMES) * phys.time_scale, rtol=1e-14)
    assert np.allclose(series[:, 4], 7.0 * phys.flux_scale, rtol=1e-14)  # Q in m^3/s


def test_export_si_needs_an_si_scene(tmp_path, slab_fields, capsys):
    r, u, p_s = slab_fields
    with RunWriter(tmp_path, MPI.COMM_WORLD, load_scene("two-phase"), r, True) as w:
        w.write_step(StepRecord(0.5, 1.0, 1.0, 2.0, 7.0, 0.9, 3.0, 0.5, 2, 0.0, 7.0))
        w.write_fields(0.5, u, p_s)
        w.finish({"outcome": "t_end"})
    assert main(["export", str(tmp_path), "--format", "vtu", "--si"]) == 2
    assert "[physical]" in capsys.readouterr().err


@pytest.fixture
def band_run(tmp_path, slab_fields):
    """A run directory whose fields change mesh (a moving front band): the whole slab at the
    first time, its first half of the cells at the second."""
    from test_fields import part

    r, u, p_s = slab_fields
    grid = gather_fields(u, p_s)
    grids = (grid, part(grid, np.arange(grid.cells.shape[0]) < grid.cells.shape[0] // 2))
    scene = load_scene("two-phase")
    with RunWriter(tmp_path / "run", MPI.COMM_WORLD, scene, r, True) as w:
        for t, g in zip(TIMES, grids, strict=True):
            w.write_step(StepRecord(t, 1.0 + t, 1.0, 2.0, 7.0, 0.9, 3.0, 0.5, 2, 0.0, 7.0))
            append_run_fields(w.dir, t, g)
        w.finish({"outcome": "t_end"})
    return tmp_path / "run", grids


@pytest.mark.parametrize("fmt", ["vtu", "xdmf"])
def test_export_keeps_each_time_on_its_own_mesh(band_run, fmt, capsys):
    run, grids = band_run
    assert main(["export", str(run), "--format", fmt]) == 0
    if fmt == "vtu":
        paths = [p for p in capsys.readouterr().out.split() if p.endswith(".vtu")]
        meshes = [meshio.read(p) for p in paths]
    else:
        meshes = [
            meshio.Mesh(g.points, [("triangle6", g.cells)], point_data=g.point_data())
            for _, g in FieldSeries(run / "export-xdmf" / "fields.xdmf").grids()
        ]
    assert len(meshes) == len(grids)
    for mesh, grid in zip(meshes, grids, strict=True):
        assert mesh.points.shape[0] == grid.points.shape[0]
        assert mesh.cells[0].data.shape == grid.cells.shape
        assert np.array_equal(mesh.point_data["displacement"], grid.displacement)
