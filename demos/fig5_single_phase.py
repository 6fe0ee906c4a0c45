# # Paper Fig. 5(a, b, i): single-phase injection
"""Paper Fig. 5(a, b, i): single-phase injection, Q0 = Rout = 20.

The claims checked (paper section 3.1): liquid injected at the centre inflates the gap at the
inlet and, confined, the slab bulges near the rim and constricts the gap there; the middle of
the cell stays flat, where the pressure is the rigid cell's Q0 ln(Rout/r) plus a constant
offset (the bulge's extra resistance); b_min decreases monotonically to a steady value.

    python demos/fig5_single_phase.py [--h 0.1] [--fast] [--out out/fig5_single_phase]
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from common import demo_parser, finish_args, run_scene

from femcell import RunResult, plot_profiles

TIMES = (0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 3.0)


# ## Step 1: simulate
# The bundled scene runs until the film stops changing (outcome "steady"), under backward Euler:
# the default BDF2 at its default step_tol undershoots the steady b_min by 1e-3 near t = 2.4 and
# climbs back (h_surface 0.2; the undershoot is 3e-4, 4e-5 and 0 at step_tol 1e-3, 2e-4 and
# 2e-5: an error of the time step, within its tolerance), which the monotone check below would
# take for the physics; backward Euler's steps decrease b_min monotonically at any step_tol.
INTEGRATOR = "numerics.integrator='be'"


def simulate(h: float, out: Path, reuse: bool) -> RunResult:
    return run_scene("single-phase", [f"numerics.h_surface={h}", INTEGRATOR], out / "run", reuse)


# ## Step 2: draw the figure
# (a) b(r, t) and (b) p(r, t) at several times, the rigid-cell pressure dotted; (i) b_min(t).
def draw(data: RunResult, png: Path) -> Path:
    Q0, Rout = data.scene.injection.Q0, data.scene.cell.Rout
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
    plot_profiles(data, "b", times=TIMES, ax=axes[0])
    axes[0].set_title("(a) gap b(r, t)")
    plot_profiles(data, "p", times=TIMES, ax=axes[1])
    r = data.profiles().r[1:]
    axes[1].plot(r, Q0 * np.log(Rout / r), "k:", label="rigid cell")
    axes[1].set_ylim(0, 1.2 * data.profiles().p.max())
    axes[1].legend(loc="upper right")
    axes[1].set_title("(b) pressure p(r, t)")
    s = data.series
    axes[2].plot(s["t"], s["b_min"], "k-")
    axes[2].set(xlabel="t", ylabel="b_min", title="(i) minimum gap")
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")
    return png


# ## Step 3: check what the figure shows
def check(data: RunResult) -> None:
    Q0, Rout = data.scene.injection.Q0, data.scene.cell.Rout
    assert data.summary["outcome"] == "steady", data.summary["outcome"]
    stored = data.profiles()  # every stored profile; the last is the steady state
    b, p, rr = stored.b[-1], stored.p[-1], stored.r
    s = data.series
    print(f"steady b_min = {s['b_min'][-1]:.4f} at r = {rr[np.argmin(b)]:.3f}; b(0) = {b[0]:.3f}")
    assert b[0] > 1.5, "the gap opens at the inlet"
    assert b.min() < 0.8 and rr[np.argmin(b)] > Rout - 1, "a bulge constricts the gap at the rim"
    middle = (rr > 10) & (rr < 16)
    assert np.max(np.abs(b[middle] - 1)) < 0.025, "the middle of the cell stays flat"
    offset = p[middle] - Q0 * np.log(Rout / rr[middle])
    assert offset.min() > 0 and np.ptp(offset) < 0.25, "rigid profile plus a constant offset"
    assert np.all(np.diff(s["b_min"]) <= 1e-9), "b_min decreases monotonically to its steady value"
    assert 0.65 < s["b_min"][-1] < 0.78


def main(argv=None) -> Path:
    args = finish_args(demo_parser(__doc__, "out/fig5_single_phase"), argv)
    data = simulate(args.h, args.out, args.reuse)
    png = draw(data, args.out / "fig5_single_phase.png")
    check(data)
    return png


if __name__ == "__main__":
    main()
