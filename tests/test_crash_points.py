"""Every crash point at the end of a run recovers to the truth on `--resume`.

The final step of a run writes, in this order (femcell/stepping/observers.py, ResultsRecorder):
its series and diagnostics rows, its profile, its slab fields and ``fields_final.vtu``, the
checkpoint (``checkpoint.npz``, then a "running" ``summary.json`` with the checkpoint's t and
step), and last (``RunWriter.finish``) the summary with the outcome. A kill before the
checkpoint leaves an older checkpoint: the resume drops the rows past it and recomputes them. A
kill after ``checkpoint.npz`` was replaced leaves the final state in the checkpoint while the
summary still says "running": the resume must see that the restored state already met its end
criterion and record the outcome without a step.

Each crash is a monkeypatched RunWriter method raising :class:`Crash` in-process (nothing after
it is written, as after kill -9); each test's docstring says what used to happen (reproduced on
main before the fix).
"""

from __future__ import annotations

import numpy as np
import pytest

from femcell.cli import main
from femcell.config.scene import load_scene
from femcell.io.output import RunWriter
from femcell.io.results import load_run
from femcell.stepping.events import EventDetector

# A coarse two-phase run that escapes after about 30 steps (checkpoints every 4).
QUICK = [
    "numerics.h_surface=0.4",
    "numerics.h_max=0.4",
    "stopping.t_end=0.2",
    "output.checkpoint_every=4",
    "output.fields_every=0",
]
ESCAPING = [*QUICK, "cell.Rout=3", "bubble.Rinit=2.7"]
SUMMARY_KEYS = ("t_final", "R_final", "Q_final", "p_b_final", "b_min_final", "b_min_smallest")


class Crash(Exception):
    """Stands for a kill -9: nothing after it is written."""


def sets(items):
    return sum((["--set", s] for s in items), [])


def cli(*args):
    return main(["run", *args, "--quiet"])


def crash_at(monkeypatch, point: str, final_steps: int | None) -> None:
    """Patch RunWriter so the run dies at ``point`` of its final step, the one that writes row
    number ``final_steps`` (None: ``point`` is "finish", which only the final step calls)."""

    def final(writer) -> bool:
        return final_steps is None or writer.steps == final_steps

    def before(name):
        original = getattr(RunWriter, name)

        def patched(self, *args, **kw):
            if final(self):
                raise Crash(point)
            return original(self, *args, **kw)

        monkeypatch.setattr(RunWriter, name, patched)

    if point == "checkpoint_summary":  # checkpoint.npz replaced, summary.json not yet
        original = RunWriter.checkpoint

        def patched(self, state):
            if not final(self):
                return original(self, state)
            stale = (self.dir / "summary.json").read_bytes()
            original(self, state)
            (self.dir / "summary.json").write_bytes(stale)
            raise Crash(point)

        monkeypatch.setattr(RunWriter, "checkpoint", patched)
    else:
        before(point)


@pytest.fixture(scope="module")
def escaped(tmp_path_factory):
    """The uninterrupted escaping run."""
    out = tmp_path_factory.mktemp("reference") / "run"
    assert cli("two-phase", *sets(ESCAPING), "--out", str(out)) == 0
    data = load_run(out)
    assert data.summary["outcome"] == "escaped"
    return data


def assert_same_run(out, reference):
    got = load_run(out)
    assert got.series["t"].size == reference.series["t"].size  # no row lost or doubled
    for key, ref in reference.series.items():
        assert np.allclose(got.series[key], ref, rtol=1e-10, atol=1e-12), key
    assert got.diagnostics["t"].size == reference.diagnostics["t"].size
    assert got.profiles["t"].size == reference.profiles["t"].size  # no profile doubled
    assert np.allclose(got.profiles["t"], reference.profiles["t"], rtol=1e-10, atol=0)
    for key in ("outcome", "steps", "message"):
        assert got.summary[key] == reference.summary[key], key
    for key in SUMMARY_KEYS:
        assert got.summary[key] == pytest.approx(reference.summary[key], rel=1e-10), key
    assert (out / "fields_final.vtu").is_file()


@pytest.mark.parametrize(
    "point", ["write_profile", "write_fields", "checkpoint", "checkpoint_summary", "finish"]
)
def test_each_crash_point_of_the_final_step_recovers(tmp_path, monkeypatch, capsys, escaped, point):
    """Used to, killed after the final checkpoint (``checkpoint_summary``, ``finish``): the
    resume started from the final state with summary.json saying "running" and stepped past the
    stop (a 33rd row with the front further past Rout - escape_gap, outcome escaped a step
    late). Killed before it (``write_profile``, ``write_fields``, ``checkpoint``): the series
    was recomputed right, but the summary's b_min_smallest covered only the rows computed after
    the resume (0.986 instead of the run's 0.942)."""
    out = tmp_path / "run"
    steps = escaped.summary["steps"]
    crash_at(monkeypatch, point, steps)
    monkeypatch.setenv("FEMCELL_DEBUG", "1")  # the CLI lets the crash through
    with pytest.raises(Crash):
        main(["run", "two-phase", *sets(ESCAPING), "--out", str(out), "--quiet"])
    monkeypatch.undo()
    assert load_run(out).summary["outcome"] == "running"
    crashed = (out / "series.csv").read_bytes()
    capsys.readouterr()
    assert cli("--out", str(out), "--resume") == 0
    captured = capsys.readouterr()
    assert_same_run(out, escaped)
    if point in ("checkpoint_summary", "finish"):  # the final state was in the checkpoint
        err = captured.err.strip()
        assert len(err.splitlines()) == 1 and "had already ended (escaped at t =" in err
        assert f"after {steps} steps" in err and "nothing computed" in err
        assert (out / "series.csv").read_bytes() == crashed  # nothing computed
    else:
        assert "escaped at t =" in captured.out
    assert cli("--out", str(out), "--resume") == 0  # and now it is finished for good
    assert "already finished (escaped" in capsys.readouterr().err


@pytest.mark.parametrize(
    "scene, overrides, outcome",
    [
        ("two-phase", [*QUICK, "stopping.t_end=0.03"], "t_end"),
        ("single-phase", [*QUICK, "cell.Rout=5", "injection.Q0=5", "stopping.t_end=10"], "steady"),
        ("single-phase", [*QUICK, "cell.Rout=5", "injection.Q0=20"], "choked"),
    ],
)
def test_killed_before_the_outcome_is_recorded(
    tmp_path, monkeypatch, capsys, scene, overrides, outcome
):
    """Used to: a t_end run killed before its final summary failed on resume with "IndexError:
    index -1 is out of bounds" (exit 1, summary left "running"); a steady one got a 53rd row
    and a choked one an 86th, with b_min 0.0449 instead of 0.0497 (10% past b_choke = 0.05,
    which the step had just been shortened onto)."""
    out = tmp_path / "run"
    crash_at(monkeypatch, "finish", None)
    monkeypatch.setenv("FEMCELL_DEBUG", "1")
    with pytest.raises(Crash):
        main(["run", scene, *sets(overrides), "--out", str(out), "--quiet"])
    monkeypatch.undo()
    assert load_run(out).summary["outcome"] == "running"
    crashed = (out / "series.csv").read_bytes()
    capsys.readouterr()
    assert cli("--out", str(out), "--resume") == 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"had already ended ({outcome} at t =" in err
    got = load_run(out)
    assert (out / "series.csv").read_bytes() == crashed  # nothing computed
    rows, s = got.series, got.summary
    assert s["outcome"] == outcome and s["steps"] == rows["t"].size
    assert s["t_final"] == rows["t"][-1] and s["b_min_final"] == rows["b_min"][-1]
    assert s["b_min_smallest"] == rows["b_min"].min()


def scripted(detector: EventDetector, script):
    """Feed detect() a script of steps; after each, met() on the same step must give the same
    outcome and note without changing the detector (as on a restore after that step)."""
    outcomes = []
    for args in script:
        outcome = detector.detect(*args)
        state = (detector.steady_count, detector.note)
        watch = detector.collapse
        kept = (list(watch.t), list(watch.log_b)) if watch else None
        assert detector.met(*args) == outcome
        assert (detector.steady_count, detector.note) == state
        assert kept == ((list(watch.t), list(watch.log_b)) if watch else None)
        outcomes.append(outcome)
        if outcome is not None:
            return outcomes
    return outcomes


def test_met_asks_detect_again_without_counting_twice():
    """met() is detect() on the restored counters with the final step taken back: a steady
    count of 4 of 5 is not steady, 5 is; a collapse or floor is found again without a second
    record; t_end and escape are plain thresholds."""
    steady = EventDetector(load_scene("single-phase", ["stopping.t_end=100"]))
    b = np.ones(5)
    out = scripted(steady, [(0.1 * k, 0.0, b, b, 0.1) for k in range(1, 10)])
    assert out == [None] * 4 + ["steady"]  # STEADY_SPAN = 0.5 in steps of 0.1

    compressible = EventDetector(load_scene("near-choke", ["stopping.t_end=100"]))
    t = np.linspace(0.0, 0.999, 200)
    collapsing = 0.049 * (1.0 - t) ** 2  # finite-time closing: the latest half falls fastest
    script = [(tk, 5.0, np.array([bk, 1.0]), np.ones(2), 1e-3) for tk, bk in zip(t, collapsing)]
    out = scripted(compressible, script)
    assert out[-1] == "choked" and out.count(None) == len(out) - 1
    assert "collapsing" in compressible.note or "b_floor" in compressible.note

    two_phase = EventDetector(load_scene("two-phase", ["stopping.t_end=1"]))
    Rout, gap = two_phase.Rout, two_phase.stopping.escape_gap
    ones = np.ones(3)
    assert scripted(two_phase, [(0.5, Rout - 2 * gap, ones, ones, 0.1)]) == [None]
    assert scripted(two_phase, [(0.6, Rout - 0.5 * gap, ones, ones, 0.1)]) == ["escaped"]
    assert scripted(two_phase, [(1.0, 1.0, ones, ones, 0.1)]) == ["t_end"]
