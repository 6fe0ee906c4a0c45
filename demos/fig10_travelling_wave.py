# # Paper Fig. 10: travelling-wave fronts without films
"""Paper Fig. 10 (fig:tw): travelling-wave fronts without films (C = 0).

The co-moving strip problem of :mod:`femcell.physics.travelling` is solved for imposed front
speeds Rdot, continued from the static front in both directions. Draws (a) the gap b(x) for
Rdot = -5 ... 20 at Gamma = 0, (b) the same at Gamma = 1 and (c) the additional pressure drop
dp(Rdot) for Gamma = 0, 0.5, 1, and reports the critical retreat speed at Gamma = 0 (where the
gap behind the front closes and Newton stops finding solutions): it is bracketed by bisection
from the last converged speed and estimated by extrapolating b_min(Rdot) linearly to zero.

One strip serves every speed: it is sized for the fastest advance (L_plus grows with the decay
length ell = 2 Rdot / 3 of the far field, see :mod:`femcell.studies.travelling`) and factored
once. Writes ``branch_G*.csv`` (Rdot, q, dp, m, b_min, x_bmin), ``profiles.csv`` and
``fig10_travelling_wave.png`` under --out.

    python demos/fig10_travelling_wave.py [--fast] [--out out/fig10_travelling_wave]

Ends with asserts on what the figure shows (paper §5.2): q = Rdot, dp = 2 Gamma at Rdot = 0
(maximal there at Gamma = 0; at Gamma > 0 the maximum is at Rdot ~ 0.33 Gamma, see check()),
the gap widens ahead of an advancing front and narrows behind a retreating one, and the
critical retreat speed lies just below -5 at Gamma = 0.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from common import write_wave_branches, write_wave_profiles  # noqa: E402

from femcell import strip_for, wave_branch  # noqa: E402

PROFILE_SPEEDS = (-5.0, -2.0, 0.0, 2.0, 5.0, 10.0, 20.0)


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fast", action="store_true", help="coarse mesh, Rdot <= 5")
    parser.add_argument("--out", default="out/fig10_travelling_wave")
    parser.add_argument("--refine", type=float, default=1.0, help="mesh refinement factor")
    return parser.parse_args(argv)


# ## Step 1: the branches
# One strip, sized for the fastest advance (``femcell.strip_for``), serves every speed; each
# ``femcell.wave_branch`` continues from the static front in both directions. At Gamma = 0 the
# retreating side goes past -5 so that the critical retreat speed is met and bracketed.
def compute(fast: bool, refine: float = 1.0):
    """The three branches (Gamma = 0 down to the critical speed) on one strip."""
    Rdot_max = 5.0 if fast else 20.0
    params = strip_for(Rdot_max, refine=0.5 if fast else refine)
    speeds = np.unique(
        np.concatenate([np.arange(-5.0, Rdot_max + 0.01, 1.0 if fast else 0.5), PROFILE_SPEEDS])
    )
    speeds = speeds[speeds <= Rdot_max]
    branches = {}
    for Gamma in (0.0, 0.5, 1.0):
        # at Gamma = 0 continue past -5 so that the critical speed is met and bracketed
        extra = np.arange(-7.0, -5.0, 0.5) if Gamma == 0.0 else []
        targets = np.concatenate([speeds, extra])
        branches[Gamma] = wave_branch(targets, Gamma, params=params, tol=1e-2 if fast else 1e-3)
    return params, branches


# ## Step 2: draw the figure
# (a, b) the gap b(x) at the profile speeds for Gamma = 0 and 1, (c) dp(Rdot) for each Gamma.
def draw(branches, path: Path):
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, Gamma in zip(axes[:2], (0.0, 1.0), strict=True):
        for sol in branches[Gamma].solutions:
            if sol.Rdot in PROFILE_SPEEDS:
                ax.plot(sol.x, sol.b, label=f"Rdot = {sol.Rdot:g}")
        ax.axvline(0.0, ls=":", c="k")
        ax.set(xlim=(-6, 10), xlabel="x", ylabel="b", title=f"Gamma = {Gamma:g}")
        ax.legend(fontsize=7)
    for Gamma, br in branches.items():
        axes[2].plot(br.column("Rdot"), br.column("dp"), label=f"Gamma = {Gamma:g}")
    axes[2].set(xlabel="Rdot", ylabel="dp")
    axes[2].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ## Step 3: check what the figure shows
# Without films q = Rdot; the static front has dp = 2 Gamma; dp falls away from rest; the gap
# widens ahead of an advancing front and narrows behind a retreating one, which ends at a
# critical speed just below -5 at Gamma = 0.
def check(branches, fast: bool):
    for Gamma, br in branches.items():
        Rdot, q, dp = br.column("Rdot"), br.column("q"), br.column("dp")
        assert np.allclose(q, Rdot, atol=1e-9), "no films: q = Rdot"
        i0 = int(np.flatnonzero(Rdot == 0.0)[0])
        assert abs(dp[i0] - 2 * Gamma) < 1e-3, "static front: dp = 2 Gamma"
        # paper: dp falls on both sides of the static front. Measured: for Gamma = 0 dp is
        # largest at rest; with Gamma > 0, dp = 2 Gamma / b(0) - Rdot int (1 - 1/b^2) has a
        # positive slope at rest (the static suction narrows the gap ahead, an extra viscous
        # drop, more than the opening at x = 0 lowers the capillary jump), so the maximum sits
        # at Rdot = 0.33 Gamma, 0.04 Gamma^2 above 2 Gamma (benchmarks/tw_dp_rest.py, 2 meshes)
        assert np.all(dp[np.abs(Rdot) >= 1.0] < dp[i0]), "dp falls away from the static front"
        if Gamma == 0.0:
            assert np.argmax(dp) == i0, "without surface tension dp is largest at rest"
        sol = {s.Rdot: s for s in br.solutions}
        assert sol[5.0].b_min > 0.999, "an advancing front widens the gap behind and ahead"
        if Gamma == 0.0:
            assert sol[-5.0].b_min < 0.3, "a retreating front narrows the gap behind it"
    crit = branches[0.0].critical
    assert crit is not None, "the Gamma = 0 branch ends at a critical retreat speed"
    assert -6.0 < crit["Rdot_extrapolated"] < -5.0 and crit["Rdot_ok"] < -5.0, crit


# ## Running it
# ``main`` writes the branches (``branch_G*.csv``), the profiles (``profiles.csv``), the picture
# and ``summary.json``, then runs the checks.
def main(argv=None):
    args = parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    params, branches = compute(args.fast, args.refine)
    for Gamma, br in branches.items():
        write_wave_branches(out / f"branch_G{Gamma:g}.csv", [br])
    profiles = [
        s for s in branches[0.0].solutions + branches[1.0].solutions if s.Rdot in PROFILE_SPEEDS
    ]
    write_wave_profiles(out / "profiles.csv", profiles)
    draw(branches, out / "fig10_travelling_wave.png")
    report = {
        "strip": {"L_minus": params.L_minus, "L_plus": params.L_plus, "h_front": params.h_front},
        "critical": {str(G): br.critical for G, br in branches.items()},
        "Rdot_at_max_dp": {
            str(G): float(br.column("Rdot")[np.argmax(br.column("dp"))])
            for G, br in branches.items()
        },
        "dp_at_rest": {
            str(G): float(br.column("dp")[br.column("Rdot") == 0][0]) for G, br in branches.items()
        },
        "seconds": time.perf_counter() - t0,
    }
    (out / "summary.json").write_text(json.dumps(report, indent=2))
    print(json.dumps(report, indent=2))
    check(branches, args.fast)


if __name__ == "__main__":
    main()
