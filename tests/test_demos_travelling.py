"""The travelling-wave demos (paper Figs. 10-12) in their --fast form: each ends in asserts on
what its figure shows, so running it is the test."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

DEMOS = Path(__file__).resolve().parents[1] / "demos"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, DEMOS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["fig10_travelling_wave", "fig11_films"])
def test_travelling_wave_demo_fast(name, tmp_path):
    load(name).main(["--fast", "--out", str(tmp_path)])
    assert any(tmp_path.glob("*.png"))


def test_fig12_demo_fast(tmp_path, monkeypatch):

    demo = load("fig12_reduced")
    front_table, bulge_table = demo.front_table, demo.bulge_table
    monkeypatch.setattr(
        demo, "front_table", lambda *a, **k: front_table(*a, **k, cache_dir=tmp_path)
    )
    monkeypatch.setattr(demo, "bulge_table", lambda **k: bulge_table(**k, cache_dir=tmp_path))
    demo.main(["--fast", "--out", str(tmp_path)])
    assert (tmp_path / "fig12.png").is_file() and (tmp_path / "comparison.json").is_file()
