"""Writes that a killed run or a full disk cannot leave half done (used by the run writer).

* CSV rows are appended as one ``write`` per file (:class:`RowFiles`); a failed or short write
  is cut back in every file, so both files keep whole rows only, and as many of them.
* Small files (JSON, NPZ, TOML, XDMF text) are replaced atomically (:func:`replace_atomically`:
  a temporary file, fsync, rename); :func:`overwrite_in_place` is the last resort for a file
  that must be rewritten on a disk too full for a copy.
* HDF5 appends are refused unless the disk has room (:func:`ensure_space`: a write that fails
  inside HDF5 would corrupt the file), and HDF5 errors, also those h5py reports only when it
  flushes on close, become :class:`OutputError` (:func:`h5_errors`).

A write that fails raises :class:`OutputError` ("no space left on device writing ..."), which is
also the run observers' :class:`~femcell.stepping.observers.ObserverFailure`: the step engine
ends the run with the outcome "failed" and that message.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from ..stepping.observers import ObserverFailure

__all__ = [
    "OutputError",
    "RowFiles",
    "ensure_space",
    "h5_errors",
    "output_error",
    "overwrite_in_place",
    "replace_atomically",
]


class OutputError(OSError, ObserverFailure):
    """Writing a result file failed (typically: no space left on device)."""

    def __str__(self) -> str:
        return str(self.strerror)


def output_error(path: Path, exc: BaseException) -> OutputError:
    """``exc``, raised writing ``path``, as an OutputError (a full disk says so)."""
    code = getattr(exc, "errno", None)
    if code in (errno.ENOSPC, errno.EDQUOT) or "No space left" in str(exc):
        return OutputError(errno.ENOSPC, f"no space left on device writing {path}")
    return OutputError(code or errno.EIO, f"cannot write {path}: {exc}")


def ensure_space(path: Path, nbytes: int) -> None:
    """Refuse an append that the file system has no room for (before HDF5 corrupts the file)."""
    st = os.statvfs(path.parent)
    free = st.f_bavail * st.f_frsize
    if free < nbytes + 64 * 1024:
        raise OutputError(
            errno.ENOSPC,
            f"no space left on device writing {path} ({free // 1024} KiB free,"
            f" about {nbytes // 1024 + 64} KiB needed)",
        )


@contextlib.contextmanager
def h5_errors(path: Path):
    """HDF5 write errors as OutputError; h5py reports a failed flush on close only as an
    'Exception ignored' message (sys.unraisablehook), which this turns into the error."""
    caught: list[BaseException] = []
    hook = sys.unraisablehook
    sys.unraisablehook = lambda u: caught.append(u.exc_value)
    try:
        yield
    except OutputError:
        raise
    except (OSError, RuntimeError) as exc:
        raise output_error(path, exc) from None
    finally:
        sys.unraisablehook = hook
    if caught:
        raise output_error(path, caught[0])


def replace_atomically(path: Path, data: bytes) -> None:
    """Replace ``path`` by ``data`` (a temporary file beside it, fsync, rename)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise output_error(path, exc) from None
    finally:
        tmp.unlink(missing_ok=True)


def overwrite_in_place(path: Path, data: bytes) -> None:
    """Overwrite an existing file's blocks (needs no free space when the file does not grow):
    the last resort for the final summary on a full disk."""
    try:
        with open(path, "r+b") as fh:
            fh.write(data)
            fh.truncate()
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        raise output_error(path, exc) from None


class RowFiles:
    """Append handles on CSV files that add one whole row to each, or none at all."""

    def __init__(self, paths: Sequence[Path]):
        self.paths = list(paths)
        self.fds = [os.open(p, os.O_WRONLY | os.O_APPEND) for p in self.paths]

    def append(self, rows: Sequence[str]) -> None:
        sizes = [os.fstat(fd).st_size for fd in self.fds]
        for path, fd, row in zip(self.paths, self.fds, rows, strict=True):
            data = row.encode()
            try:
                if os.write(fd, data) != len(data):  # a short write: the disk is full
                    raise OSError(errno.ENOSPC, "short write")
            except OSError as exc:
                for fd_, size in zip(self.fds, sizes, strict=True):
                    os.ftruncate(fd_, size)  # shrinking needs no space
                raise output_error(path, exc) from None

    def close(self) -> None:
        for fd in self.fds:
            os.close(fd)
        self.fds = []
