"""Field files: meshio and pyvista read every field at every time; resume pruning keeps XML."""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

from femcell.io.fields import FieldSeries, gather_fields, prune_run_fields
from femcell.io.output import RunWriter, StepRecord

TIMES = (0.1, 0.25, 0.4)


def step(t: float) -> StepRecord:
    return StepRecord(t, 0.0, 0.0, 1.0, 1.0, 0.9, 1.0, 0.1, 2, 0.0, 1.0)


@pytest.fixture
def run_dir(tmp_path, slab_fields):
    """A run with fields at three times, the displacement scaled by k + 1 at the k-th."""
    r, u, p_s = slab_fields
    u0 = u.x.array.copy()
    with RunWriter(tmp_path, MPI.COMM_WORLD, {"name": "f"}, r, False) as w:
        for k, t in enumerate(TIMES):
            w.write_step(step(t))
            u.x.array[:] = (k + 1) * u0
            w.write_fields(t, u, p_s)
        w.write_final_fields(u, p_s)
        w.finish({"outcome": "t_end"})
    u.x.array[:] = u0
    return tmp_path, gather_fields(u, p_s)


@pytest.mark.parametrize("name, nodes", [("fields.xdmf", 6), ("fields_p1.xdmf", 3)])
def test_meshio_reads_every_field_at_every_time(run_dir, name, nodes):
    meshio = pytest.importorskip("meshio")
    out, grid = run_dir
    ref = grid if nodes == 6 else grid.p1()
    with meshio.xdmf.TimeSeriesReader(out / name) as reader:
        points, cells = reader.read_points_cells()
        assert np.array_equal(points, ref.points) and len(cells) == 1
        assert cells[0].data.shape == (ref.cells.shape[0], nodes)
        assert reader.num_steps == len(TIMES)
        for k, t in enumerate(TIMES):
            t_read, point_data, _ = reader.read_data(k)
            assert t_read == t  # exactly the series' t
            assert sorted(point_data) == ["displacement", "solid_pressure"]
            assert np.allclose(point_data["displacement"], (k + 1) * ref.displacement, atol=1e-14)
            assert np.array_equal(point_data["solid_pressure"], ref.solid_pressure)


def test_meshio_reads_the_final_state(run_dir):
    meshio = pytest.importorskip("meshio")
    out, grid = run_dir
    mesh = meshio.read(out / "fields_final.vtu")
    assert mesh.cells[0].type == "triangle6" and np.array_equal(mesh.cells[0].data, grid.cells)
    assert np.allclose(mesh.point_data["displacement"], len(TIMES) * grid.displacement)
    assert np.array_equal(mesh.point_data["solid_pressure"], grid.solid_pressure)


def test_pyvista_reads_the_mesh_once_with_both_fields(run_dir):
    pv = pytest.importorskip("pyvista")
    out, grid = run_dir
    reader = pv.get_reader(out / "fields.xdmf")
    assert reader.time_values == list(TIMES)
    for k, t in enumerate(TIMES):
        reader.set_active_time_value(t)
        data = reader.read()
        data = data.combine() if isinstance(data, pv.MultiBlock) else data
        assert data.n_points == grid.points.shape[0]
        warped = data.warp_by_vector("displacement")  # what ParaView's warp-by-vector does
        magnitude = np.linalg.norm(data["displacement"], axis=1)
        assert magnitude.max() > magnitude.min()  # |u| colours with a real range
        assert np.allclose(warped.points, data.points + data["displacement"])
        assert np.allclose(data["displacement"], (k + 1) * grid.displacement, atol=1e-14)


def test_prune_keeps_earlier_times_and_plain_xml(run_dir):
    out, grid = run_dir
    assert prune_run_fields(out, 0.3) == 0.25
    text = (out / "fields.xdmf").read_text()
    assert "ns0" not in text and "XInclude" not in text and text.count("<Time ") == 2
    series = FieldSeries(out / "fields.xdmf")
    assert series.times() == [0.1, 0.25] == FieldSeries(out / "fields_p1.xdmf").times()
    series.append(0.5, grid)
    assert series.times() == [0.1, 0.25, 0.5]
    assert prune_run_fields(out, 0.05) is None and not (out / "fields.xdmf").exists()
