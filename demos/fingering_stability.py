"""Beyond the paper (issue 23): does the confined slab stabilise or destabilise the front?

For ``two-phase`` and ``two-phase-st`` (Q0 = Rout = 20) the azimuthal growth rates sigma_n of
the front R + zeta cos(n theta) are computed at R = 5, 10, 15 by the three models of
:mod:`femcell.stability` at the same flux: the soft slab linearised about the computed run
(full), the travelling-wave front laws on a rigid outer region (reduced), and the rigid cell
(closed form). Draws sigma_n against n per R and the most unstable and neutral modes against
R (``<scene>/stability.png``), writes ``<scene>/stability.csv`` and ``report.json`` (the
table, the front laws' slopes and critical modes, the checks' numbers) under --out.

    python demos/fingering_stability.py [--fast] [--out out/fingering_stability]

Ends with asserts that answer the physical question from the computed numbers (see
docs/guide/stability.md): the slab destabilises fast fronts at every wavelength (R = 5, 10:
sigma_full > sigma_rigid), the excess saturating at short waves, because the front's pressure
drop falls with its speed (dp_front' < 0: the slab opens the gap ahead of a faster front),
which the front laws show as q_front' + K_n dp_front' -> 0 (ill-posed above n* ~ R q' / |dp'|);
near the rim (R = 15 of 20) it instead damps the longest waves (n = 2) below the rigid cell.
``--fast``: h = 0.2, modes 2, 4, 8, radii 5, 15, coarse travelling-wave strip.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from pathlib import Path

from common import demo_parser, finish_args

import femcell

SCENES = ("two-phase", "two-phase-st")
MODELS = ("full", "reduced", "rigid")


def compute(name: str, args) -> dict:
    """The three models' results for one scene (amplification for the closed forms)."""
    scene = femcell.load_scene(name, [f"numerics.h_surface={args.h}"])
    modes, radii = (
        ((2, 4, 8), (5.0, 15.0)) if args.fast else ((2, 3, 4, 6, 8, 12), (5.0, 10.0, 15.0))
    )
    refine = 0.25 if args.fast else 0.5
    out, seconds = {}, {}
    for model in MODELS:
        t0 = time.perf_counter()
        out[model] = femcell.stability(scene, modes, R=radii, model=model, refine=refine,
                               amplification=model != "full")  # fmt: skip
        seconds[model] = time.perf_counter() - t0
    femcell.save_stability(args.out / name, scene, out, title=f"{name} (Q0 = Rout = 20)")
    return {"scene": scene, "results": out, "seconds": seconds}


def table(runs: dict) -> dict:
    """sigma_n per scene, model and R (the issue's Show table), with the front laws' slopes."""
    out = {}
    for name, run in runs.items():
        res = run["results"]
        out[name] = {
            "n": res["full"].n,
            "R": res["full"].R,
            **{m: {"sigma": res[m].sigma, "Rdot": res[m].Rdot, "t": res[m].t} for m in MODELS},
            "reduced_slopes": res["reduced"].notes["slopes"],
            "reduced_critical_n": res["reduced"].notes["critical_n"],
            "seconds": run["seconds"],
        }
    return out


def check(runs: dict) -> dict:
    """The physical answer, asserted on the computed numbers (module docstring)."""
    found = {}
    for name, run in runs.items():
        full, rigid = run["results"]["full"], run["results"]["rigid"]
        reduced = run["results"]["reduced"]
        n, R = full.n, full.R
        ratio = [[f / r for f, r in zip(full.sigma[i], rigid.sigma[i])] for i in range(len(R))]
        found[name] = {"full_over_rigid": ratio}
        fast = [i for i, r in enumerate(R) if r <= 10.0]
        for i in fast:  # fast fronts: destabilised at every wavelength, saturating at short
            assert min(ratio[i]) > 1.0, (name, R[i], ratio[i])
            assert ratio[i][-1] < max(ratio[i]), (name, R[i], ratio[i])
        near_rim = R.index(15.0)
        assert ratio[near_rim][0] < 1.0, (name, ratio[near_rim])  # n = 2 damped near the rim
        slopes = reduced.notes["slopes"]
        assert all(ddp < 0 for _, _, ddp in slopes), slopes  # the mechanism's sign
        critical = reduced.notes["critical_n"]
        assert all(a < b for a, b in zip(critical, critical[1:])), critical
        ill = [s is None for s in reduced.sigma[0]]
        assert any(ill) and all(n[j] > critical[0] for j, bad in enumerate(ill) if bad)
        found[name]["critical_n"] = critical
    return found


def provenance(args) -> dict:
    """When, where and from which commit the numbers come (benchmarks/results convention)."""
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, cwd=Path(__file__).parent).stdout.strip()  # fmt: skip
    return {
        "commit": commit,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": platform.node(),
        "cores": len(os.sched_getaffinity(0)),
        "load": open("/proc/loadavg").read().split()[:3],
        "h_surface": args.h,
        "fast": bool(args.fast),
    }


def main(argv=None) -> None:
    ap = demo_parser(__doc__, "out/fingering_stability")
    args = finish_args(ap, argv)
    meta = provenance(args)
    runs = {name: compute(name, args) for name in SCENES}
    report = {"source": meta, "table": table(runs)}
    (args.out / "report.json").write_text(json.dumps(report, indent=1))  # kept if a check fails
    report["checks"] = check(runs)
    (args.out / "report.json").write_text(json.dumps(report, indent=1))
    for name in SCENES:
        print(f"{name}: {args.out / name / 'stability.png'}")
    print(f"report: {args.out / 'report.json'}; checks passed")


if __name__ == "__main__":
    main()
