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

  That alone left a Ctrl-C or SIGTERM in a first run's set-up blocking the next run for those
  15 minutes (the claim is made by FFCx, which renames it to ``.c.failed`` only on an
  ``Exception``, and femcell's set-up interrupt is a ``KeyboardInterrupt``). So femcell also
  says whose a claim is: :func:`install_claim_guard` wraps FFCx's claim-or-wait step, writes
  ``<module>.c.owner`` (host and pid) next to each claim this process makes, hands its own
  unfinished claims back when a compile is interrupted (:func:`handing_back_claims`), at exit
  and before femcell ends a process with ``os._exit`` (:func:`release_own_claims`, which first
  kills the C compiler still running for it), and, while it waits for another process's claim,
  sets that claim aside as soon as its owner on this host no longer runs (kill -9 included) and
  no process still compiles that module, checking every :data:`POLL_S` seconds. A hand-back or
  take-over while the old compiler wrote on would let two compilers write one object file.
"""

from __future__ import annotations

import atexit
import contextlib
import fcntl
import math
import os
import signal
import socket
import time
from pathlib import Path

__all__ = [
    "JIT_WAIT_S",
    "POLL_S",
    "handing_back_claims",
    "STALE_AFTER_S",
    "install_claim_guard",
    "release_own_claims",
    "set_aside_if_orphaned",
    "set_aside_stale_claims",
]

#: How long a process waits for another one compiling the same form (FFCx's default: 10 s).
JIT_WAIT_S = 300
#: A claim without its mark this old belongs to a compile that died.
STALE_AFTER_S = 900.0
#: How often a waiting process checks whether the owner of the claim it waits for still runs.
POLL_S = 5

_OWN_CLAIMS: set[Path] = set()  # the claims this process made (its compiles)
_GUARD: list = []  # the wrapped FFCx function, once installed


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


def install_claim_guard() -> None:
    """Wrap ``ffcx.codegeneration.jit.get_cached_module`` (the same in FFCx 0.5 and 0.9), once
    per process: claims carry their owner, a dead owner's claim is set aside, this process's
    unfinished claims are handed back at exit."""
    if _GUARD:
        return
    from ffcx.codegeneration import jit

    original = jit.get_cached_module

    def get_cached_module(module_name, object_names, cache_dir, timeout):
        return _claim_or_wait(original, module_name, object_names, cache_dir, timeout)

    jit.get_cached_module = get_cached_module
    _GUARD.append(original)
    atexit.register(release_own_claims)


def _claim_or_wait(original, module_name, object_names, cache_dir, timeout):
    """FFCx's claim-or-wait in slices of :data:`POLL_S` seconds, up to ``timeout`` in all, the
    claim's owner checked before each slice."""
    claim = Path(cache_dir) / f"{module_name}.c"
    deadline = time.monotonic() + timeout
    while True:
        set_aside_if_orphaned(claim)
        wait = max(1, min(POLL_S, math.ceil(deadline - time.monotonic())))
        try:
            found = original(module_name, object_names, cache_dir, wait)
        except TimeoutError:
            if time.monotonic() >= deadline:
                raise
            continue
        if found[0] is None:  # this process made the claim: it compiles the module now
            _OWN_CLAIMS.add(claim)
            with contextlib.suppress(OSError):
                claim.with_suffix(".c.owner").write_text(f"{socket.gethostname()} {os.getpid()}\n")
        return found


def set_aside_if_orphaned(claim: Path) -> bool:
    """Rename an unfinished ``claim`` whose owner (its ``.c.owner``) ran on this host and has
    ended to ``.c.stale``; whether it did. Decided under a lock (``.c.lock``), so that two
    waiting processes never both act on one claim."""
    owner, done = claim.with_suffix(".c.owner"), claim.with_suffix(".c.cached")
    if not owner.exists() or done.exists():
        return False
    try:
        with open(claim.with_suffix(".c.lock"), "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if done.exists() or not _owner_gone(owner) or _compiler_running(claim):
                return False
            if claim.exists():
                claim.replace(claim.with_suffix(".c.stale"))
            owner.unlink(missing_ok=True)
            return True
    except OSError:
        return False


def _owner_gone(owner: Path) -> bool:
    """Whether the process ``owner`` names (host and pid) ran here and has ended (a zombie
    counts as ended); an unreadable record or another host's says no."""
    try:
        host, pid_text = owner.read_text().split()
        pid = int(pid_text)
    except (OSError, ValueError):
        return False
    if host != socket.gethostname() or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:
        return False  # EPERM: it runs, as another user
    try:
        return _stat_fields(Path(f"/proc/{pid}"))[0] == "Z"
    except (OSError, IndexError):
        return False


def _stat_fields(proc: Path) -> list[str]:
    """The fields of ``/proc/<pid>/stat`` after the command name: state, parent pid, ..."""
    return (proc / "stat").read_text().rsplit(")", 1)[1].split()


def _processes() -> dict[int, tuple[int, bytes]]:
    """pid -> (parent pid, command line) of every process /proc shows (empty without /proc)."""
    table = {}
    for entry in Path("/proc").glob("[0-9]*"):
        with contextlib.suppress(OSError, ValueError, IndexError):
            parent = int(_stat_fields(entry)[1])
            table[int(entry.name)] = (parent, (entry / "cmdline").read_bytes())
    return table


def _kill_compilers(claims) -> None:
    """SIGKILL this process's descendants that work on one of ``claims``' modules (its name in
    their command line: the C compiler cffi started, its cc1, as and ld): left running, they
    would write the module's object file while a process that took the claim over compiles the
    same one. Other children (a notebook kernel's own) are left alone."""
    names = [claim.stem.encode() for claim in claims]
    table, parents, found = _processes(), [os.getpid()], []
    while parents:
        children = [pid for pid, (parent, _) in table.items() if parent in parents]
        found += children
        parents = children
    for pid in found:
        if any(name in table[pid][1] for name in names):
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


def _compiler_running(claim: Path) -> bool:
    """Whether a process still works on ``claim``'s module (its name in the command line: the
    compiler of an owner killed with SIGKILL runs on)."""
    name = claim.stem.encode()
    return any(name in cmdline for _, cmdline in _processes().values())


@contextlib.contextmanager
def handing_back_claims():
    """Around a compile: an interrupt (Ctrl-C, femcell's set-up interrupt) or error that ends
    it hands back the claim at once (FFCx does so for an ``Exception`` only), so that a later
    compile of the same form, in this process too (a notebook), does not wait for it."""
    try:
        yield
    except BaseException:
        release_own_claims()
        raise


def release_own_claims() -> None:
    """Hand back this process's claims whose compile did not finish (renamed ``.c.failed``, as
    FFCx does after a failed compile) and remove its owner records. At exit, and before femcell
    ends a process with ``os._exit``."""
    unfinished = [c for c in _OWN_CLAIMS if not c.with_suffix(".c.cached").exists()]
    if unfinished:  # a compile is under way: its compiler must not write on after the hand-back
        _kill_compilers(unfinished)
    for claim in list(_OWN_CLAIMS):
        if claim in unfinished:
            with contextlib.suppress(OSError):
                claim.replace(claim.with_suffix(".c.failed"))
        with contextlib.suppress(OSError):
            claim.with_suffix(".c.owner").unlink(missing_ok=True)
        _OWN_CLAIMS.discard(claim)
