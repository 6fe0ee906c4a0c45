"""Whole-process runs of the issue-24 cases, the code before and now alternated in one run.

Each case is ``python -m femcell run SCENE --out DIR --quiet [--set ...]`` started as a fresh
process with a tree on PYTHONPATH: the baseline (``--base``, e.g. /work/base) and this tree,
alternately ``--repeat`` times after one untimed short warm-up run of each (meshes cached,
forms compiled), so that the machine's load affects both alike. Per run: wall and CPU seconds
(user + system of the process), peak memory, steps, outcome, the final time; per case: the ratio of
the medians (now / before: below 1 is faster) and the largest difference between the two
trees' series (each column relative to its largest magnitude: what the speed change moved).

    python benchmarks/paired_runs.py --base /work/base [--case two-phase --case fast] [--repeat 3]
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

from meta import ROOT, Result, ratio, timed_run, tree_env  # noqa: E402

#: The warm-up run's end: a few steps mesh into the cache and compile every kernel.
WARM_UP_T_END = 0.01
#: name -> (scene, overrides)
CASES = {
    "two-phase": ("two-phase", []),
    "fast": ("two-phase", ["numerics.preset=fast"]),
    "two-phase-st": ("two-phase-st", []),
    "single-phase-Q29": ("single-phase", ["injection.Q0=29"]),
    "choke": ("choke", []),
}


def series(out: Path) -> dict[str, np.ndarray]:
    with open(out / "series.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def difference(a: dict, b: dict) -> float | None:
    """Largest column difference relative to the column's magnitude (None: other step counts)."""
    if a.keys() != b.keys() or len(a["t"]) != len(b["t"]):
        return None
    return max(float(np.abs(a[k] - b[k]).max() / max(np.abs(b[k]).max(), 1e-300)) for k in a)


def one_run(tree: Path, scene: str, sets: list[str], out: Path) -> dict:
    cmd = [sys.executable, "-m", "femcell", "run", scene, "--out", str(out), "--quiet"]
    cmd += [a for s in sets for a in ("--set", s)]
    row = timed_run(cmd, tree_env(tree))
    if row["returncode"] != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed in {tree}:\n{row['stderr']}")
    summary = json.loads((out / "summary.json").read_text())
    row.update(
        steps=summary["steps"],
        outcome=summary["outcome"],
        t_final=summary.get("t_final"),
        run_wall_s=summary.get("wall_s"),
    )
    del row["stdout"], row["stderr"]
    return row


def paired(case: str, trees: dict[str, Path], repeat: int, tmp: Path) -> dict:
    scene, sets = CASES[case]
    for label, tree in trees.items():  # warm-up: meshes cached, kernels compiled
        one_run(tree, scene, [*sets, f"stopping.t_end={WARM_UP_T_END}"], tmp / f"{case}-{label}-w")
    runs = {label: [] for label in trees}
    for k in range(repeat):
        for label, tree in trees.items():
            out = tmp / f"{case}-{label}-{k}"
            runs[label].append(one_run(tree, scene, sets, out))
            print(f"  {case} {label}: {runs[label][-1]['wall_s']:.2f} s", file=sys.stderr)
    row = dict(case=case, scene=scene, sets=sets, runs=runs)
    if "before" in trees:
        for key in ("wall_s", "cpu_s"):
            before = [r[key] for r in runs["before"]]
            row[f"ratio_{key}"] = ratio(before, [r[key] for r in runs["now"]])
        row["series_difference"] = difference(
            series(tmp / f"{case}-now-0"), series(tmp / f"{case}-before-0")
        )
    return row


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, default=None, help="the baseline tree (code before)")
    ap.add_argument("--case", action="append", choices=sorted(CASES), default=[])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    trees = {"now": ROOT} if args.base is None else {"before": args.base, "now": ROOT}
    result = Result("paired_runs", trees, argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.case or list(CASES):
            row = paired(case, trees, args.repeat, Path(tmp))
            rows.append(row)
            med = {k: sorted(r["wall_s"] for r in v)[len(v) // 2] for k, v in row["runs"].items()}
            print(
                f"{case:18s} "
                + " ".join(f"{k} {v:.2f} s" for k, v in med.items())
                + (
                    f"  ratio wall {row['ratio_wall_s']} cpu {row['ratio_cpu_s']}"
                    f" series diff {row['series_difference']}"
                    if "before" in trees
                    else ""
                ),
                flush=True,
            )
    table = [table_row(row) for row in rows]
    title = "Whole-process runs, the code before and now alternated (median of the repeats)"
    notes = (
        "wall and CPU s: median of the repeats of one process each (user + system); ratio:"
        " now / before (below 1: faster); series diff: the largest difference between the"
        " two trees' series, each column relative to its largest magnitude."
    )
    print(result.write(args.out, title, table, notes=notes, repeat=args.repeat, cases=rows))
    return rows


def table_row(row: dict) -> dict:
    """One flat table row of a case: medians, ratios, steps, outcome."""
    out = dict(case=row["case"], command=" ".join(["run", row["scene"], *row["sets"]]))
    for label, runs in row["runs"].items():
        for key in ("wall_s", "cpu_s"):
            out[f"{label} {key[:-2]} s"] = sorted(r[key] for r in runs)[len(runs) // 2]
        out[f"{label} steps"] = runs[0]["steps"]
        out[f"{label} outcome"] = f"{runs[0]['outcome']} at {runs[0]['t_final']:.6g}"
    for key in ("ratio_wall_s", "ratio_cpu_s", "series_difference"):
        if key in row:
            out[key.replace("_", " ").replace(" s", "")] = row[key]
    return out


if __name__ == "__main__":
    main()
