"""The form compiler's cache, kept usable when a compile was cut short.

dolfinx compiles each form once per machine into a shared cache (``~/.cache/fenics``, or under
``$XDG_CACHE_HOME``). FFCx claims a form by creating ``<module>.c`` and marks it done with
``<module>.c.cached``; a second process that finds the claim waits for the mark, by default
10 s, then fails with "JIT compilation timed out". Two things broke femcell there:

* two processes compiling the same form at once (the ranks' serial checks under ``mpirun``,
  pytest-xdist's workers, a sweep's workers) on a loaded machine, where one compile takes more
  than 10 s: the waiting process failed (CI of 2026-12-22, ``tests/mpi`` on a cold cache).
  femcell waits :data:`JIT_WAIT_S` instead.
* a compile that never finished (Ctrl-C, SIGTERM or kill -9 during the first run's set-up)
  leaves a claim without its mark, and every later run on the machine waited and failed.
  Before its first compile a process moves aside every claim older than :data:`STALE_AFTER_S`
  that has no mark (``<module>.c.stale``): no compile of femcell's forms takes that long, so
  its owner is gone.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

__all__ = ["JIT_WAIT_S", "STALE_AFTER_S", "set_aside_stale_claims"]

#: How long a process waits for another one compiling the same form (FFCx's default: 10 s).
JIT_WAIT_S = 300
#: A claim without its mark this old belongs to a compile that died.
STALE_AFTER_S = 900.0


def set_aside_stale_claims(
    cache_dir: str | Path, older_than_s: float = STALE_AFTER_S
) -> list[Path]:
    """Rename each unfinished, old ``*.c`` claim in ``cache_dir`` to ``*.c.stale``; the names
    set aside. A missing or unreadable cache is left alone (the compiler makes it)."""
    folder = Path(cache_dir)
    if not folder.is_dir():
        return []
    moved = []
    now = time.time()
    for claim in folder.glob("*.c"):
        with contextlib.suppress(OSError):  # another process may finish or move it meanwhile
            if claim.with_suffix(".c.cached").exists():
                continue
            if now - claim.stat().st_mtime < older_than_s:
                continue  # maybe compiling right now
            claim.replace(claim.with_suffix(".c.stale"))
            moved.append(claim)
    return moved
