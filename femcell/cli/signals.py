"""SIGINT and SIGTERM as a request to stop a run between steps (``femcell run``).

While a :class:`SignalStop` is active, the first SIGINT or SIGTERM is only recorded; the
step engine asks it between steps (:meth:`SignalStop.stop_requested`), ends the run after the
current step with the outcome "interrupted" (a checkpoint written, the summary's message
naming the signal), and the command exits with 128 + the signal number. A second signal exits
at once, or as soon as a write under way has ended (an HDF5 file cut mid-append may not open
again): the rows written so far stay whole, the summary says "interrupted" (through
:attr:`SignalStop.last_words`) and a resume restarts from the last checkpoint.

Before the run steps (the set-up: mesh, forms, solver; a resume's checks) a signal stops the
command at once: the handler raises :class:`SetupInterrupted` (a ``KeyboardInterrupt``), which
the command reports in one line with 128 + the signal number. The set-up writes nothing into
the run directory until the model is built, and a long set-up sits in C code (gmsh, the form
compiler) where Python runs no handler: a watcher thread woken by the signal itself
(``signal.set_wakeup_fd``) ends the process with that line when the handler has not run
within :data:`SETUP_GRACE_S`, so nothing half-written is left either way. A signal that lands
while a module imports ends the process there and then (the same line): raised inside an
extension's initialisation, the exception would come out as that extension's own error.
"""

from __future__ import annotations

import signal
import socket
import threading

from mpi4py import MPI

from ..stepping.observers import RunObserver
from . import SetupInterrupted, exit_at_once, inside_an_import, note_setup_signal, raise_pending

__all__ = ["SETUP_GRACE_S", "SignalStop", "setup_line"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: How long the watcher lets Python's handler act on a signal in set-up before it ends the
#: process itself (the main thread is then inside a long C call: nothing is being written).
SETUP_GRACE_S = 1.0


def setup_line(signum: int) -> str:
    return f"femcell run: interrupted by {signal.Signals(signum).name} during set-up; no step taken"


class SignalStop(RunObserver):
    """A run observer that turns SIGINT/SIGTERM into the outcome "interrupted"; a context
    manager that installs (and restores) the signal handlers."""

    def __init__(self):
        self.received: signal.Signals | None = None
        self.comm = MPI.COMM_WORLD
        self._old: dict = {}
        self.stepping = False  # set at the run's start: from then on a signal ends a step
        # (message, leave) -> done: what a second signal records before exiting; False when it
        # will call leave() itself, after a write under way (RunWriter.abandon)
        self.last_words = None
        self._handled = threading.Event()
        self._wakeup: tuple[socket.socket, socket.socket] | None = None
        self._old_fd = -1

    def _handle(self, signum, frame) -> None:
        self._handled.set()
        if not self.stepping:
            if inside_an_import(frame):  # an exception would come out mangled: end here
                exit_at_once(signum, setup_line(signum))
            note_setup_signal(signum)  # raised again at the run's start if a callback drops it
            raise SetupInterrupted(signum)
        if self.received is not None:
            name = signal.Signals(signum).name

            def leave() -> None:
                exit_at_once(signum, f"femcell run: second {name}; exiting")

            message = (
                f"stopped at once by a second {name} during a step; a resume restarts"
                " from the last checkpoint"
            )
            # the record says "interrupted", not "running"; a write under way ends first
            if self.last_words is not None and not self.last_words(message, leave):
                return  # the writer calls leave() when its write is done
            leave()
        self.received = signal.Signals(signum)

    def _watch(self, reader: socket.socket) -> None:
        """The watcher thread: a signal in set-up that Python's handler does not take up in
        time (the main thread is in C) ends the process with the set-up's line."""
        while True:
            try:
                data = reader.recv(16)
            except OSError:
                return
            if not data:
                return
            signum = data[-1]
            if self.stepping or signum not in SIGNALS:
                continue
            if not self._handled.wait(SETUP_GRACE_S) and not self.stepping:
                exit_at_once(signum, setup_line(signum))
            self._handled.clear()

    def _start_watcher(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return  # set_wakeup_fd is the main thread's only
        reader, writer = socket.socketpair()
        writer.setblocking(False)
        self._old_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        self._wakeup = (reader, writer)
        threading.Thread(target=self._watch, args=(reader,), daemon=True).start()

    def _stop_watcher(self) -> None:
        if self._wakeup is None:
            return
        signal.set_wakeup_fd(self._old_fd)
        for sock in self._wakeup:
            sock.close()
        self._wakeup = None

    def _install(self) -> None:
        for s in SIGNALS:  # again at every step: gmsh resets SIGINT when imported and finalised
            if signal.getsignal(s) != self._handle:
                self._old.setdefault(s, signal.signal(s, self._handle))

    def on_start(self, start) -> None:
        raise_pending()  # a signal in set-up whose exception a C callback swallowed
        self.comm = start.comm
        self.stepping = True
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
        self._start_watcher()
        return self

    def __exit__(self, *exc) -> None:
        self._stop_watcher()
        for s, handler in self._old.items():
            signal.signal(s, handler)
