"""Field files: meshio and pyvista read every field at every time, on each time's own mesh (a
moving front band); resume pruning keeps plain XML and drops the meshes of dropped times."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from femcell.config.scene import Scene
from femcell.io.fields import (
    FieldGrid,
    FieldSeries,
    append_run_fields,
    gather_fields,
    prune_run_fields,
)
from femcell.io.output import RunWriter, StepRecord

TIMES = (0.1, 0.25, 0.4)


def step(t: float) -> StepRecord:
    return StepRecord(t, 0.0, 0.0, 1.0, 1.0, 0.9, 1.0, 0.1, 2, 0.0, 1.0)


@pytest.fixture
def run_dir(tmp_path, slab_fields):
    """A run with fields at three times, the displacement scaled by k + 1 at the k-th."""
    r, u, p_s = slab_fields
    u0 = u.x.array.copy()
    with RunWriter(tmp_path, MPI.COMM_WORLD, Scene(name="f"), r, False) as w:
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


def test_vtk_reads_the_final_state_and_its_pvd(run_dir):
    """fields_final.vtu through VTK's own reader (pyvista: what ParaView opens), directly and
    through the .pvd: quadratic triangles, both fields, the final time."""
    pv = pytest.importorskip("pyvista")
    out, grid = run_dir
    data = pv.read(out / "fields_final.vtu")
    assert data.n_points == grid.points.shape[0] and data.n_cells == grid.cells.shape[0]
    assert set(data.celltypes) == {pv.CellType.QUADRATIC_TRIANGLE}
    assert np.array_equal(data.points, grid.points)
    np.testing.assert_array_equal(data.cells.reshape(-1, 7)[:, 1:], grid.cells)
    assert np.allclose(data["displacement"], len(TIMES) * grid.displacement)
    assert np.array_equal(data["solid_pressure"], grid.solid_pressure)
    reader = pv.get_reader(out / "fields_final.pvd")
    assert reader.time_values == [TIMES[-1]]
    assert reader.read()[0].n_points == grid.points.shape[0]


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


# -- one mesh per band: a series whose mesh changes (a moving front band) ---------------------
def part(grid, keep):
    """The grid restricted to the cells ``keep`` (nodes renumbered): a mesh of its own."""
    cells = grid.cells[keep]
    used = np.unique(cells)
    renumber = np.full(grid.points.shape[0], -1, dtype=np.int64)
    renumber[used] = np.arange(used.size)
    return FieldGrid(
        grid.points[used], renumber[cells], grid.displacement[used], grid.solid_pressure[used]
    )


@pytest.fixture
def band_dir(tmp_path, slab_fields):
    """Fields at four times on three meshes: A, A, B (fewer cells), C (moved points)."""
    grid = gather_fields(*slab_fields[1:])
    n = grid.cells.shape[0]
    a, b = grid, part(grid, np.arange(n) < n // 2)
    c = FieldGrid(a.points + [0.5, 0.0, 0.0], a.cells, 2 * a.displacement, a.solid_pressure)
    grids = dict(zip(MESH_TIMES, (a, a, b, c), strict=True))
    for t, g in grids.items():
        append_run_fields(tmp_path, t, g)
    return tmp_path, grids


MESH_TIMES = (0.1, 0.2, 0.3, 0.4)


def step_meshes(h5_path):
    with h5py.File(h5_path, "r") as f:
        steps = sorted(f["steps"].values(), key=lambda g: g.attrs["t"])
        return [int(g.attrs.get("mesh", 0)) for g in steps], sorted(k for k in f if k != "steps")


def test_each_mesh_is_stored_once_and_named_by_its_times(band_dir):
    out, grids = band_dir
    assert step_meshes(out / "fields.h5") == ([0, 0, 1, 2], ["mesh", "mesh_1", "mesh_2"])
    assert step_meshes(out / "fields_p1.h5") == ([0, 0, 1, 2], ["mesh", "mesh_1", "mesh_2"])
    text = (out / "fields.xdmf").read_text()
    assert text.count("<Topology ") == text.count("<Geometry ") == len(MESH_TIMES)
    assert text.count("fields.h5:/mesh_1/points") == 1 and "XInclude" not in text
    for (t, read), (t_ref, ref) in zip(FieldSeries(out / "fields.xdmf").grids(), grids.items()):
        assert t == t_ref and np.array_equal(read.points, ref.points)
        assert np.array_equal(read.cells, ref.cells)
        assert np.array_equal(read.displacement, ref.displacement)


@pytest.mark.parametrize("name, nodes", [("fields.xdmf", 6), ("fields_p1.xdmf", 3)])
def test_meshio_reads_every_time_on_its_own_mesh(band_dir, name, nodes):
    meshio = pytest.importorskip("meshio")
    out, grids = band_dir
    with meshio.xdmf.TimeSeriesReader(out / name) as reader:
        assert reader.num_steps == len(grids)
        for k, (t, grid) in enumerate(grids.items()):
            ref = grid if nodes == 6 else grid.p1()
            reader.mesh_grid = reader.collection[k]  # meshio reads one grid's mesh: this one's
            points, cells = reader.read_points_cells()
            assert points.shape == ref.points.shape and np.array_equal(points, ref.points)
            assert cells[0].data.shape == (ref.cells.shape[0], nodes)
            t_read, data, _ = reader.read_data(k)
            assert t_read == t and data["displacement"].shape == ref.displacement.shape
            assert np.array_equal(data["displacement"], ref.displacement)


def test_pyvista_reads_every_time_on_its_own_mesh(band_dir):
    pv = pytest.importorskip("pyvista")
    out, grids = band_dir
    reader = pv.get_reader(out / "fields.xdmf")
    assert reader.time_values == list(MESH_TIMES)
    for t, grid in grids.items():
        reader.set_active_time_value(t)
        data = reader.read()
        data = data.combine() if isinstance(data, pv.MultiBlock) else data
        assert data.n_points == grid.points.shape[0]
        assert data.n_cells == grid.cells.shape[0]
        assert np.allclose(data.points, grid.points)
        assert np.array_equal(data["displacement"], grid.displacement)


def test_prune_drops_the_meshes_of_the_dropped_times(band_dir):
    out, grids = band_dir
    assert prune_run_fields(out, 0.35) == 0.3
    for h5 in ("fields.h5", "fields_p1.h5"):
        assert step_meshes(out / h5) == ([0, 0, 1], ["mesh", "mesh_1"])
    append_run_fields(out, 0.45, grids[0.1])  # the band back where it was: mesh 0 again
    assert step_meshes(out / "fields.h5") == ([0, 0, 1, 0], ["mesh", "mesh_1"])
    append_run_fields(out, 0.5, grids[0.4])  # a new mesh: the pruned one's index is free again
    assert step_meshes(out / "fields.h5") == ([0, 0, 1, 0, 2], ["mesh", "mesh_1", "mesh_2"])
    assert prune_run_fields(out, 0.25) == 0.2
    assert step_meshes(out / "fields_p1.h5") == ([0, 0], ["mesh"])
    assert (out / "fields.xdmf").read_text().count("<Time ") == 2


def test_resume_keeps_a_series_that_lost_mesh_0(band_dir):
    """A series whose first mesh is gone (its times pruned, or its steps cut) is still the
    current layout: the resumed run keeps it instead of starting afresh."""
    out, grids = band_dir
    with h5py.File(out / "fields.h5", "a") as f:  # as if the first times were never written
        for key in [k for k, g in f["steps"].items() if g.attrs["t"] < 0.25]:
            del f["steps"][key]
    assert prune_run_fields(out, 1.0) == 0.4
    assert step_meshes(out / "fields.h5") == ([1, 2], ["mesh_1", "mesh_2"])
    assert FieldSeries(out / "fields.xdmf").times() == [0.3, 0.4]
    assert [g.points.shape for _, g in FieldSeries(out / "fields.xdmf").grids()] == [
        grids[0.3].points.shape,
        grids[0.4].points.shape,
    ]


def test_prune_drops_steps_without_their_mesh_and_half_written_meshes(band_dir):
    out, grids = band_dir
    with h5py.File(out / "fields.h5", "a") as f:
        del f["mesh_2/cells"]  # an append cut short while writing mesh 2
    assert prune_run_fields(out, 1.0) == 0.3  # its time goes, in both series
    assert step_meshes(out / "fields.h5") == ([0, 0, 1], ["mesh", "mesh_1"])
    assert FieldSeries(out / "fields_p1.xdmf").times() == [0.1, 0.2, 0.3]
    text = (out / "fields.xdmf").read_text()
    assert "mesh_2" not in text and text.count("<Time ") == 3


def test_an_older_single_mesh_file_reads_and_extends(band_dir, tmp_path_factory):
    """Files of an older femcell: /mesh alone and no mesh attribute on the steps."""
    _, grids = band_dir
    out = tmp_path_factory.mktemp("old")
    for t in (0.1, 0.2):
        append_run_fields(out, t, grids[0.1])
    with h5py.File(out / "fields.h5", "a") as f:
        for group in f["steps"].values():
            del group.attrs["mesh"]
    assert prune_run_fields(out, 0.15) == 0.1
    append_run_fields(out, 0.3, grids[0.3])
    series = FieldSeries(out / "fields.xdmf")
    assert [g.points.shape[0] for _, g in series.grids()] == [
        grids[0.1].points.shape[0],
        grids[0.3].points.shape[0],
    ]
    assert step_meshes(out / "fields.h5")[1] == ["mesh", "mesh_1"]


def test_plots_show_every_time_on_its_own_mesh(band_dir):
    pv = pytest.importorskip("pyvista")
    from PIL import Image

    from femcell.io.plotting import _grid_from_dir, animate_slab

    out, grids = band_dir
    for t, grid in grids.items():  # the grid plot_slab_field(out, t=...) renders
        shown = _grid_from_dir(pv, out, t)
        assert shown.n_points == grid.points.shape[0] and np.allclose(shown.points, grid.points)
    with Image.open(animate_slab(out, out / "slab.gif")) as gif:
        assert gif.n_frames == len(grids)


def test_an_append_extends_the_xdmf_text_and_reads_no_earlier_step(
    tmp_path, slab_fields, monkeypatch
):
    """Each append adds its own Grid to the XDMF file's text (it used to rebuild the text
    from every stored step, quadratic in a long run): the text equals the one rebuilt from
    the HDF5 file after every append, across mesh changes; a text that does not list exactly
    the earlier steps (a step lost to a crash between the two files) is rebuilt whole."""
    from femcell.io import fields

    grid = gather_fields(*slab_fields[1:])
    b = part(grid, np.arange(grid.cells.shape[0]) < 5)
    calls, grid_xml = [], fields._grid_xml
    monkeypatch.setattr(fields, "_grid_xml", lambda *a: calls.append(a[1]) or grid_xml(*a))
    series = FieldSeries(tmp_path / "fields.xdmf")
    for t, g in zip((0.0, 0.1, 0.2, 0.3, 0.4), (grid, grid, b, grid, b)):
        calls.clear()
        series.append(t, g)
        assert len(calls) == 1  # the new step only (the first append rebuilds: one step)
        with h5py.File(series.h5, "r") as f:
            assert series.xdmf.read_text() == fields.xdmf_text(f, series.h5.name), t
    text = series.xdmf.read_text()
    cut = text.rindex('\n<Grid Name="slab_')
    series.xdmf.write_text(text[:cut] + text[text.index("\n</Grid></Domain>", cut) :])
    calls.clear()
    series.append(0.5, grid)
    assert len(calls) == 6  # rebuilt whole: the dropped step is listed again
    assert series.times() == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
    with h5py.File(series.h5, "r") as f:
        assert series.xdmf.read_text() == fields.xdmf_text(f, series.h5.name)
