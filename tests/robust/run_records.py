"""What a true run record is, read from the files alone (json, csv, h5py: no femcell reader, so
that a reader's leniency cannot hide a defect of the writer).

A finished, failed or interrupted run directory is consistent when its summary parses (no NaN
or Infinity token), every CSV row is whole and finite, ``summary.steps`` equals the rows of
``series.csv`` and ``diagnostics.csv``, the summary's final values are the last row's,
``b_min_smallest`` is the series' smallest ``b_min``, the times increase, the profiles and the
slab fields are stored at times of the series (or t = 0), and the checkpoint is no later than
the summary.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
from pathlib import Path

import h5py
import numpy as np

SERIES = ("t", "R", "Rdot", "p_b", "Q", "b_min", "r_bmin")
FINAL_KEYS = {"t_final": "t", "R_final": "R", "p_b_final": "p_b", "Q_final": "Q"}


def snapshot(out: Path) -> dict[str, str]:
    """Every file under ``out`` (names and contents), to show a refusal touched nothing."""
    return {
        str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(Path(out).rglob("*"))
        if p.is_file()
    }


def _reject_constant(token: str):
    raise ValueError(f"non-finite JSON token {token}")


def read_summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text(), parse_constant=_reject_constant)


def read_rows(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and rows of a CSV written by femcell, refusing a partial or non-finite row."""
    text = path.read_text()
    if text and not text.endswith("\n"):
        raise ValueError(f"{path.name}: ends in a partial row")
    header, *rows = list(csv.reader(text.splitlines()))
    data = np.array([[float(v) for v in row] for row in rows], dtype=float)
    data = data.reshape(len(rows), len(header))
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{path.name}: a non-finite value")
    return header, data


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300)


def _series_problems(summary: dict, out: Path) -> tuple[list[str], np.ndarray]:
    header, series = read_rows(out / "series.csv")
    problems = [] if tuple(header) == SERIES else [f"series.csv header {header}"]
    diag_header, diag = read_rows(out / "diagnostics.csv")
    steps = summary.get("steps")
    if not (steps == len(series) == len(diag)):
        problems.append(f"steps {steps}, series rows {len(series)}, diagnostics rows {len(diag)}")
    t = series[:, 0] if len(series) else np.empty(0)
    if np.any(np.diff(t) <= 0):
        problems.append("series times do not increase")
    if len(diag) == len(series) and not np.array_equal(diag[:, diag_header.index("t")], t):
        problems.append("diagnostics times differ from the series'")
    if len(series):
        last = dict(zip(SERIES, series[-1], strict=True))
        for key, column in FINAL_KEYS.items():
            if key in summary and not _close(summary[key], last[column]):
                problems.append(
                    f"summary {key} = {summary[key]} but the last row has {last[column]}"
                )
        smallest = float(series[:, SERIES.index("b_min")].min())
        if "b_min_smallest" in summary and not _close(summary["b_min_smallest"], smallest):
            problems.append(f"b_min_smallest {summary['b_min_smallest']} != series' {smallest}")
    return problems, t


def _stored_times_problems(out: Path, t: np.ndarray, t_final: float) -> list[str]:
    problems = []
    allowed = np.concatenate([[0.0], t])
    with h5py.File(out / "profiles.h5", "r") as h5:
        times = np.asarray(h5["t"][...], dtype=float)
        sizes = {  # the datasets that grow by one row a profile (r is the fixed grid)
            name: h5[name].shape[0]
            for name in h5
            if isinstance(h5[name], h5py.Dataset) and h5[name].maxshape[0] is None
        }
    if len(set(sizes.values())) > 1:
        problems.append(f"profiles.h5 datasets of different lengths {sizes}")
    if not np.all(np.isin(times, allowed)):
        problems.append("profiles.h5 holds times the series does not")
    for xdmf in sorted(out.glob("fields*.xdmf")):
        found = [float(v) for v in re.findall(r'<Time Value="([^"]+)"', xdmf.read_text())]
        if not np.all(np.isin(found, allowed)):
            problems.append(f"{xdmf.name} holds times the series does not")
    return problems


def record_problems(out: Path) -> list[str]:
    """What is untrue or inconsistent in the run directory ``out`` (empty: none)."""
    out = Path(out)
    try:
        summary = read_summary(out)
        problems, t = _series_problems(summary, out)
        t_final = summary.get("t_final")
        problems += _stored_times_problems(out, t, t_final)
    except (OSError, ValueError, KeyError) as exc:
        return [f"{type(exc).__name__}: {exc}"]
    if (out / "checkpoint.npz").is_file():
        with np.load(out / "checkpoint.npz") as ck:
            t_ck = float(ck["t"])
        if t_final is not None and t_ck > t_final * (1 + 1e-12):
            problems.append(f"checkpoint at t = {t_ck} after the summary's t_final = {t_final}")
    return problems


def series_columns(out: Path) -> dict[str, np.ndarray]:
    header, data = read_rows(Path(out) / "series.csv")
    return {name: data[:, i] for i, name in enumerate(header)}


def assert_series_equal(out: Path, reference: dict[str, np.ndarray], rtol: float = 1e-10) -> None:
    series = series_columns(out)
    assert series["t"].size == reference["t"].size, (series["t"].size, reference["t"].size)
    for key in SERIES:
        scale = np.maximum(1.0, np.abs(reference[key]))
        assert np.max(np.abs(series[key] - reference[key]) / scale) < rtol, key
