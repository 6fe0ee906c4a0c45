"""The choke time at the default numerics against the converged one (issue 24's accuracy aim).

Three threshold chokes (the gap crossing stopping.b_choke): single-phase at Q0 = 29, the bundled
``choke`` scene (incompressible gas, Rinit = 0.5) and its Rinit = 10 variant (paper Fig. 7). Each
tree given with ``--root`` runs every case at the default numerics; the reference is the first
root's BDF2 at a tight step_tol (``--ref-step-tol``, default 2e-5) on the same mesh. Each run is
a fresh process with that tree first on PYTHONPATH, started in a neutral directory; the file
records the choke time, its error against the reference, the accepted steps and the CPU time.

    python benchmarks/choke_accuracy.py --root /work/wt/speed --root /work/base
        [--case single-phase-Q29] [--set numerics.h_surface=0.2] [--ref-step-tol 2e-5]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from meta import Result, timed_run, tree_env  # noqa: E402

CASES = {
    "single-phase-Q29": ("single-phase", ["injection.Q0=29"]),
    "choke": ("choke", []),
    "choke-Rinit10": ("choke", ["bubble.Rinit=10"]),
}
#: The worker run in each tree: one in-memory run, its end as one JSON line.
WORKER = """
import json, sys, time
import femcell
name, *sets = sys.argv[1:]
t0 = time.process_time()
result = femcell.run(femcell.load_scene(name, tuple(sets)), None, progress=False)
if isinstance(result, dict):  # femcell before the RunResult (issue 21): the summary dict
    series, outcome = result["series"], result["outcome"]
else:
    series, outcome = result.series, result.outcome
print(json.dumps(dict(outcome=outcome, t=float(series["t"][-1]),
    b_min=float(series["b_min"][-1]), steps=len(series["t"]), cpu_s=time.process_time() - t0,
    femcell=femcell.__file__)))
"""


def run_case(root: Path, scene: str, sets: list[str]) -> dict:
    """One run of ``scene`` with ``sets`` in the tree ``root``: its end (outcome, choke time,
    steps, CPU seconds) and the process's wall and CPU seconds."""
    done = timed_run([sys.executable, "-c", WORKER, scene, *sets], tree_env(root))
    if done["returncode"] != 0:
        raise RuntimeError(f"{scene} {sets} in {root} failed:\n{done['stderr']}")
    end = json.loads(done["stdout"].strip().splitlines()[-1])
    if not end["femcell"].startswith(str(root)):
        raise RuntimeError(f"{root}: the worker imported {end['femcell']}")
    return {**end, "wall_s": done["wall_s"], "process_cpu_s": done["cpu_s"]}


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", action="append", type=Path, required=True)
    parser.add_argument("--case", action="append", choices=tuple(CASES))
    parser.add_argument("--set", action="append", default=[], dest="sets")
    parser.add_argument("--ref-step-tol", type=float, default=2e-5)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    roots = [r.resolve() for r in args.root]
    result = Result("choke_accuracy", {f"root{i}": r for i, r in enumerate(roots)}, argv)
    rows, details = [], {}
    for case in args.case or CASES:
        scene, sets = CASES[case]
        sets = [*sets, *args.sets]
        ref = run_case(roots[0], scene, [*sets, f"numerics.step_tol={args.ref_step_tol!r}"])
        details[case] = {"reference": ref}
        for i, root in enumerate(roots):
            run = run_case(root, scene, sets)
            details[case][f"root{i}"] = run
            error = (run["t"] - ref["t"]) / ref["t"]
            rows.append(
                dict(
                    case=case,
                    tree=f"root{i}",
                    outcome=run["outcome"],
                    t_choke=round(run["t"], 5),
                    t_reference=round(ref["t"], 5),
                    error_pct=round(100 * error, 2),
                    steps=run["steps"],
                    cpu_s=round(run["cpu_s"], 1),
                )
            )
            print(rows[-1], flush=True)
    notes = (
        f"Reference: root0's BDF2 at numerics.step_tol = {args.ref_step_tol:g} on the same mesh"
        f" (sets: {args.sets or 'none'}). The aim (issue 24): |error| <= 1% at the default."
    )
    return result.write(
        args.out, "Choke time at the default numerics", rows, notes=notes, runs=details
    )


if __name__ == "__main__":
    print(main())
