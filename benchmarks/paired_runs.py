"""Whole-process runs of the issue-24 cases (its Aims rows), several trees alternated in one run.

Each run case is ``python -m femcell run SCENE --out DIR --quiet [--set ...]`` started as a
fresh process with a tree on PYTHONPATH, every tree in turn, ``--repeat`` times after one
untimed short warm-up run of each (meshes cached, forms compiled), so that the machine's load
affects them alike. The trees are ``--root A --root B ...`` (the first is the reference of the
ratios), or ``--base X`` for the pair (X, this tree) labelled before/now. Per run: wall and CPU
seconds (user + system of the process and its children), peak memory, steps, outcome, the final
time; per case: the ratio of the medians (each tree / the first: below 1 is faster) and the
largest difference between the trees' series (each column relative to its largest magnitude).

Three cases are other commands, not warmed up (their first-run cost is the point): ``reduced``
builds the reduced model's front and bulge tables for two-phase-st in an empty cache and runs
it; ``fig7`` is the Fig. 7 demo (17 runs, 2 workers); ``mpi-h0.02`` is two-phase at
h_surface 0.02 under ``mpirun -n 2`` (``serial-h0.02`` the same run serial). They are left out
unless named with ``--case`` (minutes each).

    python benchmarks/paired_runs.py --root /work/base --root . [--case two-phase] [--repeat 3]
    python benchmarks/paired_runs.py --base /work/base --case reduced --case fig7 --repeat 1
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from meta import MPIRUN, ROOT, Result, ratio, timed_run, tree_env  # noqa: E402

#: The warm-up run's end: a few steps mesh into the cache and compile every kernel.
WARM_UP_T_END = 0.01
#: name -> (scene, overrides)
CASES = {
    "two-phase": ("two-phase", []),
    "fast": ("two-phase", ["numerics.preset=fast"]),
    "two-phase-st": ("two-phase-st", []),
    "single-phase-Q29": ("single-phase", ["injection.Q0=29"]),
    "choke": ("choke", []),
    "serial-h0.02": ("two-phase", ["numerics.h_surface=0.02"]),
}
#: Cases run only when named (minutes each): name -> how the command is made (see the docstring)
OPTIONAL = ("serial-h0.02", "mpi-h0.02", "reduced", "fig7")
#: The reduced model's first run with its tables built in an empty cache (``TMP``).
REDUCED = """
import sys, femcell
from femcell.studies.reduced import bulge_table, front_table, run_reduced
cache, out = sys.argv[1:]
scene = femcell.load_scene("two-phase-st")
b = scene.bubble
front = front_table(b.Gamma, b.C, cache_dir=cache, quiet=True)
bulge = bulge_table(cache_dir=cache, quiet=True)
run_reduced(scene, out, front, bulge, quiet=True)
"""


def series(out: Path) -> dict[str, np.ndarray]:
    with open(out / "series.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def difference(a: dict, b: dict) -> float | None:
    """Largest column difference relative to the column's magnitude (None: other step counts)."""
    if a.keys() != b.keys() or len(a["t"]) != len(b["t"]):
        return None
    return max(float(np.abs(a[k] - b[k]).max() / max(np.abs(b[k]).max(), 1e-300)) for k in a)


def command(case: str, tree: Path, scene: str, sets: list[str], out: Path) -> list[str]:
    """The command line of one run of ``case`` in ``tree`` (results into ``out``)."""
    if case == "reduced":
        (out / "cache").mkdir(parents=True)
        return [sys.executable, "-c", REDUCED, str(out / "cache"), str(out)]
    if case == "fig7":
        return [sys.executable, str(tree / "demos" / "fig7_rinit_sweep.py"), "--workers", "2"]
    cmd = [sys.executable, "-m", "femcell", "run", scene, "--out", str(out), "--quiet"]
    cmd += [a for s in sets for a in ("--set", s)]
    return ([*MPIRUN, "-n", "2"] if case == "mpi-h0.02" else []) + cmd


def described(case: str, scene: str, sets: list[str]) -> str:
    """The command of a case as the results table names it."""
    if case == "fig7":
        return "demos/fig7_rinit_sweep.py --workers 2"
    if case == "reduced":
        return "run two-phase-st --model reduced, its tables built in an empty cache"
    return " ".join(["mpirun -n 2" if case == "mpi-h0.02" else "", "run", scene, *sets]).strip()


def one_run(tree: Path, scene: str, sets: list[str], out: Path, case: str = "") -> dict:
    cmd = command(case, tree, scene, sets, out)
    if case == "fig7":
        cmd += ["--out", str(out)]
    row = timed_run(cmd, tree_env(tree))
    if row["returncode"] != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed in {tree}:\n{row['stderr']}")
    del row["stdout"], row["stderr"]
    if case == "fig7":
        return row
    summary = json.loads((out / "summary.json").read_text())
    row.update(
        steps=summary["steps"],
        outcome=summary["outcome"],
        t_final=summary.get("t_final"),
        run_wall_s=summary.get("wall_s"),
    )
    return row


def paired(case: str, trees: dict[str, Path], repeat: int, tmp: Path) -> dict:
    """The case's runs in every tree, alternated; ratios and series differences against the
    first tree."""
    scene, sets = CASES.get(case, ("two-phase-st" if case == "reduced" else "two-phase", []))
    if case == "mpi-h0.02":
        sets = CASES["serial-h0.02"][1]
    if case not in ("reduced", "fig7"):  # warm-up: meshes cached, kernels compiled
        for label, tree in trees.items():
            warm = [*sets, f"stopping.t_end={WARM_UP_T_END}"]
            one_run(tree, scene, warm, tmp / f"{case}-{label}-w", case)
    runs = {label: [] for label in trees}
    for k in range(repeat):
        for label, tree in trees.items():
            out = tmp / f"{case}-{label}-{k}"
            runs[label].append(one_run(tree, scene, sets, out, case))
            print(f"  {case} {label}: {runs[label][-1]['wall_s']:.2f} s", file=sys.stderr)
    row = dict(case=case, scene=scene, sets=sets, runs=runs)
    first, *others = trees
    for label in others:
        for key in ("wall_s", "cpu_s"):
            ref = [r[key] for r in runs[first]]
            row[f"ratio_{key} {label}"] = ratio(ref, [r[key] for r in runs[label]])
        if case != "fig7":
            row[f"series_difference {label}"] = difference(
                series(tmp / f"{case}-{label}-0"), series(tmp / f"{case}-{first}-0")
            )
    return row


def tree_labels(roots: list[Path], base: Path | None) -> dict[str, Path]:
    """label -> tree: ``--root`` trees by position and folder name, else before/now."""
    if roots:
        return {f"{i}:{root.resolve().name}": root.resolve() for i, root in enumerate(roots)}
    return {"now": ROOT} if base is None else {"before": base, "now": ROOT}


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, default=None, help="the baseline tree (code before)")
    ap.add_argument("--root", type=Path, action="append", default=[], help="a tree (repeat)")
    choices = sorted({*CASES, *OPTIONAL})
    ap.add_argument("--case", action="append", choices=choices, default=[])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    trees = tree_labels(args.root, args.base)
    result = Result("paired_runs", trees, argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.case or [c for c in CASES if c not in OPTIONAL]:
            row = paired(case, trees, args.repeat, Path(tmp))
            rows.append(row)
            med = {k: sorted(r["wall_s"] for r in v)[len(v) // 2] for k, v in row["runs"].items()}
            ratios = {k: v for k, v in row.items() if k.startswith(("ratio", "series"))}
            print(f"{case:18s} " + " ".join(f"{k} {v:.2f} s" for k, v in med.items()), ratios)
    table = [table_row(row) for row in rows]
    title = "Whole-process runs, the code before and now alternated (median of the repeats)"
    notes = (
        "wall and CPU s: median of the repeats of one process each (user + system, with its"
        " children); ratio: each tree / the first (before: now / before; below 1: faster);"
        " series diff: the largest difference between its series and the first tree's, each"
        " column relative to its largest magnitude."
    )
    print(result.write(args.out, title, table, notes=notes, repeat=args.repeat, cases=rows))
    return rows


def table_row(row: dict) -> dict:
    """One flat table row of a case: medians, ratios, steps, outcome."""
    out = dict(case=row["case"], command=described(row["case"], row["scene"], row["sets"]))
    for label, runs in row["runs"].items():
        for key in ("wall_s", "cpu_s"):
            out[f"{label} {key[:-2]} s"] = sorted(r[key] for r in runs)[len(runs) // 2]
        if "steps" in runs[0]:
            out[f"{label} steps"] = runs[0]["steps"]
            out[f"{label} outcome"] = f"{runs[0]['outcome']} at {runs[0]['t_final']:.6g}"
    for key, value in row.items():
        if key.startswith(("ratio_", "series_")):
            out[key.replace("_wall_s", " wall").replace("_cpu_s", " cpu").replace("_", " ")] = value
    return out


if __name__ == "__main__":
    main()
