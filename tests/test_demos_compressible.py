"""The compressible-gas demos (paper Figs. 6 and 9) in their --fast form: h = 0.2, fewer runs,
each ending in its asserts on what the figure shows."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

DEMOS = Path(__file__).resolve().parents[1] / "demos"


def _demo(name):
    """Load a demo as `python demos/NAME.py` would: with demos/ on the path (demos.common)."""
    if str(DEMOS) not in sys.path:
        sys.path.insert(0, str(DEMOS))
    spec = importlib.util.spec_from_file_location(name, DEMOS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["fig6_compressible", "fig9_near_choking"])
def test_demo_fast(name, tmp_path):
    path = _demo(name).main(["--fast", "--out", str(tmp_path / name)])
    assert path.is_file() and path.stat().st_size > 10_000
