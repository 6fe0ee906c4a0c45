"""The reduced model (paper eq. tw_app): rigid limits, gas-volume identities, inverse use."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.io.output import SERIES_COLUMNS
from femcell.physics.gas import Bottle, ImposedFlux, Step, Syringe
from femcell.studies.reduced import (
    BulgeTable,
    FrontTable,
    ReducedParams,
    bulge_table,
    front_build_estimate,
    front_table,
    infer_flux,
    reduced_series,
    run_reduced,
    step_equations,
)


def rigid_front(Gamma=0.0):
    """No deformation, no films: q_front = Rdot and dp_front = 2 Gamma (the static jump)."""
    Rdot = np.linspace(-5.0, 200.0, 400)
    return FrontTable(
        Gamma, 0.0, Rdot, Rdot.copy(), np.full_like(Rdot, 2 * Gamma), np.ones_like(Rdot)
    )


def flat_bulge():
    q = np.linspace(0.0, 3.0, 31)
    return BulgeTable(q, np.zeros_like(q), np.ones_like(q))


PARAMS = ReducedParams(Rout=20.0, Rinit=0.5, H=0.0, t_end=1e9)


def test_incompressible_rigid_limit():
    """q_front = Rdot, no bulge: R^2 = Rinit^2 + 2 Q0 t and p_b = Q0 ln(Rout/R) + 2 Gamma."""
    rows = np.array(reduced_series(rigid_front(0.5), flat_bulge(), ImposedFlux(20.0), PARAMS))
    t, R, Rdot, pb, Q = rows[:, :5].T
    assert R[-1] == pytest.approx(19.9, abs=1e-8)
    assert np.allclose(Q, 20.0)
    assert np.allclose(pb, 20.0 * np.log(20.0 / R) + 1.0, rtol=1e-10)
    assert np.allclose(Rdot, 20.0 / R, rtol=1e-10)
    exact = np.sqrt(0.25 + 40.0 * t)
    assert np.max(np.abs(R - exact) / exact) < 1e-9  # R1^2 - R0^2 = 2 Q0 dt: exact


@pytest.mark.parametrize("law", ["syringe", "bottle"])
def test_compressible_gas_volume(law):
    """Rigid front: the bubble volume R^2/2 follows the law's gas volume (exactly, the scheme
    is conservative)."""
    p_a = 50.0
    if law == "syringe":
        injection = Syringe(Q0=20.0, p_a=p_a, V0=200.0)
    else:
        injection = Bottle(Q0=20.0, p_a=p_a, V0=0.125)
    rows = np.array(reduced_series(rigid_front(), flat_bulge(), injection, PARAMS))
    t, R, _, pb, Q = rows[:, :5].T
    s = 1 + pb / p_a
    if law == "syringe":  # V0 (1 - 1/s) of the pumped gas is stored compressed
        volume = 0.125 + 20.0 * t - 200.0 * (1 - 1 / s)
    else:  # all gas sits in the bubble
        volume = (0.125 + 20.0 * t) / s
    assert np.max(np.abs(R**2 / 2 - volume) / volume) < 1e-9
    assert Q[1:].max() > 0 and np.all(Q[-20:] > 0)
    assert np.max(pb) < 20.0 * np.log(40.0)  # never above the rigid incompressible start


def test_infer_flux_round_trip(tmp_path):
    """Q inferred from the reduced model's own R(t) is its Q (incompressible: Q0)."""
    scene = load_scene("two-phase", ["cell.Rout=10", "injection.Q0=10"])
    run_reduced(scene, tmp_path, front=rigid_front(), bulge=flat_bulge())
    header = (tmp_path / "series.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == SERIES_COLUMNS
    out = infer_flux(tmp_path / "series.csv", rigid_front())
    assert np.allclose(out["Q_inferred"], 10.0, rtol=1e-9)
    # a two-column (t, R) experiment: Rdot from differences, Q ~ Q0 away from the ends
    data = np.genfromtxt(tmp_path / "series.csv", delimiter=",", names=True)
    two = tmp_path / "exp.csv"
    np.savetxt(two, np.c_[data["t"], data["R"]], delimiter=",", header="t,R", comments="")
    Q = infer_flux(two, rigid_front())["Q_inferred"]
    assert np.allclose(Q[5:-5], 10.0, rtol=2e-2)


def films_front():
    """A smooth made-up table with films and a front pressure drop: q = Rdot (1 - m(Rdot))."""
    Rdot = np.linspace(0.0, 30.0, 61)
    q = Rdot * (1 - 0.3 * Rdot / (5 + Rdot))
    return FrontTable(0.1, 1.0, Rdot, q, 0.2 - 0.05 * Rdot + 1e-3 * Rdot**2, 1 + 0.01 * Rdot)


def test_speed_inverts_the_spline_exactly():
    """speed(q) solves q_front(Rdot) = q to round-off on every piece and at the knots."""
    front = films_front()
    for Rdot in [0.0, 0.3, 4.99, 5.0, 17.25, 29.9, 30.0]:
        q = float(front.q_front(Rdot))
        assert front.speed(q) == pytest.approx(Rdot, abs=1e-12)
    r, slope = front.speed_and_slope(float(front.q_front(7.3)))
    eps = 1e-6
    fd = 2 * eps / (front.q_front(r + eps) - front.q_front(r - eps))
    assert slope == pytest.approx(fd, rel=1e-7)


@pytest.mark.parametrize(
    "law",
    [ImposedFlux(8.0), Syringe(Q0=8.0, p_a=30.0, V0=50.0), Bottle(Q0=8.0, p_a=30.0, V0=2.0)],
    ids=lambda law: law.name,
)
def test_step_equations_jacobian(law):
    """The exact Jacobian of the step equations against central differences (every law)."""
    q = np.linspace(0.0, 2.0, 21)
    bulge = BulgeTable(q, 0.3 * q**2, 1 - 0.1 * q)
    params = ReducedParams(Rout=10.0, Rinit=1.0, H=0.02, t_end=1e9)
    step = Step(0.3, 0.01, 1.5)
    front = films_front()
    F, J, _ = step_equations(front, bulge, params, law, step, 3.0, 3.1, 7.0)
    for j, e in enumerate(([1e-6, 0.0], [0.0, 1e-6])):
        Fp = step_equations(front, bulge, params, law, step, 3.0, 3.1 + e[0], 7.0 + e[1])[0]
        Fm = step_equations(front, bulge, params, law, step, 3.0, 3.1 - e[0], 7.0 - e[1])[0]
        for i in range(2):
            fd = (Fp[i] - Fm[i]) / 2e-6
            assert J[i][j] == pytest.approx(fd, rel=1e-6, abs=1e-9), (i, j)


def test_front_table_cached_and_inverse(tmp_path, capfd):
    """The travelling-wave table (coarse): built once, with a notice naming the estimate and
    the cache file and progress over the speeds, then read silently from the cache; the speed
    inverse recovers Rdot; q_front = (1 - m) Rdot < Rdot with films."""
    kw = dict(Rdot_max=3.0, Rdot_min=-1.0, step=1.0, refine=0.5, cache_dir=tmp_path)
    a = front_table(0.1, 1 / 12, **kw)
    built = capfd.readouterr().err.splitlines()
    b = front_table(0.1, 1 / 12, **kw)
    assert capfd.readouterr().err == ""
    (path,) = tmp_path.glob("front-*.npz")
    assert built[0].startswith("femcell: building the travelling-wave front table")
    assert "5 speeds from -1 to 3" in built[0] and built[0].endswith(f"cached in {path}")
    assert "speeds=1/5" in built[1] and built[-1].strip().startswith("5 speeds solved in")
    assert np.array_equal(a.q, b.q) and np.array_equal(a.dp, b.dp)
    assert a.speed(float(a.q_front(2.5))) == pytest.approx(2.5, abs=1e-10)
    pos = a.Rdot > 0
    assert np.all(a.q[pos] < a.Rdot[pos])


def test_front_build_estimate_from_earlier_builds(tmp_path):
    """The notice's estimate is the median measured seconds per speed of the front tables
    already in the cache times the speeds to solve; none before a first build, and a file that
    is not a table is no measurement."""
    assert front_build_estimate(10, tmp_path) is None
    assert front_build_estimate(10, None) is None
    for name, speeds, seconds in (("a", 5, 10.0), ("b", 4, 16.0), ("c", 2, 6.0)):  # 2, 4, 3 s
        np.savez(
            tmp_path / f"front-{name}.npz",
            Rdot=np.arange(speeds * 1.0),
            build_seconds=np.array(seconds),
        )
    (tmp_path / "front-partial.npz").write_bytes(b"not a table")
    np.savez(tmp_path / "bulge-x.npz", q=np.arange(3.0), build_seconds=np.array(99.0))
    assert front_build_estimate(10, tmp_path) == pytest.approx(30.0)


def test_bulge_table_drops_repeated_fluxes(tmp_path):
    """A cached bulge branch whose Q repeats or dips before its maximum (pressure steps near
    the fold) is reduced to strictly increasing Q, so that dp_bulge(Q) is a function."""
    import hashlib
    import json

    key = dict(h_surface=0.1, Rout=30.0, R=5.0, b_stop=0.2)
    digest = hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:12]
    q = np.array([0.0, 0.5, 1.0, 1.0, 0.99, 1.2, 1.3, 1.25])
    np.savez(
        tmp_path / f"bulge-{digest}.npz",
        q=q,
        dp=0.1 * q,
        b_min=1 - 0.2 * q,
        build_seconds=np.array(1.0),
        key=np.array(json.dumps(key, sort_keys=True)),
    )
    table = bulge_table(h_surface=0.1, cache_dir=tmp_path)
    assert np.array_equal(table.q, [0.0, 0.5, 1.0, 1.2, 1.3])
    assert table.dp_bulge(1.1) == pytest.approx(0.11)


def test_reduced_run_needs_no_mpi(tmp_path):
    """With its tables at hand the reduced model (and the CLI module) import neither mpi4py nor
    the FEM stack (a fresh interpreter: this test process has them loaded already)."""
    import subprocess
    import sys

    code = f"""
import sys
import json
import time
from types import SimpleNamespace

import numpy as np
import femcell.cli, femcell.cli.run
from femcell.config.toml_io import load_scene
from femcell.studies.reduced import BulgeTable, FrontTable, run_reduced
Rdot = np.linspace(-5.0, 200.0, 400)
front = FrontTable(0.0, 0.0, Rdot, Rdot.copy(), np.zeros_like(Rdot), np.ones_like(Rdot))
q = np.linspace(0.0, 3.0, 31)
bulge = BulgeTable(q, np.zeros_like(q), np.ones_like(q))
summary = run_reduced(load_scene("two-phase-st"), {str(tmp_path)!r}, front, bulge)
assert summary["outcome"] == "escaped", summary
print(sorted(m for m in ("mpi4py", "dolfinx", "petsc4py", "gmsh", "ufl") if m in sys.modules))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
    assert (tmp_path / "series.csv").is_file()


def test_table_range_checked():
    with pytest.raises(ValueError, match="outside the front table"):
        rigid_front().speed(1e6)


def test_cli_reduced_run_and_infer_flux(tmp_path, monkeypatch):
    """`femcell run SCENE --model reduced` writes the series; `femcell infer-flux` reads it."""
    from femcell.cli import main
    from femcell.studies import reduced

    monkeypatch.setattr(reduced, "front_table", lambda Gamma, C, **kw: rigid_front(Gamma))
    monkeypatch.setattr(reduced, "bulge_table", lambda **kw: flat_bulge())
    out = tmp_path / "run"
    status = main(
        [
            "run",
            "two-phase",
            "--set",
            "cell.Rout=10",
            "--set",
            "injection.Q0=10",
            "--model",
            "reduced",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert status == 0 and (out / "series.csv").is_file() and (out / "summary.json").is_file()
    assert main(["infer-flux", str(out)]) == 0
    data = np.genfromtxt(out / "inferred_flux.csv", delimiter=",", names=True)
    assert np.allclose(data["Q_inferred"], data["Q_true"], rtol=1e-9)


def test_cli_bad_input():
    from femcell.cli import main

    assert main(["wave", "--sweep", "1:2"]) == 2
    assert main(["wave"]) == 2
    assert main(["infer-flux", "/nonexistent/run"]) == 2


def test_tables_cache_in_the_user_cache_dir(tmp_path, monkeypatch):
    """By default the tables live in the user's cache (``$FEMCELL_CACHE_DIR/tables``, looked
    up when needed), not in the source tree."""
    monkeypatch.setenv("FEMCELL_CACHE_DIR", str(tmp_path))
    assert front_build_estimate(10) is None
    (tmp_path / "tables").mkdir()
    np.savez(tmp_path / "tables" / "front-a.npz", Rdot=np.arange(4.0), build_seconds=np.array(8.0))
    assert front_build_estimate(10) == pytest.approx(20.0)


def test_bulge_build_estimate_from_earlier_builds(tmp_path):
    """The bulge notice's estimate is measured: earlier bulge builds' seconds, scaled from
    their h_surface like h^-2.5; none before a first build."""
    from femcell.studies.reduced_tables import bulge_build_estimate

    assert bulge_build_estimate(0.1, tmp_path) is None
    for name, h, seconds in (("a", 0.1, 6.0), ("b", 0.2, 1.0), ("c", 0.1, 12.0)):
        key = np.array(json.dumps(dict(h_surface=h, Rout=30.0, R=5.0, b_stop=0.2)))
        np.savez(tmp_path / f"bulge-{name}.npz", build_seconds=np.array(seconds), key=key)
    (tmp_path / "bulge-partial.npz").write_bytes(b"not a table")
    # 6, 1 * 2**2.5 = 5.66, 12: the median 6
    assert bulge_build_estimate(0.1, tmp_path) == pytest.approx(6.0)
    assert bulge_build_estimate(0.2, tmp_path) == pytest.approx(6.0 / 2**2.5)


def test_speed_progress_time_left_leaves_out_the_strip_set_up():
    """The bar's time left is the time per speed measured since the first speed (the static
    front, after the strip is factored) times the speeds left; nothing before a second."""
    from femcell.studies.reduced_tables import _SpeedProgress

    bar = _SpeedProgress(10, quiet=True)
    bar.solved(SimpleNamespace(Rdot=0.0, b_min=0.9))
    assert bar.time_left() is None
    assert bar.values(1.0, 0.0, 0.9, 0.0)["left"] == "measuring"
    now = time.perf_counter()
    bar._t0, bar._t_first, bar.done = now - 100.0, now - 10.0, 3  # 100 s set-up, 5 s a speed
    assert bar.time_left() == pytest.approx(5.0 * 7, rel=0.05)
    assert bar.values(3.0, 1.0, 0.9, 0.0)["left"].endswith(" s")  # under two minutes: seconds
