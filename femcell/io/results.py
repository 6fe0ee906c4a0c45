"""Reading a run directory back: the CSV series, profiles, summary and checkpoint.

The files and their formats are those written by :class:`femcell.io.output.RunWriter` (see
:mod:`femcell.io.output`). Everything here only reads, and works while the run is still going:
a CSV row cut short by a killed (or running) writer is dropped, and the HDF5 profiles are
opened without taking the writer's lock.

This module imports neither :mod:`femcell.io.output` nor MPI or dolfinx, so analysis and plotting
stay light.
"""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # numpy loads when a file is read
    import numpy as np


__all__ = [
    "RunData",
    "SERIES_COLUMNS",
    "complete_rows",
    "load_checkpoint",
    "load_profiles",
    "load_run",
    "load_summary",
    "read_csv",
]

#: the columns of series.csv (defined here, without MPI, so that the reduced model can write a
#: series without importing mpi4py; femcell.io.output re-exports it)
SERIES_COLUMNS = ("t", "R", "Rdot", "p_b", "Q", "b_min", "r_bmin")


def complete_rows(path: Path, warn: bool = True) -> tuple[list[str], list[list[str]]]:
    """Header and complete rows of a CSV file.

    The writer appends whole rows, but a file from an older femcell, a crash inside a write or a
    full disk may end in a partial last line: it is dropped with a warning (``warn``), as is any
    other row that is not a full set of finite numbers.
    Also used by :class:`femcell.io.output.RunWriter` to check and cut the files it resumes.
    """
    with open(path, newline="") as fh:
        text = fh.read()
    header, *rows = list(csv.reader(io.StringIO(text))) or [[]]

    def complete(row: list[str]) -> bool:
        try:
            return len(row) == len(header) and all(math.isfinite(float(v)) for v in row)
        except ValueError:
            return False

    kept = [row for row in rows if complete(row)]
    if warn and len(kept) < len(rows):
        what = "a partial last row" if text and not text.endswith("\n") else "incomplete rows"
        warnings.warn(
            f"{path}: dropped {len(rows) - len(kept)} row(s) ({what}, e.g. from a killed run or"
            " a full disk)",
            stacklevel=3,
        )
    return header, kept


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a femcell CSV file, by name (``newton_its`` as integers, the rest floats).

    Args:
        path: The file.
    """
    import numpy as np

    header, rows = complete_rows(Path(path))
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    out = {name: data[:, i].copy() for i, name in enumerate(header)}
    if "newton_its" in out:
        out["newton_its"] = out["newton_its"].astype(np.int64)
    return out


def load_checkpoint(out_dir: str | Path) -> dict[str, Any]:
    """The state saved by :meth:`femcell.io.output.RunWriter.checkpoint` (0-d arrays as scalars).

    Args:
        out_dir: The run directory.
    """
    import numpy as np

    with np.load(Path(out_dir) / "checkpoint.npz", allow_pickle=False) as data:
        return {k: (data[k].item() if data[k].ndim == 0 else data[k]) for k in data.files}


def load_summary(out_dir: str | Path) -> dict[str, Any]:
    """``summary.json`` of a run directory (empty if missing).

    Infinity (``injection.p_a``) is stored as the JSON number ``1e999``, which ``json`` reads
    back as ``inf``; see :func:`femcell.io.output.to_json`.
    """
    path = Path(out_dir) / "summary.json"
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from None


def load_profiles(out_dir: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """``profiles.h5`` of a run directory: its datasets by name and its attributes (``scene``
    decoded); both empty if the file is missing. Works while the run is still writing.

    Args:
        out_dir: The run directory.
    """
    path = Path(out_dir) / "profiles.h5"
    return _read_profiles(path) if path.is_file() else ({}, {})


def _read_profiles(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    import h5py

    try:  # neither take nor wait for the lock of a writer that is still running
        f = h5py.File(path, "r", locking=False)
    except TypeError:  # h5py < 3.5
        f = h5py.File(path, "r")
    with f:
        n = f["t"].shape[0]  # a running writer may be one row ahead in some datasets
        data = {k: (f[k][:] if k == "r" else f[k][:n]) for k in f}
        attrs = dict(f.attrs)
    if isinstance(attrs.get("scene"), str | bytes):
        attrs["scene"] = json.loads(attrs["scene"])
    return data, attrs


@dataclass
class RunData:
    """A run directory read back by :func:`load_run`.

    Attributes:
        path: The run directory.
        series: ``series.csv`` by column.
        diagnostics: ``diagnostics.csv`` by column (empty if missing).
        profiles: ``profiles.h5`` datasets by name (empty if missing).
        summary: ``summary.json`` (empty if missing).
        profile_attrs: The attributes of ``profiles.h5`` (``scene`` decoded).
    """

    path: Path
    series: dict[str, np.ndarray]
    diagnostics: dict[str, np.ndarray]
    profiles: dict[str, np.ndarray]
    summary: dict[str, Any]
    profile_attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def scene(self) -> dict[str, Any]:
        """The scene dict (from the summary, else from the profiles file)."""
        return self.summary.get("scene") or self.profile_attrs.get("scene") or {}

    @property
    def two_phase(self) -> bool:
        """Whether the run has a front."""
        import numpy as np

        if self.profiles:
            return "R" in self.profiles
        law = self.scene.get("injection", {}).get("law")
        return law != "single-phase" if law else bool(np.any(self.series["R"] != 0))

    @property
    def label(self) -> str:
        """The scene name, else the directory name."""
        return self.scene.get("name") or self.path.name

    def profile_at(self, t: float) -> int:
        """Index of the stored profile nearest to time t."""
        import numpy as np

        if self.profiles.get("t", np.empty(0)).size == 0:
            raise ValueError(f"{self.path}: no profiles stored")
        return int(np.argmin(np.abs(self.profiles["t"] - t)))


def load_run(out_dir: str | Path) -> RunData:
    """Read a run directory written by :class:`femcell.io.output.RunWriter`, also while it runs.

    Args:
        out_dir: The run directory; it must hold at least ``series.csv``.
    """
    path = Path(out_dir)
    diag = path / "diagnostics.csv"
    profiles, attrs = load_profiles(path)
    return RunData(
        path,
        read_csv(path / "series.csv"),
        read_csv(diag) if diag.is_file() else {},
        profiles,
        load_summary(path),
        attrs,
    )
