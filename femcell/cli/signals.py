"""SIGINT and SIGTERM as a request to stop a run between steps (``femcell run``).

While a :class:`SignalStop` is active, the first SIGINT or SIGTERM is only recorded; the
step engine asks it between steps (:meth:`SignalStop.stop_requested`), ends the run after the
current step with the outcome "interrupted" (a checkpoint written, the summary's message
naming the signal), and the command exits with 128 + the signal number. A second signal exits
at once: the rows written so far stay whole and a resume restarts from the last checkpoint.
"""

from __future__ import annotations

import os
import signal
import sys

from mpi4py import MPI

from ..stepping.observers import RunObserver

__all__ = ["SignalStop"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class SignalStop(RunObserver):
    """A run observer that turns SIGINT/SIGTERM into the outcome "interrupted"; a context
    manager that installs (and restores) the signal handlers."""

    def __init__(self):
        self.received: signal.Signals | None = None
        self.comm = MPI.COMM_WORLD
        self._old: dict = {}

    def _handle(self, signum, frame) -> None:
        if self.received is not None:
            print(f"femcell run: second {signal.Signals(signum).name}; exiting", file=sys.stderr)
            os._exit(128 + signum)
        self.received = signal.Signals(signum)

    def _install(self) -> None:
        for s in SIGNALS:  # again at every step: gmsh resets SIGINT when imported and finalised
            if signal.getsignal(s) != self._handle:
                self._old.setdefault(s, signal.signal(s, self._handle))

    def on_start(self, start) -> None:
        self.comm = start.comm
        self._install()

    def stop_requested(self) -> str | None:
        self._install()
        name = "" if self.received is None else self.received.name
        if self.comm.size > 1:  # a signal may reach only some ranks: all stop together
            name = self.comm.allreduce(name, op=MPI.MAX)
        if not name:
            return None
        self.received = self.received or signal.Signals[name]
        self.stop_reason = f"interrupted by {name}"
        return "interrupted"

    @property
    def exit_status(self) -> int:
        return 128 + int(self.received or signal.SIGINT)

    def __enter__(self) -> SignalStop:
        self._old = {}
        self._install()
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._old.items():
            signal.signal(s, handler)
