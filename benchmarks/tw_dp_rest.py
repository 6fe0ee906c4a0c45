"""Where is dp(Rdot) largest? A fine Rdot grid near the static front at two meshes.

The paper (§5.2, Fig. 10c) states dp = 2 Gamma at rest and a smaller dp on both sides. Without
films (C = 0, q = Rdot) the definition dp = p_b - lim (p + q x) with the front condition
p(0+) = -2 Gamma / b(0) and p' = -Rdot / b^2 gives exactly

    dp(Rdot) = 2 Gamma / b(0) - Rdot * I(Rdot),     I = integral over x > 0 of (1 - 1/b^2),

so dp'(0) = -2 Gamma b1 - I_s, with b1 = d b(0) / d Rdot at rest and I_s the integral over the
static profile. At Gamma = 0 both terms vanish (b_s = 1) and dp is largest at rest; for
Gamma > 0 the static suction closes the gap ahead (I_s < 0, a positive contribution) while the
advancing front opens it at x = 0 (b1 > 0, a negative one), and the sign of the sum decides on
which side the maximum lies. This script evaluates both terms, the finite-difference slope of
the branch, and the maximum of dp (a parabola through the largest grid value and its
neighbours) at each refinement.

    python benchmarks/tw_dp_rest.py [--Gamma 0.5 1] [--refine 0.5 1] [--grid -0.5:1.5:0.05]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from femcell import strip_for, wave_branch


def liquid_integral(sol) -> float:
    """Simpson's rule on the P2 nodes x >= 0 of 1 - 1/b^2 (exact for the P2 interpolant's
    quadratic pieces up to the nonlinearity)."""
    k = int(np.argmin(np.abs(sol.x)))
    x, f = sol.x[k:], 1.0 - 1.0 / sol.b[k:] ** 2
    h = x[2::2] - x[:-2:2]
    return float(np.sum(h * (f[:-2:2] + 4 * f[1::2] + f[2::2]) / 6))


def rest_analysis(Gamma: float, refine: float, grid: np.ndarray, eps: float = 1e-3) -> dict:
    params = strip_for(max(grid.max(), 1.0), refine=refine)
    t0 = time.perf_counter()
    speeds = np.unique(np.concatenate([grid, [-eps, eps]]))
    br = wave_branch(speeds, Gamma, 0.0, params=params)
    sols = {round(s.Rdot, 12): s for s in br.solutions}
    static, plus, minus = sols[0.0], sols[eps], sols[-eps]
    k = int(np.argmin(np.abs(static.x)))
    b1 = (plus.b[k] - minus.b[k]) / (2 * eps)
    I_s = liquid_integral(static)
    identity = [
        abs(s.dp - (2 * Gamma / s.b[k] - s.Rdot * liquid_integral(s))) for s in br.solutions
    ]
    Rdot, dp = br.column("Rdot"), br.column("dp")
    on_grid = np.isin(np.round(Rdot, 12), np.round(grid, 12))
    Rg, dg = Rdot[on_grid], dp[on_grid]
    i = int(np.clip(np.argmax(dg), 1, dg.size - 2))
    a, b, c = np.polyfit(Rg[i - 1 : i + 2], dg[i - 1 : i + 2], 2)
    R_max = -b / (2 * a)
    return {
        "Gamma": Gamma,
        "refine": refine,
        "dp0": static.dp,
        "b1": b1,
        "slope_terms": (-2 * Gamma * b1, -I_s),
        "slope_formula": -2 * Gamma * b1 - I_s,
        "slope_fd": (plus.dp - minus.dp) / (2 * eps),
        "identity_err": max(identity),
        "Rdot_max": R_max,
        "dp_max": c - b * b / (4 * a),
        "branch": (Rg, dg),
        "seconds": time.perf_counter() - t0,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--Gamma", type=float, nargs="+", default=[0.5, 1.0])
    parser.add_argument("--refine", type=float, nargs="+", default=[0.5, 1.0])
    parser.add_argument("--grid", default="-0.5:1.5:0.05", help="start:stop:step (inclusive)")
    args = parser.parse_args(argv)
    a, b, s = (float(v) for v in args.grid.split(":"))
    grid = np.round(np.arange(a, b + 0.5 * s, s), 12)
    results = [rest_analysis(G, r, grid) for G in args.Gamma for r in args.refine]
    print(
        f"{'Gamma':>5} {'refine':>6} {'dp(0)-2G':>10} {'-2G b1':>9} {'-I_s':>9} {'slope':>9}"
        f" {'slope_fd':>9} {'ident':>8} {'Rdot_max':>9} {'dp_max-2G':>10} {'s':>6}"
    )
    for r in results:
        t1, t2 = r["slope_terms"]
        print(
            f"{r['Gamma']:5.2g} {r['refine']:6.2g} {r['dp0'] - 2 * r['Gamma']:10.2e} {t1:9.5f}"
            f" {t2:9.5f} {r['slope_formula']:9.5f} {r['slope_fd']:9.5f}"
            f" {r['identity_err']:8.1e} {r['Rdot_max']:9.4f}"
            f" {r['dp_max'] - 2 * r['Gamma']:10.3e} {r['seconds']:6.0f}"
        )
    print("\ndp(Rdot) on the grid (columns: the refinements in order, then their difference)")
    for G in args.Gamma:
        rows = [r for r in results if r["Gamma"] == G]
        Rg = rows[0]["branch"][0]
        print(f"Gamma = {G:g}")
        for j, R in enumerate(Rg):
            vals = [r["branch"][1][j] for r in rows if r["branch"][0].size > j]
            diff = vals[-1] - vals[0] if len(vals) > 1 else float("nan")
            print(f"  {R:6.2f} " + " ".join(f"{v:13.9f}" for v in vals) + f" {diff:9.2e}")


if __name__ == "__main__":
    main()
