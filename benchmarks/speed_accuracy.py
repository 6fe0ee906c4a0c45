"""Speed against accuracy: presets and further resolutions of bundled scenes against a
converged reference.

Every configuration runs in a fresh interpreter (``python -c``: import, mesh from the cache,
step, no output files), so "whole" is the wall time of the whole process as a user sees it and
"stepping" the time stepping alone. Errors are the largest deviation of R(t), p_b(t) and
b_min(t) from the reference (linearly interpolated onto the reference's times, over the common
time range), relative to the reference's range of that quantity, and the relative error of the
final time (the escape or choke time when the run ends by one). The reference is the tightest
configuration in the table (``--reference``); how converged it is shows in the row of the next
tightest. Configurations are run in turn, ``--repeat`` times, with the minimum time reported.
"whole" and "stepping" are wall times; "CPU" the processor time of the whole child process
(user + system) and of the stepping alone, which a shared machine inflates far less. The load
average is printed before and after the table.

``--integrator bdf2`` runs the same presets and resolutions with numerics.integrator = "bdf2"
(its own step control: no dt_max cap, ``BDF2_CONFIGS``) against the same reference;
``--reference bdf2`` takes a tighter BDF2 run as the reference instead (and shows how far the
backward-Euler reference is from it in the row "be-reference").

    python benchmarks/speed_accuracy.py --scene two-phase [--repeat 2] [--json out/sa.json]
        [--png benchmarks/speed_accuracy_two-phase.png] [--integrator bdf2] [--reference bdf2]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
_DRIVER = r"""
import json, sys, time
t0 = time.perf_counter()
c0 = time.process_time()
import femcell
from femcell.coupling.model import Model
from femcell.stepping.stepper import Stepper
scene = femcell.load_scene(sys.argv[1], json.loads(sys.argv[2]))
model = Model.from_scene(scene, cache_dir=sys.argv[3])
stepper = Stepper(model)
stepper.start()
t1, c1 = time.perf_counter(), time.process_time()
result = stepper.run()
t2, c2 = time.perf_counter(), time.process_time()
import resource
s = result.series
print(json.dumps(dict(outcome=result.outcome, steps=result.steps, its=int(s["its"].sum()),
    stepping=t2 - t1, inside=t2 - t0, stepping_cpu=c2 - c1, t=s["t"].tolist(), R=s["R"].tolist(),
    p_b=s["p_b"].tolist(), b_min=s["b_min"].tolist(), film_nodes=model.film.N,
    slab_dofs=model.slab.num_dofs,
    peak_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)))
"""

#: (label, overrides) per configuration: the presets, further resolutions, and last the
#: reference. The mesh error is far below the time-step error here (h_surface 0.1 -> 0.05
#: moves p_b by 1e-4 of its range, benchmarks/convergence_two_phase.py), so the reference
#: keeps h_surface = 0.1 and tightens the time step; "accurate" (step_tol twice the
#: reference's) shows how far it is converged.
BE = "numerics.integrator='be'"  # named: BDF2 is the default integrator
CONFIGS = [
    ("fast", [BE, "numerics.preset='fast'"]),
    ("default", [BE]),
    ("accurate", [BE, "numerics.preset='accurate'"]),
    (
        "h0.15/tol1e-2",
        [BE, "numerics.h_surface=0.15", "numerics.step_tol=1e-2", "numerics.dt_max=0.5"],
    ),
    ("h0.1/tol2e-3", [BE, "numerics.step_tol=2e-3", "numerics.dt_max=0.2"]),
    ("reference", [BE, "numerics.step_tol=5e-4", "numerics.dt_max=0.05"]),
]
BDF2 = "numerics.integrator='bdf2'"
#: The same presets under BDF2 and resolutions of its own: no dt_max cap (the error estimate
#: bounds the step; dt_max = 100 is longer than any run), the step_tol a BDF2 run needs for
#: the accuracy of the BE rows.
BDF2_CONFIGS = [
    ("fast", [BDF2, "numerics.preset='fast'"]),
    ("default", [BDF2]),
    ("accurate", [BDF2, "numerics.preset='accurate'"]),
    ("h0.15/tol1e-2", [BDF2, "numerics.h_surface=0.15", "numerics.step_tol=1e-2"]),
    ("h0.1/tol2e-4", [BDF2, "numerics.step_tol=2e-4"]),
]
#: A BDF2 reference (``--reference bdf2``): second order, so far better converged than the BE
#: one at the same cost; the BE reference then shows as the row "be-reference".
BDF2_REFERENCE = ("reference", [BDF2, "numerics.step_tol=2e-5", "numerics.dt_max=100"])


def run_config(scene: str, overrides: list[str], cache: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    t0 = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(
        [sys.executable, "-c", _DRIVER, scene, json.dumps(overrides), cache],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    whole = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["whole"] = whole
    row["whole_cpu"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return row


def errors(row: dict, ref: dict) -> dict:
    """Largest deviations from the reference, relative to the reference's range."""
    t, tr = np.array(row["t"]), np.array(ref["t"])
    inside = tr <= min(t[-1], tr[-1])
    out = {}
    for key in ("R", "p_b", "b_min"):
        yr = np.array(ref[key])
        scale = max(np.ptp(yr), 1e-300)
        y = np.interp(tr[inside], t, np.array(row[key]))
        out[key] = float(np.max(np.abs(y - yr[inside])) / scale) if np.ptp(yr) > 0 else 0.0
    out["t_end"] = abs(t[-1] - tr[-1]) / tr[-1]
    return out


def plot(scene: str, rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.6))
    for r in rows[:-1]:
        err = max(r["err"][k] for k in ("R", "p_b", "b_min"))
        ax.loglog(r["whole"], max(err, 1e-6), "o")
        ax.annotate(r["label"], (r["whole"], max(err, 1e-6)), fontsize=7)
    ax.set_xlabel("whole-process wall time (s)")
    ax.set_ylabel("max relative error of R, p_b, b_min")
    ax.set_title(f"{scene}: error against time")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="two-phase")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--only", default="", help="comma-separated labels (reference always runs)")
    ap.add_argument("--cache", default=str(ROOT / "meshes"))
    ap.add_argument("--json")
    ap.add_argument("--png")
    ap.add_argument("--replot", metavar="JSON", help="only redraw --png from a --json file")
    ap.add_argument("--integrator", choices=("be", "bdf2"), default="be")
    ap.add_argument("--reference", choices=("be", "bdf2"), default="be")
    ap.add_argument(
        "--reuse-reference",
        metavar="JSON",
        help="take the reference rows from a --json file of an earlier run of this scene",
    )
    args = ap.parse_args(argv)
    if args.replot:
        plot(args.scene, json.loads(Path(args.replot).read_text()), Path(args.png))
        return []
    table = CONFIGS[:-1] if args.integrator == "be" else BDF2_CONFIGS
    configs = [c for c in table if not args.only or c[0] in args.only.split(",")]
    stored = []
    if args.reuse_reference:
        stored = [r for r in json.loads(Path(args.reuse_reference).read_text()) if "t" in r]
    elif args.reference == "bdf2":
        configs += [("be-reference", CONFIGS[-1][1]), BDF2_REFERENCE]
    else:
        configs.append(CONFIGS[-1])
    print(f"load average before: {os.getloadavg()}", file=sys.stderr)
    rows = []
    for label, overrides in configs:
        best = None
        for _ in range(args.repeat):
            r = run_config(args.scene, overrides, args.cache)
            if best is None or r["whole"] < best["whole"]:
                best = r
        best["label"] = label
        rows.append(best)
        print(f"  ran {label}: {best['whole']:.1f} s", file=sys.stderr)
    rows += stored
    ref = rows[-1]
    load = os.getloadavg()
    print(
        f"{args.scene} ({args.integrator}): errors against 'reference' ({args.reference}),"
        f" relative to its range; load average after {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}"
    )
    print(
        f"{'config':15s} {'whole s':>8s} {'CPU s':>6s} {'step s':>7s} {'CPU s':>6s}"
        f" {'steps':>6s} {'newton':>7s} {'R err':>8s} {'p_b err':>8s} {'bmin err':>8s}"
        f" {'t_end err':>9s} {'MB':>5s}  outcome"
    )
    for r in rows:
        r["err"] = errors(r, ref)
        e = r["err"]
        print(
            f"{r['label']:15s} {r['whole']:8.2f} {r['whole_cpu']:6.2f} {r['stepping']:7.2f}"
            f" {r['stepping_cpu']:6.2f} {r['steps']:6d} {r['its']:7d} {e['R']:8.1e}"
            f" {e['p_b']:8.1e} {e['b_min']:8.1e} {e['t_end']:9.1e} {r['peak_mb']:5.0f}"
            f"  {r['outcome']}"
        )
    be_ref = [r for r in rows if r["label"] == "be-reference"]
    if be_ref:  # the same rows against the backward-Euler reference of the BE table
        print("the same against 'be-reference' (R, p_b, b_min, t_end):")
        for r in rows:
            r["err_be"] = e = errors(r, be_ref[0])
            print(
                f"{r['label']:15s} {e['R']:8.1e} {e['p_b']:8.1e} {e['b_min']:8.1e}"
                f" {e['t_end']:9.1e}"
            )
    if args.png:
        Path(args.png).parent.mkdir(parents=True, exist_ok=True)
        plot(args.scene, rows, Path(args.png))
    if args.json:
        series = ("t", "R", "p_b", "b_min")  # kept for the references (--reuse-reference)
        slim = [
            {k: v for k, v in r.items() if "reference" in r["label"] or k not in series}
            for r in rows
        ]
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(slim, indent=1))
    return rows


if __name__ == "__main__":
    main()
