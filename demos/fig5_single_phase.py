"""Paper Fig. 5(a, b, i): single-phase injection, Q0 = Rout = 20.

Runs the bundled ``single-phase`` scene to its steady state and draws the gap b(r, t) and the
pressure p(r, t) at several times (with the rigid-cell profile Q0 ln(Rout/r) dotted) and the
minimum gap b_min(t). Ends with asserts on what the figure shows.

    python demos/fig5_single_phase.py [--h 0.1] [--out out/fig5_single_phase]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from femcell.config.scene import load_scene  # noqa: E402
from femcell.io.plotting import plot_profiles  # noqa: E402
from femcell.io.results import load_run  # noqa: E402
from femcell.stepping.stepper import run  # noqa: E402

TIMES = (0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 3.0)


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, default=0.1, help="element size along the bottom")
    ap.add_argument("--out", type=Path, default=Path("out/fig5_single_phase"))
    args = ap.parse_args(argv)

    scene = load_scene("single-phase", [f"numerics.h_surface={args.h}"])
    summary = run(scene, args.out / "run", progress=True)
    data = load_run(args.out / "run")
    Q0, Rout = scene.injection.Q0, scene.cell.Rout

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
    plot_profiles(data, "b", times=TIMES, ax=axes[0])
    axes[0].set_title("(a) gap b(r, t)")
    plot_profiles(data, "p", times=TIMES, ax=axes[1])
    r = data.profiles["r"][1:]
    axes[1].plot(r, Q0 * np.log(Rout / r), "k:", label="rigid cell")
    axes[1].set_ylim(0, 1.2 * data.profiles["p"].max())
    axes[1].legend(loc="upper right")
    axes[1].set_title("(b) pressure p(r, t)")
    s = data.series
    axes[2].plot(s["t"], s["b_min"], "k-")
    axes[2].set_xlabel("t")
    axes[2].set_ylabel("b_min")
    axes[2].set_title("(i) minimum gap")
    fig.tight_layout()
    png = args.out / "fig5_single_phase.png"
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")

    # What the figure shows (paper section 3.1):
    assert summary["outcome"] == "steady", summary["outcome"]
    b = data.profiles["b"][-1]
    p = data.profiles["p"][-1]
    rr = data.profiles["r"]
    assert b[0] > 1.5, "the gap opens at the inlet"
    assert b.min() < 0.8 and rr[np.argmin(b)] > Rout - 1, "a bulge constricts the gap at the rim"
    middle = (rr > 10) & (rr < 16)
    assert np.max(np.abs(b[middle] - 1)) < 0.025, "the middle of the cell stays flat"
    offset = p[middle] - Q0 * np.log(Rout / rr[middle])
    assert offset.min() > 0 and np.ptp(offset) < 0.25, "rigid profile plus a constant offset"
    assert np.all(np.diff(s["b_min"]) <= 1e-9), "b_min decreases monotonically to its steady value"
    assert 0.65 < s["b_min"][-1] < 0.78
    return png


if __name__ == "__main__":
    main()
