"""The CSV rows of a run directory as :class:`femcell.io.output.RunWriter` keeps them: one
row's text, a CSV started, cut back to a resume's checkpoint or rewritten from the checkpoint's
copy of its rows, and a summary's final values as of the last row written."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from femcell.io.durable import replace_atomically
from femcell.io.results import SERIES_COLUMNS, complete_rows

__all__ = ["final_values", "row_text", "start_csv"]

#: The summary's final values and the series column each is the last row's value of.
FINALS = {"R_final": "R", "Q_final": "Q", "p_b_final": "p_b", "b_min_final": "b_min"}


def row_text(values: Sequence[float], int_column: int | None = None) -> str:
    """One CSV row as the writer writes it (``repr``: the floats round-trip exactly)."""
    cells = [repr(float(v)) for v in values]
    if int_column is not None:
        cells[int_column] = str(int(values[int_column]))
    return ",".join(cells) + "\n"


def start_csv(
    path: Path, columns: Sequence[str], t_resume: float | None, kept: np.ndarray | None = None
) -> None:
    """A new CSV file with its header, or (resuming) the old one cut to whole rows <= t_resume,
    or rewritten from ``kept`` (the checkpoint's copy of its rows)."""
    if kept is not None:
        its = columns.index("newton_its") if "newton_its" in columns else None
        text = ",".join(columns) + "\n" + "".join(row_text(row, its) for row in kept)
        replace_atomically(path, text.encode())
    elif t_resume is not None and path.is_file():
        header, rows = complete_rows(path)
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows(
            [header, *(r for r in rows if float(r[0]) <= t_resume)]
        )
        replace_atomically(path, buf.getvalue().encode())
    else:
        replace_atomically(path, (",".join(columns) + "\n").encode())


def final_values(rows: Sequence[Sequence[float]], summary: Mapping[str, Any]) -> dict[str, Any]:
    """The final values ``summary`` has (``R_final``, ..., ``b_min_smallest``) as of the last
    of the series ``rows`` ({} when there is none)."""
    if not len(rows):
        return {}
    table = np.array(rows, dtype=float).reshape(-1, len(SERIES_COLUMNS))
    col = dict(zip(SERIES_COLUMNS, table.T, strict=True))
    fixed = {k: float(col[c][-1]) for k, c in FINALS.items() if k in summary}
    if "b_min_smallest" in summary:
        fixed["b_min_smallest"] = float(col["b_min"].min())
    return fixed
