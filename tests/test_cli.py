"""The command line: run writes a result directory, bad input is one line with exit code 2."""

from __future__ import annotations

import json

from femcell.cli import main
from femcell.config.scene import load_scene


def test_run_writes_results(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "run",
            "single-phase",
            "--out",
            str(out),
            "--quiet",
            "--set",
            "numerics.h_surface=0.2",
            "--set",
            "stopping.t_end=0.02",
        ]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "t_end" and summary["scene"]["numerics"]["h_surface"] == 0.2
    assert "t_end" in capsys.readouterr().err


def test_bad_input_is_one_line_and_exit_code_2(tmp_path, capsys):
    code = main(["run", "single-phase", "--out", str(tmp_path), "--set", "injection.Q0=-1"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip() == "femcell run: error: injection.Q0 = -1.0: must be >= 0"
    assert not (tmp_path / "series.csv").exists()
    assert main(["run", "no-such-scene", "--out", str(tmp_path)]) == 2
    assert "bundled scenes" in capsys.readouterr().err


def test_show_round_trips_and_scenes_lists(tmp_path, capsys):
    assert main(["show", "two-phase-st", "--set", "bubble.Gamma=2.5"]) == 0
    text = capsys.readouterr().out
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert load_scene(str(path)).bubble.Gamma == 2.5
    assert main(["scenes"]) == 0
    listing = capsys.readouterr().out
    assert "single-phase" in listing and "choke" in listing
