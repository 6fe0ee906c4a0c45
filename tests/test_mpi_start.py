"""femcell.mpi_start: Open MPI's serial defaults, set only for a process no launcher started."""

from __future__ import annotations

import os
import subprocess
import sys

from femcell.mpi_start import LAUNCHER_VARIABLES, SERIAL_DEFAULTS, launched, serial_mpi_defaults


def test_defaults_only_without_a_launcher_and_before_mpi(monkeypatch):
    monkeypatch.delitem(sys.modules, "mpi4py.MPI", raising=False)
    env = {"OMPI_MCA_btl": "self"}  # the user's own setting wins
    chosen = serial_mpi_defaults(env)
    assert env["OMPI_MCA_btl"] == "self" and "OMPI_MCA_btl" not in chosen
    assert {k: env[k] for k in chosen} == {
        k: v for k, v in SERIAL_DEFAULTS.items() if k != "OMPI_MCA_btl"
    }
    under_mpirun = {"OMPI_COMM_WORLD_SIZE": "2"}
    assert launched(under_mpirun) and serial_mpi_defaults(under_mpirun) == {}
    assert under_mpirun == {"OMPI_COMM_WORLD_SIZE": "2"}
    monkeypatch.setitem(sys.modules, "mpi4py.MPI", object())  # MPI already initialised
    assert serial_mpi_defaults({}) == {}


def test_mpi_initialises_with_the_serial_defaults():
    """MPI, PETSc and a MUMPS solve work in a process started with the defaults."""
    code = (
        "from femcell.mpi_start import serial_mpi_defaults; import os; serial_mpi_defaults();"
        "from mpi4py import MPI; from petsc4py import PETSc;"
        "A = PETSc.Mat().createAIJ((2, 2), nnz=1); A.setValue(0, 0, 2.0); A.setValue(1, 1, 4.0);"
        "A.assemble(); ksp = PETSc.KSP().create(); ksp.setOperators(A); ksp.setType('preonly');"
        "ksp.getPC().setType('lu'); ksp.getPC().setFactorSolverType('mumps');"
        "b, x = A.createVecs(); b.set(4.0); ksp.solve(b, x);"
        "print(MPI.COMM_WORLD.size, os.environ['OMPI_MCA_ess_singleton_isolated'], x.getArray())"
    )
    # a process started by one that initialised MPI (this test's, under pytest-xdist) inherits
    # the singleton's PMIx/Open MPI variables: start from an environment without them
    inherited = ("OMPI_", "PMIX_", "PMI_", "PRTE_")
    env = {
        k: v
        for k, v in os.environ.items()
        if k.startswith("OMPI_ALLOW_RUN_AS_ROOT")
        or not (k.startswith(inherited) or k in LAUNCHER_VARIABLES)
    }
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[:2] == ["1", "1"] and "[2. 1.]" in done.stdout
