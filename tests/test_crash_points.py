"""Every crash point at the end of a run recovers to the truth on `--resume`.

The final step of a run writes, in this order (femcell/io/recorder.py, ResultsRecorder):
its series and diagnostics rows, its profile, its slab fields and ``fields_final.vtu``, the
checkpoint (``checkpoint.npz``, then a "running" ``summary.json`` with the checkpoint's t and
step), and last (``RunWriter.finish``) the summary with the outcome. A kill before the
checkpoint leaves an older checkpoint: the resume drops the rows past it and recomputes them. A
kill after ``checkpoint.npz`` was replaced leaves the final state in the checkpoint while the
summary still says "running": the resume must see that the restored state already met its end
criterion and record the outcome without a step.

A run that ends at a step failure ("failed", "pinched") has no final step: after the failure it
writes a checkpoint of its last accepted state that records the outcome and message, then the
summary; the tests at the end kill it at each of those points, and resume runs from copies of
the directory made after each of its last steps (what a kill -9 there leaves).

Each crash is a monkeypatched RunWriter method raising :class:`Crash` in-process (nothing after
it is written, as after kill -9); each test's docstring says what used to happen (reproduced on
main before the fix).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from femcell.cli import main
from femcell.config.toml_io import load_scene
from femcell.io.output import RunWriter
from femcell.io.recorder import ResultsRecorder
from femcell.io.results import load_run
from femcell.simulation import run
from femcell.stepping.engine import Stepper
from femcell.stepping.events import EventDetector
from femcell.stepping.observers import RunObserver
from femcell.stepping.pinch import PINCH_STEPS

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
    steady = EventDetector.for_scene(load_scene("single-phase", ["stopping.t_end=100"]))
    b = np.ones(5)
    out = scripted(steady, [(0.1 * k, 0.0, b, b, 0.1) for k in range(1, 10)])
    assert out == [None] * 4 + ["steady"]  # STEADY_SPAN = 0.5 in steps of 0.1

    compressible = EventDetector.for_scene(load_scene("near-choke", ["stopping.t_end=100"]))
    t = np.linspace(0.0, 0.999, 200)
    collapsing = 0.049 * (1.0 - t) ** 2  # finite-time closing: the latest half falls fastest
    script = [(tk, 5.0, np.array([bk, 1.0]), np.ones(2), 1e-3) for tk, bk in zip(t, collapsing)]
    out = scripted(compressible, script)
    assert out[-1] == "choked" and out.count(None) == len(out) - 1
    assert "collapsing" in compressible.note or "b_floor" in compressible.note

    two_phase = EventDetector.for_scene(load_scene("two-phase", ["stopping.t_end=1"]))
    Rout, gap = two_phase.Rout, two_phase.stopping.escape_gap
    ones = np.ones(3)
    assert scripted(two_phase, [(0.5, Rout - 2 * gap, ones, ones, 0.1)]) == [None]
    assert scripted(two_phase, [(0.6, Rout - 0.5 * gap, ones, ones, 0.1)]) == ["escaped"]
    assert scripted(two_phase, [(1.0, 1.0, ones, ones, 0.1)]) == ["t_end"]


# -- runs that end at a step failure: "pinched" and "failed" ---------------------------------
# The cheapest pinch found (docs/verification/extremes.md, the C = 100 row, made small):
# Rout = 3 chokes at the rim first, Rout = 5 pinches after about 80 steps. Checkpoints at
# every step, so a copy of the directory after any step is what a kill -9 there leaves.
PINCHING = [
    "bubble.C=100",
    "cell.Rout=5",
    "numerics.h_surface=0.2",
    "output.checkpoint_every=1",
    "output.fields_every=0",
]
# A failure without the pinch signature (about 40 steps): Newton fails with the constriction
# 0.37 ahead of the front still at b = 0.75, far above PINCH_GAP.
FAILING = ["bubble.C=100", "cell.Rout=10", "numerics.h_surface=0.3", "numerics.h_max=0.3"]
FAILING += PINCHING[-2:]
# Kept copies of the directory: enough to resume from before the pinch watch's whole window.
KEPT = PINCH_STEPS + 3


class Snapshots(RunObserver):
    """Copies the run directory after each accepted step, keeping the last ``KEPT``. Observers
    after the writer see a step once its row and checkpoint are on disk, so each copy is what
    a kill -9 right after that step leaves ("running", rows up to its checkpoint)."""

    def __init__(self, out, root):
        self.out, self.root, self.dirs = out, root, {}

    def on_step(self, step) -> None:
        self.dirs[step.index] = self.root / f"step{step.index}"
        shutil.copytree(self.out, self.dirs[step.index])
        for old in [k for k in self.dirs if k <= step.index - KEPT]:
            shutil.rmtree(self.dirs.pop(old))


@dataclass
class Ended:
    """A run that ended at a step failure: its directory and the copies of its last steps."""

    out: Path
    data: object
    snapshots: dict

    def copy(self, back: int, to: Path) -> Path:
        """A copy of the directory as a kill -9 ``back`` steps before the last accepted step
        left it."""
        return shutil.copytree(self.snapshots[self.data.summary["steps"] - back], to)


def end_at_failure(tmp_path_factory, overrides, outcome) -> Ended:
    root = tmp_path_factory.mktemp(outcome)
    out, snapshots = root / "run", Snapshots(root / "run", root)
    run(load_scene("two-phase-st", overrides), out, progress=False, observers=[snapshots])
    data = load_run(out)
    assert data.summary["outcome"] == outcome, data.summary["message"]
    return Ended(out, data, snapshots.dirs)


@pytest.fixture(scope="module")
def pinched(tmp_path_factory):
    return end_at_failure(tmp_path_factory, PINCHING, "pinched")


@pytest.fixture(scope="module")
def failed(tmp_path_factory):
    return end_at_failure(tmp_path_factory, FAILING, "failed")


def assert_same_end(out, reference):
    """The series, profiles and summary of the uninterrupted run (no final fields: a run
    that ends at a step failure has no final step)."""
    got = load_run(out)
    assert got.summary["outcome"] == reference.summary["outcome"], got.summary["message"]
    assert got.summary["message"] == reference.summary["message"]
    assert got.series["t"].size == reference.series["t"].size  # no row lost or doubled
    for key, ref in reference.series.items():  # bit for bit: the checkpoint holds the vectors
        assert np.array_equal(got.series[key], ref), key  # and the kept LU, so the resume
    assert np.array_equal(got.profiles["t"], reference.profiles["t"])  # repeats the steps
    assert got.summary["steps"] == reference.summary["steps"]
    for key in SUMMARY_KEYS:
        assert got.summary[key] == pytest.approx(reference.summary[key], rel=1e-10), key


class StopAt(RunObserver):
    """Interrupts the run (a clean stop, as on SIGTERM) after accepted step ``steps``."""

    stop_reason = "interrupted by the test"

    def __init__(self, steps: int):
        self.steps = steps

    def on_start(self, start) -> None:
        self.start = start

    def stop_requested(self) -> str | None:
        return "interrupted" if self.start.accepted_steps() >= self.steps else None


@pytest.mark.parametrize("back", [0, 2, PINCH_STEPS])
def test_resume_near_the_pinch_keeps_it(tmp_path, pinched, back):
    """Used to: the pinch watch's rows (the last PINCH_STEPS + 1 accepted steps) lived only in
    memory, so a run resumed from a checkpoint 0, 2 or 5 steps before its last accepted step
    ended "failed" ("... last accepted state: b_min = 0.291 ...") where the uninterrupted run
    ended "pinched": the outcome depended on where the run had been interrupted."""
    out = pinched.copy(back, tmp_path / "run")
    assert load_run(out).summary["outcome"] == "running"
    assert cli("--out", str(out), "--resume") == 0
    assert_same_end(out, pinched.data)


def test_interrupt_near_the_pinch_keeps_it(tmp_path, pinched):
    """The same after a clean interrupt (SIGTERM's path: outcome "interrupted", a checkpoint
    at the step it stopped after) three steps before the last accepted step; it used to end
    "failed" as well."""
    out = pinched.copy(PINCH_STEPS + 2, tmp_path / "run")
    steps = pinched.data.summary["steps"]
    stopped = run(
        load_scene(out / "scene.toml"),
        out,
        progress=False,
        resume=True,
        observers=[StopAt(steps - 3)],
    )
    assert stopped.outcome == "interrupted" and stopped.summary["steps"] == steps - 3
    assert cli("--out", str(out), "--resume") == 0
    assert_same_end(out, pinched.data)


def crash_at_end(monkeypatch, point: str) -> None:
    """Patch the writes after a step failure (ResultsRecorder.on_finish) so the run dies at
    ``point``: "checkpoint" (before the final checkpoint is written), "checkpoint_summary"
    (checkpoint.npz replaced, summary.json not yet) or "finish" (before the outcome)."""
    ending = []
    on_finish = ResultsRecorder.on_finish

    def finishing(self, summary):
        ending.append(True)
        return on_finish(self, summary)

    monkeypatch.setattr(ResultsRecorder, "on_finish", finishing)
    original = getattr(RunWriter, point.split("_")[0])

    def patched(self, *args):
        if not ending:
            return original(self, *args)
        if point == "checkpoint_summary":
            stale = (self.dir / "summary.json").read_bytes()
            original(self, *args)
            (self.dir / "summary.json").write_bytes(stale)
        raise Crash(point)

    monkeypatch.setattr(RunWriter, point.split("_")[0], patched)


def count_steps(monkeypatch) -> list:
    """Patch Stepper.advance to count the steps tried (none: nothing computed)."""
    calls, advance = [], Stepper.advance

    def counted(self):
        calls.append(self.steps)
        return advance(self)

    monkeypatch.setattr(Stepper, "advance", counted)
    return calls


@pytest.mark.parametrize("point", ["checkpoint", "checkpoint_summary", "finish"])
@pytest.mark.parametrize("outcome", ["pinched", "failed"])
def test_killed_after_the_step_failure(tmp_path, monkeypatch, capsys, request, outcome, point):
    """A run that ends at a step failure writes, after it, a checkpoint of its last accepted
    state and then its outcome. Killed at any point of that, the resume ends with the
    uninterrupted run's outcome and message, exit 0 (pinched) or 1 (failed); once the final
    checkpoint is written it computes nothing. Used to: a pinched run wrote no final
    checkpoint, so a kill before its summary resumed from the last periodic one, with an
    empty pinch watch: "failed" (even with a checkpoint at every step). A failed run killed
    after its final checkpoint, or resumed once finished, tried the failing step again (up to
    numerics.max_retries solves) before it recorded the same failure."""
    ended = request.getfixturevalue(outcome)
    code = 0 if outcome == "pinched" else 1
    out = ended.copy(PINCH_STEPS + 1, tmp_path / "run")  # far enough back for the pinch watch
    crash_at_end(monkeypatch, point)
    with pytest.raises(Crash):
        run(load_scene(out / "scene.toml"), out, progress=False, resume=True)
    monkeypatch.undo()
    assert load_run(out).summary["outcome"] == "running"
    crashed = (out / "series.csv").read_bytes()
    tried = count_steps(monkeypatch)
    capsys.readouterr()
    assert cli("--out", str(out), "--resume") == code
    err = capsys.readouterr().err.strip()
    assert_same_end(out, ended.data)
    assert (out / "series.csv").read_bytes() == crashed  # no row added
    if point == "checkpoint":  # the failure was not recorded: its step is tried again
        assert tried == [ended.data.summary["steps"]]
    else:
        assert tried == []
        assert len(err.splitlines()) == 1 and f"had already ended ({outcome} at t =" in err
        assert "nothing computed" in err and ended.data.summary["message"] in err
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert cli("--out", str(out), "--resume") == code  # and now it is finished for good
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"already finished ({outcome} at t =" in err
    assert tried in ([], [ended.data.summary["steps"]])  # nothing more
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_finished_failed_run_resumes_to_itself(tmp_path, monkeypatch, capsys, failed):
    """Used to: resuming a run recorded "failed" at a step tried the failing step again and
    rewrote summary.json; now, like a finished run, nothing is computed or rewritten, and the
    exit status stays 1 (the run failed), the one line naming the failure."""
    out = shutil.copytree(failed.out, tmp_path / "run")
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    tried = count_steps(monkeypatch)
    capsys.readouterr()
    assert cli("--out", str(out), "--resume") == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "already finished (failed at t =" in err
    assert failed.data.summary["message"] in err and "nothing to do" in err
    assert tried == []
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
