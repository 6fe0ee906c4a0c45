"""Accuracy: the travelling wave against a time-dependent two-phase run (paper §5.4).

For each stored profile of a finished run with the front in [R_lo, R_hi], the travelling wave
is solved at the run's own Rdot (same Gamma, C) and compared with the run around the front:

* the gap: max |b_run(R + x) - b_tw(x)| over |x| <= 5;
* the additional pressure drop: from the run, dp_run = p_b - H/R - p_outer(R), with the flat
  (long-wave) outer pressure p_outer(r) = Q ln(Rout/r) + c fitted at r_m = (R + Rout)/2, half
  way to the rim (the travelling wave leaves out the H/R curvature term);
* the flux: q_tw(Rdot) against the run's Q/R.

    python benchmarks/tw_consistency.py RUN_DIR [--R 15 25] [--refine 1]

Prints a table and writes ``tw_consistency.csv`` into RUN_DIR.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

import femcell
from femcell import strip_for
from femcell.studies.travelling import wave_solver  # one solver continued along the run: internal


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--R", type=float, nargs=2, default=(15.0, 25.0))
    parser.add_argument("--refine", type=float, default=1.0)
    args = parser.parse_args(argv)
    run = femcell.load(args.run)
    bubble, Rout = run.scene.bubble, float(run.scene.cell.Rout)
    Gamma, C, H = float(bubble.Gamma), float(bubble.C), float(bubble.H)
    prof, series = run.profiles(), run.series
    Rdot_t = np.interp(prof.t, series["t"], series["Rdot"])
    Q_t = np.interp(prof.t, series["t"], series["Q"])
    pb_t = np.interp(prof.t, series["t"], series["p_b"])
    pick = np.flatnonzero((prof.R >= args.R[0]) & (prof.R <= args.R[1]))
    solver = wave_solver(strip_for(float(Rdot_t[pick].max()), C, refine=args.refine))
    _, X = solver.solve(0.0, Gamma, C)
    rows = []
    Rdot_prev = 0.0
    for i in pick:
        R, Rdot, Q, pb = prof.R[i], Rdot_t[i], Q_t[i], pb_t[i]
        for r in np.linspace(Rdot_prev, Rdot, 4)[1:]:  # continuation from the last solution
            sol, X = solver.solve(r, Gamma, C, guess=X)
        Rdot_prev = Rdot
        r_m = 0.5 * (R + Rout)
        p_m = np.interp(r_m, prof.r, prof.p[i])
        p_outer = Q * np.log(Rout / R) + (p_m - Q * np.log(Rout / r_m))
        dp_run = pb - H / R - p_outer
        x = np.linspace(-5, 5, 201)
        b_run = np.interp(R + x, prof.r, prof.b[i])
        b_tw = np.interp(x, sol.x, sol.b)
        rows.append(
            dict(
                t=prof.t[i],
                R=R,
                Rdot=Rdot,
                q_run=Q / R,
                q_tw=sol.q,
                dp_run=dp_run,
                dp_tw=sol.dp,
                gap_diff=float(np.max(np.abs(b_run - b_tw))),
                b_front_run=float(np.interp(R, prof.r, prof.b[i])),
                b_front_tw=float(sol.b[solver.op.k]),
            )
        )
    keys = list(rows[0])
    print("  ".join(f"{k:>11s}" for k in keys))
    for row in rows:
        print("  ".join(f"{row[k]:11.5g}" for k in keys))
    with (args.run / "tw_consistency.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, keys)
        writer.writeheader()
        writer.writerows(rows)


if __name__ == "__main__":
    main()
