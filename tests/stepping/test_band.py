"""The front band (numerics.front_band): the surface layer only over a band of r that follows
the front, the state carried over when the band moves, checkpoints and resume across a move."""

from __future__ import annotations

import hashlib
import json
import logging
import re

import gmsh
import h5py
import meshio
import numpy as np
import pytest

from femcell.config.schema import FRONT_BAND_DEFAULT
from femcell.config.toml_io import load_scene
from femcell.config.validation import SceneError
from femcell.coupling.model import (
    BAND_QUANTUM,
    Model,
    band_for,
    band_moves,
    front_band_width,
    mesh_params,
)
from femcell.fem.mesh import _REVISION, MeshParams, create_mesh
from femcell.io.fields import FieldGrid, FieldSeries, append_run_fields, mesh_name
from femcell.io.results import load_checkpoint, load_run
from femcell.physics.singular import RHO_MAX
from femcell.simulation import run
from femcell.stepping.band import LINE_ROUND_OFF
from femcell.stepping.observers import RunObserver

# Coarse and short: the front runs from 0.5 to about 3.6, the width-3 band moves twice.
COARSE = ["numerics.h_surface=0.2", "stopping.t_end=0.4"]
BAND = "numerics.front_band=3"
#: The band changes the slab mesh above the bottom outside [r0, r1] (coarser there): the series
#: differ from the whole-layer run by that discretisation difference, measured at 1e-4..4e-4
#: of each quantity's range on this coarse mesh (benchmarks/front_band.py at the default mesh).
SERIES_TOL = 2e-3
KEYS = ("R", "p_b", "b_min")


def bottom_vertices(params: MeshParams) -> np.ndarray:
    mesh = create_mesh(params, cache_dir=None).mesh
    x = mesh.geometry.x
    return np.sort(x[x[:, 1] == 0.0, 0])


def edge_lengths(params: MeshParams, box) -> np.ndarray:
    """Lengths of the mesh edges whose midpoints lie in box = (x0, x1, y0, y1)."""
    mesh = create_mesh(params, cache_dir=None).mesh
    mesh.topology.create_connectivity(1, 0)
    v = mesh.topology.connectivity(1, 0).array.reshape(-1, 2)
    a, b = mesh.geometry.x[v[:, 0]], mesh.geometry.x[v[:, 1]]
    mid = 0.5 * (a + b)
    x0, x1, y0, y1 = box
    inside = (mid[:, 0] > x0) & (mid[:, 0] < x1) & (mid[:, 1] > y0) & (mid[:, 1] < y1)
    return np.linalg.norm(b - a, axis=1)[inside]


# -- the mesh ---------------------------------------------------------------------------------
LAYER = dict(Rout=8.0, h_surface=0.1, h_max=0.4, surface_layer=0.5)


def test_layer_band_keeps_the_layer_only_over_the_band():
    band = MeshParams(**LAYER, layer_band=(2.0, 4.0))
    whole = MeshParams(**LAYER)
    over, beside = (2.3, 3.7, 0.3, 0.45), (5.5, 7.0, 0.3, 0.45)
    assert edge_lengths(band, over).max() <= 1.3 * 0.1  # the layer's size h_surface
    assert edge_lengths(whole, beside).max() <= 1.3 * 0.1
    # beside the band: the grading from the bottom, h_surface + (growth - 1) y ~ 0.18
    assert np.median(edge_lengths(band, beside)) > 1.5 * 0.1


@pytest.mark.parametrize("h", [0.2, 0.1])
def test_bottom_vertices_identical_with_and_without_band(h):
    """The film's line (and every film-side array) transfers exactly between bands: the size
    on y = 0 is h_surface with or without the layer, and gmsh meshes the curves first."""
    params = dict(Rout=20.0, h_surface=h, surface_layer=RHO_MAX)
    whole = bottom_vertices(MeshParams(**params))
    assert whole.size > 20.0 / h
    assert np.array_equal(whole, bottom_vertices(MeshParams(Rout=20.0, h_surface=h)))
    for band in [(0.0, 3.5), (2.0, 5.5), (9.5, 14.0), (16.5, 20.0)]:
        assert np.array_equal(whole, bottom_vertices(MeshParams(**params, layer_band=band)))


def test_cache_keys_of_existing_meshes_unchanged():
    params = MeshParams(Rout=20.0, h_surface=0.1, surface_layer=0.5)
    data = [20.0, 0.1, params.growth, params.h_max, params.rim_size, params.corner_size]
    data += [0.1, (), (), gmsh.__version__, _REVISION, 0.5]  # the key before layer_band
    assert params.key() == hashlib.sha1(json.dumps(data).encode()).hexdigest()[:12]
    banded = [MeshParams(Rout=20.0, h_surface=0.1, surface_layer=0.5, layer_band=b).key()
              for b in [(0.0, 3.5), (0.5, 4.0)]]  # fmt: skip
    assert len({params.key(), *banded}) == 3


@pytest.mark.parametrize(
    ("band", "word"),
    [((1.0,), "pair"), ((3.0, 2.0), "layer_band.r1"), ((-1.0, 2.0), "layer_band.r0"),
     ((0.0, 21.0), "layer_band.r1")],
)  # fmt: skip
def test_bad_layer_band_names_the_field(band, word):
    with pytest.raises(SceneError, match=word):
        MeshParams(Rout=20.0, surface_layer=0.5, layer_band=band)


# -- where the band goes --------------------------------------------------------------------
def test_band_for_is_quantised_with_more_room_ahead():
    scene = load_scene("two-phase-st", [BAND])
    for R in np.linspace(0.5, 19.5, 77):
        r0, r1 = band_for(scene, R)
        assert r0 % BAND_QUANTUM == 0 and r1 % BAND_QUANTUM == 0
        assert 0.0 <= r0 and r1 <= scene.cell.Rout
        assert r0 == 0.0 or R - r0 >= RHO_MAX + BAND_QUANTUM  # room behind
        assert r1 == scene.cell.Rout or r1 - R >= R - r0  # more room ahead
        assert not band_moves(scene, (r0, r1), R, 0.0)  # a new band is never moved at once
    assert band_moves(scene, (2.0, 5.5), 5.0, 0.0) and band_moves(scene, (2.0, 5.5), 2.6, 0.0)
    assert band_moves(scene, (2.0, 5.5), 4.2, 0.5)  # a long last step: more margin
    assert not band_moves(scene, (2.0, 5.5), 4.2, 0.0)
    assert not band_moves(scene, (0.0, 2.5), 0.5, 0.0)  # the axis end never moves


def test_band_only_for_a_jump_with_singular_subtraction():
    st = load_scene("two-phase-st", [BAND])
    assert front_band_width(st) == 3.0
    assert front_band_width(load_scene("two-phase-st")) == FRONT_BAND_DEFAULT == 8.0  # default
    assert front_band_width(load_scene("experiment")) == 8.0
    assert (
        front_band_width(load_scene("two-phase-st", [BAND, "numerics.singular_subtraction=false"]))
        == 0
    )
    for name in ("two-phase", "single-phase"):
        scene = load_scene(name, [BAND])
        assert front_band_width(scene) == 0
        assert mesh_params(scene) == mesh_params(load_scene(name))
    assert mesh_params(st, (0.0, 3.5)).layer_band == (0.0, 3.5)
    assert load_scene("two-phase-st", ["numerics.front_band='off'"]).numerics.front_band == 0.0


@pytest.mark.parametrize("value", ["1", "2.99", "-1", "'wide'", "true"])
def test_bad_front_band_is_one_line_naming_the_key(value):
    with pytest.raises(SceneError) as info:
        load_scene("two-phase-st", [f"numerics.front_band={value}"])
    assert "numerics.front_band" in str(info.value) and "\n" not in str(info.value)


# -- runs -----------------------------------------------------------------------------------
class BandLog(RunObserver, logging.Handler):
    """The number of band rebuilds after each accepted step, counted from the band's log
    lines (an observer is told the start and the steps, not the engine's internals)."""

    logger = logging.getLogger("femcell.stepping.band")

    def __init__(self):
        logging.Handler.__init__(self, logging.INFO)
        self.moves, self.rebuilds = 0, []

    def emit(self, record) -> None:
        self.moves += "band moved to" in record.getMessage()

    def on_start(self, start) -> None:
        self.level = self.logger.level
        self.logger.setLevel(logging.INFO)
        self.logger.addHandler(self)

    def on_step(self, step) -> None:
        self.rebuilds.append(self.moves)

    def on_finish(self, summary) -> None:
        self.logger.removeHandler(self)
        self.logger.setLevel(self.level)


def as_dict(result) -> dict:
    """A run's summary with its series (what the old femcell.run returned)."""
    return {**result.summary, "series": result.series}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    cache = tmp_path_factory.mktemp("meshes")
    whole_layer = load_scene("two-phase-st", [*COARSE, "numerics.front_band='off'"])
    whole = as_dict(run(whole_layer, None, progress=False, cache_dir=cache))
    log = BandLog()
    out = tmp_path_factory.mktemp("band") / "run"
    scene = load_scene("two-phase-st", [*COARSE, BAND, "output.checkpoint_every=1"])
    band = as_dict(run(scene, out, progress=False, cache_dir=cache, observers=[log]))
    return dict(whole=whole, band=band, log=log.rebuilds, out=out, cache=cache, scene=scene)


def test_moving_band_gives_the_whole_layer_series(runs):
    whole, band = runs["whole"], runs["band"]
    assert band["front_band"]["rebuilds"] >= 2 and "front_band" not in whole
    assert band["outcome"] == whole["outcome"] == "t_end"
    assert abs(band["steps"] - whole["steps"]) <= 0.1 * whole["steps"]
    low, high = band["front_band"]["slab_dofs_min"], band["front_band"]["slab_dofs_max"]
    assert high < whole["slab_dofs"] and low <= high
    t_ref = whole["series"]["t"]
    for key in KEYS:
        values = np.interp(t_ref, band["series"]["t"], band["series"][key])
        err = np.max(np.abs(values - whole["series"][key])) / np.ptp(whole["series"][key])
        assert err < SERIES_TOL, (key, err)


def test_band_summary_and_checkpoint(runs):
    fb = runs["band"]["front_band"]
    summary = load_run(runs["out"]).summary["front_band"]
    assert summary["rebuilds"] == fb["rebuilds"] and summary["rebuild_s"] > 0
    ck = load_checkpoint(runs["out"])
    assert tuple(ck["band"]) == tuple(fb["final"]) and int(ck["band_rebuilds"]) == fb["rebuilds"]


def test_band_moves_are_logged_at_info_only(caplog):
    scene = load_scene("two-phase-st", ["numerics.h_surface=0.2", "stopping.t_end=0.15", BAND])
    with caplog.at_level(logging.INFO, logger="femcell.stepping.band"):
        summary = run(scene, None, progress=False).summary
    moves = [r for r in caplog.records if "band moved to" in r.getMessage()]
    assert len(moves) == summary["front_band"]["rebuilds"] >= 1
    assert all(r.levelno == logging.INFO for r in moves)


class StopAfter(RunObserver):
    """Ends the run ("interrupted", with its final checkpoint) after ``steps`` steps."""

    def __init__(self, steps: int):
        self.steps = steps

    def on_start(self, start) -> None:
        self.start = start

    def stop_requested(self) -> str | None:
        if self.start.accepted_steps() < self.steps:
            return None
        self.stop_reason = "interrupted by the test"
        return "interrupted"


def series_meshes(out) -> list[int]:
    """The mesh index of each stored field time (sorted by time), after checking the series:
    times strictly increasing, every time's mesh stored (and no other), the XDMF naming each
    time's own."""
    with h5py.File(out / "fields.h5", "r") as f:
        steps = sorted(f["steps"].values(), key=lambda g: g.attrs["t"])
        times = [float(g.attrs["t"]) for g in steps]
        meshes = [int(g.attrs.get("mesh", 0)) for g in steps]
        assert sorted(k for k in f if k != "steps") == sorted({mesh_name(k) for k in meshes})
    assert np.all(np.diff(times) > 0) and times == FieldSeries(out / "fields.xdmf").times()
    text = (out / "fields.xdmf").read_text()
    assert [mesh_name(k) for k in meshes] == re.findall(r"fields.h5:/(mesh\w*)/points", text)
    return meshes


def test_band_run_writes_its_fields_on_each_band(runs):
    """Every field time is on the mesh of the band at that step: the series changes mesh
    exactly where the band moved; meshio and pyvista read every time with its own points."""
    out, band = runs["out"], runs["band"]
    meshes = series_meshes(out)
    grids = FieldSeries(out / "fields.xdmf").grids()
    t_series = list(band["series"]["t"])
    rebuilds = [runs["log"][t_series.index(t)] for t, _ in grids]
    assert len(set(meshes)) >= 2 and len(set(rebuilds)) >= 2  # fields on at least two bands
    for k in range(1, len(meshes)):  # the mesh changes where (and only where) the band moved
        assert (meshes[k] == meshes[k - 1]) == (rebuilds[k] == rebuilds[k - 1])
    assert grids[-1][0] == t_series[-1]
    final = meshio.read(out / "fields_final.vtu")
    assert np.array_equal(final.points, grids[-1][1].points)
    assert "band" not in band["message"]  # no note that the series ends early
    with meshio.xdmf.TimeSeriesReader(out / "fields.xdmf") as reader:
        assert reader.num_steps == len(grids)
        for k, (t, grid) in enumerate(grids):
            reader.mesh_grid = reader.collection[k]  # meshio reads one grid's mesh: this one's
            points, cells = reader.read_points_cells()
            assert points.shape == grid.points.shape and cells[0].data.shape == grid.cells.shape
            t_read, data, _ = reader.read_data(k)
            assert t_read == t and data["displacement"].shape == grid.displacement.shape
    pv = pytest.importorskip("pyvista")
    reader = pv.get_reader(out / "fields.xdmf")
    assert reader.time_values == [t for t, _ in grids]
    for t, grid in grids:
        reader.set_active_time_value(t)
        data = reader.read()
        data = data.combine() if isinstance(data, pv.MultiBlock) else data
        assert data.n_points == grid.points.shape[0] and data.n_cells == grid.cells.shape[0]


@pytest.mark.parametrize("where", ["before_move", "between_moves"])
def test_resume_across_a_band_move_is_bit_identical(runs, tmp_path, where):
    """Stopped at the step whose state makes the next step move the band, or between the two
    moves; the resumed run rebuilds the checkpoint's band and moves it at the same states."""
    log = runs["log"]  # log[k]: rebuilds before step k + 1 (a move comes before its step)
    first, second = log.index(1), log.index(2)
    stop = first if where == "before_move" else (first + 1 + second) // 2
    out = tmp_path / "run"
    kw = dict(progress=False, cache_dir=runs["cache"])
    assert run(runs["scene"], out, observers=[StopAfter(stop)], **kw).outcome == "interrupted"
    ck = load_checkpoint(out)
    assert int(ck["band_rebuilds"]) == (0 if where == "before_move" else 1)
    t_stop = FieldSeries(out / "fields.xdmf").times()[-1]
    assert t_stop == float(load_run(out).series["t"][-1])
    # fields written after the checkpoint on a mesh of their own (a run killed before its next
    # checkpoint): the resume drops that time and its mesh
    last = FieldSeries(out / "fields.xdmf").grids()[-1][1]
    moved = FieldGrid(
        last.points + [1.0, 0.0, 0.0], last.cells, last.displacement, last.solid_pressure
    )
    append_run_fields(out, t_stop + 1e-3, moved)
    resumed = as_dict(run(runs["scene"], out, resume=True, **kw))
    assert resumed["outcome"] == "t_end"
    assert resumed["front_band"]["rebuilds"] == runs["band"]["front_band"]["rebuilds"]
    a, b = load_run(out).series, load_run(runs["out"]).series
    assert all(np.array_equal(a[k], b[k]) for k in b), "series differ"
    final, ref = (
        load_checkpoint(out),
        load_checkpoint(runs["out"]),
    )
    for key in ("p", "w", "scalars", "X", "X_prev", "X_older", "band"):
        assert np.array_equal(final[key], ref[key]), key
    # the field series: the uninterrupted run's times, plus the stop's final fields
    series_meshes(out)
    got, want = (dict(FieldSeries(d / "fields.xdmf").grids()) for d in (out, runs["out"]))
    assert sorted(got) == sorted({*want, t_stop})
    for t, grid in want.items():
        assert np.array_equal(got[t].points, grid.points), t
        assert np.array_equal(got[t].displacement, grid.displacement), t


def test_line_round_off_bound_holds_between_bands():
    scene = load_scene("two-phase-st", ["numerics.h_surface=0.2", BAND])
    a, b = (
        Model.from_scene(scene, band=band, cache_dir=None) for band in [(0.0, 2.5), (9.5, 13.0)]
    )
    assert a.film.line.r.shape == b.film.line.r.shape
    assert np.max(np.abs(a.film.line.r - b.film.line.r)) <= LINE_ROUND_OFF


def test_quasi_steady_model_gets_the_band_around_its_front():
    from femcell.coupling.model import quasi_steady_closure

    scene = load_scene("two-phase-st", ["numerics.h_surface=0.2", BAND])
    closure = quasi_steady_closure(scene, 10.0, "p_b", 20.0)
    model = Model.from_scene(scene, closure=closure, quasi_steady=True)
    assert model.band == band_for(scene, 10.0) and model.band[0] < 10.0 < model.band[1]


def test_cli_refuses_a_bad_front_band_in_one_line(tmp_path, capsys):
    from femcell.cli import main

    code = main(
        ["run", "two-phase-st", "--out", str(tmp_path / "r"), "--set", "numerics.front_band=2"]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "numerics.front_band = 2.0" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "r").exists()
