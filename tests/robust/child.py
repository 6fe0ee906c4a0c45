"""How the signal tests start a femcell process (imported by name: this folder is on sys.path)."""

from __future__ import annotations

import signal


def default_sigint() -> None:
    """``preexec_fn``: the child starts with SIGINT's default disposition, as from a shell.

    An ignored SIGINT is inherited through exec, and pytest-xdist's workers may hold one: gmsh
    4.8 saves the disposition it finds when imported and puts it back at every
    ``gmsh.finalize()``, and it imports while the worker still ignores SIGINT, so after the
    worker's first mesh its children ignored Ctrl-C (the CI of 2026-12-22 saw femcell finish a
    run it had been sent SIGINT in). femcell itself leaves an ignored SIGINT ignored, as a
    background job must."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
