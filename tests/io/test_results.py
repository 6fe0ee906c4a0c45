"""Reading run directories back, on hand-made files: cut rows, a running writer, fallbacks."""

from __future__ import annotations

import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from femcell.io.results import RunData, load_checkpoint, load_run, read_csv

SERIES_HEADER = "t,R,Rdot,p_b,Q,b_min,r_bmin\n"


def test_read_csv_exact_and_drops_incomplete_rows(tmp_path):
    path = tmp_path / "diagnostics.csv"
    t = [1 / 3, 2 / 3 + 1e-300, 1e30 / 7]
    rows = [f"{ti!r},0.1,{k + 1},{-ti / 11!r},5e-324" for k, ti in enumerate(t)]
    path.write_text(
        "t,dt,newton_its,volume_error,Q_out\n"
        + "".join(row + "\n" for row in rows[:2])
        + "1.0,nan,3,0,0\n"  # not finite: dropped
        + "1.0,x,3,0,0\n"  # not a number: dropped
        + rows[2]
        + "\n0.99,0.5,1e-"  # cut short by a killed writer
    )
    with pytest.warns(UserWarning, match=r"dropped 3 row\(s\) \(a partial last row"):
        data = read_csv(path)
    assert list(data) == ["t", "dt", "newton_its", "volume_error", "Q_out"]
    assert data["t"].tolist() == t and data["volume_error"].tolist() == [-ti / 11 for ti in t]
    assert data["newton_its"].dtype == np.int64 and data["newton_its"].tolist() == [1, 2, 3]
    assert data["Q_out"].tolist() == [5e-324] * 3


def test_read_csv_header_only(tmp_path):
    (tmp_path / "series.csv").write_text(SERIES_HEADER)
    data = read_csv(tmp_path / "series.csv")
    assert list(data) == SERIES_HEADER.strip().split(",")
    assert all(v.shape == (0,) for v in data.values())


def test_load_run_series_only(tmp_path):
    (tmp_path / "series.csv").write_text(SERIES_HEADER + "0.5,0,0,1,2,0.3,0.1\n")
    run = load_run(tmp_path)
    assert isinstance(run, RunData) and run.path == tmp_path
    assert (run.diagnostics, run.profiles, run.summary, run.profile_attrs) == ({}, {}, {}, {})
    assert run.scene == {} and run.label == tmp_path.name and run.two_phase is False
    with pytest.raises(ValueError, match="no profiles"):
        run.profile_at(0.5)
    (tmp_path / "series.csv").write_text(SERIES_HEADER + "0.5,0.7,0.1,1,2,0.3,0.1\n")
    assert load_run(tmp_path).two_phase is True  # no scene: R != 0 decides


def test_load_run_while_writer_is_one_row_ahead(tmp_path):
    (tmp_path / "series.csv").write_text(SERIES_HEADER + "0.5,0.7,0.1,1,2,0.3,0.1\n")
    scene = {"name": "demo", "injection": {"law": "syringe"}}
    r = np.linspace(0.0, 3.0, 5)
    with h5py.File(tmp_path / "profiles.h5", "w") as f:
        f["r"] = r
        f["t"] = [0.1, 0.3]
        f["R"] = [0.5, 0.6, 0.7]  # written before t: one row ahead
        for name in "bpwm":
            f[name] = np.arange(15.0).reshape(3, 5)
        f.attrs["scene"] = json.dumps(scene)
    run = load_run(tmp_path)
    assert run.profiles["t"].tolist() == [0.1, 0.3] and run.profiles["R"].tolist() == [0.5, 0.6]
    assert run.profiles["b"].shape == (2, 5) and np.array_equal(run.profiles["r"], r)
    assert run.profile_attrs["scene"] == scene and run.scene == scene  # no summary yet
    assert run.label == "demo" and run.two_phase is True and run.profile_at(0.25) == 1
    summary = {"outcome": "running", "scene": {**scene, "name": "from summary"}}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    assert load_run(tmp_path).label == "from summary"


def test_load_checkpoint_scalars(tmp_path):
    np.savez(tmp_path / "checkpoint.npz", t=np.float64(1 / 3), step=np.int64(4), x=np.ones(3))
    back = load_checkpoint(tmp_path)
    assert back["t"] == 1 / 3 and isinstance(back["t"], float)
    assert back["step"] == 4 and isinstance(back["step"], int)
    assert np.array_equal(back["x"], np.ones(3))


def test_output_reexports_the_readers():
    import femcell.io.output
    import femcell.io.results

    assert femcell.io.output.load_checkpoint is femcell.io.results.load_checkpoint
    assert "load_checkpoint" in femcell.io.output.__all__


def test_import_is_light():
    code = (
        "import sys, femcell.io.results; "
        "print(*(m in sys.modules for m in ('femcell.io.output', 'mpi4py', 'dolfinx')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False", "False"]
