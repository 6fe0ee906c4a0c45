"""Compressible gas (paper sections 3.3 and 4.2): the compressibility number, the collapse watch
that tells a choke from the near-choking creep, the flux divergence at the rim, and the
incompressible limit p_a -> infinity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from femcell.config.scene import Scene
from femcell.config.toml_io import load_scene
from femcell.coupling.model import scene_law
from femcell.physics.compressibility import compressibility_number
from femcell.physics.state import CoupledState, Scalars
from femcell.simulation import run
from femcell.stepping.choke import (
    CollapseWatch,
    choke_fall_error,
    flux_diverging,
    watched_by_collapse,
)
from femcell.stepping.error import local_error
from femcell.stepping.events import EVENT_TOL

COARSE = ["numerics.h_surface=0.2"]


# -- the compressibility number ----------------------------------------------------------------


def test_compressibility_number_is_the_papers_formula():
    """C = 4 Q0 V0 / (Rout^2 p_a) (paper section 3.3) with the resolved V0 of each law."""
    syringe = load_scene("syringe")  # Q0 = 20, V0 = Rout^2/2 = 200, p_a = 10
    assert compressibility_number(syringe) == pytest.approx(4 * 20 * 200 / (20**2 * 10))
    near = load_scene("near-choke")  # Q0 = 40, V0 = 200, p_a = 1000
    assert compressibility_number(near) == pytest.approx(0.08)
    bottle = load_scene("near-choke-bottle")  # V0 = Rinit^2/2
    assert compressibility_number(bottle) == pytest.approx(4 * 40 * 0.125 / (400 * 1000))
    given = syringe.replace({"injection.V0": 50.0, "injection.p_a": 2.0})
    assert compressibility_number(given) == pytest.approx(4 * 20 * 50 / (400 * 2))


def test_compressibility_number_is_none_without_a_gas_reservoir():
    assert compressibility_number(load_scene("two-phase")) is None
    assert compressibility_number(load_scene("single-phase")) is None


def test_compressibility_number_planar_uses_the_cell_volume():
    """Planar cell: V_cell = Rout^2, so C = 2 Q0 V0 / (Rout^2 p_a) (same meaning, per width)."""
    s = Scene(
        cell={"Rout": 10.0, "geometry": "planar"},
        injection={"law": "syringe", "Q0": 5.0, "p_a": 4.0},
    )
    assert s.V0 == 100.0
    assert compressibility_number(s) == pytest.approx(2 * 5 * 100 / (100 * 4))


# -- the collapse watch ------------------------------------------------------------------------


def _watch(times, gaps, **kw):
    w = CollapseWatch(b_choke=kw.get("b_choke", 0.05), b_floor=kw.get("b_floor", 1e-3), ratio=2.0)
    for t, b in zip(times, gaps, strict=True):
        why = w.update(float(t), float(b))
        if why is not None:
            return why, t
    return None, None


def test_creeping_gap_never_chokes():
    """b = 0.05 t*/t (near-choking: p_b ~ t, b ~ 1/p_b): it falls 20-fold and never 'collapses'."""
    t = np.linspace(1.0, 20.0, 400)
    why, _ = _watch(t, 0.0499 / t)
    assert why is None


def test_exponentially_decaying_gap_never_chokes():
    """b = 0.05 exp(-(t - 1)): both halves of the watched interval fall equally."""
    t = np.linspace(1.0, 4.0, 300)
    why, _ = _watch(t, 0.0499 * np.exp(-(t - 1.0)))
    assert why is None


@pytest.mark.parametrize("alpha", [0.5, 1.0, 2.0])
def test_finite_time_collapse_chokes_before_the_gap_closes(alpha):
    """b = 0.05 ((t_c - t)/t_c)^alpha closes at t_c = 1: the watch calls it on the way, while b
    is still above the floor, and no later than when b has fallen 100-fold."""
    t = 1.0 - np.geomspace(1.0, 1e-6, 400)
    b = 0.0499 * (1.0 - t) ** alpha
    why, t_choke = _watch(t, b, b_floor=1e-9)
    assert why == "collapse"
    assert 0.0499 * (1.0 - t_choke) ** alpha > 0.0499 / 100


def test_gap_below_the_floor_chokes_and_a_recovering_gap_resets():
    why, _ = _watch([0.0, 0.1], [0.04, 5e-4])
    assert why == "floor"
    w = CollapseWatch(b_choke=0.05, b_floor=1e-3, ratio=2.0)
    for t, b in [(0.0, 0.04), (0.1, 0.03), (0.2, 0.06)]:
        assert w.update(t, b) is None
    assert w.t == []  # above b_choke again: a new excursion starts afresh


def test_nodal_jumps_of_the_minimum_do_not_fake_a_collapse():
    """A creeping minimum with +-15 % jumps as it moves between mesh vertices."""
    t = np.linspace(1.0, 6.0, 300)
    jumps = 1.0 + 0.15 * np.sign(np.sin(40 * t))
    why, _ = _watch(t, 0.0499 / t * jumps / 1.15)
    assert why is None


class _Line:
    r = np.linspace(0.0, 20.0, 9)
    Rout = 20.0


class _GapModel:
    """Just what local_error reads of a model: the film's nodes, the gap, the scene, the law."""

    def __init__(self, scene, gaps):
        self.scene, self.film, self.gaps = scene, type("Film", (), {"line": _Line})(), gaps
        self.law = scene_law(scene)

    def gap(self, state):
        return self.gaps[state.t]


def _hopping_minimum_error(scene, b_min_level):
    """local_error of three equal steps in which everything is constant in time except the
    gap at two corner nodes, whose minimum hops from one to the other (a kink in min b, as
    when the constriction moves between vertices): each node's gap is linear in t."""
    base = np.full(9, 0.5)
    gaps = {}
    for t in (0.0, 1.0, 2.0):
        b = base.copy()
        b[-3], b[-2] = b_min_level * (1.3 - 0.3 * t), b_min_level * (0.7 + 0.1 * t)
        gaps[t] = b
    states = [
        CoupledState(t, np.zeros(9), Scalars(R=10.0, p_b=100.0, Q=27.0), np.zeros(9))
        for t in (2.0, 1.0, 0.0)
    ]
    return local_error(_GapModel(scene, gaps), *states, dt=1.0, step_tol=5e-3)


def test_error_estimate_leaves_a_watched_gap_to_the_collapse_watch():
    """Below b_choke with compressible gas (the collapse watch's regime) the hops of the nodal
    minimum do not limit the step; above b_choke, min b relative to itself still does: here
    min b = 0.7, 0.8, 0.7 (x level), a deviation of 0.2 / 0.7; with imposed flux the cap on
    the closing node's fall (an approaching threshold choke) limits it more."""
    near, single = load_scene("near-choke"), load_scene("single-phase")
    watched = [
        watched_by_collapse(scene_law(s), s.stopping.b_choke, b)
        for s, b in [(near, 0.04), (near, 0.06), (single, 0.04)]
    ]
    assert watched == [True, False, False]
    assert _hopping_minimum_error(near, 0.01) == 0.0
    expected = 0.5 * (0.2 / 0.7) / 5e-3
    assert _hopping_minimum_error(near, 0.1) == pytest.approx(expected)
    # imposed flux: the approach to a threshold choke caps the fall of ln b at the closing node
    # (femcell.stepping.choke); here it falls from 0.010 to 0.007 in one step, which the cap
    # makes the larger of the two errors (backward Euler: order 1)
    cap = choke_fall_error(math.log(0.010 / 0.007), 5e-3, order=1)
    assert cap > expected
    assert _hopping_minimum_error(single, 0.01) == pytest.approx(cap)


# -- the flux divergence -----------------------------------------------------------------------


def test_flux_diverging_needs_a_compressible_law_overpressure_and_the_rim():
    def diverging(s, **kw):
        return flux_diverging(scene_law(s), s.stopping, s.cell.Rout, **kw)

    s = load_scene("syringe")  # Q0 = 20, Rout = 20, diverge_factor 2, diverge_gap 1
    assert diverging(s, R=19.5, Q=41.0, p_b=3.0)
    assert not diverging(s, R=19.5, Q=39.0, p_b=3.0)  # below 2 Q0
    assert not diverging(s, R=18.5, Q=80.0, p_b=3.0)  # not within a slab thickness
    assert not diverging(s, R=19.5, Q=80.0, p_b=-1.0)  # no overpressure left
    assert not diverging(load_scene("two-phase"), R=19.5, Q=80.0, p_b=3.0)


# -- runs --------------------------------------------------------------------------------------


def _series(name, *overrides):
    result = run(load_scene(name, [*COARSE, *overrides]), None, progress=False)
    assert result.outcome != "failed", result.summary["message"]
    return result.summary, result.series


def test_large_p_a_recovers_the_incompressible_series():
    """p_a -> infinity: the syringe law Q = Q0 + d/dt[V0/(1 + p_b/p_a)] tends to Q = Q0.

    Both runs take the same fixed steps (dt = 0.005 to t = 0.3), so they differ only by the
    neglected term Q - Q0 ~ -V0 (dp_b/dt) / p_a (p_b << p_a). Relative to Q0 its size is
    eps = V0 max|dp_b/dt| / (p_a Q0), with max|dp_b/dt| taken from the incompressible run
    (its first step, p_b jumping from 0 to ~3: ~6e2): eps ~ 6e3 / p_a. Q must differ from Q0
    by at most eps, R and p_b (which integrate that flux) by a few eps, and the difference
    must fall like 1/p_a.
    """
    fixed = ["numerics.dt_initial=0.005", "numerics.dt_max=0.005", "numerics.step_tol=1e6"]
    _, inc = _series("two-phase", "stopping.t_end=0.3", *fixed)
    t, p_b = np.append(0.0, inc["t"]), np.append(0.0, inc["p_b"])  # from the undeformed start
    pb_rate = np.max(np.abs(np.diff(p_b) / np.diff(t)))
    diffs = {}
    for p_a in (1e5, 1e7):
        _, comp = _series("syringe", f"injection.p_a={p_a}", "stopping.t_end=0.3", *fixed)
        assert np.array_equal(comp["t"], inc["t"])  # the same steps: compare them one by one
        eps = 200.0 * pb_rate / (p_a * 20.0)
        dR = np.max(np.abs(comp["R"] - inc["R"]) / inc["R"])
        dp = np.max(np.abs(comp["p_b"] - inc["p_b"])) / np.max(np.abs(inc["p_b"]))
        dQ = np.max(np.abs(comp["Q"] - 20.0)) / 20.0
        assert dQ <= eps and max(dR, dp) <= 5 * eps, (p_a, eps, dQ, dR, dp)
        diffs[p_a] = max(dR, dp, dQ)
    assert diffs[1e5] / diffs[1e7] == pytest.approx(100.0, rel=0.05)


def test_compressibility_number_separates_diverging_from_escaping_runs():
    """Paper section 3.3: the flux diverges as R -> Rout for C > 1, not for C <~ 1 (syringe,
    Q0 = Rout = 20, V0 = 200, C = 40 / p_a): C = 0.5 escapes with Q ~ Q0 and p_b ~ 0 at the
    rim; C = 2 reaches the rim with overpressure left, and the run ends "diverged" with Q past
    2 Q0 within a slab thickness of the rim, p_b and Q of that moment in the summary; and the
    more compressible gas reaches the rim later."""
    weak, s_weak = _series("syringe", "injection.p_a=80")
    strong, s_strong = _series("syringe", "injection.p_a=20")
    assert weak["compressibility_number"] == pytest.approx(0.5)
    assert strong["compressibility_number"] == pytest.approx(2.0)
    assert weak["outcome"] == "escaped"
    assert weak["Q_final"] < 1.5 * 20 and weak["p_b_final"] < 0.05 * max(s_weak["p_b"])
    assert strong["outcome"] == "diverged"
    assert strong["Q_final"] > 2 * 20 and strong["R_final"] > 19.0
    assert strong["p_b_final"] > 0.25 * max(s_strong["p_b"])  # overpressure left at the rim
    assert strong["Q_final"] == s_strong["Q"][-1] and strong["p_b_final"] == s_strong["p_b"][-1]
    t_weak = np.interp(19.0, s_weak["R"], s_weak["t"])
    t_strong = np.interp(19.0, s_strong["R"], s_strong["t"])
    assert t_strong > 1.1 * t_weak


def _golden(name, integrator="be"):
    """A bundled scene's stored golden series (h_surface = 0.2) and its outcome, under backward
    Euler or (the scenes of make_golden.BDF2_SCENES) BDF2.

    tests/test_golden.py checks that the code reproduces these series and outcomes exactly, so
    physics checks on them hold for the code without running the scene twice in the suite."""
    from pathlib import Path

    folder = Path(__file__).resolve().parent / "golden"
    path = (folder / "bdf2" if integrator == "bdf2" else folder) / f"{name}.csv"
    header = path.read_text().splitlines()[0]
    outcome = header.split("outcome=")[1].strip()
    cols = ("t", "R", "Rdot", "p_b", "Q", "b_min", "r_bmin", "dt", "its")
    data = np.loadtxt(path, delimiter=",", ndmin=2)
    return outcome, {k: data[:, j] for j, k in enumerate(cols)}


@pytest.mark.parametrize(
    "name, integrator", [("near-choke", "be"), ("near-choke-bottle", "be"), ("near-choke", "bdf2")]
)
def test_near_choking_run_neither_chokes_nor_fails(name, integrator):
    """Q0 = 2 Rout, p_a = 1000 (paper section 4.2): incompressible gas would choke; here b_min
    falls far below the paper's fixed 0.05 floor, but only creeps: Q is held near the
    single-phase threshold (1.365 Rout at h = 0.2) while p_b rises, and the bubble reaches the
    rim with pent-up pressure, so the flux diverges there."""
    outcome, s = _golden(name, integrator)
    assert outcome == "diverged"
    assert s["b_min"].min() < 0.05
    mid = (s["R"] > 9.0) & (s["R"] < 11.0)
    assert np.all(np.abs(s["Q"][mid] / (1.365 * 20) - 1) < 0.05)
    assert np.all(np.diff(s["p_b"][mid]) > 0)
    assert s["Q"][-1] > 2 * 40 and s["R"][-1] > 19.0


@pytest.mark.slow
def test_syringe_at_three_times_the_threshold_flux_diverges_at_the_rim():
    """Q0 = 3 Rout (paper Fig. 9's largest flux): the gas compresses to p_b ~ 8 p_a and b_min
    creeps below 1e-3 near the clamped corner, yet the gap reopens as the front nears the rim
    and the flux diverges there (it used to end "choked" at the old floor 1e-3, R = 18.4),
    in a few hundred steps (675 before the step control left b_min to the collapse watch)."""
    summary, s = _series("near-choke", "injection.Q0=60")
    assert summary["outcome"] == "diverged", summary["message"]
    assert s["b_min"].min() < 1e-3 and s["p_b"].max() > 5000
    assert s["R"][-1] > 19.0 and s["Q"][-1] > 2 * 60
    assert summary["steps"] < 400


def test_nearly_incompressible_gas_above_the_threshold_chokes_by_collapse():
    """p_a = 1e9 at Q0 = 29 (the choke scene's flux): the gas barely compresses, so b_min
    collapses in finite time as with incompressible gas, and the collapse watch (not the
    floor) calls the choke shortly after b_min passes 0.05 -- at the time the incompressible
    run chokes under the same (default) integrator, BDF2 (golden choke series: t = 1.4075 at
    h = 0.2; backward Euler's default steps choke it at 1.476, 4% later, its step_tol 1e-3 at
    1.448; BDF2 at step_tol 1e-3 at 1.4196)."""
    summary, s = _series("syringe", "injection.Q0=29", "injection.p_a=1e9", "stopping.t_end=3")
    assert summary["integrator"] == "bdf2"
    _, inc = _golden("choke", "bdf2")
    assert summary["outcome"] == "choked" and "collapsing" in summary["message"]
    assert s["b_min"][-1] > 1e-3  # above the floor: the trend decided
    assert s["t"][-1] == pytest.approx(inc["t"][-1], rel=0.02)


@pytest.mark.parametrize(
    "name, integrator",
    [(n, "be") for n in ("syringe", "bottle", "near-choke", "near-choke-bottle")]
    + [("near-choke", "bdf2")],
)
def test_diverged_run_ends_on_its_criterion(name, integrator):
    """The step that ends a "diverged" run is shortened onto the criterion (as for choke and
    escape, femcell.stepping.events): max((Rout - R) / diverge_gap, 2 Q0 / Q) is below 1 at
    the last step, by at most EVENT_TOL, and not yet below 1 at the step before."""
    scene = load_scene(name)
    st, Rout = scene.stopping, scene.cell.Rout
    outcome, s = _golden(name, integrator)
    value = np.maximum(
        (Rout - s["R"]) / st.diverge_gap, st.diverge_factor * scene.injection.Q0 / s["Q"]
    )
    assert outcome == "diverged"
    assert 1 - EVENT_TOL <= value[-1] < 1.0, value[-1]
    assert value[-2] >= 1.0 or s["p_b"][-2] <= 0
