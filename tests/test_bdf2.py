"""Variable-step BDF2 (``numerics.integrator = "bdf2"``): the stencil, every time derivative of
the coupled problem (film, front, gas laws), what the gas laws conserve, the error estimate and
step control, the order of convergence in dt, and an exact resume."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_film import dense_jw, uniform_line

from femcell.config.toml_io import load_scene
from femcell.coupling.predictor import quadratic_deviation, quadratic_weights
from femcell.physics.film import Film
from femcell.physics.front import BubbleClosure
from femcell.physics.gas import Bottle, Step, Syringe
from femcell.physics.integrator import backward_euler, bdf2, stencil_for
from femcell.physics.state import CoupledState, Scalars
from femcell.simulation import run
from femcell.stepping.control import StepControl, StepRejected
from femcell.stepping.observers import RunObserver

# Three unequal previous times and a step: t_m, t_0, t_1 and t_1 + dt.
TIMES = (0.11, 0.2, 0.35)
DT = 0.27


def quadratic(t):
    return 1.3 - 0.7 * t + 2.9 * t * t


def test_bdf2_stencil_differentiates_quadratics_exactly_at_any_step_ratio():
    for dt, dt_prev in [(0.1, 0.1), (0.3, 0.1), (0.05, 0.2), (0.24, 0.1)]:
        t0, t1 = 1.0, 1.0 + dt_prev
        st = bdf2(dt, dt_prev)
        assert sum(st.weights) == pytest.approx(1.0, abs=1e-15)
        q_star = st.combine([quadratic(t1), quadratic(t0)])
        rate = (quadratic(t1 + dt) - q_star) / st.dt_eff
        assert rate == pytest.approx(-0.7 + 5.8 * (t1 + dt), rel=1e-12)
    # constant steps: the textbook (3 q_{n+1} - 4 q_n + q_{n-1}) / (2 h)
    st = bdf2(0.1, 0.1)
    assert st.dt_eff == pytest.approx(2 * 0.1 / 3)
    assert st.weights == pytest.approx((4 / 3, -1 / 3))


def test_backward_euler_stencil_is_the_plain_difference_bit_for_bit():
    st = backward_euler(0.013)
    x = np.array([0.1, 0.7])
    assert st.combine([x]) is x and st.dt_eff == 0.013 and st.order == 1
    assert stencil_for(0.013, 1.0, None) == st
    assert stencil_for(0.013, 1.0, 0.99).order == 2
    with pytest.raises(ValueError, match="dt_prev"):
        bdf2(0.1, 0.0)


@pytest.mark.parametrize("law", [Syringe(5.0, 10.0, 30.0), Bottle(5.0, 10.0, 30.0)])
def test_gas_laws_under_bdf2_are_exact_for_a_quadratic_compressed_volume(law):
    """With V_u/s a quadratic in t, the BDF2 law returns Q = (Q0 +) d(V_u/s)/dt exactly."""
    t_prev, t_older, t = 0.4, 0.25, 0.4 + 0.31

    def volume(tt):  # the compressed volume V_u/s, prescribed
        return 27.0 - 3.0 * tt + 1.5 * tt * tt

    def p_b(tt):  # the pressure that gives it: V_u/s = volume -> s = V_u / volume
        return law.p_a * (law.uncompressed_volume(tt) / volume(tt) - 1.0)

    step = Step(t_prev, t - t_prev, p_b(t_prev), t_older=t_older, p_b_older=p_b(t_older))
    Q = law.outflow(p_b(t), step)
    imposed = law.Q0 if isinstance(law, Syringe) else 0.0
    assert Q == pytest.approx(imposed + (-3.0 + 3.0 * t), rel=1e-12)
    # dG/dp_b is exact
    G, _, dG = law.residual(Q, p_b(t), step)
    eps = 1e-6
    fd = (law.residual(Q, p_b(t) + eps, step)[0] - law.residual(Q, p_b(t) - eps, step)[0]) / (
        2 * eps
    )
    assert G == pytest.approx(0.0, abs=1e-12) and dG == pytest.approx(fd, rel=1e-7)


@pytest.mark.parametrize("law", [Syringe(5.0, 10.0, 30.0), Bottle(5.0, 10.0, 30.0)])
def test_gas_is_conserved_when_integrated_with_the_same_stencil(law):
    """What BDF2 conserves: the gas delivered into the cell, integrated with the BDF2 stencil
    (Y_{n+1} = sum c_k Y_k + dt_eff (Q - Q0)), equals the loss of compressed volume V_u/s to
    round-off, over arbitrary steps and pressures (first step backward Euler). The plain sum of
    Q dt does not (it telescopes under backward Euler only)."""
    rng = np.random.default_rng(3)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 0.2, 40))])
    pb = 2.0 + rng.uniform(-1.0, 1.0, t.size)
    imposed = law.Q0 if isinstance(law, Syringe) else 0.0
    Y, plain = [0.0], 0.0
    for n in range(1, t.size):
        older = {} if n == 1 else dict(t_older=t[n - 2], p_b_older=pb[n - 2])
        step = Step(t[n - 1], t[n] - t[n - 1], pb[n - 1], **older)
        Q = law.outflow(pb[n], step)
        st = step.stencil
        Y.append(st.combine(Y[-1:] if n == 1 else [Y[-1], Y[-2]]) + st.dt_eff * (Q - imposed))
        plain += (Q - imposed) * step.dt
    change = law.compressed_volume(pb[-1], t[-1]) - law.compressed_volume(pb[0], t[0])
    assert Y[-1] == pytest.approx(change, abs=1e-12 * law.V0)
    assert abs(plain - change) > 1e-6 * law.V0  # the plain quadrature is not the invariant


def test_front_position_row_is_the_bdf2_derivative():
    """The kinematic Rdot row: zero for R(t) quadratic and Rdot its exact derivative."""
    from femcell.physics.closure import FrontValues

    closure = BubbleClosure(0.0, 0.0, 0.0, Syringe(5.0, 10.0, 30.0))

    def state(t):
        return CoupledState(t, np.zeros(3), Scalars(R=quadratic(t), p_b=1.0), np.zeros(3))

    tm, t0, t1 = TIMES
    closure.begin_step(state(t0), t1 - t0, state(tm))
    front = FrontValues(
        R=quadratic(t1),
        p=0.0,
        dp_dR=0.0,
        b=1.0,
        db_dR=0.0,
        sigma=0.0,
        dsigma_dR=0.0,
        dsigma_ddp=0.0,
        omega=1.0,
        domega_dR=0.0,
    )
    s = Scalars(R=quadratic(t1), Rdot=-0.7 + 5.8 * t1, p_b=1.0, Q=5.0)
    assert closure.residual(s, front).residual[3] == pytest.approx(0.0, abs=1e-12)
    closure.begin_step(state(t0), t1 - t0)  # backward Euler: the plain difference quotient
    be = (quadratic(t1) - quadratic(t0)) / (t1 - t0)
    assert closure.residual(s, front).residual[3] == pytest.approx(s.Rdot - be, abs=1e-12)


def film_states(film, times, w_of_t, R_of_t, p_b=2.0, Q=5.0, dp=0.0):
    return [
        CoupledState(t, np.zeros(film.N), Scalars(R=R_of_t(t), p_b=p_b, Q=Q, dp=dp), w_of_t(t))
        for t in times
    ]


def test_film_flux_and_swept_volume_are_exact_for_motions_quadratic_in_time():
    """sigma = Q + d psi/dt at the quadrature points and at R, and the swept gap volume of the
    kinematic condition over dt_eff, are exact when psi and the swept volume are quadratic in
    t (w quadratic in t at each node; front moving at constant speed over a uniform gap)."""
    closure = BubbleClosure(0.0, 0.0, 0.0, Syringe(5.0, 10.0, 30.0))
    film = Film(uniform_line(), closure, subtract_singular=False)
    r = film.line.r
    wa, wb, wc = 0.03 * np.cos(r), 0.02 * np.sin(0.5 * r), -0.01 * np.exp(-r / 4)

    def w_of_t(t):
        return wa + t * wb + t * t * wc

    tm, t0, t1 = TIMES
    prev, older = film_states(film, (t0, tm), w_of_t, lambda t: 2.0 + 1.7 * t)
    t_new = t1
    film.begin_step(prev, t_new - t0, older)
    s = Scalars(R=2.0 + 1.7 * t_new, p_b=2.0, Q=5.0)
    w = w_of_t(t_new)
    V = film.vertex_psi(w)
    fields = film.quadrature_fields(w, s, V)
    exact_rate = film.psi_at_quadrature(wb + 2 * t_new * wc)
    assert np.max(np.abs(fields.sigma - 5.0 - exact_rate)) < 1e-11
    point = film.front_point(np.zeros(film.N), w, s, V)
    assert point.values.sigma == pytest.approx(5.0 + film.psi_at(wb + 2 * t_new * wc, s.R))

    # front at constant speed over a time-independent uniform gap 1 + w0 (axisymmetric):
    # the swept volume (1 + w0)(R^2 - R_k^2)/2 is quadratic in t, so BDF2 is exact
    w0 = np.full(film.N, 0.05)
    prev, older = film_states(film, (t0, tm), lambda t: w0, lambda t: 2.0 + 1.7 * t)
    film.begin_step(prev, t_new - t0, older)
    fv = film.front_point(np.zeros(film.N), w0, s, film.vertex_psi(w0)).values
    dt_eff = film.stencil.dt_eff
    assert fv.swept_gap / dt_eff == pytest.approx(1.05 * s.R * 1.7, rel=1e-12)
    assert fv.swept_area / dt_eff == pytest.approx(s.R * 1.7, rel=1e-12)


@pytest.mark.parametrize("sub", [False, True])
def test_bdf2_jacobian_matches_finite_differences(sub):
    closure = BubbleClosure(1.0, 0.1, 0.1, Syringe(5.0, 10.0, 30.0))
    film = Film(uniform_line(), closure, subtract_singular=sub)
    line, N = film.line, film.N
    rng = np.random.default_rng(1)
    older = CoupledState(0.26, np.zeros(N), Scalars(3.2, 1.0, 2.1, 5.0, 0.7), 0.04 * np.sin(line.r))
    prev = CoupledState(0.3, np.zeros(N), Scalars(3.3, 1.2, 2.0, 5.0, 0.72), 0.05 * np.sin(line.r))
    film.begin_step(prev, 0.05, older)
    w = 0.05 * np.cos(0.7 * line.r) + 0.01 * rng.standard_normal(N)
    p = 3 * np.log(9 / (line.r + 1)) + 0.01 * rng.standard_normal(N)
    y = film.layout.pack(p, Scalars(R=3.37, Rdot=2.5, p_b=4.0, Q=5.5, dp=0.8))
    ev, eps = film.evaluate(w, y), 1e-6

    def res(ww, yy):
        return film.evaluate(ww, yy, jacobian=False).residual

    Jw_fd = np.column_stack(
        [(res(w + eps * e, y) - res(w - eps * e, y)) / (2 * eps) for e in np.eye(N)]
    )
    D_fd = np.column_stack(
        [(res(w, y + eps * e) - res(w, y - eps * e)) / (2 * eps) for e in np.eye(film.size)]
    )
    assert np.abs(dense_jw(film, ev) - Jw_fd).max() < 1e-7 * np.abs(Jw_fd).max()
    assert np.abs(ev.D - D_fd).max() < 1e-7 * np.abs(D_fd).max()


def test_quadratic_predictor_and_the_second_order_step_control():
    tm, t0, t1 = TIMES
    h, h1, h2 = DT, t1 - t0, t0 - tm
    x = [quadratic(t) for t in (t1 + h, t1, t0, tm)]
    assert quadratic_deviation(*x, h, h1, h2) == pytest.approx(0.0, abs=1e-14)
    weights = quadratic_weights(h, h1, h2)
    assert sum(c * v for c, v in zip(weights, x[1:])) == pytest.approx(x[0], rel=1e-14)
    # a cubic: the deviation is y''' h (h + h1)(h + h1 + h2) / 6 (y''' = 6 here)
    cubic = [t**3 for t in (t1 + h, t1, t0, tm)]
    assert quadratic_deviation(*cubic, h, h1, h2) == pytest.approx(h * (h + h1) * (h + h1 + h2))
    control = StepControl(dt_min=1e-7, dt_max=1e3, max_retries=8, snes_max_it=12)
    assert control.next_dt(0.1, 8.0, 0, 3, order=2) == pytest.approx(0.1 * 0.9 / 2.0)
    assert control.next_dt(0.1, 4.0, 0, 3) == pytest.approx(0.1 * 0.9 / 2.0)  # BE: sqrt
    assert control.cut(StepRejected(27.0), order=2) == pytest.approx(0.3)


# -- the coupled problem ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def coarse_two_phase():
    from femcell.coupling.model import Model

    return Model.from_scene(load_scene("two-phase", ["numerics.h_surface=0.25"]))


def march(model, n: int, T: float, method: str) -> CoupledState:
    """n constant steps to T from the initial state (BDF2: the first step backward Euler)."""
    problem = model.problem
    state = model.initial_state()
    X = problem.vector_from(state)
    history = [state]
    for _ in range(n):
        older = history[-2] if method == "bdf2" and len(history) > 1 else None
        problem.solve(history[-1], T / n, X, older=older)
        history = [history[-1], problem.state_from(X, history[-1].t + T / n)]
    return history[-1]


def difference(a: CoupledState, b: CoupledState) -> float:
    return max(abs(a.p_b - b.p_b), abs(a.R - b.R), float(np.max(np.abs(a.w - b.w))))


@pytest.mark.parametrize("method, order", [("be", 1.0), ("bdf2", 2.0)])
def test_order_of_convergence_in_dt(coarse_two_phase, method, order):
    """Two-phase (h_surface 0.25) to t = 1 with 8, 16, 32 constant steps: the differences of
    successive solutions (p_b, R and the deflection) fall like dt^order (measured: BE 1.04, BDF2
    2.05-2.15 against a 256-step BDF2 reference)."""
    s8, s16, s32 = (march(coarse_two_phase, n, 1.0, method) for n in (8, 16, 32))
    slope = math.log2(difference(s8, s16) / difference(s16, s32))
    assert slope == pytest.approx(order, abs=0.25)


BDF2_QUICK = [
    "numerics.integrator='bdf2'",
    "numerics.h_surface=0.4",
    "numerics.h_max=0.4",
    "stopping.t_end=0.5",
    "numerics.dt_max=100",
    "output.checkpoint_every=3",
    "output.fields_every=0",
]


def test_bdf2_run_resumes_exactly(tmp_path):
    """The checkpoint carries the state before the previous one, so a resumed BDF2 run takes
    the same steps as the uninterrupted one (not a backward-Euler restart)."""
    from test_resume import StopAfter, assert_same_series

    scene = load_scene("two-phase", BDF2_QUICK)
    reference = run(scene, None, progress=False).series
    assert reference["t"].size > 8
    out = tmp_path / "run"
    run(scene, out, progress=False, observers=[StopAfter(7)])
    summary = run(scene, out, progress=False, resume=True).summary
    assert summary["integrator"] == "bdf2"
    assert_same_series(out, reference)


def test_bdf2_presets_lift_the_dt_max_cap_and_explicit_keys_win():
    from femcell.config.scene import Scene
    from femcell.config.schema import BDF2_PRESETS, DT_UNCAPPED, PRESETS

    be = load_scene("two-phase", ["numerics.integrator='be'"]).numerics
    assert be.dt_max == 0.1  # backward Euler keeps its numbers
    plain = load_scene("two-phase").numerics  # BDF2 is the default, with its default preset
    assert plain.integrator == "bdf2" and plain.dt_max == DT_UNCAPPED
    assert plain.step_tol == BDF2_PRESETS["default"]["step_tol"]
    assert Scene().numerics == load_scene("single-phase").numerics  # a scene built in code too
    fast = load_scene("two-phase", ["numerics.integrator='bdf2'", "numerics.preset='fast'"])
    assert fast.numerics.step_tol == BDF2_PRESETS["fast"]["step_tol"]
    capped = fast.replace({"numerics.dt_max": 0.3}).numerics
    assert capped.dt_max == 0.3 and capped.h_surface == BDF2_PRESETS["fast"]["h_surface"]
    back = fast.replace({"numerics.integrator": "be"}).numerics  # the BE preset applies again
    assert back.dt_max == PRESETS["fast"]["dt_max"]


class VolumeErrors(RunObserver):
    """Collects each accepted step's volume_error."""

    def __init__(self):
        self.errors = []

    def on_step(self, step) -> None:
        self.errors.append(step.record.volume_error)


def test_bdf2_syringe_run_conserves_gas_to_round_off():
    """The full coupled problem under BDF2: with the ledger integrating the injected gas with
    the step's stencil, gas volume balances to round-off on the compressible syringe scene (the
    plain sum of Q dt was off by 17% of the gas volume at h_surface 0.25)."""
    scene = load_scene("syringe", [*BDF2_QUICK[:3], "stopping.t_end=1.0", "numerics.dt_max=100"])
    watcher = VolumeErrors()
    summary = run(scene, None, progress=False, observers=[watcher]).summary
    assert summary["steps"] > 10 and summary["integrator"] == "bdf2"
    assert max(abs(e) for e in watcher.errors) < 1e-9


def test_single_phase_bdf2_run_ends_steady_near_the_backward_euler_steady_state():
    """The steady test holds max |db/dt| < steady_tol over a span of time, not a count of steps:
    BDF2's steps double as the film settles (2, 4, 8, ...), so 5 steps below the tolerance ran
    past t_end = 20. It now ends steady a few time units after backward Euler (t = 3.82 in the
    golden series; the gap is BDF2's own step there, the stretch it ends is 4 long), at the
    same p_b to 2e-5, well before t_end."""
    from femcell.stepping.events import EventDetector

    golden = np.loadtxt(Path(__file__).parent / "golden" / "single-phase.csv", delimiter=",")
    t_be, p_b_be = golden[-1, 0], golden[-1, 3]
    scene = load_scene(
        "single-phase",
        ["numerics.h_surface=0.2", "numerics.preset='fast'", "numerics.integrator='bdf2'"],
    )
    result = run(scene, None, progress=False)
    summary, series = result.summary, {**result.series, "dt": result.diagnostics["dt"]}
    assert summary["outcome"] == "steady" and summary["integrator"] == "bdf2"
    t_final, dt_last = series["t"][-1], series["dt"][-1]
    assert dt_last >= EventDetector.STEADY_SPAN  # one step below the tolerance sufficed
    assert t_be < t_final < t_be + 7.0 < scene.stopping.t_end
    assert series["p_b"][-1] == pytest.approx(p_b_be, rel=2e-5)
