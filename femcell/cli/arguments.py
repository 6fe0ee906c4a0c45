"""Command-line argument types that check a value when it is parsed, before any work.

Each is an ``argparse`` ``type=``: it returns the value converted, or raises
``argparse.ArgumentTypeError`` with what is allowed, which the command line reports in one
line with exit status 2 (``femcell wave: error: argument --profiles: ...``). Paths are checked
as the command will use them: a file to write needs an existing, writable folder; an output
folder must be creatable; a run directory must hold a run.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import tempfile
from pathlib import Path

__all__ = [
    "count",
    "csv_or_run",
    "finite",
    "fraction",
    "like_key",
    "new_file",
    "nonnegative",
    "out_dir",
    "positive",
    "run_dir",
    "workers",
]

#: What makes a directory a run directory (femcell run writes both first).
RUN_MARKERS = ("summary.json", "series.csv")


def _bad(text: str, what: str) -> argparse.ArgumentTypeError:
    return argparse.ArgumentTypeError(f"must be {what}, got {text!r}")


def finite(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise _bad(text, "a number") from None
    if not math.isfinite(value):
        raise _bad(text, "a finite number")
    return value


def positive(text: str) -> float:
    """A finite number > 0."""
    value = finite(text)
    if value <= 0:
        raise _bad(text, "a number > 0")
    return value


def nonnegative(text: str) -> float:
    """A finite number >= 0."""
    value = finite(text)
    if value < 0:
        raise _bad(text, "a number >= 0")
    return value


def fraction(text: str) -> float:
    """A number strictly between 0 and 1 (a relative tolerance)."""
    value = finite(text)
    if not 0 < value < 1:
        raise _bad(text, "a number > 0 and < 1")
    return value


def like_key(dotted: str):
    """A number in the range of the scene key ``dotted`` (``"bubble.Gamma"``): the option sets
    that key (or stands for it), so it is refused where the scene would refuse it.

    Returns:
        The argument type (its message names the option's range as the scene's message does).
    """
    from ..config.schema import SECTIONS
    from ..config.validation import SceneError, check_value

    section, name = dotted.split(".")
    spec = {f.name: f for f in dataclasses.fields(SECTIONS[section])}[name].metadata["spec"]

    def parse(text: str) -> float:
        value = finite(text)
        try:
            return float(check_value(dotted, value, spec))
        except SceneError as exc:  # "bubble.Gamma = -1.0: must be >= 0 and <= 10000.0 (why)"
            why = str(exc).split(": ", 1)[1].removeprefix("must be ")
            bounds, _, reason = why.partition(" (")
            reason = f" ({reason}" if reason else ""
            raise argparse.ArgumentTypeError(
                f"must be {bounds}, as {dotted}{reason}, got {text!r}"
            ) from None

    parse.__name__ = f"like_{name}"
    return parse


def count(text: str) -> int:
    """An integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise _bad(text, "an integer >= 1") from None
    if value < 1:
        raise _bad(text, "an integer >= 1")
    return value


def workers(text: str) -> int:
    """A number of pool workers: an integer from 1 to 4 x the machine's cores."""
    value = count(text)
    most = 4 * (os.cpu_count() or 1)
    if value > most:
        raise _bad(text, f"an integer from 1 to {most} (4 x the cores)")
    return value


def _existing_ancestor(path: Path) -> Path:
    for parent in (path, *path.parents):
        if parent.exists():
            return parent
    return Path.cwd()


def _creatable_in(folder: Path, text: str) -> None:
    """Refuse unless something can be created in ``folder`` (tried: permissions, a read-only
    or special file system only show when one writes)."""
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {folder} is not a directory")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".femcell-probe-", dir=folder))
    except OSError as exc:
        raise argparse.ArgumentTypeError(
            f"{text!r}: cannot write in {folder} ({exc.strerror})"
        ) from None


def new_file(text: str) -> Path:
    """A file to write: its folder exists and is writable; it is not a directory."""
    if not text.strip():
        raise _bad(text, "a file name")
    path = Path(text).expanduser()
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a directory; give a file name")
    if not path.parent.exists():
        raise argparse.ArgumentTypeError(f"{text!r}: the folder {path.parent} does not exist")
    _creatable_in(path.parent, text)
    return path


def out_dir(text: str) -> Path:
    """An output folder: not empty, not a file (nor under one), creatable where it is missing."""
    if not text.strip():
        raise _bad(text, "a directory name")
    path = Path(text).expanduser()
    ancestor = _existing_ancestor(path)
    if not ancestor.is_dir():
        where = "is a file" if ancestor == path else f"lies under the file {ancestor}"
        raise argparse.ArgumentTypeError(f"{text!r} {where}; give a directory")
    _creatable_in(ancestor, text)
    return path


def csv_or_run(text: str) -> Path:
    """A run directory, or a CSV file whose header names the columns ``t`` and ``R``."""
    path = Path(text).expanduser()
    if path.is_dir():
        return run_dir(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r} does not exist (a run directory or a CSV)")
    try:
        with open(path, encoding="utf-8") as fh:
            header = fh.readline().strip().split(",")
    except (OSError, UnicodeDecodeError) as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is unreadable ({exc})") from None
    if not {"t", "R"} <= set(header):
        raise argparse.ArgumentTypeError(
            f"{text!r} is neither a run directory nor a CSV with columns t and R"
        )
    return path


def run_dir(text: str) -> Path:
    """A run directory: a folder holding a run's summary.json and series.csv."""
    path = Path(text).expanduser()
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is not a directory (a run directory)")
    missing = [name for name in RUN_MARKERS if not (path / name).is_file()]
    if missing:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a run directory (no {' or '.join(missing)})"
        )
    return path
