"""Could the singular forcing's slab response be tabulated in R? Its interpolation error.

The condensed Newton (``numerics.solver = "condensed"``) needs g(R) = T A^-1 b_s(R), the
bottom trace of the slab's response to the singular forcing, at every front position a Newton
iterate visits. One alternative to assembling b_s(R) by compiled kernels at each iterate is a
table of g and g' = dg/dR on a grid of knots in R (the bottom nodes, spacing h_surface / 2)
with cubic Hermite interpolation between them. This measures that interpolation's error
against the exact g(R) at points between knots, for knot spacings from the bottom-node grid
down to 1/8 of it: max |g_interp - g| / max |g| over the bottom nodes, on the
``two-phase-st`` slab (whole surface layer), fronts in [R0, R0 + span].

    python benchmarks/singular_table.py [--h 0.2 --h 0.1] [--R0 3 --span 1]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from meta import ROOT, Result  # noqa: E402

import femcell  # noqa: E402


def exact(model, R: float) -> tuple[np.ndarray, np.ndarray]:
    """(g(R), g'(R)) by assembly and back-substitution (the "lu" reference's way)."""
    slab, singular = model.slab, model.problem.singular
    b, db = singular.forcing(R), singular.derivative(R)
    return slab.trace(slab.solve(b)).copy(), slab.trace(slab.solve(db)).copy()


def hermite(t: float, H: float, a, b) -> np.ndarray:
    """Cubic Hermite between knots a = (g, g') and b at the fraction t of the spacing H."""
    h00, h10 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t
    h01, h11 = -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * a[0] + h10 * H * a[1] + h01 * b[0] + h11 * H * b[1]


def errors(model, R0: float, span: float, spacing: float) -> dict:
    knots = np.arange(R0, R0 + span + 0.5 * spacing, spacing)
    values = [exact(model, R) for R in knots]
    scale = max(np.abs(g).max() for g, _ in values)
    worst, linear = [], []
    for k in range(knots.size - 1):
        for t in (0.25, 0.5, 0.75):
            g, _ = exact(model, knots[k] + t * spacing)
            worst.append(np.abs(hermite(t, spacing, values[k], values[k + 1]) - g).max())
            lin = (1 - t) * values[k][0] + t * values[k + 1][0]
            linear.append(np.abs(lin - g).max())
    return dict(
        spacing=spacing,
        knots=int(knots.size),
        hermite_max=float(max(worst) / scale),
        hermite_median=float(np.median(worst) / scale),
        linear_max=float(max(linear) / scale),
    )


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, action="append", default=[])
    ap.add_argument("--R0", type=float, default=3.0)
    ap.add_argument("--span", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    result = Result("singular_table", {"tree": ROOT}, argv)
    rows = []
    for h in args.h or [0.2, 0.1]:
        sets = [f"numerics.h_surface={h}", "numerics.front_band='off'", "numerics.solver='lu'"]
        model = femcell.Model.from_scene(femcell.load_scene("two-phase-st", sets))
        for k in range(4):
            row = dict(h_surface=h, **errors(model, args.R0, args.span, 0.5 * h / 2**k))
            rows.append(row)
            print(
                f"h {h}: knots every {row['spacing']:.4g} ({row['knots']}): Hermite max"
                f" {row['hermite_max']:.2e} (median {row['hermite_median']:.2e}), linear"
                f" {row['linear_max']:.2e}",
                flush=True,
            )
    title = "Tabulating g(R) = T A^-1 b_s(R): cubic Hermite error between knots (relative)"
    notes = (
        f"two-phase-st slab (whole surface layer), fronts in [{args.R0}, {args.R0 + args.span}];"
        " knots every h_surface/2 (the bottom-node grid) down to 1/8 of it; error at 1/4, 1/2,"
        " 3/4 of each interval, max over the bottom nodes / max |g|."
    )
    print(result.write(args.out, title, rows, notes=notes, R0=args.R0, span=args.span))
    return rows


if __name__ == "__main__":
    main()
