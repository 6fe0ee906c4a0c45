"""femcell sweep: variants on an mpi4py.futures pool (launched under mpirun by the command)."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.io.results import load_run
from femcell.simulation import run

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.mpi
def test_sweep_runs_each_variant_like_a_serial_run(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    cmd = [
        sys.executable,
        "-m",
        "femcell",
        "sweep",
        "two-phase",
        "--param",
        "bubble.Rinit",
        "--values",
        "4,12",
        "--set",
        "numerics.h_surface=0.2",
        "--set",
        "stopping.t_end=0.3",
        "--out",
        str(tmp_path),
        "--workers",
        "2",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    with open(tmp_path / "sweep.csv", newline="") as fh:
        rows = {float(r["value"]): r for r in csv.DictReader(fh)}
    assert set(rows) == {4.0, 12.0}
    for value, row in rows.items():
        assert row["outcome"] == "t_end"
        data = load_run(tmp_path / f"Rinit={row['value']}")
        serial = run(
            load_scene(
                "two-phase",
                ["numerics.h_surface=0.2", "stopping.t_end=0.3", f"bubble.Rinit={value}"],
            ),
            None,
            progress=False,
        )
        assert np.allclose(data.series["R"], serial.series["R"], rtol=1e-10)
        assert float(row["b_min_final"]) == pytest.approx(serial.series["b_min"][-1])


def test_sweep_rejects_a_bad_value_before_running(tmp_path, capsys):
    from femcell.cli import main

    code = main(
        [
            "sweep",
            "two-phase",
            "--param",
            "bubble.Rinit",
            "--values",
            "4,25",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 2 and "bubble.Rinit = 25" in capsys.readouterr().err
    assert not (tmp_path / "sweep.csv").exists()


def test_sweep_result_rows_and_json(tmp_path):
    from femcell.studies.sweep import SweepResult

    rows = (dict(value=4.0, outcome="t_end", t_final=0.3), dict(value=12.0, outcome="choked"))
    result = SweepResult("bubble.Rinit", (4.0, 12.0), rows, tmp_path / "sweep.csv")
    assert result.column("outcome") == ["t_end", "choked"]
    import json

    assert json.loads(result.to_json()) == {
        "param": "bubble.Rinit",
        "table": str(tmp_path / "sweep.csv"),
        "rows": [dict(r) for r in rows],
    }
