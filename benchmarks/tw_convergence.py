"""Accuracy of the travelling wave: mesh refinement and truncation length.

For a few speeds and (Gamma, C), solves the strip problem at two (or more) mesh resolutions
(``refine`` scales every size near the front) and at doubled lengths L_minus, L_plus on the
coarsest mesh (the core around the front keeps its triangulation, so the doubling measures
truncation alone), and prints q and dp with their changes.

    python benchmarks/tw_convergence.py [--refine 0.5 1] [--Rdot -3 1 5] [--cases 0,1 0.1,0.0833]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from femcell import WaveParams, strip_for, travelling_wave


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--refine", type=float, nargs="+", default=[0.5, 1.0])
    parser.add_argument("--Rdot", type=float, nargs="+", default=[-3.0, 1.0, 5.0])
    parser.add_argument(
        "--cases", nargs="+", default=["0,1", "0.0833333333333,0.1"], help="C,Gamma pairs"
    )
    args = parser.parse_args(argv)
    Rmax = max(max(args.Rdot), 0.0)
    print(
        f"{'C':>8} {'Gamma':>6} {'Rdot':>6} {'refine':>6} {'L+':>7} {'q':>14} {'dp':>14}"
        f" {'|dq|':>9} {'|ddp|':>9} {'s':>6}"
    )
    for case in args.cases:
        C, Gamma = (float(v) for v in case.split(","))
        for Rdot in args.Rdot:
            runs = [(r, strip_for(Rmax, C, refine=r)) for r in args.refine]
            coarse = runs[0][1]
            doubled = dataclasses.replace(
                coarse, L_minus=2 * coarse.L_minus, L_plus=2 * coarse.L_plus
            )
            solved = []
            for label, params in [*runs, ("2L", doubled)]:
                t0 = time.perf_counter()
                s = travelling_wave(WaveParams(Gamma, C), Rdot, strip=params)
                # refinements against the previous resolution, the doubling against the coarsest
                ref = solved[0] if label == "2L" else (solved[-1] if solved else None)
                dq = abs(s.q - ref.q) if ref else float("nan")
                ddp = abs(s.dp - ref.dp) if ref else float("nan")
                print(
                    f"{C:8.4g} {Gamma:6.3g} {Rdot:6.3g} {label!s:>6} {params.L_plus:7.1f}"
                    f" {s.q:14.10f} {s.dp:14.10f} {dq:9.2e} {ddp:9.2e}"
                    f" {time.perf_counter() - t0:6.1f}",
                    flush=True,
                )
                solved.append(s)


if __name__ == "__main__":
    main()
