"""Measurement tables for the book, rendered from the data files in ``benchmarks/results/``.

    .venv/bin/python tools/results_tables.py benchmarks/results/NAME.json   # prints Markdown
    .venv/bin/python tools/results_tables.py --check                        # checks every file

The book's verification and performance pages never type a measured number: each table is a
``{results-table}`` directive (``docs/_ext/femcell_docs.py``) that calls :func:`render` on one
data file. A data file is one JSON object::

    {
      "title": "what was measured",
      "source": {"date": "2026-12-18", "commit": "487e038", "machine": "...",
                 "load": "...", "command": "...", "origin": "where the numbers come from"},
      "columns": ["config", "CPU s", ...],
      "rows": [["fast", 2.8, ...], ...],
      "notes": "optional: how to read the table"
    }

``date``, ``commit`` and ``machine`` are required (a number without them cannot be compared
with anything later). Cells are numbers, or strings where the measured text carries more than a
number ("1.368 (bracket 1.365-1.370)", "1.5e-02" kept in its printed form). Files written by
other tools in another shape are accepted when they carry ``rows`` as objects and the same
``source`` fields (their ``columns`` then default to the keys of the first row). A raw study
output without ``rows`` (rendered by its own script) needs the ``source`` fields only.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
REQUIRED_SOURCE = ("date", "commit", "machine")


class ResultsError(ValueError):
    """A data file that cannot be rendered (missing provenance, ragged rows, bad JSON)."""


def load(path: Path) -> dict[str, Any]:
    """The data file at ``path``, checked: provenance present, every row as wide as the header."""
    data = _raw(path)
    _check_source(path, data)
    rows = data.get("rows")
    if not isinstance(rows, list) or not rows:
        raise ResultsError(f"{path}: no rows")
    if isinstance(rows[0], dict):
        columns = data.get("columns") or list(rows[0])
        rows = [[row.get(c, "") for c in columns] for row in rows]
    else:
        columns = data.get("columns")
    if not columns:
        raise ResultsError(f"{path}: no columns")
    for i, row in enumerate(rows):
        if len(row) != len(columns):
            raise ResultsError(f"{path}: row {i} has {len(row)} cells, header {len(columns)}")
    return {**data, "columns": list(columns), "rows": rows}


def cell_text(value: Any) -> str:
    """One cell as Markdown: numbers as JSON wrote them, ``|`` escaped, empty for null."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    return str(value).replace("|", "\\|").replace("\n", " ")


def provenance(data: dict[str, Any]) -> str:
    """The sentence under a table: when, where and how it was measured."""
    s = data["source"]
    parts = [f"measured {s['date']} at commit `{s['commit']}` on {s['machine']}"]
    if s.get("load"):
        parts.append(f"load: {s['load']}")
    text = "; ".join(parts) + "."
    if s.get("command"):
        text += f" Command: `{s['command']}`."
    if s.get("origin"):
        text += f" Source: {s['origin']}."
    return text


def select(data: dict[str, Any], columns: list[str]) -> dict[str, Any]:
    """The table with only ``columns`` (named as in the file, in the order given)."""
    unknown = [c for c in columns if c not in data["columns"]]
    if unknown:
        raise ResultsError(f"no column {unknown[0]!r}; the columns are {data['columns']}")
    index = [data["columns"].index(c) for c in columns]
    return {**data, "columns": columns, "rows": [[row[i] for i in index] for row in data["rows"]]}


def render(path: Path, *, title: bool = True, columns: list[str] | None = None) -> str:
    """The Markdown of one data file: optional bold title, the table (all its columns, or
    ``columns``), its provenance, notes."""
    data = load(path)
    if columns:
        data = select(data, columns)
    lines = []
    if title and data.get("title"):
        lines += [f"**{data['title']}**", ""]
    lines.append("| " + " | ".join(cell_text(c) for c in data["columns"]) + " |")
    lines.append("|" + "---|" * len(data["columns"]))
    lines += ["| " + " | ".join(cell_text(c) for c in row) + " |" for row in data["rows"]]
    path = path.resolve()
    shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
    lines += ["", f"*Data:* `{shown}`; {provenance(data)}"]
    if data.get("notes"):
        lines += ["", data["notes"]]
    return "\n".join(lines) + "\n"


def dump(data: dict[str, Any]) -> str:
    """A data file's text: indented, one row per line (diffs show which row changed)."""
    head = {k: v for k, v in data.items() if k != "rows"}
    text = json.dumps(head, indent=1, ensure_ascii=False)[:-2]
    rows = ",\n  ".join(json.dumps(row, ensure_ascii=False) for row in data["rows"])
    return text + f',\n "rows": [\n  {rows}\n ]\n}}\n'


def check_all(folder: Path = RESULTS) -> list[str]:
    """Every data file's problem, one line each (empty: all fine). A table (a file with
    ``rows``) must render; a raw study output without ``rows`` (read by its own script, e.g.
    ``benchmarks/stability_table.py``) must still carry its provenance."""
    problems = []
    for path in sorted(folder.glob("*.json")):
        try:
            if "rows" in _raw(path):
                render(path)
            else:
                _check_source(path, _raw(path))
        except ResultsError as exc:
            problems.append(str(exc))
    return problems


def _raw(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ResultsError(f"{path}: {exc}") from exc
    if not isinstance(data, dict):
        raise ResultsError(f"{path}: not a JSON object")
    return data


def _check_source(path: Path, data: dict[str, Any]) -> None:
    source = data.get("source", {})
    missing = [k for k in REQUIRED_SOURCE if not source.get(k)]
    if missing:
        raise ResultsError(f"{path}: source lacks {', '.join(missing)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path, help="data files to print as Markdown")
    ap.add_argument("--check", action="store_true", help="check every file in benchmarks/results")
    args = ap.parse_args(argv)
    if args.check:
        problems = check_all()
        print("\n".join(problems) or f"{len(list(RESULTS.glob('*.json')))} data files render")
        return 1 if problems else 0
    for path in args.files:
        print(render(path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
