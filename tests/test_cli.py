"""The command line: run writes a result directory, bad input is one line with exit code 2."""

from __future__ import annotations

import json

from femcell.cli import main
from femcell.config.toml_io import load_scene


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
    assert "t_end" in capsys.readouterr().out  # the result line goes to stdout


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


def test_failed_run_exits_1_with_its_message(tmp_path, capsys):
    """Newton limited to one iteration and no retries: the first step fails during the run."""
    sets = ["numerics.h_surface=0.2", "numerics.snes_max_it=1", "numerics.max_retries=0"]
    argv = ["run", "single-phase", "--out", str(tmp_path), "--quiet"]
    code = main([*argv, *(a for s in sets for a in ("--set", s))])
    err = capsys.readouterr().err
    assert code == 1
    assert "failed at t = 0" in err and "step at t = 0 failed after 1 tries" in err


def test_value_error_during_a_run_is_a_failure_not_bad_input(tmp_path, capsys, monkeypatch):
    """Only a SceneError (validation) exits 2; a ValueError raised mid-run exits 1."""
    import femcell.simulation as simulation

    def broken(*args, **kwargs):
        raise ValueError("matrix is singular")

    monkeypatch.setattr(simulation.Model, "from_scene", broken)
    code = main(["run", "single-phase", "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 1
    assert err.strip() == "femcell run: failed: ValueError: matrix is singular"


def test_bad_input_is_caught_before_any_solver_starts(tmp_path, capsys, monkeypatch):
    """Mesh ranges are the scene's: numerics.growth = 1 is rejected in the user's key names
    before the model is built (it used to pass the scene and fail in the mesher)."""
    import femcell.simulation as simulation

    def must_not_run(*args, **kwargs):
        raise AssertionError("a solver was set up for bad input")

    monkeypatch.setattr(simulation.Model, "from_scene", must_not_run)
    for bad, message in [
        ("numerics.growth=1", "numerics.growth = 1.0: must be > 1 and <= 3"),
        ("numerics.h_surface=0.75", "numerics.h_surface = 0.75: must be > 0 and <= 0.5"),
        ("numerics.petsc.-ksp_type='cg'", "numerics.petsc.-ksp_type: not a PETSc option name"),
    ]:
        code = main(["run", "single-phase", "--out", str(tmp_path), "--set", bad])
        assert code == 2
        assert message in capsys.readouterr().err
    assert main(["run", str(tmp_path / "missing.toml"), "--out", str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["quasisteady", "--gap", "30"]) == 2
    assert "--gap = 30.0: must be > 0 and < cell.Rout = 20.0" in capsys.readouterr().err


def test_petsc_table_shows_and_round_trips(tmp_path, capsys):
    sets = ["numerics.petsc.ksp_type='preonly'", "numerics.petsc.snes_linesearch_damping=0.5"]
    assert main(["show", "two-phase", *(a for s in sets for a in ("--set", s))]) == 0
    text = capsys.readouterr().out
    assert '[numerics.petsc]\nksp_type = "preonly"\nsnes_linesearch_damping = 0.5\n' in text
    path = tmp_path / "s.toml"
    path.write_text(text)
    petsc = load_scene(str(path)).numerics.petsc
    assert petsc == {"ksp_type": "preonly", "snes_linesearch_damping": 0.5}
    assert type(petsc) is dict
