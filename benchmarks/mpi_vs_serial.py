"""The same run serially and under ``mpirun -n 2``: identical series, both times.

Runs ``python -m femcell run SCENE --out DIR --quiet`` (with ``--set`` overrides) once
serially and once as ``mpirun -n NP`` (after one untimed serial run that meshes into the
cache and compiles the forms), alternately ``--repeat`` times. Wall seconds of the whole
command, CPU seconds of all its processes (``getrusage(RUSAGE_CHILDREN)``: mpirun's ranks are
its children, so both ranks' CPU is summed) and the run's own ``wall_s`` (summary.json). The
series (``series.csv``) of every parallel run is compared with the serial one column by column
(largest difference relative to the column's largest magnitude).

    python benchmarks/mpi_vs_serial.py --scene two-phase --set numerics.integrator=be \\
        [--np 2] [--repeat 1]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd: list[str], out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    summary = json.loads((out / "summary.json").read_text())
    return dict(wall=wall, cpu=cpu, run_wall=summary["wall_s"], steps=summary["steps"])


def series(out: Path) -> dict[str, np.ndarray]:
    with open(out / "series.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def difference(a: dict, b: dict) -> float:
    """Largest column difference relative to the column's magnitude (inf if lengths differ)."""
    if a.keys() != b.keys() or len(a["t"]) != len(b["t"]):
        return float("inf")
    return max(float(np.abs(a[k] - b[k]).max() / max(np.abs(b[k]).max(), 1e-300)) for k in a)


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="two-phase")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--np", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)
    run = [sys.executable, "-m", "femcell", "run", args.scene, "--quiet"]
    run += [a for s in args.set for a in ("--set", s)]
    mpi = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-n", str(args.np)]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        timed([*run, "--out", str(tmp / "warm")], tmp / "warm")
        ref = series(tmp / "warm")
        for k in range(args.repeat):
            for label, prefix in (("serial", []), (f"mpirun -n {args.np}", mpi)):
                out = tmp / f"{k}-{len(rows)}"
                row = timed([*prefix, *run, "--out", str(out)], out)
                row.update(label=label, diff=difference(series(out), ref))
                rows.append(row)
                print(f"  {label}: {row['wall']:.1f} s", file=sys.stderr)
    load = os.getloadavg()
    print(f"{args.scene} {' '.join(args.set)}; load average after {load[0]:.1f} {load[1]:.1f}")
    head = f"{'run':12s} {'wall s':>7s} {'CPU s':>7s} {'run wall_s':>10s} {'steps':>5s}"
    print(f"{head}  series diff")
    for r in rows:
        print(
            f"{r['label']:12s} {r['wall']:7.2f} {r['cpu']:7.2f} {r['run_wall']:10.2f}"
            f" {r['steps']:5d}  {r['diff']:.1e}"
        )
    return rows


if __name__ == "__main__":
    main()
