"""Convergence of the soft cell's frozen-base growth rates in h_surface and in the time step.

sigma_n at R = 5, 10, 15 (n = 2, 4, 8, 12) for a scene at numerics.h_surface 0.2 and 0.1
(default step_tol) and at step_tol 5e-3 and 1.25e-3 (h 0.2): the base run and the mode slabs
change with h, the base state's rates with the step. Writes
benchmarks/results/stability_convergence_<scene>.json with the rates and their differences.

    .venv/bin/python benchmarks/stability_convergence.py [--scene two-phase-st]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import femcell

sys.path.insert(0, str(Path(__file__).resolve().parent))
from meta import short_source  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "h0.2": ["numerics.h_surface=0.2"],
    "h0.1": ["numerics.h_surface=0.1"],
    "h0.2_tol1.25e-3": ["numerics.h_surface=0.2", "numerics.step_tol=1.25e-3"],
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="two-phase-st")
    p.add_argument("--modes", type=int, nargs="+", default=[2, 4, 8, 12])
    p.add_argument("--R", type=float, nargs="+", default=[5.0, 10.0, 15.0])
    args = p.parse_args()
    out = {"scene": args.scene, "modes": args.modes, "R": args.R, "cases": {}}
    for name, overrides in CASES.items():
        t0 = time.perf_counter()
        r = femcell.stability(femcell.load_scene(args.scene, overrides), args.modes, R=args.R)
        out["cases"][name] = {"sigma": r.sigma, "Rdot": r.Rdot, "t": r.t,
                              "wall_s": time.perf_counter() - t0}  # fmt: skip
        print(name, np.round(r.sigma, 4).tolist(), flush=True)
    s = {k: np.array(v["sigma"]) for k, v in out["cases"].items()}
    out["relative_change"] = {
        "h 0.2 -> 0.1": (np.abs(s["h0.1"] - s["h0.2"]) / np.abs(s["h0.1"])).tolist(),
        "step_tol 5e-3 -> 1.25e-3": (
            np.abs(s["h0.2_tol1.25e-3"] - s["h0.2"]) / np.abs(s["h0.2"])
        ).tolist(),
    }
    out["source"] = short_source()
    path = ROOT / f"benchmarks/results/stability_convergence_{args.scene}.json"
    path.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
