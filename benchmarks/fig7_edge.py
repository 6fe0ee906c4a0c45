"""Does the bubble of the ``choke`` scene escape from Rinit = 11?  The outcome against the time
step tolerance, the integrator and the mesh.

The paper (Fig. 7b-d) has Q0 = 29, no surface tension: Rinit <= 10 chokes, Rinit = 11 "nearly
chokes" and escapes. That case is marginal: the smallest gap it passes through lies just above
the choke criterion b_choke = 0.05, so its outcome is decided by the discretisation error of the
runs. This script runs one Rinit at a list of (integrator, step_tol, h_surface) and prints the
outcome, the end time, the smallest b_min (and where), the steps and the CPU time, so that the
converged answer can be read off (both integrators approach it from opposite sides).

    nice .venv/bin/python benchmarks/fig7_edge.py --out out/fig7_edge.json
    nice .venv/bin/python benchmarks/fig7_edge.py --cases bdf2:2e-5:0.05 be:2e-5:0.1

A case is ``INTEGRATOR:STEP_TOL:H_SURFACE``; ``--set KEY=VALUE`` adds scene overrides to all.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

import femcell

CASES = (
    "bdf2:5e-3:0.1",
    "bdf2:1e-3:0.1",
    "bdf2:2e-4:0.1",
    "bdf2:5e-5:0.1",
    "bdf2:2e-5:0.1",
    "bdf2:1e-5:0.1",
    "be:5e-3:0.1",
    "be:1e-3:0.1",
    "be:2e-4:0.1",
    "be:5e-5:0.1",
    "bdf2:2e-5:0.05",
)


def run_case(case: str, Rinit: float, extra: list[str]) -> dict:
    """One run of ``choke`` at Rinit with the case's integrator, step_tol and h_surface."""
    integrator, step_tol, h = case.split(":")
    overrides = [f"bubble.Rinit={Rinit}", f"numerics.integrator={integrator}"]
    overrides += [f"numerics.step_tol={step_tol}", f"numerics.h_surface={h}", *extra]
    scene = femcell.load_scene("choke", overrides)
    cpu0, t0 = time.process_time(), time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        summary = femcell.run(scene, out, progress=False).summary
        series = femcell.load(out).series
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - t0
    k = int(np.argmin(series["b_min"]))
    return dict(
        case=case,
        integrator=integrator,
        step_tol=float(step_tol),
        h_surface=float(h),
        outcome=summary["outcome"],
        t_final=summary["t_final"],
        b_min_smallest=float(series["b_min"][k]),
        t_at_smallest=float(series["t"][k]),
        R_at_smallest=float(series["R"][k]),
        steps=summary["steps"],
        cpu_s=cpu,
        wall_s=wall,
        message=summary.get("message", ""),
    )


def table(rows: list[dict]) -> str:
    head = "case              outcome    t_final  min b_min (t, R)        steps    CPU s   wall s"
    lines = [head]
    for r in rows:
        where = f"({r['t_at_smallest']:.3f}, {r['R_at_smallest']:6.3f})"
        lines.append(
            f"{r['case']:<17} {r['outcome']:<9} {r['t_final']:8.4f}  {r['b_min_smallest']:.4f}"
            f" {where:<16} {r['steps']:6d} {r['cpu_s']:8.1f} {r['wall_s']:8.1f}"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--Rinit", type=float, default=11.0)
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", type=Path, help="JSON file for the rows (written after each run)")
    args = ap.parse_args()
    print(f"choke, Rinit = {args.Rinit:g}; load average before {os.getloadavg()}", flush=True)
    rows = []
    for case in args.cases:
        rows.append(run_case(case, args.Rinit, args.set))
        r = rows[-1]
        line = f"  {case}: {r['outcome']} at t = {r['t_final']:.4f}, min b_min "
        print(
            f"{line}{r['b_min_smallest']:.4f}, {r['steps']} steps, {r['cpu_s']:.1f} CPU s",
            flush=True,
        )
        if args.out:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(dict(Rinit=args.Rinit, rows=rows), indent=1))
    print(f"load average after {os.getloadavg()}")
    print(table(rows))


if __name__ == "__main__":
    main()
