"""What every benchmark result carries, and how it is written and paired with a baseline.

A result file is small JSON under ``benchmarks/results/<name>.json`` holding the
measurements and the context they mean something in: the date, the git commit (and whether the
tree had uncommitted changes) of every tree measured, the machine (CPU model, cores, memory),
the load average before and after, and the command that made it. The docs' performance pages
are generated from these files (``tools/``); nothing measured is typed by hand.

Speed is compared *paired*: the code before (a baseline tree, e.g. ``--base /work/base``) and
the code now run alternately in one invocation, each as a fresh process with the tree on
``PYTHONPATH``, so that whatever else the machine does affects both alike.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
#: Where measured processes start: ``python -m`` and ``-c`` put their working directory first on
#: sys.path, so a process started inside a femcell checkout would import that checkout's
#: femcell whatever PYTHONPATH says.
NEUTRAL_DIR = tempfile.gettempdir()
#: How the benchmarks start a run on several ranks (root in a container: Open MPI's consent).
MPIRUN = ["mpirun", "--allow-run-as-root", "--oversubscribe"]
#: Where the benchmarks' runs keep Python's bytecode (:func:`tree_env`): the user's cache.
BYTECODE_DIR = (
    Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "femcell-benchmarks" / "pyc"
)


def git_commit(tree: Path) -> dict:
    """The commit of a source tree, and whether it has uncommitted changes."""

    def git(*args: str) -> str:
        done = subprocess.run(["git", "-C", str(tree), *args], capture_output=True, text=True)
        return done.stdout.strip() if done.returncode == 0 else ""

    return dict(
        path=str(tree),
        commit=git("rev-parse", "HEAD"),
        dirty=bool(git("status", "--porcelain", "--untracked-files=no")),
    )


def machine() -> dict:
    """The machine: host, CPU model, cores, memory, Python and the BLAS thread setting."""
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory = 0
    try:
        pages = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        memory = round(pages / 2**30, 1)
    except (ValueError, OSError):
        pass
    return dict(
        host=platform.node(),
        cpu=cpu,
        cores=os.cpu_count(),
        memory_gib=memory,
        system=platform.platform(),
        python=platform.python_version(),
        openblas_threads=os.environ.get("OPENBLAS_NUM_THREADS", ""),
    )


def load_average() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def short_source(tree: Path = ROOT) -> dict:
    """The provenance block of a result file written by a one-tree study: the tree's short
    commit, the date and time, the host and the load average."""
    commit = git_commit(tree)["commit"][:7]
    return dict(commit=commit, date=time.strftime("%Y-%m-%d %H:%M"), machine=platform.node(),
                load=load_average())  # fmt: skip


class Result:
    """A benchmark's result file, in the book's data-file shape (``tools/results_tables.py``):
    ``title``, ``source`` (date, commit, machine, load, command), ``columns`` and flat
    ``rows`` (one table), ``notes``; the raw measurements under ``details``; the trees
    measured (commit, uncommitted changes) and the machine in full under ``trees`` and
    ``machine``."""

    def __init__(self, name: str, trees: dict[str, Path], argv: list[str] | None = None):
        self.name = name
        self.trees = {label: git_commit(Path(tree)) for label, tree in trees.items()}
        self.machine = machine()
        self.date = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        self.command = " ".join(["python", *(sys.argv if argv is None else [sys.argv[0], *argv])])
        self.load_before = load_average()

    def write(
        self,
        out: Path | None,
        title: str,
        rows: list[dict],
        columns: list[str] | None = None,
        notes: str = "",
        **details,
    ) -> Path:
        """Write the file (``out``, default ``benchmarks/results/<name>.json``: a rerun
        replaces it, the date inside says when; git keeps the earlier ones)."""
        load_after = load_average()
        commits = ", ".join(
            f"{label} {t['commit'][:7]}{' (+ changes)' if t['dirty'] else ''}"
            for label, t in self.trees.items()
        )
        m = self.machine
        data = dict(
            title=title,
            source=dict(
                date=self.date,
                commit=commits,
                machine=f"{m['host']}: {m['cpu']}, {m['cores']} cores, {m['memory_gib']} GiB",
                load=f"load average {self.load_before} before, {load_after} after",
                command=self.command,
                origin=f"benchmarks/{self.name}.py",
            ),
            columns=columns or list(rows[0]),
            rows=rows,
            notes=notes,
            trees=self.trees,
            machine=self.machine,
            details=details,
        )
        if out is None:
            RESULTS.mkdir(parents=True, exist_ok=True)
            out = RESULTS / f"{self.name}.json"
        out = Path(out)
        out.write_text(json.dumps(data, indent=1, default=_plain) + "\n")
        return out


def _plain(value):
    """JSON for numpy scalars and arrays."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def tree_env(tree: Path, **extra: str) -> dict[str, str]:
    """The environment that runs ``tree``'s femcell: it first on PYTHONPATH, one BLAS thread
    (unless the caller's environment says otherwise). Start the process in
    :data:`NEUTRAL_DIR` (``timed_run`` does)."""
    env = dict(os.environ, PYTHONPATH=str(tree), **extra)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env.setdefault("OMP_NUM_THREADS", "1")
    # Python's bytecode as an installed femcell has it: written once (the warm-up), then
    # read. A sandbox's PYTHONDONTWRITEBYTECODE=1 would otherwise recompile every changed or
    # new module in every run, and a tree checked out for the comparison has none at all.
    if "PYTHONPYCACHEPREFIX" not in extra:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env.setdefault("PYTHONPYCACHEPREFIX", str(BYTECODE_DIR))
    return env


def timed_run(
    cmd: list[str], env: dict[str, str], cwd: Path | None = None, keep: int = 4000
) -> dict:
    """Run a command to its end: wall seconds, CPU seconds of it and its children (user +
    system, from getrusage), its peak resident memory (MB), its return code and the last
    ``keep`` characters of its output (0: all)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    cwd = NEUTRAL_DIR if cwd is None else cwd
    done = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return dict(
        wall_s=round(wall, 4),
        cpu_s=round(cpu, 4),
        peak_mb=round(after.ru_maxrss / 1024, 1),
        returncode=done.returncode,
        stdout=done.stdout[-keep:] if keep else done.stdout,
        stderr=done.stderr[-keep:] if keep else done.stderr,
    )


def ratio(before: list[float], after: list[float]) -> float | None:
    """median(after) / median(before): below 1 is faster."""
    if not before or not after:
        return None
    med = sorted(after)[len(after) // 2], sorted(before)[len(before) // 2]
    return round(med[0] / med[1], 4) if med[1] else None
