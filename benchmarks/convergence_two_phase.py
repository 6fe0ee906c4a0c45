"""Self-convergence of the two-phase runs under mesh and time-step refinement.

For each scene (default: ``two-phase`` and ``two-phase-st``, paper Fig. 5) runs the mesh
sequence h_surface = 0.2, 0.1, 0.05 at the default step tolerance, and the step tolerances
5e-3, 1e-3 at h_surface = 0.1 (each sequence as one ``femcell sweep`` on two workers), then
prints the largest differences of R(t), p_b(t) and b_min(t) between successive refinements
(on a common time grid, relative to the range of the finest run) and of the escape time, with
the observed ratio of successive differences. Also writes convergence.json and a plot.

    python benchmarks/convergence_two_phase.py [--out out/convergence] [--reuse]
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import femcell

QUANTITIES = ("R", "p_b", "b_min")


def sweep(scene: str, param: str, values: list[str], out: Path, fixed: list[str], reuse: bool):
    if not (reuse and (out / "sweep.csv").is_file()):
        cmd = [
            sys.executable,
            "-m",
            "femcell",
            "sweep",
            scene,
            "--param",
            param,
            "--values",
            ",".join(values),
            "--out",
            str(out),
            "--workers",
            "2",
        ]
        for f in fixed:
            cmd += ["--set", f]
        subprocess.run(cmd, check=True)
    with open(out / "sweep.csv", newline="") as fh:  # the sweep names the run directories
        dirs = {float(row["value"]): row["dir"] for row in csv.DictReader(fh)}
    return [femcell.load(dirs[float(v)]) for v in values]


def differences(runs) -> dict:
    """Max differences of each quantity between successive runs, on a common time grid."""
    t_end = min(r.series["t"][-1] for r in runs)
    grid = np.linspace(0.0, t_end, 2001)[1:]
    finest = runs[-1].series
    out = {}
    for q in QUANTITIES:
        curves = [np.interp(grid, r.series["t"], r.series[q]) for r in runs]
        scale = np.ptp(np.interp(grid, finest["t"], finest[q])) or 1.0
        out[q] = [float(np.abs(a - b).max() / scale) for a, b in zip(curves, curves[1:])]
    ends = [float(r.series["t"][-1]) for r in runs]
    out["t_final"] = [abs(a - b) / ends[-1] for a, b in zip(ends, ends[1:])]
    out["outcomes"] = [r.summary["outcome"] for r in runs]
    out["wall_s"] = [r.summary.get("wall_s") for r in runs]
    out["steps"] = [r.summary.get("steps") for r in runs]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="two-phase,two-phase-st")
    ap.add_argument("--h", default="0.2,0.1,0.05")
    ap.add_argument("--tols", default="5e-3,1e-3")
    ap.add_argument("--out", type=Path, default=Path("out/convergence"))
    ap.add_argument("--reuse", action="store_true", help="reuse finished sweeps in --out")
    args = ap.parse_args(argv)
    hs, tols = args.h.split(","), args.tols.split(",")
    report = {}
    for scene in args.scenes.split(","):
        mesh = sweep(scene, "numerics.h_surface", hs, args.out / scene / "mesh", [], args.reuse)
        step = sweep(
            scene,
            "numerics.step_tol",
            tols,
            args.out / scene / "step",
            ["numerics.h_surface=0.1"],
            args.reuse,
        )
        report[scene] = {"mesh": differences(mesh), "step": differences(step)}
    (args.out / "convergence.json").write_text(json.dumps(report, indent=2))

    print(
        f"\nlargest differences between successive refinements (relative to the range of the"
        f" finest run); mesh h = {args.h}, step_tol = {args.tols} at h = 0.1"
    )
    head = f"{'scene':14s} {'study':5s} " + " ".join(f"{q:>22s}" for q in (*QUANTITIES, "t_final"))
    print(head)
    for scene, studies in report.items():
        for study, d in studies.items():
            cells = []
            for q in (*QUANTITIES, "t_final"):
                vals = d[q]
                ratio = f" ({vals[0] / vals[1]:.1f}x)" if len(vals) > 1 and vals[1] > 0 else ""
                cells.append(" ".join(f"{v:.1e}" for v in vals) + ratio)
            print(f"{scene:14s} {study:5s} " + " ".join(f"{c:>22s}" for c in cells))
        for study, d in studies.items():
            print(
                f"  {scene} {study}: outcomes {d['outcomes']}, steps {d['steps']}, wall "
                + ", ".join(f"{w:.0f} s" for w in d["wall_s"] if w is not None)
            )
    return report


if __name__ == "__main__":
    main()
