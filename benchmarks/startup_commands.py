"""Start-up of the cheap commands and of a fast run, paired with the code before (issue 24).

Six commands, each a fresh process, the two trees (``--base`` and this one) alternated
``--repeat`` times (the order flipped every round), medians of wall and CPU seconds:
``femcell --help``, ``femcell scenes``, ``femcell show two-phase``, ``python -c "import
femcell"`` and ``femcell run two-phase --set numerics.preset=fast`` (mesh cached and forms
compiled by a warm-up round), and that run stopped at t = 0.002 (two steps: start-up and
build). Then ``--repeat`` rounds of ``python -X importtime`` runs of each command (self
import seconds summed by top-level package, medians) and one cProfile of the fast run, cut into
start-up (imports, the parser), the build (mesh, slab, compliance: ``Simulation.__init__``
less its imports) and the steps (Newton solves, the writer's per-step output, the final fields).
Last, MPI's initialisation alone under the settings of :data:`MPI_VARIANTS`.

Python's bytecode: ``--bytecode cached`` (default) keeps both trees' and the system packages'
bytecode in a private ``PYTHONPYCACHEPREFIX`` (filled by the warm-up), as an installed
femcell runs; ``--bytecode none`` sets ``PYTHONDONTWRITEBYTECODE=1``, as some sandboxes do:
then every femcell module and dolfinx's (Debian ships no bytecode for it) compiles each run.

    python benchmarks/startup_commands.py --base /path/to/old/tree [--repeat 5]
"""

from __future__ import annotations

import argparse
import collections
import pstats
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from meta import NEUTRAL_DIR, ROOT, Result, ratio, timed_run, tree_env  # noqa: E402

FAST_RUN = ("-m", "femcell", "run", "two-phase", "--set", "numerics.preset=fast", "--quiet")
SHORT_RUN = (*FAST_RUN, "--set", "stopping.t_end=0.002")  # two steps: start-up and build
COMMANDS = {
    "femcell --help": ("-m", "femcell", "--help"),
    "femcell scenes": ("-m", "femcell", "scenes"),
    "femcell show two-phase": ("-m", "femcell", "show", "two-phase"),
    "import femcell": ("-c", "import femcell"),
    "femcell run two-phase (fast)": FAST_RUN,
    "femcell run two-phase (fast, t_end 0.002)": SHORT_RUN,
}
#: cProfile buckets of the fast run: name -> (file suffix, function) whose cumulative time it is.
PROFILE_PARTS = {
    "total": ("femcell/cli/__init__.py", "main"),
    "all imports": ("<frozen importlib._bootstrap>", "_find_and_load"),
    "parser (imports the commands)": ("femcell/cli/__init__.py", "build_parser"),
    "Simulation.__init__ (build, with imports)": ("femcell/simulation.py", "__init__"),
    "Simulation.run (steps)": ("femcell/simulation.py", "run"),
    "Newton solves": ("femcell/coupling/problem.py", "solve"),
    "writer, per step": ("femcell/io/recorder.py", "on_step"),
    "final fields (vtu, xdmf)": ("femcell/io/output.py", "write_final_fields"),
    "form compiler (ffcx_jit, cache lookups)": ("dolfinx/jit.py", "ffcx_jit"),
    "mesh (create_mesh)": ("femcell/fem/mesh.py", "create_mesh"),
    "compliance": ("femcell/fem/slab.py", "compliance"),
}
#: MPI initialisation (``from mpi4py import MPI`` and COMM_WORLD's size in a fresh process):
#: Open MPI's defaults, what a serial ``femcell run`` sets (femcell.mpi_start), and that with
#: fewer components still (shared memory and the collective components a singleton never uses).
MPI_VARIANTS = {
    "Open MPI defaults": ({}, False),
    "serial_mpi_defaults() (femcell run)": ({}, True),
    "+ btl=self": ({"OMPI_MCA_btl": "self"}, True),
    "+ btl=self, coll=self,basic,libnbc": (
        {"OMPI_MCA_btl": "self", "OMPI_MCA_coll": "self,basic,libnbc"},
        True,
    ),
}
_MPI_CODE = """import time
t = time.perf_counter()
if {serial}:
    from femcell.mpi_start import serial_mpi_defaults
    serial_mpi_defaults()
from mpi4py import MPI
MPI.COMM_WORLD.size
print(time.perf_counter() - t)
"""
_IMPORT_LINE = re.compile(r"import time:\s+(\d+) \|\s+(\d+) \|(\s*)(\S+)$")


def command(args: tuple[str, ...], out: Path) -> list[str]:
    runs = {FAST_RUN: "fast", SHORT_RUN: "short"}
    extra = ["--out", str(out / runs[args])] if args in runs else []
    return [sys.executable, *args, *extra]


def bytecode_env(tree: Path, mode: str, pycache: Path) -> dict[str, str]:
    env = tree_env(tree, PYTHONPYCACHEPREFIX=str(pycache))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if mode == "none":
        env.pop("PYTHONPYCACHEPREFIX")
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def import_sums(stderr: str, top: int = 12) -> dict[str, float]:
    """Self import seconds summed by top-level package (``-X importtime``), the largest
    ``top`` and the total."""
    sums = collections.Counter()
    for line in stderr.splitlines():
        m = _IMPORT_LINE.match(line)
        if m:
            sums[m.group(4).split(".")[0]] += int(m.group(1)) / 1e6
    out = {"(total)": round(sum(sums.values()), 4)}
    out.update({name: round(s, 4) for name, s in sums.most_common(top)})
    return out


def profile_parts(prof: Path) -> dict[str, float]:
    """Cumulative seconds of each of PROFILE_PARTS in a cProfile file (0: never called)."""
    stats = pstats.Stats(str(prof)).stats
    parts = {}
    for name, (suffix, func) in PROFILE_PARTS.items():
        cum = [v[3] for k, v in stats.items() if k[0].endswith(suffix) and k[2] == func]
        parts[name] = round(max(cum, default=0.0), 4)
    top = sorted(stats.items(), key=lambda kv: -kv[1][2])[:8]  # by own time
    parts["largest own time"] = {f"{Path(k[0]).name}:{k[2]}": round(v[2], 4) for k, v in top}
    return parts


def run_checked(cmd: list[str], env: dict[str, str]) -> dict:
    row = timed_run(cmd, env, keep=0)
    if row["returncode"] != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {row['stderr'][-2000:]}")
    return row


def paired(trees: dict[str, Path], envs: dict, repeat: int, tmp: Path) -> dict:
    """{command: {tree: [timed rows]}}, the trees alternated, the order flipped each round."""
    runs = {name: {label: [] for label in trees} for name in COMMANDS}
    for k in range(repeat):
        order = list(trees) if k % 2 == 0 else list(trees)[::-1]
        for name, args in COMMANDS.items():
            for label in order:
                row = run_checked(command(args, tmp / f"{label}-{k}"), envs[label])
                runs[name][label].append({key: row[key] for key in ("wall_s", "cpu_s")})
            time.sleep(0.05)
    return runs


def import_rows(env: dict[str, str], out: Path) -> dict[str, dict[str, float]]:
    """{command: its self import seconds by package} from one ``-X importtime`` run each."""
    rows = {}
    for name, args in COMMANDS.items():
        done = run_checked([sys.executable, "-X", "importtime", *command(args, out)[1:]], env)
        rows[name] = import_sums(done["stderr"])
    return rows


def median_imports(trees: dict[str, Path], envs: dict, repeat: int, tmp: Path) -> dict:
    """{tree: {command: median self import seconds by package}} over ``repeat`` rounds of
    :func:`import_rows`, the trees alternated."""
    rounds = {label: [] for label in trees}
    for k in range(repeat):
        for label in trees if k % 2 == 0 else list(trees)[::-1]:
            rounds[label].append(import_rows(envs[label], tmp / f"imp-{label}-{k}"))
    medians = {}
    for label, rows in rounds.items():
        medians[label] = {}
        for name in COMMANDS:
            keys = dict.fromkeys(key for row in rows for key in row[name])
            values = {key: sorted(row[name].get(key, 0.0) for row in rows) for key in keys}
            medians[label][name] = {  # a package in the largest of some rounds only: dropped
                key: v[len(v) // 2] for key, v in values.items() if v[len(v) // 2]
            }
    return medians


def profile_run(env: dict[str, str], tmp: Path, label: str) -> dict:
    """PROFILE_PARTS of one cProfile'd fast run."""
    prof = tmp / f"{label}.prof"
    cmd = command(FAST_RUN, tmp / f"prof-{label}")
    subprocess.run(
        [cmd[0], "-m", "cProfile", "-o", str(prof), *cmd[1:]],
        env=env, cwd=NEUTRAL_DIR, check=True, capture_output=True,
    )  # fmt: skip
    return profile_parts(prof)


def mpi_init(repeat: int) -> dict[str, float]:
    """Median seconds of each of MPI_VARIANTS (this tree's femcell), the variants alternated."""
    times = {name: [] for name in MPI_VARIANTS}
    base = {k: v for k, v in tree_env(ROOT).items() if not k.startswith("OMPI_MCA_")}
    for _ in range(repeat):
        for name, (extra, serial) in MPI_VARIANTS.items():
            cmd = [sys.executable, "-c", _MPI_CODE.format(serial=serial)]
            times[name].append(float(run_checked(cmd, {**base, **extra})["stdout"].split()[-1]))
    return {name: round(sorted(t)[len(t) // 2], 4) for name, t in times.items()}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, default=None)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--bytecode", choices=("cached", "none"), default="cached")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    trees = {"now": ROOT} if args.base is None else {"before": args.base, "now": ROOT}
    result = Result("startup_commands", trees, argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        envs = {
            label: bytecode_env(tree, args.bytecode, tmp / "pyc") for label, tree in trees.items()
        }
        for label in trees:  # warm-up: meshes cached, kernels compiled, bytecode written
            for arg in COMMANDS.values():
                run_checked(command(arg, tmp / f"warm-{label}"), envs[label])
        runs = paired(trees, envs, args.repeat, tmp)
        imports = median_imports(trees, envs, args.repeat, tmp)
        profiles = {label: profile_run(envs[label], tmp, label) for label in trees}
        mpi = mpi_init(args.repeat)
    table = []
    for name in COMMANDS:
        row = dict(command=name)
        for label in trees:
            rows = runs[name][label]
            row[f"{label} wall s"] = sorted(r["wall_s"] for r in rows)[len(rows) // 2]
            row[f"{label} CPU s"] = sorted(r["cpu_s"] for r in rows)[len(rows) // 2]
            row[f"{label} imports s"] = imports[label][name]["(total)"]
        if "before" in trees:
            for key in ("wall_s", "cpu_s"):
                before = [r[key] for r in runs[name]["before"]]
                row[f"ratio {key[:-2]}"] = ratio(before, [r[key] for r in runs[name]["now"]])
        table.append(row)
        print("  ".join(f"{k}: {v}" for k, v in row.items()))
    for label, parts in profiles.items():
        print(f"cProfile of the fast run ({label}):", parts)
    print("MPI initialisation (medians, s):", mpi)
    title = "Start-up: the cheap commands and a fast two-phase run, paired (medians)"
    notes = (
        f"Whole process wall and CPU seconds (getrusage), {args.repeat} rounds, the trees"
        f" alternated; bytecode {args.bytecode}; imports s: self import seconds summed"
        " (python -X importtime, median of the rounds); ratio: now / before (below 1 is faster)."
    )
    out = result.write(
        args.out, title, table, notes=notes, runs=runs, imports=imports, profiles=profiles,
        mpi_init_s=mpi, bytecode=args.bytecode,
    )  # fmt: skip
    print(out)
    return dict(table=table, profiles=profiles)


if __name__ == "__main__":
    main()
