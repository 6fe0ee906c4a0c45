"""RunResult and femcell.load: a run's results as one object, the same from memory and disk."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import femcell
from femcell.cli import main
from femcell.config.scene import Scene
from femcell.config.toml_io import load_scene
from femcell.io.fields import FieldSeries
from femcell.io.run_result import Profiles, RunResult, load

SETS = ["numerics.h_surface=0.2", "stopping.t_end=0.06", "output.fields_every=4"]


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """The same short two-phase run in memory and through the command line."""
    scene = load_scene("two-phase", SETS)
    memory = femcell.run(scene, progress=False)
    out = tmp_path_factory.mktemp("result") / "run"
    sets = [a for s in SETS for a in ("--set", s)]
    assert main(["run", "two-phase", "--out", str(out), "--quiet", *sets]) == 0
    return memory, load(out)


def test_load_round_trips_the_in_memory_run(pair):
    """femcell.load gives back the scene, outcome, series, diagnostics and profiles."""
    memory, disk = pair
    assert isinstance(disk, RunResult) and disk.run_dir is not None and memory.run_dir is None
    assert isinstance(disk.scene, Scene) and disk.scene == memory.scene
    assert disk.scene.to_dict() == load_scene("two-phase", SETS).to_dict()
    assert disk.outcome == memory.outcome == "t_end"
    for got, want in ((disk.series, memory.series), (disk.diagnostics, memory.diagnostics)):
        assert sorted(got) == sorted(want)
        assert all(np.array_equal(got[k], want[k]) for k in want)
    assert list(disk.series) == ["t", "R", "Rdot", "p_b", "Q", "b_min", "r_bmin"]
    a, b = disk.profiles(), memory.profiles()
    assert isinstance(a, Profiles) and a.b.shape == (a.t.size, a.r.size)
    for name in ("r", "t", "b", "p", "w", "R", "m"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert femcell.load is load


def test_profiles_at_a_time_are_the_nearest_stored(pair):
    _, disk = pair
    every = disk.profiles()
    for t in (0.0, 0.031, 1e9):
        one = disk.profiles(t=t)
        i = int(np.argmin(np.abs(every.t - t)))
        assert one.t == every.t[i] and isinstance(one.t, float) and isinstance(one.R, float)
        assert np.array_equal(one.b, every.b[i]) and np.array_equal(one.m, every.m[i])
        assert np.array_equal(one.w, one.b - 1.0) or np.allclose(one.w, one.b - 1.0)


def test_fields_from_disk_and_the_in_memory_final_fields(pair):
    """A run directory's field series through the io.fields reader; an in-memory run keeps its
    final state only, the same as the directory's last time."""
    memory, disk = pair
    steps = disk.fields()
    assert [t for t, _ in steps] == FieldSeries(disk.run_dir / "fields.xdmf").times()
    assert steps[-1][0] == disk.series["t"][-1] and len(steps) >= 2
    ((t, grid),) = memory.fields()
    assert t == steps[-1][0]
    for name in ("points", "cells", "displacement", "solid_pressure"):
        assert np.array_equal(getattr(grid, name), getattr(steps[-1][1], name)), name


def test_an_in_memory_run_without_fields_says_why():
    empty = RunResult(None, {"outcome": "t_end"}, {}, {})
    with pytest.raises(ValueError, match="keeps only its final slab fields"):
        empty.fields()
    with pytest.raises(ValueError, match="no profiles stored"):
        empty.profiles()
    assert empty.outcome == "t_end" and RunResult(None, {}, {}, {}).outcome == "running"


def test_plot_in_memory_and_from_disk(pair, tmp_path):
    memory, disk = pair
    with pytest.raises(ValueError, match="give out=DIR"):
        memory.plot()
    paths = memory.plot(("series", "profiles"), out=tmp_path / "pictures")
    assert [p.name for p in paths] == ["series.png", "profiles_b.png", "profiles_p.png"]
    assert all(p.is_file() and p.stat().st_size > 1000 for p in paths)
    (path,) = disk.plot("series")
    assert path == disk.run_dir / "series.png" and path.is_file()
    with pytest.raises(ValueError, match="must be some of"):
        disk.plot("nothing")


def test_plot_the_in_memory_final_slab(pair, tmp_path):
    pytest.importorskip("pyvista")
    memory, _ = pair
    (path,) = memory.plot("slab", out=tmp_path)
    assert path == tmp_path / "slab_displacement.png" and path.stat().st_size > 10000


def test_export_in_memory_and_from_disk(pair, tmp_path):
    meshio = pytest.importorskip("meshio")
    memory, disk = pair
    with pytest.raises(ValueError, match="give out=DIR"):
        memory.export("vtu")
    (path, pvd) = memory.export("vtu", tmp_path / "mem")
    mesh = meshio.read(path)
    ((_, grid),) = memory.fields()
    assert np.array_equal(mesh.point_data["displacement"], grid.displacement)
    assert pvd.name == "fields.pvd"
    written = disk.export("vtu")
    assert len(written) == len(disk.fields()) + 1
    assert all(p.parent == disk.run_dir / "export-vtu" for p in written)


def test_to_json_reads_back(pair):
    memory, disk = pair
    for result in (memory, disk):
        data = json.loads(result.to_json())
        assert data["outcome"] == "t_end" and data["series"]["t"] == result.series["t"].tolist()
        assert data["scene"]["injection"]["p_a"] == math.inf  # written as 1e999
        assert data["diagnostics"]["newton_its"] == result.diagnostics["newton_its"].tolist()
        assert "scene" not in data["summary"]
    assert json.loads(memory.to_json())["run_dir"] is None
    assert json.loads(disk.to_json())["run_dir"] == str(disk.run_dir)


def test_load_of_a_running_or_missing_run(tmp_path, pair):
    _, disk = pair
    with pytest.raises(FileNotFoundError, match="not a run directory"):
        load(tmp_path)
    summary = json.loads((disk.run_dir / "summary.json").read_text())
    partial = tmp_path / "partial"
    partial.mkdir()
    lines = (disk.run_dir / "series.csv").read_text().splitlines()
    (partial / "series.csv").write_text("\n".join(lines[:4]) + "\n")
    (partial / "summary.json").write_text(json.dumps({**summary, "outcome": "running"}))
    running = load(partial)
    assert running.outcome == "running" and running.series["t"].size == 3
    assert running.scene == disk.scene and running.diagnostics == {}
    assert "running" in repr(running) and str(partial) in repr(running)


def test_reading_results_needs_no_mpi_or_dolfinx():
    """femcell.load and RunResult stay light: analysis and plotting of a run directory import
    neither MPI nor dolfinx."""
    import subprocess
    import sys

    code = (
        "import sys, femcell; femcell.load; import femcell.io.run_result;"
        "print(*(m in sys.modules for m in ('mpi4py', 'dolfinx', 'petsc4py')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False", "False"]


@pytest.mark.parametrize("on_disk", [False, True])
def test_a_rigid_cells_run_says_it_has_no_slab_fields(tmp_path, on_disk):
    """Used to: "an in-memory run keeps only its final slab fields" (and, from its run
    directory, "fields.xdmf is missing (the run wrote no fields yet)") for a run with no slab."""
    scene = load_scene("two-phase", ["cell.rigid=true", "stopping.t_end=0.05"])
    result = femcell.run(scene, tmp_path / "run" if on_disk else None, progress=False)
    if on_disk:
        result = femcell.load(tmp_path / "run")
    assert result.outcome == "t_end"
    with pytest.raises(ValueError, match=r"a rigid cell \(cell.rigid = true\) has no slab fields"):
        result.fields()
