"""The compressible slab (cell.nu < 1/2): exact layer solutions, the incompressible limit, and
the volume the compressed slab gives to the gap."""

from __future__ import annotations

import sys
from pathlib import Path

import mpmath
import numpy as np
import pytest
import scipy.special as ss

from femcell.config.toml_io import load_scene
from femcell.config.validation import SceneError
from femcell.coupling.model import Model
from femcell.fem.analytic import (
    compressible_layer_transfer,
    confined_compression,
    layer_deflection,
    layer_transfer,
)
from femcell.fem.mesh import MeshParams, create_mesh
from femcell.fem.slab import Slab, surface_deflection
from femcell.io.results import load_run
from femcell.physics.film import Film
from femcell.physics.front import BubbleClosure, InletClosure
from femcell.physics.gas import ImposedFlux, Syringe
from femcell.simulation import run
from femcell.studies.reduced import run_reduced

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
from make_golden import COLUMNS, OVERRIDES  # noqa: E402
from test_film import dense_jw, iterate, uniform_line  # noqa: E402

GOLDEN = Path(__file__).resolve().parent / "golden"
COARSE = ["numerics.h_surface=0.2"]


# -- the scene key ------------------------------------------------------------------------------
def test_scene_key_defaults_to_the_incompressible_slab():
    assert load_scene("single-phase").cell.nu == 0.5
    assert load_scene("single-phase", ["cell.nu=0"]).cell.nu == 0.0


@pytest.mark.parametrize("value", ["0.6", "-0.1", "'soft'", "nan"])
def test_scene_key_refuses_bad_values(value):
    with pytest.raises(SceneError, match=r"^cell\.nu = ") as err:
        load_scene("single-phase", [f"cell.nu={value}"])
    assert "\n" not in str(err.value)


def test_surface_deflection_refuses_bad_nu():
    with pytest.raises(ValueError, match=r"cell\.nu = 0\.7"):
        surface_deflection(np.ones_like, Rout=4.0, nu=0.7, cache_dir=None)


# -- the exact transfer function of the compressible layer -------------------------------------
def transfer_by_ode(k: float, nu: float) -> float:
    """W(0) from the layer ODEs integrated exactly (matrix exponential, 30 digits: the shooting
    is ill-conditioned for large lambda), independently of the closed form: y = (U, U', W, W'),
    U'' = k^2 U + m k theta, (1 + m) W'' = k^2 W - m k U', theta = k U + W', m = 1 + lambda;
    bottom: U'(0) = k W(0), lambda theta(0) + 2 W'(0) = -1; top: U(1) = W(1) = 0."""
    with mpmath.workdps(30):
        k, nu = mpmath.mpf(k), mpmath.mpf(nu)
        lam = 2 * nu / (1 - 2 * nu)
        m = 1 + lam
        M = mpmath.matrix(
            [
                [0, 1, 0, 0],
                [k * k + m * k * k, 0, 0, m * k],
                [0, 0, 0, 1],
                [0, -m * k / (1 + m), k * k / (1 + m), 0],
            ]
        )
        E = mpmath.expm(M)

        def top(U0, W0):  # (U(1), W(1)) from the y(0) that meets the two bottom conditions
            y = E * mpmath.matrix([U0, k * W0, W0, (-1 - lam * k * U0) / (lam + 2)])
            return mpmath.matrix([y[0], y[2]])

        base = top(0, 0)
        A = mpmath.matrix(2, 2)
        for j, (U0, W0) in enumerate([(1, 0), (0, 1)]):
            col = top(U0, W0) - base
            A[0, j], A[1, j] = col[0], col[1]
        return float(mpmath.lu_solve(A, -base)[1])


@pytest.mark.parametrize("nu", [0.0, 0.3, 0.45, 0.4999])
@pytest.mark.parametrize("k", [0.3, 1.0, 3.0])
def test_closed_form_transfer_matches_the_layer_ode(nu, k):
    assert compressible_layer_transfer(k, nu) == pytest.approx(transfer_by_ode(k, nu), rel=1e-12)


def test_closed_form_transfer_limits():
    k = np.array([0.1, 0.7, 2.0, 5.0])
    # nu = 1/2: the incompressible 4 x 4 solution of the existing module
    assert np.allclose(compressible_layer_transfer(k, 0.5), layer_transfer(k), rtol=1e-12)
    for nu in (0.0, 0.3, 0.45):
        # k -> 0: the confined-compression compliance; k -> oo: the half-space, (1 - nu) / k
        assert compressible_layer_transfer(1e-6, nu) == pytest.approx(
            confined_compression(1.0, nu), rel=1e-9
        )
        assert compressible_layer_transfer(0.0, nu) == confined_compression(1.0, nu)
        assert compressible_layer_transfer(400.0, nu) == pytest.approx((1 - nu) / 400.0, rel=1e-9)


# -- the slab against the exact solutions --------------------------------------------------------
@pytest.fixture(scope="module")
def wide_mesh():
    return create_mesh(MeshParams(Rout=40.0, h_surface=0.2), cache_dir=None)


@pytest.mark.parametrize("nu", [0.3, 0.45, 0.4999])
def test_uniform_load_gives_confined_compression(wide_mesh, nu):
    """p = 2 on a wide slab: far from the rim (r < 20) uniaxial strain, w = p (1 - 2 nu) /
    (2 (1 - nu)), exactly representable, so only round-off and the rim's decayed influence
    remain (measured 2e-9 relative at nu = 0.45). nu = 0.4999 checks that the mixed form
    does not lock: its 1e-4-small deflection is as exact as the others."""
    slab = Slab(wide_mesh.mesh, wide_mesh.facet_tags, nu=nu)
    w = slab.deflection(np.full(slab.line.num_nodes, 2.0))
    far = slab.line.r < 20.0
    exact = confined_compression(2.0, nu)
    assert np.max(np.abs(w[far] / exact - 1)) < 1e-7


@pytest.fixture(scope="module")
def slabs20():
    m = create_mesh(MeshParams(Rout=20.0, h_surface=0.1), cache_dir=None)
    return {
        (nu, planar): Slab(m.mesh, m.facet_tags, planar=planar, nu=nu)
        for nu in (0.3, 0.4999)
        for planar in (False, True)
    }


@pytest.mark.parametrize("planar", [False, True], ids=["axisymmetric", "planar"])
@pytest.mark.parametrize("nu", [0.3, 0.4999])
@pytest.mark.parametrize("mode", [3, 8])
def test_harmonic_load_matches_compressible_layer(slabs20, nu, planar, mode):
    """p = J0(kr) (cos(kr) planar): w = W(0; k, nu) J0(kr) to 1e-3 of the amplitude, 8
    thicknesses from the rim (as the incompressible test in test_slab.py); nu = 0.4999 is as
    accurate as nu = 1/2 there (no locking)."""
    slab = slabs20[(nu, planar)]
    Rout = slab.line.Rout
    k = mode * np.pi / Rout if planar else ss.jn_zeros(1, mode)[-1] / Rout
    shape = (lambda r: np.cos(k * r)) if planar else (lambda r: ss.j0(k * r))
    w = slab.trace(slab.solve(slab.rhs(slab.line.load_from_function(shape))))
    r = slab.line.r
    exact = layer_deflection(r, k, planar=planar, nu=nu)
    away = r < Rout - 8
    assert np.max(np.abs(w - exact)[away]) < 1e-3 * np.max(np.abs(exact))


def test_compressible_slab_changes_the_gap_volume(slabs20):
    """A load that integrates to zero still changes the gap volume of a compressible slab
    (int w omega != 0), which is why the film books d/dt int w omega dr."""
    slab = slabs20[(0.3, False)]
    line = slab.line
    w = slab.deflection(np.exp(-(line.r**2)))
    assert line.integrate(w) > 1e-3 * np.max(np.abs(w))


# -- the incompressible limit of whole runs ---------------------------------------------------
def golden_run(name: str, *extra: str) -> dict:
    """A run with the golden settings, under backward Euler as the stored series."""
    scene = load_scene(name, [*OVERRIDES, "numerics.integrator='be'", *extra])
    result = run(scene, None, progress=False)
    d = result.diagnostics
    return {**result.series, "dt": d["dt"], "its": d["newton_its"]}  # the golden columns


def test_nu_one_half_reproduces_the_golden_series():
    stored = np.loadtxt(GOLDEN / "single-phase.csv", delimiter=",", ndmin=2)
    series = golden_run("single-phase", "cell.nu=0.5")
    new = np.column_stack([series[k] for k in COLUMNS])
    assert new.shape == stored.shape
    for j, key in enumerate(COLUMNS):
        scale = max(np.max(np.abs(stored[:, j])), 1e-300)
        assert np.max(np.abs(new[:, j] - stored[:, j])) / scale <= 1e-10, key


def test_nearly_incompressible_runs_converge_at_rate_one_minus_two_nu():
    """Single-phase to t = 2: p_b(t) and b_min(t) at nu = 0.499 and 0.4995 differ from nu = 1/2
    by O(1 - 2 nu): halving 1 - 2 nu halves the difference (the time steps differ, so the
    series are compared on the nu = 1/2 times, by linear interpolation). Measured: 9.6% and
    5.3% in p_b, 6.2% and 3.5% in b_min (ratios 1.81 and 1.75; 1.86 and 1.84 from 0.4995 to
    0.49975): the pressures reach ~50 G, so even 1 - 2 nu = 0.002 compresses the slab by a
    tenth of the gap; the O((1 - 2 nu)^2) correction is what keeps the ratios below 2."""
    ref = golden_run("single-phase", "stopping.t_end=2")
    diffs = []
    for nu in (0.499, 0.4995):
        s = golden_run("single-phase", "stopping.t_end=2", f"cell.nu={nu}")
        t = ref["t"][ref["t"] > 0.2]
        d = [
            np.max(np.abs(np.interp(t, s["t"], s[key]) - np.interp(t, ref["t"], ref[key])))
            / np.max(np.abs(ref[key]))
            for key in ("p_b", "b_min")
        ]
        diffs.append(np.array(d))
    big, small = diffs
    assert np.all(big > 1e-2) and np.all(big < 0.15)  # far above the step control's noise
    assert np.all((big / small > 1.7) & (big / small < 2.05))


# -- the volume balance with a compressible slab -------------------------------------------------
def test_two_phase_gas_volume_balance_at_nu_0_3(tmp_path):
    """Incompressible gas, no films (C = 0), nu = 0.3: the gas volume int_0^R b r dr grows by
    Q0 t although the whole gap's volume changes too (the injection law books it). The ledger's
    error is round-off; the profile integral is an independent check (trapezoid on the P2
    nodes, O(h^2))."""
    scene = load_scene("two-phase", [*COARSE, "cell.nu=0.3", "stopping.t_end=0.5"])
    summary = run(scene, tmp_path, progress=False).summary
    assert summary["outcome"] == "t_end"
    data = load_run(tmp_path)
    d = data.diagnostics
    V = 0.125 + 20.0 * d["t"]
    assert np.max(np.abs(d["volume_error"])) < 1e-9
    assert np.max(np.abs(d["volume_defect"]) / V) > 0.05  # the gap's volume change is physical
    r, b, R = data.profiles["r"], data.profiles["b"][-1], data.profiles["R"][-1]
    inside = r <= R
    rr = np.append(r[inside], R)
    bb = np.append(b[inside], np.interp(R, r, b))
    gas = np.trapz(bb * rr, rr)
    assert gas == pytest.approx(0.125 + 20.0 * data.profiles["t"][-1], rel=5e-3)


def test_single_phase_volume_balance_at_nu_0_3(tmp_path):
    """Liquid, nu = 0.3: Q0 = rim outflow + the gap's growth, step by step (the rim outflow
    measured from the pressure polynomial, so to discretisation accuracy)."""
    scene = load_scene("single-phase", [*COARSE, "cell.nu=0.3", "stopping.t_end=1"])
    run(scene, tmp_path, progress=False)
    d = load_run(tmp_path).diagnostics
    assert np.max(np.abs(d["volume_error"])) < 1e-2


def test_surface_tension_with_a_compressible_slab(tmp_path):
    """Films and a pressure jump, nu = 0.45: the step is loaded without the (incompressible)
    singular subtraction, and the gas volume, films included, still balances to round-off."""
    scene = load_scene("two-phase-st", [*COARSE, "cell.nu=0.45", "stopping.t_end=0.1"])
    model = Model.from_scene(scene)
    assert model.problem.singular is None and model.film.book_gap_volume
    summary = run(scene, tmp_path, progress=False).summary
    assert summary["outcome"] == "t_end"
    d = load_run(tmp_path).diagnostics
    assert np.max(np.abs(d["volume_error"])) < 1e-9
    assert np.max(np.abs(d["volume_defect"])) > 1e-3


def test_reduced_model_refuses_a_compressible_slab(tmp_path):
    scene = load_scene("two-phase", ["cell.nu=0.45"])
    with pytest.raises(SceneError, match=r"^cell\.nu = 0\.45: the reduced"):
        run_reduced(scene, tmp_path)


@pytest.mark.parametrize(
    "closure",
    [
        InletClosure(0.43, ImposedFlux(5.0)),
        BubbleClosure(1.0, 0.1, 0.1, ImposedFlux(5.0)),
        BubbleClosure(1.0, 0.1, 0.1, Syringe(5.0, 10.0, 30.0)),
    ],
    ids=["inlet", "bubble-st", "syringe"],
)
def test_gap_volume_booking_has_an_exact_jacobian(closure):
    """The injection law's row through gap_rate = d psi(0)/dt (a suffix row from vertex 0)
    against central differences, and the booking actually changes that row."""
    R = 0.43 if isinstance(closure, InletClosure) else 3.37
    line = uniform_line()
    film = Film(line, closure, subtract_singular=False, book_gap_volume=True)
    dp = 0.0 if isinstance(closure, InletClosure) else 0.8
    w, y = iterate(film, R, dp)
    ev = film.evaluate(w, y)
    eps = 1e-6

    def res(ww):
        return film.evaluate(ww, y, jacobian=False).residual

    fd = np.column_stack(
        [(res(w + eps * e) - res(w - eps * e)) / (2 * eps) for e in np.eye(film.N)]
    )
    J = dense_jw(film, ev)
    assert np.abs(J - fd).max() / np.abs(fd).max() < 1e-7
    law_row = film.N + 4
    plain = Film(line, closure, subtract_singular=False)
    iterate(plain, R, dp)
    w_prev = 0.05 * np.sin(line.r)  # the previous step's trace that iterate() sets
    gap_rate = (film.vertex_psi(w)[0] - film.vertex_psi(w_prev)[0]) / film.dt
    shift = ev.residual[law_row] - plain.evaluate(w, y, jacobian=False).residual[law_row]
    assert abs(gap_rate) > 1e-3 and shift == pytest.approx(gap_rate, rel=1e-10)
