"""Is a stopped run's record whole up to its checkpoint? Asked before a resume touches a file.

A resume keeps every row, profile and slab snapshot up to the checkpoint and recomputes what
came after. What came before cannot be recomputed, so it must be on disk, whole:

* ``series.csv`` and ``diagnostics.csv`` (unless the checkpoint keeps a copy of their rows,
  from which the resume rewrites them): their header, then exactly the checkpoint's number of
  steps as whole, finite rows, times increasing, the last at the checkpoint's time (rows after
  it, whole or not, are dropped by the resume);
* ``profiles.h5``: readable, its datasets of one length, a profile at every step the output
  schedule asked for, each at a time of the series;
* the slab fields (``fields*.xdmf`` / ``.h5``), when the schedule wrote any: readable, a
  snapshot at every such step.

:func:`record_problem` says what is missing or damaged (None: the record is whole); the resume
check (:func:`femcell.io.rundir.check_resume`) refuses with it. The final fields
(``fields_final.*``) are written again at the end and need not survive.

Reads only (csv, h5py, re): no MPI or dolfinx.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Sequence
from pathlib import Path

__all__ = ["FIELD_FILES", "record_problem"]

#: The slab field files of a run, by the xdmf that indexes each h5.
FIELD_FILES = {"fields.xdmf": "fields.h5", "fields_p1.xdmf": "fields_p1.h5"}
_TIME = re.compile(r'<Time Value="([^"]+)"')


def _rows(path: Path, columns: Sequence[str], steps: int, t_ck: float) -> list[float] | str:
    """The times of the first ``steps`` rows of a CSV, or what is wrong with them."""
    if not path.is_file():
        return f"{path.name} is missing"
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            lines = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        return f"{path.name} is unreadable ({exc})"
    if not lines or tuple(lines[0]) != tuple(columns):
        return f"{path.name} has no header {','.join(columns)}"
    times = []
    for number, row in enumerate(lines[1 : steps + 1], start=1):
        try:
            values = [float(v) for v in row]
        except ValueError:
            values = []
        if len(values) != len(columns) or not all(map(math.isfinite, values)):
            return f"{path.name}: row {number} of the {steps} before the checkpoint is damaged"
        if times and values[0] <= times[-1]:
            return f"{path.name}: row {number} is not later than the row before it"
        times.append(values[0])
    if len(times) < steps:
        return f"{path.name} holds {len(times)} of the {steps} rows before the checkpoint"
    if steps and times[-1] != t_ck:
        return f"{path.name}: row {steps} is at t = {times[-1]!r}, the checkpoint at {t_ck!r}"
    return times


def _due(every: int, steps: int, times: list[float]) -> set[float]:
    """The series times of the steps 1..steps the schedule writes at (every n-th)."""
    return set() if every <= 0 else {times[k - 1] for k in range(every, steps + 1, every)}


def _profiles(out: Path, every: int, times: list[float]) -> str | None:
    import h5py
    import numpy as np

    path = out / "profiles.h5"
    if not times:
        return None
    if not path.is_file():
        return "profiles.h5 is missing"
    try:
        with h5py.File(path, "r", locking=False) as h5:
            lengths = {k: h5[k].shape[0] for k in h5 if h5[k].maxshape[:1] == (None,)}
            stored = np.asarray(h5["t"][...], dtype=float) if "t" in h5 else None
    except (OSError, KeyError, ValueError) as exc:
        return f"profiles.h5 is unreadable ({exc})"
    if stored is None or len(set(lengths.values())) != 1:
        return "profiles.h5 is damaged (datasets missing or of different lengths)"
    kept = {float(t) for t in stored if t <= times[-1]}
    if not kept <= set(times):
        return "profiles.h5 holds profiles at times the series does not"
    if not _due(every, len(times), times) <= kept:
        return "profiles.h5 lacks profiles of steps before the checkpoint"
    return None


def _fields(out: Path, every: int, times: list[float]) -> str | None:
    import h5py

    due = _due(every, len(times), times)
    if not due:
        return None
    for xdmf, h5name in FIELD_FILES.items():
        try:
            text = (out / xdmf).read_text(encoding="utf-8")
            with h5py.File(out / h5name, "r", locking=False) as h5:
                h5.visit(lambda name: None)  # walks the file: a cut one fails here
        except (OSError, UnicodeDecodeError, ValueError, RuntimeError) as exc:
            return f"{xdmf} / {h5name} missing or unreadable ({exc})"
        stored = {float(v) for v in _TIME.findall(text)}
        if not due <= stored:
            return f"{xdmf} lacks slab fields of steps before the checkpoint"
    return None


def record_problem(
    out: str | Path,
    steps: int,
    t_ck: float,
    columns: dict[str, Sequence[str]],
    profiles_every: int,
    fields_every: int,
    kept_times: Sequence[float] = (),
) -> str | None:
    """What a resume from the checkpoint (after ``steps`` steps, at ``t_ck``) would lack.

    Args:
        out: The run directory.
        steps: The checkpoint's accepted steps.
        t_ck: The checkpoint's time.
        columns: The header of each CSV file (``{"series.csv": (...), ...}``).
        profiles_every: ``output.profiles_every`` of the run's scene.
        fields_every: ``output.fields_every`` of the run's scene.
        kept_times: The times of the steps up to the checkpoint as the checkpoint keeps them
            (its copy of the series), for the profiles and fields when no CSV is checked.

    Returns:
        One line saying what is missing or damaged, or None when the record is whole.
    """
    out = Path(out)
    times = None
    for name, header in columns.items():
        found = _rows(out / name, header, steps, t_ck)
        if isinstance(found, str):
            return found
        times = times or found
    times = times or [float(t) for t in kept_times]
    return _profiles(out, profiles_every, times) or _fields(out, fields_every, times)
