"""First build of the reduced model's travelling-wave front table, before and after, paired.

Times ``femcell.studies.reduced_tables.front_table(Gamma, C)`` (the table a cold cache makes
``femcell run two-phase-st --model reduced`` build; no cache: ``cache_dir=None``) in fresh
processes, alternating a baseline tree (``--base``, e.g. a git worktree of main before the
change) and this tree, ``--repeat`` times each, so that the machine's other load affects both
alike. Wall time from time.perf_counter around the process (imports included) and the build
time the table records; the tables of the two trees are compared column by column (the
largest relative and absolute differences of Rdot, q, dp, b_min). Writes
``benchmarks/results/front_table_build.json``.

    python benchmarks/front_table_build.py --base /tmp/femcell-main [--repeat 1] [--threads 1]
    python benchmarks/front_table_build.py --base . --base-threads 1 --threads 2 --out X.json
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from meta import ROOT, Result, ratio, timed_run, tree_env  # noqa: E402

#: The table of the two-phase-st scene (bubble.Gamma = 1, bubble.C = 0.1 / 12).
GAMMA, C = 1.0, 0.1 / 12

BUILD = """
import json, sys, time
import numpy as np
from femcell.studies.reduced_tables import front_table
t0 = time.perf_counter()
table = front_table({Gamma!r}, {C!r}, cache_dir=None, quiet=True)
seconds = time.perf_counter() - t0
np.savez(sys.argv[1], Rdot=table.Rdot, q=table.q, dp=table.dp, b_min=table.b_min)
print(json.dumps(dict(build_s=seconds, recorded_s=table.build_seconds, rows=int(table.Rdot.size))))
"""


def build_once(tree: Path, out: Path, threads: str) -> dict:
    env = tree_env(tree, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads)
    code = BUILD.format(Gamma=GAMMA, C=C)
    run = timed_run([sys.executable, "-c", code, str(out)], env, keep=2000)
    if run["returncode"] != 0:
        raise SystemExit(f"the build in {tree} failed:\n{run['stderr']}")
    measured = json.loads(run["stdout"].strip().splitlines()[-1])
    return dict(wall_s=run["wall_s"], cpu_s=run["cpu_s"], peak_mb=run["peak_mb"], **measured)


def differences(before: Path, after: Path) -> dict:
    """The largest relative and absolute differences of the tables' columns."""
    out = {}
    with np.load(before) as a, np.load(after) as b:
        for key in ("Rdot", "q", "dp", "b_min"):
            if a[key].shape != b[key].shape:
                out[key] = dict(shape_before=a[key].shape, shape_after=b[key].shape)
                continue
            diff = np.abs(a[key] - b[key])
            rel = diff / np.maximum(np.abs(a[key]), np.finfo(float).tiny)
            out[key] = dict(max_rel=float(rel.max()), max_abs=float(diff.max()))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="the tree before the change")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--threads", default="1", help="BLAS threads of each build (2: both cores)")
    ap.add_argument(
        "--base-threads", default=None, help="BLAS threads of the baseline's builds (--threads)"
    )
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    args.base = args.base.resolve()  # the builds start in a neutral directory
    result = Result("front_table_build", {"before": args.base, "after": ROOT}, argv)
    runs = {"before": [], "after": []}
    with tempfile.TemporaryDirectory() as tmp:
        tables = {label: Path(tmp) / f"{label}.npz" for label in runs}
        threads = {"before": args.base_threads or args.threads, "after": args.threads}
        for _ in range(args.repeat):
            for label, tree in (("before", args.base), ("after", ROOT)):
                runs[label].append(build_once(tree, tables[label], threads[label]))
                print(label, runs[label][-1], flush=True)
        diffs = differences(tables["before"], tables["after"])
    walls = {label: [r["wall_s"] for r in rs] for label, rs in runs.items()}
    rows = [
        dict(
            tree=label,
            median_wall_s=sorted(w)[len(w) // 2],
            median_build_s=sorted(r["build_s"] for r in runs[label])[len(w) // 2],
            runs=len(w),
        )
        for label, w in walls.items()
    ]
    path = result.write(
        args.out,
        "Front table (two-phase-st: Gamma 1, C 0.1/12), first build, paired",
        rows,
        notes=f"after/before wall ratio {ratio(walls['before'], walls['after'])};"
        f" BLAS threads {threads}; loaded shared machine (see load)",
        runs=runs,
        wall_ratio=ratio(walls["before"], walls["after"]),
        table_differences=diffs,
    )
    print(path)
    print(json.dumps(diffs, indent=1))


if __name__ == "__main__":
    main()
