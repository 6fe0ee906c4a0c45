"""MPI start-up for a process that no launcher started (a serial ``femcell run``).

Open MPI's MPI_Init in a singleton (a process started without ``mpirun``) starts a supporting
daemon, so that the process could spawn others, and probes its network transports (UCX); both
take most of the ~0.5 s that ``from mpi4py import MPI`` costs there, although a serial run
never spawns and never leaves the process. :func:`serial_mpi_defaults` sets, before MPI is
initialised, Open MPI's defaults for such a process: no daemon (``ess_singleton_isolated``),
the plain point-to-point layer over the process itself and shared memory (``pml = ob1``,
``btl = self,vader``) and no UCX one-sided layer. Settings the user made (any of these
variables in the environment) win; under a launcher, or once MPI is initialised, nothing is
changed. A command that spawns processes (``mpi4py.futures`` pools: ``femcell sweep``,
``phase-diagram``) must not call it.
"""

from __future__ import annotations

import os
import sys

__all__ = [
    "LAUNCHER_VARIABLES",
    "SERIAL_DEFAULTS",
    "launched",
    "launcher_size",
    "serial_mpi_defaults",
]

#: Environment variables that MPI launchers (Open MPI's mpirun, Hydra, PMIx, Slurm) set.
LAUNCHER_VARIABLES = (
    "OMPI_COMM_WORLD_SIZE",
    "OMPI_COMM_WORLD_RANK",
    "PMIX_RANK",
    "PMI_RANK",
    "PMI_SIZE",
    "MPI_LOCALNRANKS",
    "SLURM_STEP_ID",
)

#: Open MPI settings of a process that never spawns: no daemon, no network transports.
SERIAL_DEFAULTS = {
    "OMPI_MCA_ess_singleton_isolated": "1",
    "OMPI_MCA_pml": "ob1",
    "OMPI_MCA_btl": "self,vader",
    "OMPI_MCA_osc": "^ucx,rdma",
}


def launched(environ=os.environ) -> bool:
    """Whether an MPI launcher started this process."""
    return any(name in environ for name in LAUNCHER_VARIABLES)


def launcher_size(environ=os.environ) -> int:
    """How many processes the MPI launcher started (1 without one), read without MPI."""
    for name in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE"):
        if environ.get(name, "").isdigit():
            return int(environ[name])
    return 1


def serial_mpi_defaults(environ=os.environ) -> dict[str, str]:
    """Set :data:`SERIAL_DEFAULTS` where unset, if no launcher started the process and MPI
    is not initialised yet; returns what was set."""
    if launched(environ) or "mpi4py.MPI" in sys.modules:
        return {}
    chosen = {k: v for k, v in SERIAL_DEFAULTS.items() if k not in environ}
    environ.update(chosen)
    return chosen
