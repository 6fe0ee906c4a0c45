"""The stability matrix: every bundled regime pushed to its extremes, one run each.

For each case: the outcome, t_final, accepted steps, wall time (time.perf_counter around the
whole run, set-up included), the smallest accepted step, the largest |volume_error| and whether
any series value is not finite. The table goes to stdout as Markdown; ``--json FILE`` also
writes the rows (benchmarks/results/stability_matrix.json, shown in
docs/verification/extremes.md).

    .venv/bin/python benchmarks/stability_matrix.py                 # every case, h_surface 0.2
    .venv/bin/python benchmarks/stability_matrix.py --cases c10,g20 --h 0.1
    .venv/bin/python benchmarks/stability_matrix.py --cases tw-retreat   # the wave's limit
    .venv/bin/python benchmarks/stability_matrix.py --why out/stability/g20  # what limits dt
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# name -> (scene, overrides, what it probes)
CASES = {
    "threshold": ("choke", ["injection.Q0=29"], "Q0 just above the choking threshold"),
    "c10": ("two-phase-st", ["bubble.C=10"], "C = 10 with surface tension"),
    "c100": ("two-phase-st", ["bubble.C=100"], "C = 100 with surface tension"),
    "g20": ("two-phase-st", ["bubble.Gamma=20"], "Gamma = 20"),
    "syringe": ("syringe", ["injection.p_a=0.1"], "syringe, p_a = 0.1"),
    "bottle": ("bottle", ["injection.p_a=1"], "bottle, p_a = 1"),
    "q-small": ("two-phase", ["injection.Q0=0.01"], "Q0 = 0.01"),
    "q-large": ("two-phase", ["injection.Q0=200"], "Q0 = 200"),
    "rinit-small": ("two-phase", ["bubble.Rinit=0.05"], "Rinit = 0.05"),
    "rinit-rim": ("two-phase", ["bubble.Rinit=19.5"], "Rinit = Rout - 0.5"),
    "rout-2": ("two-phase", ["cell.Rout=2", "injection.Q0=2"], "Rout = 2 (Q0 = Rout)"),
    "rout-100": ("two-phase", ["cell.Rout=100", "injection.Q0=100"], "Rout = 100 (Q0 = Rout)"),
}

# name -> (Gamma, what it probes): the travelling wave continued from rest towards its retreat
# limit (paper: no solution just below Rdot = -5 at Gamma = 0); "t_final" is then the last
# converged Rdot, "steps" the solves, "smallest dt" the smallest Rdot step (the bracket width)
WAVE_CASES = {
    "tw-retreat": (0.0, "travelling wave towards its retreat limit, Γ = 0"),
}
WAVE_SPEEDS = np.arange(-8.0, 0.5, 0.5)


def run_wave_case(name: str) -> dict:
    from femcell import strip_for, wave_branch

    Gamma, what = WAVE_CASES[name]
    t0 = time.perf_counter()
    branch = wave_branch(WAVE_SPEEDS, Gamma=Gamma, params=strip_for(0.0))
    wall = time.perf_counter() - t0
    crit = branch.critical or {}
    columns = [branch.column(k) for k in ("q", "dp", "m", "b_min")]
    finite = all(np.all(np.isfinite(c)) for c in columns) and all(
        np.isfinite(v) for v in crit.values() if isinstance(v, float)
    )
    return dict(
        case=name,
        what=what,
        outcome=crit.get("result", "no limit met"),
        t_final=crit.get("Rdot_ok", float(branch.column("Rdot").min())),
        steps=len(branch.solutions),
        wall_s=wall,
        dt_min=crit.get("smallest_step"),
        volume_error=None,
        finite=finite,
        message=json.dumps(crit),
    )


def run_case(name: str, h: float, out_root: Path) -> dict:
    from femcell import load, load_scene, run

    scene_name, overrides, what = CASES[name]
    scene = load_scene(scene_name, [*overrides, f"numerics.h_surface={h}"])
    out = out_root / name
    t0 = time.perf_counter()
    summary = run(scene, out, progress=False).summary
    wall = time.perf_counter() - t0
    data = load(out)
    finite = all(np.all(np.isfinite(v)) for v in data.series.values())
    return dict(
        case=name,
        what=what,
        outcome=summary["outcome"],
        t_final=summary["t_final"],
        steps=summary["steps"],
        wall_s=wall,
        dt_min=float(data.diagnostics["dt"].min()) if summary["steps"] else None,
        volume_error=float(np.abs(data.diagnostics["volume_error"]).max())
        if summary["steps"]
        else None,
        finite=finite,
        message=summary["message"],
    )


def step_limits(run_dir: Path) -> dict:
    """Why a run took its steps, from its files (profiles stored every step): the share of steps
    whose error estimate (femcell.stepping.error) was limited by each part, and the steps per
    film element the front crossed. The w part is recomputed from the full deflection b - 1
    (the estimate itself uses the finite-element part, without the analytic singular part)."""
    from femcell import load
    from femcell.coupling.predictor import deviation  # the stepper's own estimate: internal

    data = load(run_dir)
    P, s = data.profiles(), data.series
    r = P.r
    weight = np.gradient(r) / r[-1]
    row = {t: i for i, t in enumerate(s["t"])}
    names = ("w", "b_min", "p", "R", "p_b", "Q")
    limits = []
    for k in range(2, P.t.size):
        ks, ratio = (k, k - 1, k - 2), (P.t[k] - P.t[k - 1]) / (P.t[k - 1] - P.t[k - 2])
        w = deviation(*(P.w[j] for j in ks), ratio)
        b_min = [P.b[j].min() for j in ks]
        p = [P.p[j] for j in ks]
        liquid = r >= P.R[k]
        parts = [
            np.sqrt(np.sum(weight * w * w)),
            abs(deviation(*b_min, ratio)) / b_min[0],
            np.sqrt(np.sum((weight * deviation(*p, ratio) ** 2)[liquid])) / max(abs(p[0]).max(), 1),
        ]
        for name in names[3:]:
            x = [s[name][row[P.t[j]]] for j in ks]
            parts.append(abs(deviation(*x, ratio)) / max(abs(x[0]), 1))
        limits.append(int(np.argmax(parts)))
    limits = np.array(limits)
    spacing = float(np.median(np.diff(r[r < P.R[-1]])))
    steps_per_element = {}
    for lo, hi in ((0.5, 1.0), (1.0, 2.0), (2.0, 5.0), (5.0, 10.0), (10.0, 20.0)):
        inside = (s["R"][1:] > lo) & (s["R"][1:] <= hi)
        if inside.sum() > 2:
            steps_per_element[f"{lo}-{hi}"] = spacing / float(np.diff(s["R"])[inside].mean())
    return dict(
        steps=int(s["t"].size),
        R=float(s["R"][-1]),
        limited_by={n: float(np.mean(limits == i)) for i, n in enumerate(names)},
        film_spacing=spacing,
        steps_per_element=steps_per_element,
    )


def _number(value, fmt: str) -> str:
    return "–" if value is None else format(value, fmt)


def markdown(rows: list[dict]) -> str:
    head = "| case | outcome | t_final | steps | wall (s) | smallest dt | max vol. error |\n"
    head += "|---|---|---|---|---|---|---|\n"
    body = "".join(
        f"| {r['what']} | {r['outcome']} | {r['t_final']:.4g} | {r['steps']} |"
        f" {r['wall_s']:.0f} | {_number(r['dt_min'], '.2g')} |"
        f" {_number(r['volume_error'], '.1e')} |\n"
        for r in rows
    )
    return head + body


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    every = ",".join([*CASES, *WAVE_CASES])
    p.add_argument("--cases", default=every, help="comma-separated case names")
    p.add_argument("--h", type=float, default=0.2, help="numerics.h_surface")
    p.add_argument("--out", type=Path, default=ROOT / "out" / "stability")
    p.add_argument("--json", type=Path)
    p.add_argument("--why", type=Path, metavar="RUN_DIR", help="only: why RUN_DIR took its steps")
    args = p.parse_args()
    if args.why:
        print(json.dumps(step_limits(args.why), indent=2))
        return 0
    rows = []
    for name in args.cases.split(","):
        name = name.strip()
        row = run_wave_case(name) if name in WAVE_CASES else run_case(name, args.h, args.out)
        rows.append(row)
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(markdown(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
