"""Benchmark of the factored slab operator: size, set-up and back-substitution cost, 1 and 2 ranks.

For every bottom element size ``h_surface`` (and factorisation, and rank count) a fresh worker
process meshes the slab, builds :class:`femcell.fem.slab.Slab` (assembly + MUMPS factorisation) and
times back-substitutions of a realistic right-hand side, the bottom pressure of a point injection
in a rigid cell, p = ln(Rout / max(r, 1)). Serial workers are plain ``python`` processes; workers
with R > 1 ranks run under ``mpirun -n R``. Each worker prints one JSON row; this script collects
the rows and prints one table, checks that the parallel deflections equal the serial ones (and
Cholesky the LU ones), and optionally writes everything to a JSON file.

All times are wall-clock ``time.perf_counter()`` seconds; inside a parallel run every time is the
maximum over the ranks, and so is the peak memory (``ru_maxrss``, per process).

Usage (from the repository root)::

    .venv/bin/python benchmarks/bench_slab.py                 # defaults, 10-15 s
    .venv/bin/python benchmarks/bench_slab.py --factorization both --h 0.1,0.05
    .venv/bin/python benchmarks/bench_slab.py --compliance --json out/bench.json

See ``benchmarks/README.md`` for the columns and typical timings.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROW_TAG = "FEMCELL_BENCH_ROW "  # prefix of the worker's result line on stdout
MPI_ENV = {
    "OMPI_ALLOW_RUN_AS_ROOT": "1",
    "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
    "OMPI_MCA_rmaps_base_oversubscribe": "1",  # lets --ranks exceed the number of cores
    "OMP_NUM_THREADS": "1",  # one BLAS thread per rank: the speed-up comes from MPI alone
    "OPENBLAS_NUM_THREADS": "1",
}
MUMPS_ORDERINGS = {0: "amd", 1: "user", 2: "amf", 3: "scotch", 4: "pord", 5: "metis", 6: "qamd"}

# (header, row key, format, width); formats take the value, None prints "-"
COLUMNS = [
    ("h_surface", "h_surface", "{:g}", 9),
    ("cells", "cells", "{:d}", 7),
    ("unknowns", "num_dofs", "{:d}", 8),
    ("bottom", "bottom_nodes", "{:d}", 6),
    ("ranks", "ranks", "{:d}", 5),
    ("fact", "factorization", "{}", 8),
    ("mesh s", "t_mesh", "{:.3f}", 7),
    ("asm s", "t_assemble", "{:.3f}", 7),
    ("factor s", "t_factor", "{:.3f}", 8),
    ("solve ms", "t_solve_ms", "{:.2f}", 8),
    ("compl s", "t_compliance", "{:.2f}", 7),
    ("peak MB", "peak_mb", "{:.0f}", 7),
    ("fac Mnz", "factor_mentries", "{:.2f}", 7),
    ("order", "ordering", "{}", 6),
    ("residual", "residual", "{:.1e}", 8),
    ("other", "other_cores", "{:.2f}", 5),
]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    def floats(text: str) -> list[float]:
        return [float(v) for v in text.split(",") if v.strip()]

    def ints(text: str) -> list[int]:
        return [int(v) for v in text.split(",") if v.strip()]

    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--Rout", type=float, default=20.0, help="slab radius (default 20)")
    parser.add_argument(
        "--h",
        type=floats,
        default=[0.1, 0.05, 0.025, 0.0125],
        help="comma-separated bottom element sizes h_surface (default 0.1,0.05,0.025,0.0125)",
    )
    parser.add_argument("--growth", type=float, default=1.25, help="mesh grading (default 1.25)")
    parser.add_argument("--h-max", type=float, default=0.25, help="largest element (default 0.25)")
    parser.add_argument(
        "--ranks", type=ints, default=[1, 2], help="comma-separated MPI rank counts (default 1,2)"
    )
    parser.add_argument(
        "--repeat", type=int, default=5, help="back-substitutions per run; the median is shown"
    )
    parser.add_argument(
        "--factorization", choices=("lu", "cholesky", "both"), default="lu", help="(default lu)"
    )
    parser.add_argument(
        "--ordering",
        choices=("auto", *(name for name in MUMPS_ORDERINGS.values() if name != "user")),
        default="auto",
        help="MUMPS fill-reducing ordering, ICNTL(7) (default auto: MUMPS chooses)",
    )
    parser.add_argument(
        "--compliance",
        action="store_true",
        help="also time the compliance matrix (N back-substitutions; slow on fine meshes)",
    )
    parser.add_argument(
        "--mesh-cache",
        default=None,
        metavar="DIR",
        help="read/write meshes in DIR (default: none, the mesh time includes gmsh meshing)",
    )
    parser.add_argument("--json", default=None, metavar="FILE", help="also write rows to FILE")
    parser.add_argument(
        "--tol",
        type=float,
        default=1e-10,
        help="largest accepted |w - w_ref| / max|w_ref| between runs (default 1e-10)",
    )
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds per worker run")
    parser.add_argument("--mpirun", default="mpirun", help="MPI launcher (default mpirun)")
    # worker mode (one mesh size, one factorisation, this process's MPI world)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    if not args.h or not args.ranks or min(args.ranks) < 1:
        parser.error("--h and --ranks need at least one value; ranks must be >= 1")
    return args


# -- worker ---------------------------------------------------------------------------------
def injection_pressure(r, Rout: float):
    """p = ln(Rout / max(r, 1)): the rigid-cell pressure of a point source, capped at r = 1."""
    import numpy as np

    return np.log(Rout / np.maximum(np.asarray(r, dtype=float), 1.0))


def worker(args: argparse.Namespace) -> None:
    """Benchmark one (h_surface, factorisation) on MPI.COMM_WORLD; rank 0 prints one JSON row."""
    import dolfinx
    import numpy as np
    from mpi4py import MPI
    from petsc4py import PETSc

    from femcell import MeshParams, Slab, create_mesh

    comm = MPI.COMM_WORLD
    h, factorization = args.h[0], args.factorization

    def tmax(t: float) -> float:
        return comm.allreduce(t, op=MPI.MAX)

    if args.ordering != "auto":  # read by PETSc when Slab sets up the MUMPS factorisation
        codes = {name: code for code, name in MUMPS_ORDERINGS.items()}
        PETSc.Options()["mat_mumps_icntl_7"] = codes[args.ordering]

    def peak_mb() -> float:  # ru_maxrss is in KiB on Linux
        return tmax(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)

    # Warm-up on a tiny slab: form compilation (FFCx JIT, cached on disk after the first run),
    # PETSc/MUMPS start-up and first-touch allocations must not land in the timed phases.
    tiny = create_mesh(MeshParams(Rout=2.0, h_surface=0.5, h_max=0.5), comm, cache_dir=None)
    warm = Slab(tiny.mesh, tiny.facet_tags, factorization=factorization)
    warm.solve(warm.pressure_rhs(np.ones(warm.line.num_nodes)))
    del warm, tiny
    base_mb = peak_mb()

    params = MeshParams(Rout=args.Rout, h_surface=h, growth=args.growth, h_max=args.h_max)
    comm.Barrier()
    t0 = time.perf_counter()
    slab_mesh = create_mesh(params, comm, cache_dir=args.mesh_cache)
    t_mesh = tmax(time.perf_counter() - t0)

    comm.Barrier()
    slab = Slab(slab_mesh.mesh, slab_mesh.facet_tags, factorization=factorization)
    t_assemble, t_factor = tmax(slab.timings.assemble), tmax(slab.timings.factor)
    F = slab.factor_matrix
    entries = F.getMumpsInfog(29)  # entries in the factors, all ranks; negative: millions
    factor_mentries = -entries if entries < 0 else entries / 1e6
    ordering = MUMPS_ORDERINGS.get(F.getMumpsInfog(7), str(F.getMumpsInfog(7)))

    r = slab.line.r
    b = slab.pressure_rhs(injection_pressure(r, args.Rout))
    x = slab.create_vector()
    solves = []
    for _ in range(args.repeat):
        comm.Barrier()
        t0 = time.perf_counter()
        slab.solve(b, x)
        solves.append(tmax(time.perf_counter() - t0))
    w = slab.trace(x)
    residual = b.duplicate()
    slab.A.mult(x, residual)
    residual.axpy(-1.0, b)
    rel_residual = residual.norm() / b.norm()

    t_compliance = None
    if args.compliance:
        comm.Barrier()
        slab.compliance()
        t_compliance = tmax(slab.timings.compliance)

    row = {
        "h_surface": h,
        "Rout": args.Rout,
        "cells": slab_mesh.mesh.topology.index_map(2).size_global,
        "num_dofs": slab.num_dofs,
        "bottom_nodes": slab.line.num_nodes,
        "ranks": comm.size,
        "factorization": factorization,
        "t_mesh": t_mesh,
        "t_assemble": t_assemble,
        "t_factor": t_factor,
        "t_solve_ms": 1e3 * statistics.median(solves),
        "t_solves": solves,
        "t_compliance": t_compliance,
        "peak_mb": peak_mb(),
        "base_mb": base_mb,
        "factor_mentries": factor_mentries,
        "ordering": ordering,
        "residual": rel_residual,
        "versions": {
            "dolfinx": dolfinx.__version__,
            "petsc": ".".join(map(str, PETSc.Sys.getVersion())),
        },
        "r": r.tolist(),
        "w": w.tolist(),
    }
    if comm.rank == 0:
        print(ROW_TAG + json.dumps(row), flush=True)


# -- driver ---------------------------------------------------------------------------------
def worker_command(args: argparse.Namespace, h: float, ranks: int, factorization: str):
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker"]
    cmd += ["--Rout", repr(args.Rout), "--h", repr(h), "--growth", repr(args.growth)]
    cmd += ["--h-max", repr(args.h_max), "--repeat", str(args.repeat)]
    cmd += ["--factorization", factorization, "--ordering", args.ordering]
    if args.compliance:
        cmd.append("--compliance")
    if args.mesh_cache:
        cmd += ["--mesh-cache", str(Path(args.mesh_cache).resolve())]
    if ranks > 1:
        cmd = [args.mpirun, "--allow-run-as-root", "-n", str(ranks), *cmd]
    return cmd


def cpu_sample() -> tuple[float, float] | None:
    """(busy, total) CPU seconds of the whole machine so far, from /proc/stat (Linux only)."""
    try:
        with open("/proc/stat") as f:
            ticks = [float(v) for v in f.readline().split()[1:9]]  # user .. steal
        hz = os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None
    idle = ticks[3] + ticks[4]  # idle + iowait
    return (sum(ticks) - idle) / hz, sum(ticks) / hz


def children_cpu() -> float:
    """CPU seconds used so far by finished child processes (and the ones they waited for)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def busy_cores(interval: float = 1.0) -> float | None:
    """How many cores other processes keep busy, averaged over ``interval`` seconds."""
    before = cpu_sample()
    time.sleep(interval)
    after = cpu_sample()
    if before is None or after is None or after[1] <= before[1]:
        return None
    return (after[0] - before[0]) / interval


def run_worker(args, h: float, ranks: int, factorization: str) -> dict:
    """One worker run; returns its row, or {"error": ...} if it failed."""
    # A launcher inherited from an MPI job (OMPI_/PMIX_ variables) would confuse mpirun.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    env.update(MPI_ENV)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    cmd = worker_command(args, h, ranks, factorization)
    cpu0, child0 = cpu_sample(), children_cpu()
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=args.timeout
        )
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {args.timeout:g} s", "cmd": cmd}
    wall = time.perf_counter() - t0
    cpu1, child1 = cpu_sample(), children_cpu()
    rows = [ln[len(ROW_TAG) :] for ln in proc.stdout.splitlines() if ln.startswith(ROW_TAG)]
    if proc.returncode != 0 or not rows:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-30:])
        return {"error": f"exit status {proc.returncode}:\n{tail}", "cmd": cmd}
    row = json.loads(rows[-1])
    row["t_wall_process"] = wall
    # cores kept busy by processes other than this worker while it ran: > 0.2 spoils timings
    if cpu0 is not None and cpu1 is not None and wall > 0:
        row["other_cores"] = max(0.0, ((cpu1[0] - cpu0[0]) - (child1 - child0)) / wall)
    return row


def format_table(rows: list[dict], columns=COLUMNS) -> str:
    def cell(row, key, fmt, width):
        value = row.get(key)
        return ("-" if value is None else fmt.format(value)).rjust(width)

    lines = ["  ".join(head.rjust(width) for head, _, _, width in columns)]
    lines.append("  ".join("-" * width for *_, width in columns))
    for row in rows:
        lines.append("  ".join(cell(row, key, fmt, width) for _, key, fmt, width in columns))
    return "\n".join(lines)


def compare(rows: list[dict], tol: float) -> list[dict]:
    """Deflection differences: every run against the serial run of its factorisation, and
    Cholesky against LU at the same rank count."""
    import numpy as np

    by_key = {(row["h_surface"], row["ranks"], row["factorization"]): row for row in rows}
    checks = []
    for (h, ranks, fact), row in by_key.items():
        refs = []
        if ranks != 1 and (h, 1, fact) in by_key:
            refs.append(((h, 1, fact), f"{ranks} ranks vs serial"))
        if fact == "cholesky" and (h, ranks, "lu") in by_key:
            refs.append(((h, ranks, "lu"), "cholesky vs lu"))
        for ref_key, label in refs:
            ref = by_key[ref_key]
            r, w = np.array(row["r"]), np.array(row["w"])
            r0, w0 = np.array(ref["r"]), np.array(ref["w"])
            same_nodes = r.shape == r0.shape and np.allclose(r, r0, rtol=0, atol=1e-12)
            diff = float(np.max(np.abs(w - w0))) if same_nodes else float("inf")
            scale = float(np.max(np.abs(w0)))
            checks.append(
                {
                    "h_surface": h,
                    "ranks": ranks,
                    "factorization": fact,
                    "against": label,
                    "same_nodes": bool(same_nodes),
                    "max_abs_diff": diff,
                    "max_abs_w": scale,
                    "rel_diff": diff / scale,
                    "ok": bool(same_nodes and diff <= tol * scale),
                }
            )
    return sorted(checks, key=lambda c: (-c["h_surface"], c["ranks"], c["factorization"] != "lu"))


CHECK_COLUMNS = [
    ("h_surface", "h_surface", "{:g}", 9),
    ("ranks", "ranks", "{:d}", 5),
    ("fact", "factorization", "{}", 8),
    ("against", "against", "{}", 19),
    ("max|w|", "max_abs_w", "{:.4e}", 10),
    ("max|dw|", "max_abs_diff", "{:.2e}", 8),
    ("rel", "rel_diff", "{:.2e}", 8),
    ("ok", "ok", "{}", 5),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.worker:
        worker(args)
        return 0

    factorizations = ["lu", "cholesky"] if args.factorization == "both" else [args.factorization]
    configs = [(h, n, f) for h in args.h for n in args.ranks for f in factorizations]
    print(
        f"femcell slab benchmark: Rout = {args.Rout:g}, growth = {args.growth:g}, "
        f"h_max = {args.h_max:g}, MUMPS ordering {args.ordering}; {len(configs)} runs, "
        f"{args.repeat} back-substitutions each, {os.cpu_count()} cores",
        file=sys.stderr,
        flush=True,
    )
    load_before = busy_cores()
    if load_before is not None and load_before > 0.3:
        print(
            f"  warning: other processes keep {load_before:.1f} cores busy; timings, above all"
            " those with as many ranks as cores, will be inflated",
            file=sys.stderr,
            flush=True,
        )
    rows, failures = [], []
    t_start = time.perf_counter()
    for h, ranks, fact in configs:
        row = run_worker(args, h, ranks, fact)
        label = f"h_surface = {h:g}, {ranks} rank{'s' if ranks > 1 else ''}, {fact}"
        if "error" in row:
            failures.append({"h_surface": h, "ranks": ranks, "factorization": fact, **row})
            print(f"  {label}: FAILED, {row['error']}", file=sys.stderr, flush=True)
            continue
        rows.append(row)
        other = row.get("other_cores")
        busy = f", other processes kept {other:.1f} cores busy" if other and other > 0.2 else ""
        print(f"  {label}: {row['t_wall_process']:.1f} s{busy}", file=sys.stderr, flush=True)
    t_total = time.perf_counter() - t_start

    print()
    print(
        f"Slab operator, Rout = {args.Rout:g} (times: max over ranks; solve: median of "
        f"{args.repeat} back-substitutions of p = ln(Rout / max(r, 1)))"
    )
    print(format_table(rows))
    if any((row.get("other_cores") or 0.0) > 0.2 for row in rows):
        print(
            "warning: other processes were busy during some runs ('other' > 0.2 cores);"
            " their timings are inflated, run again on a quiet machine"
        )
    checks = compare(rows, args.tol)
    if checks:
        print()
        print(f"Deflection agreement (tolerance {args.tol:g} relative to max|w|)")
        print(format_table(checks, CHECK_COLUMNS))
    print()
    print(f"total wall time {t_total:.1f} s")

    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        slim = [{k: v for k, v in row.items() if k not in ("r", "w")} for row in rows]
        meta = {
            "argv": sys.argv[1:],
            "python": platform.python_version(),
            "machine": platform.machine(),
            "cpu_count": os.cpu_count(),
            "total_wall_s": t_total,
            "busy_cores_before": load_before,
            "busy_cores_after": busy_cores(),
        }
        out = {"meta": meta, "rows": slim, "checks": checks, "failures": failures}
        path.write_text(json.dumps(out, indent=2) + "\n")
        print(f"wrote {path}")

    bad = [c for c in checks if not c["ok"]]
    return 1 if failures or bad else 0


if __name__ == "__main__":
    sys.exit(main())
