"""The step engine (femcell.stepping.engine): a run whole or in pieces, what observers are told,
and that it writes nothing itself (no io module in femcell.stepping)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.coupling.model import Model
from femcell.stepping.engine import Stepper
from femcell.stepping.observers import ObserverFailure, RunObserver, RunStart

STEPPING = Path(__file__).resolve().parents[2] / "femcell" / "stepping"
SHORT = ["numerics.h_surface=0.2", "stopping.t_end=0.02"]


def imported_modules(path: Path) -> set[str]:
    """Every module a file imports (also inside functions and TYPE_CHECKING blocks), as
    absolute femcell names where relative."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = "femcell.stepping" if node.level == 1 else "femcell" if node.level == 2 else ""
            name = ".".join(filter(None, [base, node.module]))
            found |= {name} | {f"{name}.{a.name}" for a in node.names}
    return found


def test_the_stepping_package_imports_no_io_module():
    """The engine writes nothing: the writer and the progress are observers wired above it
    (femcell.simulation), so no module of femcell.stepping imports femcell.io."""
    offenders = {
        p.name: sorted(m for m in imported_modules(p) if m.startswith("femcell.io"))
        for p in STEPPING.glob("*.py")
    }
    assert not {k: v for k, v in offenders.items() if v}


def test_the_observer_protocol_imports_no_engine():
    """observers.py is the protocol both sides share: it imports no other stepping module
    (it used to import the stepper, which imported it: a cycle)."""
    mods = imported_modules(STEPPING / "observers.py")
    assert not any(m.startswith("femcell.stepping.") for m in mods), mods


def engine(scene, observers=()) -> Stepper:
    e = Stepper(Model.from_scene(scene), list(observers))
    e.start()
    return e


@pytest.fixture(scope="module")
def scene():
    return load_scene("two-phase", SHORT)


@pytest.fixture(scope="module")
def whole(scene):
    return engine(scene).run()


def test_a_run_in_pieces_is_the_whole_run(scene, whole):
    e = engine(scene)
    e.begin()
    accepted = []
    while e.outcome is None:
        accepted.append(e.step())
    result = e.finish()
    assert result.outcome == whole.outcome == "t_end" and result.steps == whole.steps
    for key, column in whole.series.items():
        assert np.array_equal(result.series[key], column), key
    assert [a.index for a in accepted] == list(range(1, whole.steps + 1))
    assert accepted[-1].final and not any(a.final for a in accepted[:-1])
    assert result.summary["outcome"] == "t_end" and "blas" not in result.summary
    with pytest.raises(RuntimeError, match="has ended"):
        e.step()


def test_finish_before_the_end_is_refused(scene):
    e = engine(scene)
    e.begin()
    e.step()
    with pytest.raises(RuntimeError, match="has not ended"):
        e.finish()


class Watcher(RunObserver):
    """Records what the start info answers, live, at each step."""

    def __init__(self, fail_at: int | None = None):
        self.fail_at, self.seen = fail_at, []

    def on_start(self, start: RunStart) -> None:
        self.start = start

    def on_step(self, step) -> None:
        s = self.start
        profile = s.profile(step.state)
        self.seen.append((step.index, s.accepted_steps(), profile.t, float(profile.b.min())))
        if step.index == self.fail_at:
            raise ObserverFailure("the disk is full (a test)")


def test_observers_get_start_info_not_the_engine(scene, whole):
    watcher = Watcher()
    e = engine(scene, [watcher])
    e.run()
    start = watcher.start
    assert isinstance(start, RunStart) and start.scene is scene and start.two_phase
    assert start.t == 0.0 and start.slab_dofs == e.model.slab.num_dofs
    assert np.array_equal(start.r, e.model.film.line.r) and start.film_nodes == start.r.size
    assert [(i, n) for i, n, *_ in watcher.seen] == [(i, i) for i in range(1, whole.steps + 1)]
    assert [t for _, _, t, _ in watcher.seen] == list(whole.series["t"])
    assert [b for *_, b in watcher.seen] == list(whole.series["b_min"])
    u, p_s = start.slab_fields()  # the latest state's slab
    assert u.function_space.mesh is e.model.slab.mesh and np.all(np.isfinite(u.x.array))
    assert start.failure_checkpoint() is None  # no step failed
    ck = start.checkpoint()
    assert ck["steps"] == whole.steps and ck["t"] == whole.t


def test_an_observer_that_cannot_go_on_fails_the_run(scene):
    e = engine(scene, [Watcher(fail_at=3)])
    result = e.run()
    assert result.outcome == "failed" and result.steps == 3
    assert result.message == "the disk is full (a test)"


def test_a_step_failure_ends_the_run_with_a_checkpoint_that_records_it():
    scene = load_scene("single-phase", [*SHORT, "numerics.snes_max_it=1", "numerics.max_retries=0"])
    watcher = Watcher()
    e = engine(scene, [watcher])
    result = e.run()
    assert (
        result.outcome == "failed"
        and result.steps == 0
        and "failed after 1 tries" in result.message
    )
    ck = watcher.start.failure_checkpoint()
    assert ck["end_outcome"] == "failed" and ck["end_message"] == e.failure[1]
