"""How the slab's Poisson ratio moves the single-phase choking threshold and the choke time.

For each nu: the critical flux Q0_crit/Rout of the single-phase scene (bisection on full
time-dependent runs, :func:`femcell.choking_threshold`) and the outcome and time of the
``choke`` scene (incompressible gas, Q0 = 29, Rout = 20), both with ``cell.nu = nu``. Wall
times by time.perf_counter; the load average is recorded before and after (the machine is
shared). Writes a JSON file (benchmarks/results/nu_threshold.json, the table of
docs/verification/compressible.md) and prints it.

    nice .venv/bin/python benchmarks/nu_threshold.py --h-surface 0.2 --out out/nu_threshold.json
    nice .venv/bin/python benchmarks/nu_threshold.py --nu 0.49 --choke-t-end 30 --no-threshold

``--choke-t-end`` runs ``choke`` past the scene's t_end = 5 (a compressible slab may choke
later, or the bubble may escape); ``--no-choke`` / ``--no-threshold`` run one half only.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import femcell
from femcell.studies.threshold import single_phase_outcome  # one trial, slab reused: internal

NUS = (0.5, 0.49, 0.45, 0.4)


def threshold(nu: float, h_surface: float, rtol: float, lo: float, hi: float, cap: float) -> dict:
    """Q0_crit/Rout by bisection on single-phase runs between a steady ``lo`` and a choking
    ``hi`` (in units of Rout, widened by 1.5 as needed), giving up above ``cap``: a compressible
    slab may not choke at any flux worth running."""
    scene = femcell.load_scene("single-phase").replace(
        {"cell.nu": nu, "numerics.h_surface": h_surface}
    )
    Rout = scene.cell.Rout
    t0 = time.perf_counter()
    trials, slab = [], None

    def choked(q: float) -> bool:
        nonlocal slab
        trial, slab = single_phase_outcome(scene, q * Rout, slab)
        trials.append(dict(Q0_over_Rout=q, outcome=trial.outcome, t=trial.t, b_min=trial.b_min))
        print(f"  nu = {nu:g}: Q0 = {q:.4g} Rout {trial.outcome} at t = {trial.t:.3g}", flush=True)
        return trial.outcome == "choked"

    while choked(lo):
        lo, hi = lo / 1.5, lo
    while hi <= cap and not choked(hi):
        lo, hi = hi, min(1.5 * hi, cap) if hi < cap else 1.5 * hi
    out = dict(trials=trials, runs=len(trials))
    if hi > cap:
        out.update(Q0_crit_over_Rout=None, above=lo)
    else:
        while (hi - lo) / hi > rtol:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if choked(mid) else (mid, hi)
        out.update(Q0_crit_over_Rout=0.5 * (lo + hi), bracket=[lo, hi], runs=len(trials))
    out["wall_s"] = time.perf_counter() - t0
    return out


def choke_time(nu: float, h_surface: float, t_end: float | None) -> dict:
    """Outcome, end time, final b_min and R of the ``choke`` scene (t_end None: the scene's)."""
    overrides = {"cell.nu": nu, "numerics.h_surface": h_surface}
    if t_end is not None:
        overrides["stopping.t_end"] = t_end
    scene = femcell.load_scene("choke").replace(overrides)
    t0 = time.perf_counter()
    result = femcell.run(scene, None, progress=False)
    summary, series = result.summary, result.series
    return dict(
        outcome=summary["outcome"],
        t_final=float(summary["t_final"]),
        b_min=float(series["b_min"][-1]),
        R_final=float(series["R"][-1]),
        steps=int(summary["steps"]),
        wall_s=time.perf_counter() - t0,
    )


def table(rows: list[dict]) -> str:
    lines = [
        "| ν | Q0_crit/Rout | runs | `choke` (Q0 = 29) | t | R at the end |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        th, ch = r.get("threshold"), r.get("choke")
        if th is None:
            crit, runs = "not run", "—"
        else:
            crit, runs = th["Q0_crit_over_Rout"], th["runs"]
            crit = f"{crit:.3f}" if crit is not None else f"> {th['above']:.3g} (steady there)"
        choke = (
            f"{ch['outcome']} | {ch['t_final']:.3f} | {ch['R_final']:.2f}" if ch else "not run | |"
        )
        lines.append(f"| {r['nu']:g} | {crit} | {runs} | {choke} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h-surface", type=float, default=0.2)
    ap.add_argument("--rtol", type=float, default=2e-3, help="relative bracket of the threshold")
    ap.add_argument("--nu", type=float, action="append", default=None)
    ap.add_argument("--lo", type=float, default=1.25, help="first steady guess, Q0/Rout")
    ap.add_argument("--hi", type=float, default=1.6, help="first choking guess, Q0/Rout")
    ap.add_argument("--cap", type=float, default=8.0, help="largest Q0/Rout tried")
    ap.add_argument("--choke-t-end", type=float, default=None, help="default: the scene's (5)")
    ap.add_argument("--no-choke", action="store_true", help="only the threshold")
    ap.add_argument("--no-threshold", action="store_true", help="only the choke run")
    ap.add_argument("--out", type=Path, default=Path("out/nu_threshold.json"))
    args = ap.parse_args(argv)
    rows = []
    for nu in args.nu or NUS:
        load = os.getloadavg()[0]
        row = dict(nu=nu)
        if not args.no_choke:
            row["choke"] = choke_time(nu, args.h_surface, args.choke_t_end)
        if not args.no_threshold:
            row["threshold"] = threshold(nu, args.h_surface, args.rtol, args.lo, args.hi, args.cap)
        row["load_before_after"] = [load, os.getloadavg()[0]]
        rows.append(row)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(
            json.dumps(dict(h_surface=args.h_surface, rtol=args.rtol, rows=rows), indent=1)
        )
        print(json.dumps(row), flush=True)
    print(table(rows))


if __name__ == "__main__":
    main()
