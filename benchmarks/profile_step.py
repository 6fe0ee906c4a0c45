"""Where a step's time goes: cProfile of a scene's stepping, per tree, with call counts.

For each tree (``--base`` and this one) a fresh process builds the scene's model (outside the
profile), then steps it to its end under cProfile. Recorded: the stepping's wall and CPU
seconds, steps and Newton iterations, and per Newton iteration the number of slab
back-substitutions (``KSP.solve``; multi-column ``Mat.matSolve`` counted apart), FEM vector
assemblies (``assemble_vector``), singular tail integrals and cut-off polynomial evaluations
(``_smoothstep``); plus the functions with the most own time. Call counts do not depend on the
machine's load; times do.

    python benchmarks/profile_step.py --base /work/base --scene two-phase-st \\
        --set stopping.t_end=3 [--set numerics.solver=...]
"""

from __future__ import annotations

import argparse
import json
import pstats
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from meta import NEUTRAL_DIR, ROOT, Result, tree_env  # noqa: E402

#: (label, function name in cProfile's key) of the counted calls
COUNTED = (
    ("back-substitutions", "<method 'solve' of 'petsc4py.PETSc.KSP' objects>"),
    ("multi-column solves", "<method 'matSolve' of 'petsc4py.PETSc.Mat' objects>"),
    ("assemble_vector", "<built-in method dolfinx.cpp.fem.assemble_vector>"),
    ("tail_integrals", "tail_integrals"),  # before 2026-12-22: the film's quadrature of g
    ("tail_moments", "tail_moments"),  # since: its moments (femcell.physics.singular_moments)
    ("_smoothstep", "_smoothstep"),
)

# The worker: run in a fresh process with the tree on PYTHONPATH; prints one JSON line.
WORKER = r"""
import cProfile, json, pstats, sys, time
import femcell
try:  # the step engine's module before and after the front-door refactor (issue 21)
    from femcell.stepping.stepper import Stepper
except ImportError:
    from femcell.stepping.engine import Stepper
scene = femcell.load_scene(sys.argv[1], sys.argv[3:])
model = femcell.Model.from_scene(scene)
stepper = Stepper(model)
stepper.start()
profile = cProfile.Profile()
w0, c0 = time.perf_counter(), time.process_time()
profile.enable()
result = stepper.run()
profile.disable()
wall, cpu = time.perf_counter() - w0, time.process_time() - c0
profile.dump_stats(sys.argv[2])
print(json.dumps(dict(wall=wall, cpu=cpu, steps=result.steps,
                      its=int(result.series["its"].sum()), outcome=result.outcome,
                      dofs=model.slab.num_dofs, N=model.film.N, femcell=femcell.__file__)))
"""


def profile_tree(tree: Path, scene: str, sets: list[str], prof: Path, top: int) -> dict:
    cmd = [sys.executable, "-c", WORKER, scene, str(prof), *sets]
    done = subprocess.run(cmd, env=tree_env(tree), cwd=NEUTRAL_DIR, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-3000:])
    row = json.loads(done.stdout.strip().splitlines()[-1])
    if not Path(row.pop("femcell")).resolve().is_relative_to(tree.resolve()):
        raise RuntimeError(f"the worker imported another femcell than {tree}'s")
    stats = pstats.Stats(str(prof)).stats

    def calls(name: str) -> int:
        return sum(v[1] for k, v in stats.items() if k[2] == name)

    for label, name in COUNTED:
        row[f"{label} per Newton it"] = round(calls(name) / max(row["its"], 1), 2)
        row[f"{label} calls"] = calls(name)
    own = sorted(stats.items(), key=lambda kv: -kv[1][2])[:top]
    row["top_own_time"] = [
        dict(function=f"{Path(k[0]).name}:{k[1]}({k[2]})", calls=v[1], own_s=round(v[2], 3))
        for k, v in own
    ]
    return row


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, default=None)
    ap.add_argument("--scene", default="two-phase")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--top", type=int, default=12)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    trees = {"now": ROOT} if args.base is None else {"before": args.base, "now": ROOT}
    result = Result("profile_step", trees, argv)
    rows = []
    for label, tree in trees.items():
        row = dict(
            tree=label,
            **profile_tree(tree, args.scene, args.set, Path(f"/tmp/{label}.prof"), args.top),
        )
        rows.append(row)
        counts = ", ".join(f"{k} {row[f'{k} per Newton it']}" for k, _ in COUNTED)
        print(
            f"{label}: stepping {row['wall']:.2f} s wall {row['cpu']:.2f} s CPU, {row['steps']}"
            f" steps, {row['its']} Newton its; per iteration: {counts}",
            flush=True,
        )
    table = [{k: v for k, v in r.items() if k != "top_own_time"} for r in rows]
    title = f"cProfile of the stepping: {args.scene} {' '.join(args.set)}"
    notes = (
        "Stepping only (the model built outside the profile); per Newton iteration: calls of"
        " the slab back-substitution (KSP.solve), multi-column solves (Mat.matSolve), FEM vector"
        " assemblies, singular tail integrals and cut-off polynomial evaluations; wall and CPU"
        " under cProfile (inflated by it); details: the functions with the most own time."
    )
    out = result.write(
        args.out,
        title,
        table,
        notes=notes,
        top_own_time={r["tree"]: r["top_own_time"] for r in rows},
    )
    print(out)
    return rows


if __name__ == "__main__":
    main()
