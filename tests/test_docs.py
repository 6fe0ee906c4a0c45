"""The book builds with warnings as errors, and its generated parts cover what they claim to.

One Sphinx build into a temporary directory (no solver runs: the pictures are the committed
gallery files, the API reference imports femcell lazily), then checks on the HTML: every name
femcell exports has an API entry, every scene key a row, every command a help section. The data
files behind the measurement tables carry their provenance, and the paper's equation numbering
is computed as revtex numbers equations.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# As `make docs` builds it: Debian's Sphinx stack in the system interpreter (the venv's newer
# markdown-it, pulled in by pyvista, does not match Debian's MyST); conf.py imports this femcell.
SYSTEM_PYTHON = "/usr/bin/python3"
sys.path.insert(0, str(ROOT / "tools"))

import paper_equations  # noqa: E402
import results_tables  # noqa: E402
import scene_keys  # noqa: E402


@pytest.fixture(scope="module")
def book(tmp_path_factory) -> Path:
    """The book built once for this module: -W --keep-going, so any warning fails here."""
    out = tmp_path_factory.mktemp("book")
    cmd = [SYSTEM_PYTHON, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q"]
    cmd += ["-d", str(out / "doctrees"), str(ROOT / "docs"), str(out / "html")]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, f"sphinx-build failed:\n{proc.stderr[-6000:]}"
    assert not proc.stderr.strip(), f"sphinx-build warned:\n{proc.stderr[-6000:]}"
    return out / "html"


def test_the_book_builds_with_every_page(book):
    pages = {
        p.relative_to(ROOT / "docs").with_suffix(".html") for p in (ROOT / "docs").rglob("*.md")
    }
    pages = {p for p in pages if "_build" not in p.parts}
    missing = sorted(str(p) for p in pages if not (book / p).is_file())
    assert not missing, f"pages without HTML: {missing}"
    assert (book / "_static" / "mathjax" / "MathJax.js").is_file(), "MathJax not copied"


def test_every_exported_name_is_in_the_api_reference(book):
    import femcell

    html = (book / "api.html").read_text()
    documented = set(re.findall(r'id="femcell\.(\w+)"', html))
    exported = {n for n in femcell.__all__ if not n.startswith("_")}
    assert exported - documented == set(), f"exported but not documented: {exported - documented}"


def test_every_scene_key_is_in_the_keys_page(book):
    html = (book / "guide" / "scene-keys.html").read_text()
    keys = [f"{r.section}.{r.key}" if r.section else r.key for r in scene_keys.key_rows()]
    sections = {r.section for r in scene_keys.key_rows()}
    assert {"cell", "injection", "bubble", "numerics", "stopping", "output"} <= sections
    missing = [
        k
        for k in keys
        if f'<code class="docutils literal notranslate"><span class="pre">{k}</span>' not in html
    ]
    assert not missing, f"scene keys not listed: {missing}"


def test_every_command_has_its_help_in_the_cli_reference(book):
    from femcell.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    html = (book / "cli.html").read_text()
    missing = [name for name in sub.choices if f'id="femcell-{name}"' not in html]
    assert not missing, f"commands without a help section: {missing}"


def test_every_figure_demo_has_a_gallery_page():
    demos = sorted(p.stem for p in (ROOT / "demos").glob("fig*.py"))
    pages = {p.stem for p in (ROOT / "docs" / "gallery").glob("*.md")}
    assert [d for d in demos if d not in pages] == []


def test_every_gallery_picture_is_small():
    for png in (ROOT / "docs" / "gallery").glob("*.png"):
        assert png.stat().st_size < 250_000, f"{png.name}: shrink it (tools/gallery.py)"


def test_every_results_file_carries_its_provenance():
    assert results_tables.check_all() == []


def test_a_results_file_without_its_commit_is_refused(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(
        '{"source": {"date": "2026-12-22", "machine": "m"}, "columns": ["a"], "rows": [[1]]}'
    )
    with pytest.raises(results_tables.ResultsError, match="commit"):
        results_tables.render(path)
    source = {"date": "2026-12-22", "commit": "c0ffee0", "machine": "m"}
    path.write_text(json.dumps({"source": source, "columns": ["a", "b"], "rows": [[1]]}))
    with pytest.raises(results_tables.ResultsError, match="row 0 has 1 cells"):
        results_tables.render(path)


def test_a_results_table_shows_the_columns_asked_for(tmp_path):
    path = tmp_path / "t.json"
    source = {"date": "2026-12-22", "commit": "c0ffee0", "machine": "m"}
    path.write_text(json.dumps({"source": source, "columns": ["a", "b", "c"], "rows": [[1, 2, 3]]}))
    text = results_tables.render(path, columns=["c", "a"])
    assert "| c | a |" in text and "| 3 | 1 |" in text and "| b" not in text
    with pytest.raises(results_tables.ResultsError, match="no column 'd'"):
        results_tables.render(path, columns=["d"])


def test_paper_equation_numbers_follow_revtex():
    tex = r"""
    \begin{equation}\label{eq:one} a \end{equation}
    \begin{subequations}\label{eq:block}
    \begin{equation}\label{eq:two} b \end{equation}
    \begin{gather} c \\ d \label{eq:four} \end{gather}
    \end{subequations}
    \begin{gather}\label{eq:five} \begin{gathered} e \\ f \end{gathered} \end{gather}
    \begin{gather} g \nonumber \\ h \label{eq:six} \end{gather}
    % \begin{equation}\label{eq:commented} \end{equation}
    \appendix
    \begin{equation}\label{eq:app} i \end{equation}
    """
    numbers = paper_equations.equation_numbers(tex)
    assert numbers == {
        "eq:one": "1",
        "eq:block": "2",
        "eq:two": "2a",
        "eq:four": "2c",
        "eq:five": "3",
        "eq:six": "4",
        "eq:app": "A1",
    }
