"""The parallel tests: ``tests/mpi`` run by every rank of ``mpirun -n 2 python -m pytest``.

Each of those tests compares the answer on two ranks with the serial one computed in the same
process on COMM_SELF (see ``tests/mpi/conftest.py``).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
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


@pytest.mark.mpi
def test_mpi_suite_passes_under_mpirun():
    cmd = ["mpirun", "--allow-run-as-root", "-n", str(NPROCS), sys.executable, "-m", "pytest"]
    cmd += ["tests/mpi", "-q", "--color=no", "-p", "no:cacheprovider"]  # no cache: two writers
    proc = subprocess.run(
        cmd, capture_output=True, text=True, timeout=1500, env=mpi_env(), cwd=ROOT
    )
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"mpirun pytest failed ({proc.returncode}):\n{output}"
    passed = [int(n) for n in re.findall(r"^(\d+) passed", proc.stdout, re.M)]
    assert len(passed) == NPROCS, f"expected one pytest summary per rank:\n{output}"
    assert passed == [passed[0]] * NPROCS and passed[0] >= MIN_TESTS, output
    assert not re.search(r"\d+ (failed|errors?|skipped|xfailed)", proc.stdout), output
