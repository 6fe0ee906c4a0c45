"""The run-output contract: exact round trips, refusal of NaN, checkpoints, resume, XDMF/VTK."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
from mpi4py import MPI
from scipy.spatial import cKDTree

from femcell import __version__
from femcell.config.scene import Scene
from femcell.io.output import DIAGNOSTICS_COLUMNS, SERIES_COLUMNS, Profile, RunWriter, StepRecord
from femcell.io.results import load_checkpoint, load_run

EXTRA = ("cond", "front_its")


def writer_scene(two_phase: bool) -> Scene:
    law = "syringe" if two_phase else "single-phase"
    return Scene.from_dict({"name": "unit", "injection": {"law": law, "p_a": 559.0}})


def records(n: int, two_phase: bool, t0: float = 0.0) -> list[StepRecord]:
    """Awkward floats (thirds, tiny, huge, negative) to test the exact round trip."""
    rng = np.random.default_rng(7)
    t = t0 + np.cumsum(rng.uniform(1e-3, 0.1, n)) / 3
    out = []
    for k in range(n):
        v = rng.normal(size=8) * 10.0 ** rng.integers(-300, 300, 8).clip(-30, 30)
        R, Rdot = (0.5 + t[k] / 7, v[0]) if two_phase else (0.0, 0.0)
        extra = {"cond": abs(v[6]) + 1e-300, "front_its": float(k % 4)}
        out.append(StepRecord(t[k], R, Rdot, *v[1:5], 1 / 3, k + 1, v[5], v[7], extra))
    return out


def profile(rec: StepRecord, r: np.ndarray, two_phase: bool) -> Profile:
    w = np.sin(r * (1 + rec.t)) / 3
    m = np.where(r < rec.R, 0.1 + r / 30, 0.0) if two_phase else None
    return Profile(rec.t, 1 + w, np.exp(-r) * rec.p_b, w, rec.R if two_phase else None, m)


def write_run(path, r, two_phase, n=6, u=None, p_s=None, finish=True) -> list[StepRecord]:
    recs = records(n, two_phase)
    with RunWriter(path, MPI.COMM_WORLD, writer_scene(two_phase), r, two_phase, EXTRA) as w:
        for k, rec in enumerate(recs):
            w.write_step(rec)
            if k % 2 == 0:
                w.write_profile(profile(rec, r, two_phase))
            if u is not None and k in (1, n - 1):
                w.write_fields(rec.t, u, p_s)
        if u is not None:
            w.write_final_fields(u, p_s)
        w.checkpoint({"t": recs[-1].t, "state": np.arange(5.0)})
        if finish:
            w.finish({"outcome": "t_end", "message": "done", "timings": {"step": 0.5}})
    return recs


@pytest.mark.parametrize("two_phase", [True, False])
def test_round_trip_is_exact(tmp_path, slab_fields, two_phase):
    r = slab_fields[0]
    recs = write_run(tmp_path, r, two_phase)
    run = load_run(tmp_path)
    assert (tmp_path / "series.csv").read_text().splitlines()[0] == "t,R,Rdot,p_b,Q,b_min,r_bmin"
    header = (tmp_path / "diagnostics.csv").read_text().splitlines()[0]
    assert header == ",".join((*DIAGNOSTICS_COLUMNS, *EXTRA))
    for name in SERIES_COLUMNS:
        assert np.array_equal(run.series[name], [getattr(rec, name) for rec in recs]), name
    for name in DIAGNOSTICS_COLUMNS:
        assert np.array_equal(run.diagnostics[name], [getattr(rec, name) for rec in recs]), name
    for name in EXTRA:
        assert np.array_equal(run.diagnostics[name], [rec.extra[name] for rec in recs]), name
    assert run.diagnostics["newton_its"].dtype.kind == "i"

    written = [profile(rec, r, two_phase) for rec in recs[::2]]
    expected = {"r": r, "t": [p.t for p in written], "b": [p.b for p in written]}
    expected.update(p=[p.p for p in written], w=[p.w for p in written])
    if two_phase:
        expected.update(R=[p.R for p in written], m=[p.m for p in written])
    assert sorted(run.profiles) == sorted(expected)
    for name, value in expected.items():
        assert np.array_equal(run.profiles[name], np.asarray(value)), name
    assert run.profile_attrs["scene"] == writer_scene(two_phase).to_dict()
    assert run.profile_attrs["femcell_version"] == __version__
    assert run.two_phase is two_phase
    assert run.profile_at(recs[2].t + 1e-9) == 1

    s = run.summary
    assert (s["outcome"], s["t_final"], s["steps"]) == ("t_end", recs[-1].t, len(recs))
    assert s["scene"] == writer_scene(two_phase).to_dict() and s["message"] == "done"
    assert s["timings"] == {"step": 0.5} and s["wall_s"] >= 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def test_single_phase_rules(tmp_path, slab_fields):
    r = slab_fields[0]
    w = RunWriter(tmp_path, MPI.COMM_WORLD, writer_scene(False), r, False, EXTRA)
    rec = records(1, False)[0]
    with pytest.raises(ValueError, match="single-phase"):
        w.write_step(StepRecord(**{**rec.__dict__, "R": 0.5}))
    with pytest.raises(ValueError, match="single-phase"):
        w.write_profile(Profile(0.1, r, r, r, R=0.5, m=0 * r))
    w2 = RunWriter(tmp_path / "two", MPI.COMM_WORLD, writer_scene(True), r, True, EXTRA)
    with pytest.raises(ValueError, match="required"):
        w2.write_profile(Profile(0.1, r, r, r))
    w.finish({"outcome": "steady"})
    w2.finish({"outcome": "escaped"})


def test_nonfinite_and_bad_input_are_refused(tmp_path, slab_fields):
    r, u, p_s = slab_fields
    recs = records(3, True)
    w = RunWriter(tmp_path, MPI.COMM_WORLD, writer_scene(True), r, True, EXTRA)
    w.write_step(recs[0])
    w.write_profile(profile(recs[0], r, True))
    bad = [
        StepRecord(**{**recs[1].__dict__, "p_b": math.nan}),
        StepRecord(**{**recs[1].__dict__, "b_min": -math.inf}),
        StepRecord(**{**recs[1].__dict__, "extra": {"cond": math.inf, "front_its": 1.0}}),
        StepRecord(**{**recs[1].__dict__, "extra": {"cond": 1.0}}),  # a missing column
        StepRecord(**{**recs[1].__dict__, "t": recs[0].t}),  # t does not increase
        StepRecord(**{**recs[1].__dict__, "newton_its": 2.5}),
    ]
    for rec in bad:
        with pytest.raises(ValueError):
            w.write_step(rec)
    good = profile(recs[1], r, True)
    for change in ({"b": np.where(r > 1, np.nan, 1.0)}, {"R": math.inf}, {"m": r[:-1]}):
        with pytest.raises(ValueError):
            w.write_profile(Profile(**{**good.__dict__, **change}))
    p_bad = p_s.copy()
    p_bad.x.array[0] = math.nan
    with pytest.raises(ValueError, match="not finite"):
        w.write_fields(recs[0].t, u, p_bad)
    with pytest.raises(ValueError, match="outcome"):
        w.finish({"outcome": "done"})
    w.finish({"outcome": "choked"})
    run = load_run(tmp_path)
    assert run.series["t"].tolist() == [recs[0].t]
    assert run.profiles["t"].tolist() == [recs[0].t]
    assert not (tmp_path / "fields.xdmf").exists()


def test_checkpoint_round_trip(tmp_path, slab_fields):
    w = RunWriter(tmp_path, MPI.COMM_WORLD, writer_scene(True), slab_fields[0], True)
    state = {"t": 1 / 3, "R": 0.7, "step": 12, "x": np.linspace(0, 1, 7), "ids": np.arange(4)}
    w.checkpoint(state)
    w.checkpoint({**state, "t": 2 / 3})  # replaced, not appended
    back = load_checkpoint(tmp_path)
    assert back.keys() == {*state, "scene_hash"} and back["t"] == 2 / 3 and back["R"] == 0.7
    assert isinstance(back["t"], float) and back["step"] == 12 and isinstance(back["step"], int)
    assert np.array_equal(back["x"], state["x"]) and back["ids"].dtype == state["ids"].dtype
    with pytest.raises(ValueError, match="numeric"):
        w.checkpoint({"bad": None})
    w.finish({"outcome": "t_end"})


def test_summary_running_then_final(tmp_path, slab_fields):
    def summary():
        return json.loads((tmp_path / "summary.json").read_text())

    w = RunWriter(tmp_path, MPI.COMM_WORLD, writer_scene(False), slab_fields[0], False, EXTRA)
    assert summary()["outcome"] == "running" and summary()["steps"] == 0
    assert summary()["scene"] == writer_scene(False).to_dict()
    recs = records(3, False)
    for rec in recs:
        w.write_step(rec)
    w.checkpoint({"t": recs[-1].t})
    assert (summary()["outcome"], summary()["steps"], summary()["t_final"]) == (
        "running",
        3,
        recs[-1].t,
    )
    w.finish({"outcome": "steady", "b_min_final": np.float64(0.5), "t_final": 9.0})
    s = summary()
    assert (s["outcome"], s["steps"], s["t_final"], s["b_min_final"]) == ("steady", 3, 9.0, 0.5)
    w.finish({"outcome": "failed"})  # a second finish changes nothing
    assert summary()["outcome"] == "steady"


def test_exception_leaves_failed_run_with_rows(tmp_path, slab_fields):
    r = slab_fields[0]
    recs = records(5, True)
    with pytest.raises(RuntimeError, match="boom"):
        with RunWriter(tmp_path, MPI.COMM_WORLD, writer_scene(True), r, True, EXTRA) as w:
            for rec in recs[:3]:
                w.write_step(rec)
            raise RuntimeError("boom")
    run = load_run(tmp_path)
    assert run.summary["outcome"] == "failed" and "RuntimeError: boom" in run.summary["message"]
    assert run.series["t"].tolist() == [rec.t for rec in recs[:3]]
    with RunWriter(tmp_path / "b", MPI.COMM_WORLD, writer_scene(True), r, True, EXTRA) as w:
        w.write_step(recs[0])
    assert load_run(tmp_path / "b").summary["outcome"] == "failed"  # no finish() called


def xdmf_times(path) -> dict[str, list[float]]:
    """Field name -> the times of the grids carrying it (one grid per time holds both)."""
    out: dict[str, list[float]] = {}
    for grid in ET.parse(path).getroot().iter("Grid"):
        if grid.get("GridType") == "Uniform":
            t = float(grid.find("Time").get("Value"))
            for attribute in grid.iter("Attribute"):
                out.setdefault(attribute.get("Name"), []).append(t)
    return out


def test_resume_truncates_and_appends(tmp_path, slab_fields):
    r, u, p_s = slab_fields
    recs = records(8, True)
    w = RunWriter(tmp_path, MPI.COMM_WORLD, writer_scene(True), r, True, EXTRA)
    for k, rec in enumerate(recs[:6]):
        w.write_step(rec)
        w.write_profile(profile(rec, r, True))
        if k % 2 == 1:
            w.write_fields(rec.t, u, p_s)
        if k == 2:
            w.checkpoint({"t": rec.t, "x": np.ones(3)})
    del w  # "crash": no finish; then a row cut short by the kill
    with open(tmp_path / "series.csv", "a") as fh:
        fh.write("0.99,0.5,1e-")
    t_ckpt = load_checkpoint(tmp_path)["t"]
    assert t_ckpt == recs[2].t and load_run(tmp_path).series["t"].size == 6

    w = RunWriter(tmp_path, MPI.COMM_WORLD, writer_scene(True), r, True, EXTRA, resume=True)
    assert (w.steps, w.t_last) == (3, t_ckpt)
    run = load_run(tmp_path)
    assert run.series["t"].tolist() == [rec.t for rec in recs[:3]]
    assert run.diagnostics["t"].tolist() == [rec.t for rec in recs[:3]]
    assert run.profiles["t"].tolist() == [rec.t for rec in recs[:3]]
    assert xdmf_times(tmp_path / "fields.xdmf")["displacement"] == [recs[1].t]
    with h5py.File(tmp_path / "fields.h5") as h5:
        assert len(h5["steps"]) == 1 and sorted(h5["steps"][next(iter(h5["steps"]))]) == [
            "displacement",
            "solid_pressure",
        ]
    assert "ns0" not in (tmp_path / "fields.xdmf").read_text()

    later = records(3, True, t0=recs[2].t)
    for rec in later:
        w.write_step(rec)
        w.write_profile(profile(rec, r, True))
    w.write_fields(later[-1].t, u, p_s)
    w.finish({"outcome": "escaped"})
    run = load_run(tmp_path)
    assert run.series["t"].tolist() == [rec.t for rec in recs[:3] + later]
    assert run.profiles["b"].shape == (6, r.size)
    assert run.summary["steps"] == 6 and run.summary["resumed_from"] == t_ckpt
    assert xdmf_times(tmp_path / "fields.xdmf")["solid_pressure"] == [recs[1].t, later[-1].t]
    pv = pytest.importorskip("pyvista")  # the pruned and appended file still reads in VTK
    assert np.allclose(
        pv.get_reader(tmp_path / "fields.xdmf").time_values, [recs[1].t, later[-1].t]
    )
    with pytest.raises(ValueError, match="film nodes"):  # refused before any file is changed
        RunWriter(tmp_path, MPI.COMM_WORLD, writer_scene(True), r[::2], True, EXTRA, resume=True)
    assert load_run(tmp_path).series["t"].size == 6


def nodal_values(f) -> tuple[np.ndarray, np.ndarray]:
    """Node coordinates (n, 2) and values (n, bs) of a Lagrange Function."""
    x = f.function_space.tabulate_dof_coordinates()[:, :2]
    return x, f.x.array.reshape(x.shape[0], -1)


def test_xdmf_fields_readable(tmp_path, slab_fields):
    r, u, p_s = slab_fields
    recs = write_run(tmp_path, r, True, u=u, p_s=p_s)
    times = [recs[1].t, recs[-1].t]
    assert xdmf_times(tmp_path / "fields.xdmf") == {"displacement": times, "solid_pressure": times}
    with h5py.File(tmp_path / "fields.h5") as h5:
        geometry = h5["mesh/points"][:, :2]
        steps = [h5["steps"][k] for k in sorted(h5["steps"])]
        data = [[g["displacement"][:] for g in steps], [g["solid_pressure"][:] for g in steps]]
    x, exact = nodal_values(u)  # the P2 nodes of u: an exact comparison
    dist, idx = cKDTree(x).query(geometry)
    assert dist.max() < 1e-12 and geometry.shape[0] == x.shape[0] and len(data[0]) == 2
    for v in data[0]:
        assert v.shape == (x.shape[0], 3) and np.all(v[:, 2] == 0)
        assert np.allclose(v[:, :2], exact[idx], rtol=0, atol=1e-14)
    xp, pressure = nodal_values(p_s)  # P1: equal at the vertices
    dist, idx = cKDTree(geometry).query(xp)
    assert dist.max() < 1e-12 and np.allclose(data[1][-1][idx], pressure[:, 0], atol=1e-13)
    pv = pytest.importorskip("pyvista")
    reader = pv.get_reader(tmp_path / "fields.xdmf")  # VTK's XDMF reader, as in ParaView
    assert np.allclose(reader.time_values, times)
    reader.set_active_time_value(times[-1])
    grid = reader.read()
    grid = grid.combine() if isinstance(grid, pv.MultiBlock) else grid
    assert grid.n_points == geometry.shape[0]  # the mesh once, with both fields
    assert np.allclose(grid["displacement"], data[0][-1])
    assert np.allclose(grid["solid_pressure"], data[1][-1])


def test_final_fields_are_p2(tmp_path, slab_fields):
    r, u, p_s = slab_fields
    write_run(tmp_path, r, False, u=u, p_s=p_s)
    pv = pytest.importorskip("pyvista")
    grid = pv.read(tmp_path / "fields_final.pvd").combine()
    assert set(grid.celltypes) == {pv.CellType.QUADRATIC_TRIANGLE}
    x, exact = nodal_values(u)
    assert grid.n_points == x.shape[0]
    dist, idx = cKDTree(x).query(grid.points[:, :2])
    assert dist.max() < 1e-12
    assert np.allclose(grid["displacement"][:, :2], exact[idx], rtol=0, atol=1e-14)
    xp, pressure = nodal_values(p_s)  # P1, so compare at the vertices only
    dist, idx = cKDTree(grid.points[:, :2]).query(xp)
    assert np.allclose(grid["solid_pressure"][idx], pressure[:, 0], rtol=0, atol=1e-14)
