"""Start-up of a run: what it imports and what each piece costs, before and now.

Three measurements, each a fresh process, the trees (``--base`` and this one) alternated
``--repeat`` times:

* ``imports``: ``python -X importtime -m femcell run SCENE ... --set stopping.t_end=T`` (a run
  of a few steps, its mesh cached and forms compiled by a warm-up run): the cumulative import
  time of the heavy modules (gmsh, mpi4py.MPI, dolfinx, ...; 0 = not imported) and the whole
  process's wall and CPU seconds.
* ``mpi``: ``from mpi4py import MPI`` alone, with Open MPI's defaults and with
  :data:`femcell.mpi_start.SERIAL_DEFAULTS` (what a serial ``femcell run`` sets).
* ``jit``: cProfile of the same short run: the cumulative time in dolfinx's form compiler
  (``ffcx_jit``: cache lookups when the kernels are compiled) and the number of calls.

    python benchmarks/startup.py --base /work/base [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import pstats
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from meta import NEUTRAL_DIR, ROOT, Result, ratio, timed_run, tree_env  # noqa: E402

MODULES = (
    "gmsh",
    "mpi4py.MPI",
    "petsc4py.PETSc",
    "dolfinx",
    "ufl",
    "pkg_resources",
    "femcell.io.export",
    "femcell.io.fields",
    "meshio",
    "h5py",
    "matplotlib",
    "pyvista",
    "scipy.sparse",
)
SYSTEM_PYTHON = "/usr/bin/python3"


def import_times(stderr: str) -> dict[str, float]:
    """Cumulative seconds of each of MODULES in ``-X importtime`` output (0: not imported)."""
    found = {}
    for line in stderr.splitlines():
        m = re.match(r"import time:\s+\d+ \|\s+(\d+) \|(\s*)(\S+)$", line)
        if m and m.group(3) in MODULES and m.group(3) not in found:
            found[m.group(3)] = int(m.group(1)) / 1e6
    return {name: round(found.get(name, 0.0), 4) for name in MODULES}


def run_cmd(scene: str, out: Path, t_end: float) -> list[str]:
    return [
        *("-m", "femcell", "run", scene, "--out", str(out), "--quiet"),
        *("--set", f"stopping.t_end={t_end}"),
    ]


def imports(tree: Path, scene: str, t_end: float, out: Path) -> dict:
    cmd = [sys.executable, "-X", "importtime", *run_cmd(scene, out, t_end)]
    row = timed_run(cmd, tree_env(tree), keep=0)
    if row["returncode"] != 0:
        raise RuntimeError(row["stderr"])
    row["imports_s"] = import_times(row.pop("stderr"))
    del row["stdout"]
    return row


def mpi_init(serial_defaults: bool) -> float:
    """Wall seconds of ``from mpi4py import MPI`` in a fresh system Python."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("OMPI_MCA_")}
    if serial_defaults:
        sys.path.insert(0, str(ROOT))
        from femcell.mpi_start import SERIAL_DEFAULTS

        env.update(SERIAL_DEFAULTS)
    code = "import time; t = time.perf_counter(); from mpi4py import MPI;"
    code += "print(time.perf_counter() - t)"
    done = subprocess.run([SYSTEM_PYTHON, "-c", code], env=env, capture_output=True, text=True)
    return round(float(done.stdout.split()[-1]), 4)


def jit(tree: Path, label: str, scene: str, t_end: float, tmp: Path) -> dict:
    prof, out = tmp / f"jit-{label}.prof", tmp / f"jit-run-{label}"
    cmd = [sys.executable, "-m", "cProfile", "-o", str(prof), *run_cmd(scene, out, t_end)]
    subprocess.run(cmd, env=tree_env(tree), cwd=NEUTRAL_DIR, check=True, capture_output=True)
    stats = pstats.Stats(str(prof)).stats
    calls = [(v[0], v[3]) for k, v in stats.items() if k[2] == "ffcx_jit"]
    return dict(
        ffcx_jit_calls=sum(c for c, _ in calls), ffcx_jit_s=round(sum(t for _, t in calls), 4)
    )


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, default=None)
    ap.add_argument("--scene", default="two-phase")
    ap.add_argument("--t-end", type=float, default=0.002)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    trees = {"now": ROOT} if args.base is None else {"before": args.base, "now": ROOT}
    result = Result("startup", trees, argv)
    runs = {label: [] for label in trees}
    mpi = {"default": [], "serial_defaults": []}
    jits = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, tree in trees.items():  # warm-up: meshes cached, kernels compiled
            imports(tree, args.scene, args.t_end, tmp / f"warm-{label}")
        for k in range(args.repeat):
            for label, tree in trees.items():
                runs[label].append(imports(tree, args.scene, args.t_end, tmp / f"{label}-{k}"))
            for key in mpi:
                mpi[key].append(mpi_init(key == "serial_defaults"))
            time.sleep(0.1)
        for label, tree in trees.items():
            jits[label] = jit(tree, label, args.scene, args.t_end, tmp)
    summary = {}
    for label, rows in runs.items():
        med = sorted(rows, key=lambda r: r["wall_s"])[len(rows) // 2]
        summary[label] = dict(wall_s=med["wall_s"], cpu_s=med["cpu_s"], imports_s=med["imports_s"])
        print(f"{label}: whole run {med['wall_s']:.2f} s wall {med['cpu_s']:.2f} s CPU; imports:")
        print("   " + ", ".join(f"{m} {t:.2f}" for m, t in med["imports_s"].items() if t))
    if "before" in trees:
        for key in ("wall_s", "cpu_s"):
            before = [r[key] for r in runs["before"]]
            summary[f"ratio_{key}"] = ratio(before, [r[key] for r in runs["now"]])
    summary["mpi_init_s"] = {k: sorted(v)[len(v) // 2] for k, v in mpi.items()}
    wall, cpu = summary.get("ratio_wall_s"), summary.get("ratio_cpu_s")
    print(f"ratio (now / before): {wall} wall, {cpu} CPU")
    print(f"MPI init: {summary['mpi_init_s']}; JIT: {jits}")
    table = []
    for label in trees:
        row = dict(tree=label, **{k: v for k, v in summary[label].items() if k != "imports_s"})
        row.update({f"import {m} s": t for m, t in summary[label]["imports_s"].items()})
        row.update(jits[label])
        table.append(row)
    table.append(
        dict(
            tree="from mpi4py import MPI alone",
            **{f"{k} s": v for k, v in summary["mpi_init_s"].items()},
        )
    )
    title = f"Start-up: a {args.scene} run of t_end = {args.t_end} (medians), imports, MPI, JIT"
    notes = (
        "Whole process (python -X importtime -m femcell run ...), mesh and kernels cached;"
        " import columns: cumulative import seconds (0: not imported); ffcx_jit: the form"
        " compiler's calls and seconds (cache lookups); the last row: MPI initialisation with"
        " Open MPI's defaults and with femcell.mpi_start.SERIAL_DEFAULTS."
    )
    out = result.write(
        args.out, title, table, notes=notes, runs=runs, mpi_init=mpi, summary=summary
    )
    print(out)
    return summary


if __name__ == "__main__":
    main()
