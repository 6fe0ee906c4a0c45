"""The parallel tests: ``tests/mpi`` run by every rank of ``mpirun -n 2 python -m pytest``.

Each of those tests compares the answer on two ranks with the serial one computed in the same
process on COMM_SELF (see ``tests/mpi/conftest.py``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NPROCS = 2
MIN_TESTS = 5  # tests/mpi: slab, writer, three scenes stepped


def mpi_env() -> dict[str, str]:
    # A pytest process that initialised MPI itself must not hand its MPI state to mpirun.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    env.update(
        OMPI_ALLOW_RUN_AS_ROOT="1",
        OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
        OMPI_MCA_rmaps_base_oversubscribe="1",
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        PYTHONPATH=str(ROOT) + os.pathsep + env.get("PYTHONPATH", ""),
    )
    return env


# Each rank runs pytest with a JUnit report and a log of its own: read from the shared stdout,
# the two ranks' summary lines can run together under load, and when one rank fails mpirun
# aborts the other and may drop what either printed (a CI failure once showed no rank output).
_RANK_PYTEST = (
    "import os, sys; "
    "rank = os.environ.get('OMPI_COMM_WORLD_RANK') or os.environ.get('PMIX_RANK', '0'); "
    "log = os.open(f'{sys.argv[1]}/rank{rank}.log', os.O_WRONLY | os.O_CREAT | os.O_TRUNC); "
    "os.dup2(log, 1); os.dup2(log, 2); "
    "import pytest; "
    "sys.exit(pytest.main([*sys.argv[2:], f'--junitxml={sys.argv[1]}/rank{rank}.xml']))"
)


def rank_logs(folder: Path, lines: int = 60) -> str:
    """The last lines each rank printed, for a failure's message."""
    parts = []
    for path in sorted(folder.glob("rank*.log")):
        tail = path.read_text(errors="replace").splitlines()[-lines:]
        parts.append(f"--- {path.name} (last {len(tail)} lines) ---\n" + "\n".join(tail))
    return "\n".join(parts) or "(no rank wrote a log)"


def rank_reports(folder: Path) -> list[dict[str, int]]:
    """The counts of each rank's JUnit report (tests, failures, errors, skipped)."""
    counts = []
    for path in sorted(folder.glob("rank*.xml")):
        suite = ET.parse(path).getroot()
        suite = suite if suite.tag == "testsuite" else suite.find("testsuite")
        counts.append({k: int(suite.get(k, 0)) for k in ("tests", "failures", "errors", "skipped")})
    return counts


@pytest.mark.mpi
def test_mpi_suite_passes_under_mpirun(tmp_path):
    cmd = ["mpirun", "--allow-run-as-root", "-n", str(NPROCS), sys.executable, "-c", _RANK_PYTEST]
    cmd += [str(tmp_path), "tests/mpi", "-q", "--color=no", "-p", "no:cacheprovider"]  # no cache
    proc = subprocess.run(
        cmd, capture_output=True, text=True, timeout=1500, env=mpi_env(), cwd=ROOT
    )
    output = proc.stdout + proc.stderr + "\n" + rank_logs(tmp_path)
    assert proc.returncode == 0, f"mpirun pytest failed ({proc.returncode}):\n{output}"
    counts = rank_reports(tmp_path)
    assert len(counts) == NPROCS, f"expected one JUnit report per rank, got {counts}:\n{output}"
    assert counts == [counts[0]] * NPROCS and counts[0]["tests"] >= MIN_TESTS, output
    assert counts[0]["failures"] == counts[0]["errors"] == counts[0]["skipped"] == 0, output


@pytest.mark.mpi
@pytest.mark.parametrize(
    "command",
    [["wave", "--Rdot", "2"], ["run", "two-phase-st", "--model", "reduced", "--out", "OUT"]],
)
def test_the_serial_strip_under_mpirun_is_refused_in_one_line(tmp_path, command):
    """Used to: `femcell wave` on two ranks aborted in PETSc (error 62, then SIGSEGV); a reduced
    run whose table was not cached waited forever in MPI_Init on rank 0 alone."""
    command = [str(tmp_path / "out") if c == "OUT" else c for c in command]
    cmd = ["mpirun", "--allow-run-as-root", "-n", str(NPROCS), sys.executable, "-m", "femcell"]
    env = {**mpi_env(), "FEMCELL_CACHE_DIR": str(tmp_path / "cache")}  # no table cached
    proc = subprocess.run(
        [*cmd, *command], capture_output=True, text=True, timeout=300, env=env, cwd=ROOT
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.startswith("femcell")]
    assert lines and all("runs on one process, not 2" in line for line in lines), proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "cache" / "tables").exists()
