"""The travelling-wave strip: exact far field, conservation, static front, truncation, branch."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.fem.analytic import layer_ramp_response, layer_step_response
from femcell.fem.mesh import AXIS, RIM, TOP
from femcell.fem.slab import Slab
from femcell.fem.strip import StripParams, create_strip
from femcell.physics import travelling
from femcell.physics.front import film_factor
from femcell.physics.travelling import StripOperator, TravellingWave, WaveSolveError
from femcell.studies.travelling import (
    WaveParams,
    decay_length,
    gap_minimum,
    strip_for,
    travelling_wave,
    wave_branch,
    wave_solution,
    wave_solver,
    wave_summary,
    write_branch_csv,
    write_profiles_csv,
)

COARSE = dataclasses.replace(strip_for(3.0), h_front=0.02, h_surface=0.05)


@pytest.fixture(scope="module")
def coarse():
    return wave_solver(COARSE)


def test_uniform_shear_is_exact_far_field():
    """u = ((1 - z^2)/2, 0), p_s = -x solves the clamped slab under the bottom load p = -x:
    imposed on both ends of a strip (Slab.dirichlet_rhs), the deflection vanishes to round-off
    and the solid pressure equals the load."""
    strip = create_strip(dataclasses.replace(COARSE, h_front=0.05, h_surface=0.1))
    slab = Slab(strip.mesh, strip.facet_tags, planar=True, clamped=(TOP, RIM, AXIS), roller=())
    x = slab.line.r

    def shear(X):
        return np.vstack([0.5 * (1 - X[1] ** 2), np.zeros(X.shape[1])])

    b = slab.dirichlet_rhs(shear)
    b.axpy(1.0, slab.pressure_rhs(-x))
    sol = slab.solve(b)
    assert np.max(np.abs(slab.trace(sol))) < 1e-10
    u, p_s = slab.displacement(sol)
    dofs = p_s.function_space.tabulate_dof_coordinates()
    assert np.allclose(p_s.x.array, -dofs[:, 0], atol=1e-9)


@pytest.mark.parametrize("Rdot", [-2.0, -0.5, 1.0, 3.0])
def test_no_films_flux_equals_speed(coarse, Rdot):
    """C = 0: q = Rdot (volume conservation), the far-field gradient -p'(L+) equals q and the
    kinematic condition -b^2 p'(0+) = Rdot holds on the discrete profile."""
    sol, _ = coarse.solve(Rdot, 0.0, 0.0, guess=None)
    assert abs(sol.q - Rdot) < 1e-10 * (1 + abs(Rdot))
    assert abs(sol.far_gradient - sol.q) < 1e-4 * abs(Rdot)
    assert abs(sol.bubble_pressure_slope() - Rdot) < 2e-3 * abs(Rdot)
    assert sol.residual < 1e-9


def test_static_front_odd_deflection(coarse):
    """Rdot = 0: dp = 2 Gamma, b(0) = 1 and w odd in x (the step minus its mean is odd and a
    uniform pressure does not deflect the confined slab), to the discretisation error."""
    Gamma = 1.0
    sol, _ = coarse.solve(0.0, Gamma, 0.0)
    k = coarse.op.k
    w = sol.b - 1
    assert abs(sol.dp - 2 * Gamma) < 5e-4
    assert abs(sol.b[k] - 1) < 2.5e-4
    xs = np.linspace(0.01, 8, 200)
    odd = np.interp(xs, sol.x, w) + np.interp(-xs, sol.x, w)
    assert np.max(np.abs(odd)) < 3e-3 * np.max(np.abs(w))
    assert sol.x_bmin > 0  # the gap closes ahead of the front (the liquid side is pulled)


def test_static_front_is_the_exact_step_response(coarse):
    """Rdot = 0, Gamma = 1: p = -2 Gamma H(x) exactly (p' = 0, b(0) = 1), so w is the infinite
    layer's response to that step (the transfer function of femcell.fem.analytic, a quadrature
    independent of the finite elements): to 3e-3 of its peak, 5e-4 a thickness away."""
    Gamma = 1.0
    sol, _ = coarse.solve(0.0, Gamma, 0.0)
    xs = np.linspace(-8, 8, 161)
    exact = -2 * Gamma * layer_step_response(xs, dk=0.01)
    err = np.abs(np.interp(xs, sol.x, sol.b - 1) - exact) / np.max(np.abs(exact))
    assert err.max() < 3e-3 and err[np.abs(xs) >= 1].max() < 5e-4


def test_long_wave_limit_as_speed_vanishes(coarse):
    """Rdot -> 0 (C = Gamma = 0): p = -Rdot x H(x) + O(Rdot^2), so w / Rdot tends to the
    layer's exact response to that ramp, whose long-wave content is w = -p''/3 = delta(x)/3
    (integral 1/3) spread over the thickness. The deviation falls like |Rdot| for both signs
    (measured 0.115 |Rdot| of the peak, to 6e-3 at Rdot = +-0.05), and the integral of w is q/3
    for every Rdot (the slab's incompressibility with the far-field flux through the end)."""
    xs = np.linspace(-8, 8, 161)
    exact = layer_ramp_response(xs, dk=0.01)
    for sign in (1.0, -1.0):
        errs = []
        for speed in (0.5, 0.2, 0.1, 0.05):
            sol, _ = coarse.solve(sign * speed, 0.0, 0.0)
            w = sol.b - 1
            errs.append(np.max(np.abs(np.interp(xs, sol.x, w) / sol.Rdot - exact)) / exact.max())
            volume = np.sum(np.diff(sol.x) * 0.5 * (w[1:] + w[:-1]))
            assert abs(volume - sol.q / 3) < 1e-4 * abs(sol.q), (sol.Rdot, volume)
        errs = np.array(errs)
        assert errs[-1] < 8e-3, errs
        assert np.all(errs[:-1] / errs[1:] > 0.8 * np.array([2.5, 2.0, 2.0])), errs


def test_films_flux(coarse):
    """With films: q = (1 - m) Rdot with m = f1(C Rdot) b(0) < 1, so q < Rdot."""
    Rdot, C = 2.0, 1.0
    sol, _ = coarse.solve(Rdot, 0.01, C)
    k = coarse.op.k
    assert sol.m == pytest.approx(film_factor(C * Rdot)[0] * sol.b[k], rel=1e-12)
    assert sol.q == pytest.approx((1 - sol.m) * Rdot, rel=1e-10)
    assert 0 < sol.m < 1


@pytest.mark.parametrize("Rdot,Gamma,C", [(1.5, 0.3, 0.5), (-1.0, 1.0, 0.0)])
def test_jacobian_matches_finite_differences(coarse, Rdot, Gamma, C):
    sol, X = coarse.solve(Rdot, Gamma, C)
    rng = np.random.default_rng(1)
    X = X + 1e-2 * rng.standard_normal(X.size)
    J = coarse.jacobian(X)
    dX = rng.standard_normal(X.size)
    eps = 1e-6
    fd = (coarse.residual(X + eps * dX) - coarse.residual(X - eps * dX)) / (2 * eps)
    assert np.linalg.norm(J @ dX - fd) < 1e-6 * np.linalg.norm(fd)


def test_truncation_doubling():
    """Doubling L- and L+ changes q and dp by less than 1e-6 (Rdot = 1, on the default rule)."""
    base = dataclasses.replace(strip_for(1.0), h_front=0.02, h_surface=0.05)
    a = wave_solution(1.0, 0.5, 0.0, params=base)
    long = dataclasses.replace(base, L_minus=2 * base.L_minus, L_plus=2 * base.L_plus)
    b = wave_solution(1.0, 0.5, 0.0, params=long)
    assert abs(a.q - b.q) < 1e-6 and abs(a.dp - b.dp) < 1e-6


def test_decay_length_grows_with_speed():
    assert decay_length(-3.0) == 0.0
    assert decay_length(6.0) == pytest.approx(4.0)
    assert decay_length(6.0, C=1.0) < 4.0
    assert strip_for(20.0).L_plus > strip_for(2.0).L_plus


def _liquid_integral(sol) -> float:
    """Simpson on the P2 nodes x >= 0 of 1 - 1/b^2 (the scheme's own quadrature)."""
    k = int(np.argmin(np.abs(sol.x)))
    x, f = sol.x[k:], 1.0 - 1.0 / sol.b[k:] ** 2
    return float(np.sum((x[2::2] - x[:-2:2]) * (f[:-2:2] + 4 * f[1::2] + f[2::2]) / 6))


def test_dp_near_rest_and_branch_files(coarse, tmp_path):
    """Without films dp = 2 Gamma / b(0) - Rdot int_0^inf (1 - 1/b^2) dx (to the solver
    tolerance). At Gamma = 0 dp is largest at rest (the paper's Fig. 10c); at Gamma > 0 its
    slope at rest is positive (the static suction narrows the gap ahead:
    benchmarks/tw_dp_rest.py, docs/verification/travelling-wave.md), so the maximum sits at
    Rdot > 0 (measured 0.168 at Gamma = 0.5), and dp falls below 2 Gamma beyond. Branch CSV
    round trip."""
    speeds = [-1.0, -0.5, 0.0, 0.5, 1.0]
    dp0 = wave_branch(speeds, Gamma=0.0, params=COARSE).column("dp")
    assert np.argmax(dp0) == 2 and np.all(np.diff(dp0[:3]) > 0) and np.all(np.diff(dp0[2:]) < 0)
    branch = wave_branch([-0.5, -0.1, 0.0, 0.1, 0.2, 0.5, 1.0], Gamma=0.5, params=COARSE)
    dp = branch.column("dp")
    for s in branch.solutions:
        k = int(np.argmin(np.abs(s.x)))
        assert abs(s.dp - (2 * 0.5 / s.b[k] - s.Rdot * _liquid_integral(s))) < 1e-9  # solver tol
    assert dp[3] > dp[2] > dp[1] > dp[0] and dp[4] > dp[2] > dp[5] > dp[6]
    path = write_branch_csv(tmp_path / "branch.csv", branch)
    data = np.genfromtxt(path, delimiter=",", names=True)
    assert np.allclose(data["dp"], dp) and np.allclose(data["q"], branch.column("q"))
    prof_path = write_profiles_csv(tmp_path / "p.csv", branch.solutions[:1])
    prof = np.genfromtxt(prof_path, delimiter=",")
    assert prof.shape == (branch.solutions[0].x.size + 1, 4)


def test_retreat_past_critical_fails(coarse):
    with pytest.raises(WaveSolveError):
        coarse.solve(-9.0, 0.0, 0.0)


def test_bad_strip_input():
    with pytest.raises(ValueError, match="StripParams.L_plus"):
        StripParams(L_plus=0.5)
    with pytest.raises(ValueError, match="StripParams.h_front"):
        StripParams(h_front=1.0)


@pytest.mark.slow
def test_critical_retreat_speed_gamma0():
    """The paper: solutions cease to exist just below Rdot = -5 at Gamma = 0."""
    branch = wave_branch(np.arange(-8.0, 0.5, 0.5), Gamma=0.0, params=strip_for(0.0))
    crit = branch.critical
    assert crit is not None and -6.0 < crit["Rdot_fail"] < crit["Rdot_ok"] < -5.0
    assert crit["b_min_ok"] < 0.05


@pytest.mark.slow
def test_mesh_convergence():
    """q, dp at two resolutions agree to 1e-4 (Rdot = 2, Gamma = 1)."""
    a = wave_solution(2.0, 1.0, params=strip_for(2.0))
    b = wave_solution(2.0, 1.0, params=strip_for(2.0, refine=2.0))
    assert abs(a.dp - b.dp) < 1e-4


@pytest.mark.slow
def test_mesh_convergence_with_films():
    """The second (Gamma, C) case of docs/verification/travelling-wave.md's mesh table: C = 1,
    Gamma = 0.01, Rdot = 5 at refine 0.5 and 1 (measured |dq| 5.2e-7, |ddp| 8.1e-6)."""
    a = wave_solution(5.0, 0.01, 1.0, params=strip_for(5.0, 1.0, refine=0.5))
    b = wave_solution(5.0, 0.01, 1.0, params=strip_for(5.0, 1.0, refine=1.0))
    assert abs(a.q - b.q) < 3e-6 and abs(a.dp - b.dp) < 3e-5


@pytest.mark.parametrize("where", ["between two nodes", "on an element's midpoint"])
def test_operator_rejects_front_off_vertex(monkeypatch, where):
    """The strip mesh puts a bottom vertex (an even P2 node) at the front; a mesh shifted so
    that the node nearest the front is off it, or is a midpoint node, is refused."""
    params = dataclasses.replace(COARSE, h_front=0.05, h_surface=0.1)
    op = StripOperator(params)
    assert op.x[op.k] == 0.0 and op.k % 2 == 0
    assert isinstance(TravellingWave(op).solve(0.0)[0].dp, float)
    midpoint = op.x[op.k + 1]  # the midpoint node of the first element ahead of the front
    shift = -0.3 * midpoint if where == "between two nodes" else -midpoint

    def shifted_strip(p, comm):
        strip = create_strip(p, comm)
        strip.mesh.geometry.x[:, 0] += shift
        return strip

    monkeypatch.setattr(travelling, "create_strip", shifted_strip)
    with pytest.raises(RuntimeError, match="no bottom vertex at the front"):
        StripOperator(params)


def test_cli_wave(tmp_path, capsys):
    """`femcell wave --Rdot` prints the JSON summary; `--sweep` writes the branch CSV."""
    import json

    from femcell.cli import main

    assert main(["wave", "--Rdot", "1", "--Gamma", "0.5", "--refine", "0.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"Rdot", "q", "dp", "m", "b_min", "x_bmin"} <= set(out) and out["q"] == 1.0
    # advancing at Gamma = 0.5 the gap is open everywhere (b > 1): no x_bmin to report
    assert out["b_min_where"] == "far field" and out["x_bmin"] is None and out["b_min"] == 1
    csv_path, prof = tmp_path / "b.csv", tmp_path / "p.csv"
    args = ["wave", "--sweep=-1:1:3", "--refine", "0.5", "--out", str(csv_path)]
    assert main([*args, "--profiles", str(prof)]) == 0
    data = np.genfromtxt(csv_path, delimiter=",", names=True)
    assert np.allclose(data["Rdot"], [-1, 0, 1]) and prof.is_file()


@pytest.mark.slow
def test_long_wave_limit_ahead_of_the_front():
    """Far ahead, where the solution varies on ell = 2 Rdot / 3, the deflection tends to the
    slab's long-wave response w = -p''/3 as ell grows (relative deviation ~ 1/ell^2)."""
    params = strip_for(10.0, refine=0.5)
    deviation = []
    for Rdot in (5.0, 10.0):
        s = wave_solution(Rdot, 0.0, params=params)
        w = s.b - 1
        long_wave = np.gradient((s.q + Rdot * w) / s.b**3, s.x) / 3  # -p''/3, p' = -phi
        ell = 2 * Rdot / 3
        sel = (s.x > 2 * ell) & (s.x < 4 * ell)
        deviation.append(np.max(np.abs(w[sel] - long_wave[sel])) / np.max(np.abs(w[sel])))
    assert deviation[1] < 0.1 and deviation[1] < deviation[0] / 2.5, deviation


def test_gap_minimum_interior_or_far_field(coarse):
    """x_bmin is the position of a real dip of b below the far-field gap 1; an advancing
    front with films (C = 1, Rdot = 1) opens the gap everywhere, so its narrowest gap is the
    far field (x_bmin None), not a round-off wiggle near an end of the strip."""
    films, _ = coarse.solve(1.0, 0.01, 1.0, guess=None)
    assert np.all(films.b > 1 - 1e-6)  # the profile itself: no dip anywhere
    far = {"b_min": films.b.min(), "x_bmin": None, "b_min_where": "far field"}
    assert gap_minimum(films) == far
    static, _ = coarse.solve(0.0, 1.0, 0.0, guess=None)
    got = gap_minimum(static)
    k = int(np.argmin(static.b))
    assert got["b_min_where"] == "interior" and got["b_min"] == static.b[k] < 0.99
    assert got["x_bmin"] == static.x[k] > 0  # ahead of the front, where the liquid pulls
    order = np.argsort(static.x)
    x, b = static.x[order], static.b[order]
    j = int(np.searchsorted(x, got["x_bmin"]))
    assert b[j - 1] >= b[j] <= b[j + 1]  # a local minimum of the profile
    # a synthetic profile: a dip above the tolerance is reported, one below it is not
    shallow = dataclasses.replace(static, b=1 - 1e-9 * np.exp(-((static.x - 3.0) ** 2)))
    assert gap_minimum(shallow)["x_bmin"] is None
    deep = dataclasses.replace(static, b=1 - 1e-3 * np.exp(-((static.x - 3.0) ** 2)))
    assert abs(gap_minimum(deep)["x_bmin"] - 3.0) < 0.1


def test_wave_result_and_branch_as_json(coarse, tmp_path):
    """travelling_wave: the solution at one speed as a WaveResult (a scene gives its bubble's
    Gamma and C); its to_json is wave_summary's keys and values. wave_branch(out=...) writes
    the CSV and names it in its to_json, with the count and the critical speed."""
    import json

    wave = travelling_wave(WaveParams(Gamma=0.5), 1.0, strip=COARSE)
    sol = wave_solution(1.0, 0.5, 0.0, params=COARSE)
    assert wave.to_dict() == wave_summary(sol) and list(wave.to_dict()) == list(wave_summary(sol))
    assert json.loads(wave.to_json()) == json.loads(json.dumps(wave_summary(sol)))
    assert (wave.Rdot, wave.Gamma, wave.q, wave.dp) == (1.0, 0.5, sol.q, sol.dp)
    assert np.array_equal(wave.solution.b, sol.b) and wave.b_min_where == "far field"
    scene = load_scene("two-phase", ["bubble.Gamma=0.5"])
    assert travelling_wave(scene, 1.0, strip=COARSE).to_dict() == wave.to_dict()
    with pytest.raises(TypeError, match="Scene or WaveParams"):
        travelling_wave({"Gamma": 0.5}, 1.0)
    branch = wave_branch([-1.0, 1.0], Gamma=0.5, params=COARSE, out=tmp_path / "b.csv")
    assert branch.csv == tmp_path / "b.csv" and branch.csv.is_file()
    assert json.loads(branch.to_json()) == {
        "branch": str(tmp_path / "b.csv"),
        "solutions": 3,
        "critical": None,
    }
    assert [r.dp for r in branch.results()] == list(branch.column("dp"))
    assert wave_branch([1.0], Gamma=0.5, params=COARSE).to_dict()["branch"] is None
