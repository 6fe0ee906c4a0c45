"""The Show table of docs/guide/stability.md is the demo's report, rendered by a script."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def renderer():
    spec = importlib.util.spec_from_file_location(
        "stability_table", ROOT / "benchmarks" / "stability_table.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_guide_carries_the_rendered_report():
    """`python benchmarks/stability_table.py --check` passes: the page's block is the render of
    benchmarks/results/fingering_stability_report.json (no typed numbers)."""
    assert renderer().main(["--check"]) == 0


def test_the_report_is_the_issue_table_with_provenance():
    """n = 2, 3, 4, 6, 8, 12 at R = 5, 10, 15, two scenes, three models; dated, with commit and
    machine; the full model's rates finite and positive (every mode grows at these speeds)."""
    report = json.loads((ROOT / "benchmarks/results/fingering_stability_report.json").read_text())
    assert {"date", "commit", "machine", "load"} <= set(report["source"])
    assert not report["source"]["fast"]
    assert set(report["table"]) == {"two-phase", "two-phase-st"}
    for t in report["table"].values():
        assert t["n"] == [2, 3, 4, 6, 8, 12] and t["R"] == [5.0, 10.0, 15.0]
        for model in ("full", "reduced", "rigid"):
            assert len(t[model]["sigma"]) == 3 and all(len(row) == 6 for row in t[model]["sigma"])
        assert all(s > 0 for row in t["full"]["sigma"] for s in row)


def test_a_stale_page_is_caught(tmp_path, monkeypatch):
    module = renderer()
    page = tmp_path / "stability.md"
    page.write_text(f"x\n{module.BEGIN}\n| 1 | typed |\n{module.END}\ny\n")
    monkeypatch.setattr(module, "PAGE", page)
    assert module.main(["--check"]) == 1
    assert module.main([]) == 0 and module.main(["--check"]) == 0
    assert page.read_text().startswith("x\n") and page.read_text().endswith(f"{module.END}\ny\n")
