"""Two-phase runs: rigid-cell limit, gas volume with films, what a scene builds, MPI."""

from __future__ import annotations

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.coupling.model import Model, mesh_params
from femcell.io.results import load_run
from femcell.physics.front import BubbleClosure, InletClosure
from femcell.simulation import run

COARSE = ["numerics.h_surface=0.2"]


def rigid_errors(Q0: float) -> tuple[float, float]:
    """Largest relative deviations, for 2 < R < 10, of t(R) from the rigid cell's
    (R^2 - Rinit^2)/(2 Q0) and of p_b from Q0 ln(Rout/R)."""
    scene = load_scene(
        "two-phase",
        [
            *COARSE,
            f"injection.Q0={Q0}",
            "numerics.dt_max=5",
            "stopping.t_end=1000",
            "stopping.escape_gap=9.9",
        ],
    )
    s = run(scene, None, progress=False).series
    R, t, pb = s["R"], s["t"], s["p_b"]
    sel = (R > 2) & (R < 10)
    assert sel.sum() > 10 and R[-1] > 10
    t_rigid = (R[sel] ** 2 - 0.25) / (2 * Q0)
    return (
        np.abs(t[sel] / t_rigid - 1).max(),
        np.abs(pb[sel] / (Q0 * np.log(20.0 / R[sel])) - 1).max(),
    )


def test_rigid_cell_limit_for_small_injection():
    """Q0 -> 0: the gap barely deforms, R^2 = Rinit^2 + 2 Q0 t and p_b = Q0 ln(Rout/R) with
    O(Q0) relative error (compared at equal R, after the O(1) elastic transient). Measured:
    Q0 = 0.4: 2.1% and 0.78%; Q0 = 0.2: 0.99% and 0.37%; halving Q0 halves both."""
    (t4, p4), (t2, p2) = rigid_errors(0.4), rigid_errors(0.2)
    assert t4 < 0.03 and p4 < 0.015
    assert 0.4 < t2 / t4 < 0.6 and 0.4 < p2 / p4 < 0.6


def test_gas_volume_with_films_is_conserved_every_step(tmp_path):
    """Injected volume = bubble volume (gap inside R minus the residual films), every step.

    The discrete kinematic condition is the exact volume balance over a step, so the only
    difference is the slab's own volume defect int_0^Rout w r dr (zero for the confined
    incompressible slab; its discrete value comes from the quadrature of the singular forcing:
    ~1e-4 at h = 0.2, ~2e-6 at h = 0.1)."""
    scene = load_scene("two-phase-st", [*COARSE, "stopping.t_end=0.3"])
    summary = run(scene, tmp_path, progress=False).summary
    data = load_run(tmp_path)
    assert summary["outcome"] == "t_end"
    d = data.diagnostics
    gas = d["volume_error"]  # relative to the bubble volume
    V = 0.125 + 20.0 * d["t"]  # bubble volume ~ initial + injected (films are part of it)
    assert np.allclose(gas * V, d["volume_defect"], rtol=0.05, atol=1e-9)
    assert np.max(np.abs(d["volume_defect"])) < 2e-4
    m = data.profiles["m"][-1]
    R = data.profiles["R"][-1]
    r = data.profiles["r"]
    assert np.all(m[r > R] == 0) and np.all(m[(r > 0.6) & (r < R - 0.1)] > 0.05)


def test_each_scene_builds_only_what_it_needs():
    sp = Model.from_scene(load_scene("single-phase", COARSE))
    assert isinstance(sp.film.closure, InletClosure) and sp.problem.singular is None
    assert sp.film.line.r[np.argmin(np.abs(sp.film.line.r - 0.05))] == pytest.approx(0.05)
    tp = Model.from_scene(load_scene("two-phase", COARSE))
    assert isinstance(tp.film.closure, BubbleClosure) and tp.problem.singular is None
    assert mesh_params(tp.scene).surface_layer == 0.0  # no jump, no subtraction to resolve
    st = Model.from_scene(load_scene("two-phase-st", COARSE))
    assert st.problem.singular is not None and mesh_params(st.scene).surface_layer > 0
    off = load_scene("two-phase-st", [*COARSE, "numerics.singular_subtraction=false"])
    assert Model.from_scene(off).problem.singular is None
