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

sys.path.insert(0, str(Path(__file__).resolve().parent))

from meta import Result, tree_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
_DRIVER = r"""
import json, sys, time
t0 = time.perf_counter()
c0 = time.process_time()
import femcell
from femcell import Model
from femcell.stepping.engine import Stepper  # the step engine itself: internal
scene = femcell.load_scene(sys.argv[1], json.loads(sys.argv[2]))
model = Model.from_scene(scene, cache_dir=sys.argv[3])
if len(sys.argv) > 4:  # warm-up: mesh cached and forms compiled, nothing stepped
    sys.exit(0)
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
#: Every configuration names its integrator: the scene default may change.
BE = "numerics.integrator='be'"
CONFIGS = [
    ("fast", [BE, "numerics.preset='fast'"]),
    ("default", [BE, "numerics.preset='default'"]),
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
    ("default", [BDF2, "numerics.preset='default'"]),
    ("accurate", [BDF2, "numerics.preset='accurate'"]),
    ("h0.15/tol1e-2", [BDF2, "numerics.h_surface=0.15", "numerics.step_tol=1e-2"]),
    ("h0.1/tol2e-4", [BDF2, "numerics.step_tol=2e-4"]),
]
#: A BDF2 reference (``--reference bdf2``): second order, so far better converged than the BE
#: one at the same cost; the BE reference then shows as the row "be-reference".
BDF2_REFERENCE = ("reference", [BDF2, "numerics.step_tol=2e-5", "numerics.dt_max=100"])


def _env() -> dict:
    return tree_env(ROOT, OPENBLAS_NUM_THREADS="1")  # bytecode kept as installed (meta)


def warm_up(scene: str, overrides: list[str], cache: str) -> None:
    """Mesh into the cache and compile the forms, untimed, so that no row pays for them."""
    cmd = [sys.executable, "-c", _DRIVER, scene, json.dumps(overrides), cache, "warm"]
    subprocess.run(cmd, env=_env(), check=True, capture_output=True)


def run_config(scene: str, overrides: list[str], cache: str) -> dict:
    env = _env()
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


def errors_at_steps(row: dict, ref: dict) -> dict:
    """The run's own values, at its steps, against the reference interpolated there (relative
    to the reference's range): the accuracy of what series.csv holds. :func:`errors` measures
    the straight lines between the steps instead, which a long step near a bend adds to.
    The reference's own interpolation error is (its step / the run's)^2 smaller."""
    t, tr = np.array(row["t"]), np.array(ref["t"])
    mine = t <= tr[-1]
    out = {}
    for key in ("R", "p_b", "b_min"):
        yr = np.array(ref[key])
        scale = np.ptp(yr)
        y = np.interp(t[mine], tr, yr)
        out[key] = float(np.max(np.abs(np.array(row[key])[mine] - y)) / scale) if scale else 0.0
    return out


def plot(scene: str, rows: list[dict], path: Path, keys=("R", "p_b", "b_min")) -> None:
    """Error against whole-process CPU time (wall times on a shared machine mean little).

    The error is the largest over ``keys`` (of R, p_b, b_min, t_end) of each row's "err".
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.6))
    style = {"be": ("o", "C0"), "bdf2": ("s", "C1")}
    for r in rows:
        if r["err"][keys[0]] == 0 and all(r["err"][k] == 0 for k in keys):
            continue  # the reference itself
        if r["outcome"] == "failed":
            continue  # no error to speak of
        err = max(max(r["err"][k] for k in keys), 1e-6)
        marker, colour = style[r.get("integrator", "be")]
        ax.loglog(r["whole_cpu"], err, marker, color=colour)
        ax.annotate(r["label"], (r["whole_cpu"], err), fontsize=6)
    for name, (marker, colour) in style.items():
        ax.plot([], [], marker, color=colour, label=name)
    ax.legend(fontsize=7)
    ax.set_xlabel("whole-process CPU time (s)")
    ax.set_ylabel(f"max relative error of {', '.join(keys)}")
    ax.set_title(f"{scene}: error against time")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def parse(argv) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="two-phase")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--only", default="", help="comma-separated labels (reference always runs)")
    ap.add_argument("--cache", default=str(ROOT / "meshes"))
    ap.add_argument("--json", help="rows with their series, rewritten after every row")
    ap.add_argument("--png")
    ap.add_argument(
        "--results",
        metavar="NAME",
        help="also write the table as benchmarks/results/NAME.json (the book's data files)",
    )
    ap.add_argument("--replot", metavar="JSON[,JSON]", help="only redraw --png from --json file(s)")
    ap.add_argument(
        "--table",
        metavar="JSON[,JSON]",
        help="only print the table of the rows stored in --json file(s) (e.g. a BE and a BDF2"
        " run, or an interrupted one) against their row 'reference'",
    )
    ap.add_argument(
        "--error-keys", default="R,p_b,b_min", help="errors --png plots (of R,p_b,b_min,t_end)"
    )
    ap.add_argument(
        "--against-be-reference",
        action="store_true",
        help="--replot: the errors against the row 'be-reference' (stored as err_be)",
    )
    ap.add_argument("--integrator", choices=("be", "bdf2"), default="be")
    ap.add_argument("--reference", choices=("be", "bdf2"), default="be")
    ap.add_argument(
        "--reference-tol",
        type=float,
        default=2e-5,
        help="step_tol of the BDF2 reference (2e-5; looser where that is unaffordable)",
    )
    ap.add_argument(
        "--no-be-reference", action="store_true", help="with --reference bdf2: skip be-reference"
    )
    ap.add_argument(
        "--reuse-reference",
        metavar="JSON",
        help="take the reference rows from a --json file of an earlier run of this scene",
    )
    return ap.parse_args(argv)


def select(args) -> tuple[list, list[dict]]:
    """The configurations to run and the stored reference rows."""
    table = CONFIGS[:-1] if args.integrator == "be" else BDF2_CONFIGS
    configs = [c for c in table if not args.only or c[0] in args.only.split(",")]
    stored = []
    if args.reuse_reference:
        stored = [
            r
            for r in json.loads(Path(args.reuse_reference).read_text())
            if "reference" in r["label"]
        ]
        stored.sort(key=lambda r: r["label"] == "reference")  # the reference last
    elif args.reference == "bdf2":
        if not args.no_be_reference:
            configs.append(("be-reference", CONFIGS[-1][1]))
        tol = f"numerics.step_tol={args.reference_tol:g}"
        configs.append((BDF2_REFERENCE[0], [BDF2, tol, "numerics.dt_max=100"]))
    else:
        configs.append(CONFIGS[-1])
    return configs, stored


def save(path: str | None, rows: list[dict]) -> None:
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(rows))


def run_all(args, configs: list, stored: list[dict]) -> list[dict]:
    for _, overrides in configs:
        warm_up(args.scene, overrides, args.cache)
    rows = []
    for label, overrides in configs:
        best = None
        for _ in range(args.repeat):
            r = run_config(args.scene, overrides, args.cache)
            if best is None or r["whole"] < best["whole"]:
                best = r
        best["label"] = label
        best["integrator"] = "bdf2" if BDF2 in overrides else "be"
        best["overrides"] = overrides
        best["load"] = os.getloadavg()
        rows.append(best)
        save(args.json, rows + stored)  # an interrupted table keeps what has run
        print(
            f"  ran {label}: {best['whole']:.1f} s wall, {best['whole_cpu']:.1f} s CPU",
            file=sys.stderr,
        )
    return rows + stored


def print_table(title: str, rows: list[dict]) -> None:
    """Each row's errors against the row 'reference' (and against 'be-reference' if any)."""
    ref = [r for r in rows if r["label"] == "reference"][-1]
    load = os.getloadavg()
    print(f"{title}; load average after {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    print(
        f"{'config':15s} {'int':4s} {'whole s':>8s} {'CPU s':>6s} {'step s':>7s} {'CPU s':>6s}"
        f" {'steps':>6s} {'newton':>7s} {'R err':>8s} {'p_b err':>8s} {'bmin err':>8s}"
        f" {'t_end err':>9s} {'MB':>5s}  outcome (t_end)"
    )
    for r in rows:
        r["err"] = e = errors(r, ref)
        r["err_steps"] = errors_at_steps(r, ref)
        print(
            f"{r['label']:15s} {r.get('integrator', '?'):4s} {r['whole']:8.2f}"
            f" {r['whole_cpu']:6.2f} {r['stepping']:7.2f} {r['stepping_cpu']:6.2f}"
            f" {r['steps']:6d} {r['its']:7d} {e['R']:8.1e} {e['p_b']:8.1e} {e['b_min']:8.1e}"
            f" {e['t_end']:9.1e} {r['peak_mb']:5.0f}  {r['outcome']} ({r['t'][-1]:.4g})"
        )
    print("at the runs' own steps (R, p_b, b_min):")
    for r in rows:
        e = r["err_steps"]
        label = f"{r['label']:15s} {r.get('integrator', '?'):4s}"
        print(f"{label} {e['R']:8.1e} {e['p_b']:8.1e} {e['b_min']:8.1e}")
    be_ref = [r for r in rows if r["label"] == "be-reference"]
    if be_ref:  # the same rows against the backward-Euler reference of the BE table
        print("the same against 'be-reference' (R, p_b, b_min, t_end):")
        for r in rows:
            r["err_be"] = e = errors(r, be_ref[0])
            print(
                f"{r['label']:15s} {r.get('integrator', '?'):4s} {e['R']:8.1e} {e['p_b']:8.1e}"
                f" {e['b_min']:8.1e} {e['t_end']:9.1e}"
            )


def main(argv=None):
    args = parse(argv)
    if args.replot or args.table:  # rows of one or more --json files
        files = (args.replot or args.table).split(",")
        rows = [r for f in files for r in json.loads(Path(f).read_text())]
        rows = list({(r["label"], r.get("integrator", "be")): r for r in rows}.values())
        rows.sort(key=lambda r: r["label"] == "reference")  # the reference last
        if args.table:
            print_table(f"{args.scene}: errors against 'reference', relative to its range", rows)
        if args.png:
            for r in rows:
                if args.against_be_reference:  # where the reference failed (choke)
                    r["err"] = r["err_be"]
                elif "t" in r:  # rows stored without their series keep their errors
                    r["err"] = errors(r, rows[-1])
            plot(args.scene, rows, Path(args.png), tuple(args.error_keys.split(",")))
        return rows
    configs, stored = select(args)
    result = Result("speed_accuracy", {"tree": ROOT}, argv) if args.results else None
    print(f"load average before: {os.getloadavg()}", file=sys.stderr)
    rows = run_all(args, configs, stored)
    print_table(
        f"{args.scene} ({args.integrator}): errors against 'reference' ({args.reference}),"
        " relative to its range",
        rows,
    )
    save(args.json, rows)
    if args.png:
        Path(args.png).parent.mkdir(parents=True, exist_ok=True)
        plot(args.scene, rows, Path(args.png))
    if result is not None:
        write_results(args, rows, result)
    return rows


def write_results(args, rows: list[dict], result: Result) -> Path:
    """The table in the book's shape: both error measures, whole-process CPU and wall."""
    table = []
    for r in rows:
        e, es = r["err"], r["err_steps"]
        table.append(
            {
                "config": r["label"],
                "integrator": r.get("integrator", "be"),
                "wall s": round(r["whole"], 2),
                "CPU s": round(r["whole_cpu"], 2),
                "steps": r["steps"],
                "Newton": r["its"],
                **{f"{k} at steps": f"{es[k]:.1e}" for k in ("R", "p_b", "b_min")},
                **{f"{k} between": f"{e[k]:.1e}" for k in ("R", "p_b", "b_min")},
                "end time": f"{e['t_end']:.1e}",
            }
        )
    notes = (
        "Errors relative to the reference's range of each quantity. 'at steps': the run's own"
        " values (series.csv) against the reference interpolated to its times; 'between': the"
        " straight lines between the run's steps against the reference at its times (a long"
        " step across a bend of the curve adds its chord's sag). Whole-process times, one"
        " fresh interpreter per configuration (mesh cached, forms compiled), the best of"
        f" {args.repeat}."
    )
    title = f"{args.scene}: speed against accuracy ({args.integrator}, reference {args.reference})"
    out = ROOT / "benchmarks" / "results" / f"{args.results}.json"
    return result.write(out, title, table, notes=notes)


if __name__ == "__main__":
    main()
