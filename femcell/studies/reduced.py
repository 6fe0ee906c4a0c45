"""The reduced model built on the travelling wave (paper eq. tw_app, §5.4).

Far from the centre and the rim the cell is flat (long-wave, w = 0), the pressure harmonic, and
all the deformation sits in two local regions: the front, described by the travelling wave, and
the rim bulge, described by the single-phase rim solution. With the outflow Q:

    q_front(Rdot) = Q / R,     p_b = Q ln(Rout / R) + dp_bulge(Q / Rout) + dp_front(Rdot) + H / R

(the H / R term is the azimuthal curvature of the front condition, which the planar travelling
wave leaves out). Coupled to an injection law (Q = Q0, or the syringe / bottle laws of
:mod:`femcell.physics.gas`) this is an ODE for R(t): Q = Q0 gives Rdot = q_front^-1(Q0 / R)
directly; the compressible laws are stepped with backward Euler on (R, Q), using the laws' own
residuals.

The tables (``FrontTable``, ``BulgeTable``: built once and cached) are in
:mod:`femcell.studies.reduced_tables`; their names are re-exported here.
"""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path

import numpy as np

from ..config.scene import Scene
from ..config.validation import SceneError
from ..io.results import SERIES_COLUMNS
from ..physics.gas import Step, injection_law
from .reduced_tables import (
    CACHE_DIR,
    BulgeTable,
    FrontTable,
    bulge_table,
    front_build_estimate,
    front_table,
)

__all__ = [
    "BulgeTable",
    "FrontTable",
    "CACHE_DIR",
    "ReducedParams",
    "bulge_table",
    "front_build_estimate",
    "front_table",
    "infer_flux",
    "reduced_series",
    "run_reduced",
    "step_equations",
]


@dataclass
class ReducedParams:
    Rout: float
    Rinit: float
    H: float
    t_end: float


def _pressure(front: FrontTable, bulge: BulgeTable, p: ReducedParams, R, Q, Rdot):
    return Q * np.log(p.Rout / R) + bulge.dp_bulge(Q / p.Rout) + front.dp_front(Rdot) + p.H / R


def _row(front, bulge, p, t, R, Q, Rdot, pb):
    bf, bb = float(front.front_b_min(Rdot)), float(bulge.bulge_b_min(Q / p.Rout))
    return (t, R, Rdot, pb, Q, min(bf, bb), R if bf < bb else p.Rout)


def step_equations(front, bulge, p, law, step: Step, R0: float, R1: float, Q1: float):
    """The step equations, R1 - R0 = dt q_front^-1(Q1 / R_mid) and the injection law's
    residual at (R1, Q1), with their exact Jacobian; also Rdot and p_b at the step's end.

    Returns:
        ``(F, J, (Rdot1, p_b1))`` with F a pair, J its 2 x 2 Jacobian with respect to (R1, Q1).
    """
    R_mid = 0.5 * (R0 + R1)
    V_mid, dV_mid = front.speed_and_slope(Q1 / R_mid)
    V1, dV1 = front.speed_and_slope(Q1 / R1)
    dpf, dpf_dV = front.dp_front_and_slope(V1)
    dpb, dpb_dq = bulge.dp_bulge_and_slope(Q1 / p.Rout)
    log = math.log(p.Rout / R1)
    pb = Q1 * log + dpb + dpf + p.H / R1
    pb_R = -Q1 / R1 - p.H / R1**2 - dpf_dV * dV1 * Q1 / R1**2
    pb_Q = log + dpb_dq / p.Rout + dpf_dV * dV1 / R1
    G, G_Q, G_pb = law.residual(Q1, pb, step)
    F = (R1 - R0 - step.dt * V_mid, G)
    J = (
        (1.0 + 0.5 * step.dt * dV_mid * Q1 / R_mid**2, -step.dt * dV_mid / R_mid),
        (G_pb * pb_R, G_Q + G_pb * pb_Q),
    )
    return F, J, (V1, pb)


def _solve_step(system, R: float, Q: float, tol: float = 1e-12, max_it: int = 30):
    """Newton's method on the two step equations (2 x 2, solved by Cramer's rule)."""
    for _ in range(max_it):
        (f1, f2), ((a, b), (c, d)), _ = system(R, Q)
        det = a * d - b * c
        dR, dQ = (b * f2 - d * f1) / det, (c * f1 - a * f2) / det
        R, Q = R + dR, Q + dQ
        if abs(dR) <= tol * (1 + abs(R)) and abs(dQ) <= tol * (1 + abs(Q)):
            return R, Q, system(R, Q)[2]
    raise RuntimeError(f"reduced model: the step equations did not converge at R = {R:g}")


def reduced_series(
    front: FrontTable,
    bulge: BulgeTable,
    law,
    p: ReducedParams,
    dR: float = 0.05,
    R_stop: float | None = None,
    rel: float = 0.02,
) -> list[tuple]:
    """Rows (SERIES_COLUMNS) of the reduced model from R = Rinit to R_stop (escape).

    Each step solves R1 - R0 = dt q_front^-1(Q1 / R_mid), R_mid = (R0 + R1)/2, together with
    the injection law's own residual, whose Q1 is the exact volume change over the step: in
    the rigid limit (q_front = Rdot) R1^2 - R0^2 = 2 Q1 dt, so the bubble volume follows the
    gas volume exactly. Steps of min(dR, rel R) in R.
    """
    R_stop = p.Rout - 0.1 if R_stop is None else R_stop
    R, t = p.Rinit, 0.0
    Q = law.outflow(0.0, Step(0.0, 1.0, 0.0)) if not law.compressible else 0.0
    if Q > front.q[-1] * R:  # faster than the table: start where Q / R enters it (rigid clock)
        R = Q / front.q[-1] * (1 + 1e-9)
        t = (R * R - p.Rinit**2) / (2 * Q)
    Rdot = front.speed(Q / R) if Q > 0 else 0.0
    pb = float(_pressure(front, bulge, p, R, Q, Rdot)) if Q > 0 else 0.0
    rows = (
        [_row(front, bulge, p, t, R, Q, Rdot, pb)]
        if Q > 0
        else [(0.0, R, 0.0, 0.0, 0.0, 1.0, p.Rout)]
    )
    dt = 1e-4
    while R < R_stop - 1e-9 and t < p.t_end:
        h = min(dR, rel * R, R_stop - R)
        dt = min(h / max(Rdot, 1e-12), 1.25 * dt)  # the cap lets a compressed start build up
        system = partial(step_equations, front, bulge, p, law, Step(t, dt, pb), R)
        R, Q, (Rdot, pb) = _solve_step(system, R + dt * Rdot, max(Q, 1e-9))
        t += dt
        rows.append(_row(front, bulge, p, t, R, Q, Rdot, pb))
    return rows


def run_reduced(
    scene: Scene,
    out_dir,
    front: FrontTable | None = None,
    bulge: BulgeTable | None = None,
    dR: float = 0.05,
    quiet: bool = False,
) -> dict:
    """``femcell run SCENE --model reduced``: series.csv and summary.json into ``out_dir``.

    The tables not given are read from the cache or built (the front table in seconds, the
    bulge table in minutes; a notice and a progress bar on stderr unless ``quiet``)."""
    if scene.cell.nu != 0.5:
        # a compressible slab deflects under the far-field pressure ramp itself (w = p / (lambda
        # + 2)), so there is no translation-invariant front for the travelling-wave tables
        raise SceneError(
            f"cell.nu = {scene.cell.nu!r}: the reduced (travelling-wave) model needs the"
            " incompressible slab, cell.nu = 0.5"
        )
    b = scene.bubble
    front = front or front_table(b.Gamma, b.C, quiet=quiet)
    bulge = bulge or bulge_table(quiet=quiet)
    p = ReducedParams(scene.cell.Rout, b.Rinit, b.H, scene.stopping.t_end)
    t0 = time.perf_counter()
    rows = reduced_series(front, bulge, injection_law(scene.injection, scene.V0), p, dR=dR)
    wall = time.perf_counter() - t0
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "series.csv").open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(SERIES_COLUMNS)
        writer.writerows([[repr(float(v)) for v in row] for row in rows])
    escaped = rows[-1][1] >= scene.cell.Rout - 0.1 - 1e-9
    summary = {
        "model": "reduced",
        "outcome": "escaped" if escaped else "t_end",
        "t_final": rows[-1][0],
        "steps": len(rows) - 1,
        "wall_s": wall,
        "table_build_s": {"front": front.build_seconds, "bulge": bulge.build_seconds},
        "scene": scene.to_dict(),
        "parameters": asdict(p),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def infer_flux(series_csv, front: FrontTable, out_csv=None) -> dict:
    """Q(t) = q_front(Rdot) R from a measured R(t) (series.csv, or a two-column t, R file).

    Rdot is the series' own column when present, else the derivative of R(t) (central
    differences). Writes t, R, Rdot, Q_inferred and, when the series has it, Q_true.
    """
    data = np.genfromtxt(series_csv, delimiter=",", names=True)
    names = data.dtype.names
    t, R = data[names[0]], data[names[1]]
    Rdot = data["Rdot"] if "Rdot" in names else np.gradient(R, t)
    Q_inf = front.q_front(np.clip(Rdot, front.Rdot[0], front.Rdot[-1])) * R
    Q_true = data["Q"] if "Q" in names else np.full_like(t, np.nan)
    out_csv = Path(out_csv or Path(series_csv).with_name("inferred_flux.csv"))
    with out_csv.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(("t", "R", "Rdot", "Q_inferred", "Q_true"))
        for row in zip(t, R, Rdot, Q_inf, Q_true, strict=True):
            writer.writerow([repr(float(v)) for v in row])
    return {"path": str(out_csv), "t": t, "R": R, "Q_inferred": Q_inf, "Q_true": Q_true}
