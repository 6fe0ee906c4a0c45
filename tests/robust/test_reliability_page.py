"""docs/guide/reliability.md's table of what is tested matches the tests: every file it names
exists, every test file of tests/robust is in it, each property test's stated count is its
max_examples, and the stated total of drawn inputs is their sum."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAGE = (ROOT / "docs" / "guide" / "reliability.md").read_text()
ROWS = [line for line in PAGE.splitlines() if line.startswith("| ") and "`tests/" in line]
PROPERTY = re.compile(r"Hypothesis, `(test_\w+)`: (\d+) cases")


def test_every_named_test_file_exists_and_every_robust_test_is_named():
    named = {m for row in ROWS for m in re.findall(r"`(tests/[\w/]+\.py)`", row)}
    assert named and all((ROOT / path).is_file() for path in named), sorted(named)
    robust = {f"tests/robust/{p.name}" for p in (ROOT / "tests" / "robust").glob("test_*.py")}
    assert robust - {"tests/robust/test_reliability_page.py"} <= named, robust - named


def test_property_counts_are_the_tests_max_examples():
    stated = {}
    for row in ROWS:
        module = re.search(r"`tests/robust/(test_\w+)\.py`", row)
        for name, count in PROPERTY.findall(row):
            test = getattr(importlib.import_module(module.group(1)), name)
            settings = test._hypothesis_internal_use_settings  # what @settings attached
            assert settings.derandomize and settings.database is None, name
            assert settings.max_examples == int(count), (name, settings.max_examples, count)
            stated[name] = int(count)
    assert len(stated) == 4, stated
    total = sum(stated.values())
    assert f"the property tests draw {total} inputs" in PAGE.replace("\n", " ")
