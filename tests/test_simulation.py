"""femcell.Simulation: a run in memory or into a run directory, driven whole or step by step.

The numbers do not depend on how a run is kept or driven: the in-memory series, diagnostics and
profiles are those a run directory holds (written with ``repr``: exactly), and ``step()`` /
``advance(t)`` take the steps ``run()`` takes.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import femcell
import femcell.simulation as simulation
from femcell.cli import main
from femcell.config.toml_io import load_scene
from femcell.io.rundir import RunDirError
from femcell.simulation import Simulation, StepReport
from femcell.stepping.observers import RunObserver

ROOT = Path(__file__).resolve().parents[1]
#: coarse and short: about 20 steps of the front from Rinit = 0.5, profiles every 3rd step
QUICK = ["numerics.h_surface=0.2", "stopping.t_end=0.1", "output.profiles_every=3"]


def quick_scene(*extra: str):
    return load_scene("two-phase", [*QUICK, *extra])


def assert_same_columns(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for key in a:
        assert np.array_equal(a[key], b[key]), key
        assert a[key].dtype.kind == b[key].dtype.kind, key


@pytest.fixture(scope="module")
def in_memory():
    return femcell.run(quick_scene(), progress=False)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "run"
    return femcell.run(quick_scene(), out, progress=False)


def test_in_memory_run_equals_the_written_run(in_memory, written):
    """Series, diagnostics, profiles, the scene and the outcome: the same numbers, to the last
    bit (the writer's ``repr`` round-trips), with nothing written for the in-memory run."""
    assert in_memory.run_dir is None and written.run_dir is not None
    assert in_memory.outcome == written.outcome == "t_end"
    assert in_memory.series["t"].size >= 10
    assert_same_columns(in_memory.series, written.series)
    assert_same_columns(in_memory.diagnostics, written.diagnostics)
    mem, disk = in_memory.profiles(), written.profiles()
    for name in ("r", "t", "b", "p", "w", "R", "m"):
        assert np.array_equal(getattr(mem, name), getattr(disk, name)), name
    n = in_memory.series["t"].size
    assert mem.t.size == len({*range(3, n + 1, 3), n})  # every 3rd step and the final one
    assert in_memory.scene == written.scene
    for key in ("steps", "t_final", "message", "slab_dofs", "b_min_final", "R_final"):
        assert in_memory.summary[key] == written.summary[key], key


def test_step_and_advance_take_the_steps_of_run(in_memory):
    """Driven in pieces (advance to a time, single steps, advance past the end) the run takes
    the same steps: the same series, diagnostics and profiles to the last bit."""
    sim = Simulation(quick_scene(), progress=False)
    assert sim.advance(0.03) is None  # not ended: None, and the run stands at or past 0.03
    first = sim.result()
    assert first.outcome == "running" and first.series["t"][-1] >= 0.03
    assert first.series["t"][-2] < 0.03  # the first step at or past t: no more
    reports = [sim.step() for _ in range(3)]
    assert all(isinstance(r, StepReport) and r.outcome is None for r in reports)
    assert [r.index for r in reports] == list(
        range(first.series["t"].size + 1, first.series["t"].size + 4)
    )
    assert np.all(np.diff([r.t for r in reports]) > 0)
    assert reports[-1].dt == pytest.approx(reports[-1].t - reports[-2].t)
    assert reports[-1].scalars.R == sim.result().series["R"][-1]
    assert reports[-1].b_min == sim.result().series["b_min"][-1]
    result = sim.advance(np.inf)
    assert result is not None and sim.done and result.outcome == "t_end"
    assert_same_columns(result.series, in_memory.series)
    assert_same_columns(result.diagnostics, in_memory.diagnostics)
    assert np.array_equal(result.profiles().b, in_memory.profiles().b)
    assert result.summary["steps"] == in_memory.summary["steps"]
    with pytest.raises(RuntimeError, match="the run has ended"):
        sim.step()
    assert sim.run().outcome == "t_end"  # run() of an ended run: its result


def test_the_last_step_reports_the_outcome():
    sim = Simulation(load_scene("single-phase", ["numerics.h_surface=0.2", "stopping.t_end=0.02"]))
    while not (report := sim.step()).outcome:
        pass
    assert report.outcome == "t_end" and report.t == pytest.approx(0.02)
    assert report.index == sim.result().summary["steps"] == sim.result().series["t"].size


def test_femcell_run_is_simulation_run(written):
    """femcell.run returns a RunResult (no longer a dict), the directory's."""
    assert isinstance(written, femcell.RunResult)
    assert written.summary["outcome"] == written.outcome
    assert "series" not in written.summary and "load_run" not in femcell.__all__
    for name in ("Simulation", "RunResult", "load", "run", "RunObserver", "AcceptedStep"):
        assert name in femcell.__all__ and getattr(femcell, name) is not None


class CountingObserver(RunObserver):
    def __init__(self):
        self.started, self.steps, self.summary = None, [], None

    def on_start(self, start):
        self.started = (start.t, start.accepted_steps(), start.slab_dofs, start.film_nodes)

    def on_step(self, step):
        self.steps.append(step.index)

    def on_finish(self, summary):
        self.summary = summary


def test_observers_are_told_the_start_every_step_and_the_end(in_memory):
    watcher = CountingObserver()
    result = femcell.run(quick_scene(), progress=False, observers=[watcher])
    t0, steps0, dofs, nodes = watcher.started
    assert (t0, steps0) == (0.0, 0) and dofs == result.summary["slab_dofs"] > 0
    assert nodes == result.profiles().r.size
    assert watcher.steps == list(range(1, result.series["t"].size + 1))
    assert watcher.summary == result.summary


def test_progress_none_shows_lines_in_a_log_false_shows_nothing(capsys):
    scene = load_scene("single-phase", ["numerics.h_surface=0.2", "stopping.t_end=0.01"])
    femcell.run(scene, progress=False)
    assert capsys.readouterr().err == ""
    femcell.run(scene)  # stderr is not a terminal here: a header and progress lines
    err = capsys.readouterr().err
    assert "femcell: single-phase:" in err and "slab dofs" in err and "step " in err


def test_resume_is_checked_once(tmp_path, monkeypatch):
    """`femcell run --resume` checks the directory once (it used to: in the CLI and again in
    the run), before anything is built."""
    out = tmp_path / "run"
    sets = ["--set", "numerics.h_surface=0.2", "--set", "stopping.t_end=0.02"]
    assert main(["run", "single-phase", "--out", str(out), "--quiet", *sets]) == 0
    calls = []
    check = simulation.check_resume

    def counted(*args):
        calls.append(args)
        return check(*args)

    monkeypatch.setattr(simulation, "check_resume", counted)
    longer = ["--set", "numerics.h_surface=0.2", "--set", "stopping.t_end=0.03"]
    assert main(["run", "--out", str(out), "--resume", "--quiet", *longer]) == 0
    assert len(calls) == 1
    assert femcell.load(out).series["t"][-1] == pytest.approx(0.03)


def test_a_finished_run_resumes_to_itself_without_a_model(written, monkeypatch):
    def must_not_build(*args, **kwargs):
        raise AssertionError("a model was built for a finished run")

    monkeypatch.setattr(simulation.Model, "from_scene", must_not_build)
    sim = Simulation(written.scene, written.run_dir, progress=False, resume=True)
    assert sim.already_finished and sim.done and not sim.ended_on_restore
    again = sim.run()
    assert again.outcome == "t_end" and np.array_equal(again.series["t"], written.series["t"])
    with pytest.raises(RuntimeError, match="has ended"):
        sim.step()


def test_bad_arguments_are_refused_before_anything_is_built(tmp_path):
    with pytest.raises(ValueError, match="needs the run directory"):
        Simulation(quick_scene(), None, resume=True)
    with pytest.raises(TypeError, match="Scene"):
        Simulation(quick_scene().to_dict())
    with pytest.raises(RunDirError):  # no run to resume: refused, nothing written
        Simulation(quick_scene(), tmp_path / "none", resume=True)
    assert not (tmp_path / "none").exists()


def readme_script() -> str:
    """The README's Python quick start (its first ``python`` block, under "## Python"): a run in
    memory, its series and pictures through RunResult; then the same through femcell.load after
    a command-line run. The README is its one source: the test runs exactly what users read."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("```python\n", text.index("\n## Python")) + len("```python\n")
    return text[start : text.index("```", start)]


README_SCRIPT = readme_script()


def test_the_readme_script_runs(tmp_path):
    script = tmp_path / "readme.py"
    script.write_text(README_SCRIPT)
    assert len(README_SCRIPT.splitlines()) <= 16
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [line for line in proc.stdout.splitlines() if line.startswith("t_end")]
    assert len(lines) == 2 and lines[0] == lines[1]  # the same run, in memory and from disk
    for name in ("series.png", "profiles_b.png", "profiles_p.png", "slab_displacement.png"):
        assert (tmp_path / "pictures" / name).is_file(), name
    assert (tmp_path / "runs" / "tp" / "series.png").is_file()
