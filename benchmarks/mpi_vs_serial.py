"""The same run serially and under ``mpirun -n 2``, at several mesh sizes: times and series.

For every ``--h`` (numerics.h_surface) and tree (this one, and the baseline with ``--base``):
one untimed serial run meshes into the cache and compiles the kernels, then the serial run and
``mpirun -n NP`` alternate ``--repeat`` times. Each run is ``python -m femcell run SCENE --out
DIR --quiet --set numerics.h_surface=H [--set ...]``. Recorded: the whole command's wall
seconds, CPU seconds of all its processes (``getrusage(RUSAGE_CHILDREN)``: mpirun's ranks are
its children, so both ranks' CPU is summed), the run's own ``wall_s`` and set-up phases
(``summary.json``: mesh, assembly, factorisation, compliance), slab dofs and film nodes, and
the largest difference of every parallel series column from the serial one (relative to the
column's largest magnitude). The ratio is parallel / serial wall (below 1: two ranks pay).

    python benchmarks/mpi_vs_serial.py --h 0.2 --h 0.1 --h 0.05 [--base /work/base]
    python benchmarks/mpi_vs_serial.py --h 0.02 --repeat 1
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


def series(out: Path) -> dict[str, np.ndarray]:
    with open(out / "series.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def difference(a: dict, b: dict) -> float | None:
    """Largest column difference relative to the column's magnitude (None: other lengths)."""
    if a.keys() != b.keys() or len(a["t"]) != len(b["t"]):
        return None
    return max(float(np.abs(a[k] - b[k]).max() / max(np.abs(b[k]).max(), 1e-300)) for k in a)


def one_run(tree: Path, prefix: list[str], run: list[str], out: Path) -> dict:
    cmd = [*prefix, sys.executable, "-m", "femcell", *run, "--out", str(out)]
    row = timed_run(cmd, tree_env(tree))
    if row["returncode"] != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{row['stderr']}")
    summary = json.loads((out / "summary.json").read_text())
    del row["stdout"], row["stderr"]
    row.update(
        run_wall_s=summary["wall_s"],
        steps=summary["steps"],
        slab_dofs=summary.get("slab_dofs"),
        film_nodes=summary.get("film_nodes"),
        setup_s={k: round(v, 3) for k, v in summary.get("setup_s", {}).items()},
    )
    return row


def measure(tree: Path, label: str, run: list[str], np_: int, repeat: int, tmp: Path) -> dict:
    warm = tmp / f"{label}-warm"
    one_run(tree, [], run, warm)
    ref = series(warm)
    runs = {"serial": [], f"mpirun -n {np_}": []}
    for k in range(repeat):
        for key, prefix in (("serial", []), (f"mpirun -n {np_}", [*MPIRUN, "-n", str(np_)])):
            out = tmp / f"{label}-{k}-{len(runs[key])}-{key[:6]}"
            row = one_run(tree, prefix, run, out)
            row["series_difference"] = difference(series(out), ref)
            runs[key].append(row)
            print(f"  {label} {key}: {row['wall_s']:.1f} s", file=sys.stderr, flush=True)
    return runs


def table_row(tree: str, h: float, runs: dict) -> dict:
    (serial, parallel) = runs.values()
    med = lambda rows, key: sorted(r[key] for r in rows)[len(rows) // 2]  # noqa: E731
    row = dict(tree=tree, h_surface=h, slab_dofs=serial[0]["slab_dofs"])
    row.update(film_nodes=serial[0]["film_nodes"], steps=serial[0]["steps"])
    for name, rows in (("serial", serial), ("2 ranks", parallel)):
        row[f"{name} wall s"] = med(rows, "wall_s")
        row[f"{name} CPU s"] = med(rows, "cpu_s")
        setup = rows[0]["setup_s"]
        row[f"{name} factor+compliance s"] = round(
            setup.get("factor", 0) + setup.get("compliance", 0), 3
        )
    row["2 ranks / serial (wall)"] = ratio(
        [r["wall_s"] for r in serial], [r["wall_s"] for r in parallel]
    )
    diffs = [r["series_difference"] for r in parallel]
    row["series diff"] = None if None in diffs else max(diffs)
    return row


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="two-phase")
    ap.add_argument("--h", type=float, action="append", default=[])
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--np", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--base", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    trees = {"now": ROOT} if args.base is None else {"before": args.base, "now": ROOT}
    result = Result("mpi_vs_serial", trees, argv)
    table, details = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for h in args.h or [0.2, 0.1, 0.05]:
            run = ["run", args.scene, "--quiet", "--set", f"numerics.h_surface={h}"]
            run += [a for s in args.set for a in ("--set", s)]
            for label, tree in trees.items():
                runs = measure(tree, f"{label}-{h}", run, args.np, args.repeat, Path(tmp))
                table.append(table_row(label, h, runs))
                details.append(dict(tree=label, h_surface=h, runs=runs))
                print(json.dumps(table[-1]), flush=True)
    title = f"{args.scene}: serial against mpirun -n {args.np} (medians of {args.repeat})"
    notes = (
        "Whole command (python -m femcell run ...), mesh cached and kernels compiled by a"
        " serial warm-up; CPU s sums both ranks (Open MPI polls while a rank waits, so CPU"
        " beyond 2x the wall means waiting); factor+compliance: the run's own set-up phases"
        " (rank 0); series diff: largest parallel - serial difference over the columns."
    )
    out = result.write(args.out, title, table, notes=notes, sets=args.set, runs=details)
    print(out)
    return table


if __name__ == "__main__":
    main()
