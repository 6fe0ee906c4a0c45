"""`femcell scenes` and `femcell show`: the derived numbers as TOML comments above the scene."""

from __future__ import annotations

import re

import pytest

from femcell.cli import main
from femcell.config.derived import si_numbers
from femcell.config.toml_io import load_scene


def test_show_prints_the_derived_numbers_as_toml_comments(capsys, tmp_path):
    assert main(["show", "experiment"]) == 0
    text = capsys.readouterr().out
    assert "# Q0/Rout = 1.777, above the single-phase choking threshold 1.3656" in text
    assert "# compressibility C = 4 Q0 V0/(Rout^2 p_a) = 0.02545 (V0 = 8)" in text
    assert "# time scale 12 mu d^3/(G b0^3) = 2.68 s, t_end = 60 s" in text
    (tmp_path / "e.toml").write_text(text)
    assert load_scene(tmp_path / "e.toml") == load_scene("experiment")  # still valid TOML
    assert main(["show", "single-phase"]) == 0
    text = capsys.readouterr().out
    assert "Q0/Rout = 1, below" in text and "compressibility" not in text and "scale" not in text


def shown_si_numbers(text: str) -> dict[str, str]:
    """The ``name = value`` pairs of the comment block ``# [physical] converts to ...``."""
    lines = text.splitlines()
    start = lines.index("# [physical] converts to the non-dimensional numbers")
    block = []
    for line in lines[start + 1 :]:
        if not line.startswith("#   "):
            break
        block.append(line[4:])
    return dict(re.findall(r"([A-Za-z_][\w ]*?) = ([^,]+)", ", ".join(block)))


def test_show_of_an_si_scene_prints_its_nondimensional_numbers(capsys, tmp_path):
    assert main(["show", "experiment", "--set", "physical.Q0='300 ml/min'"]) == 0
    text = capsys.readouterr().out
    shown = shown_si_numbers(text)
    names = ["Rout", "Q0", "Gamma", "film parameter C", "H", "p_a", "V0", "Rinit", "t_end"]
    assert list(shown) == names
    scene = load_scene("experiment", ["physical.Q0='300 ml/min'"])
    expected = {
        "Rout": scene.cell.Rout,
        "Q0": scene.injection.Q0,
        "Gamma": scene.bubble.Gamma,
        "film parameter C": scene.bubble.C,
        "H": scene.bubble.H,
        "p_a": scene.injection.p_a,
        "V0": scene.V0,
        "Rinit": scene.bubble.Rinit,
        "t_end": scene.stopping.t_end,
    }
    for name, value in expected.items():
        assert float(shown[name]) == pytest.approx(value, rel=1e-5), name
    assert float(shown["Q0"]) == pytest.approx(load_scene("experiment").injection.Q0 * 2 / 3)
    assert list(si_numbers(scene).values()) == list(expected.values())
    (tmp_path / "e.toml").write_text(text)
    assert load_scene(tmp_path / "e.toml") == scene  # the comments keep it valid TOML


def test_show_of_an_si_scene_without_gas_reservoir_says_V0_none(capsys):
    assert main(["show", "experiment", "--set", "injection.law=incompressible"]) == 0
    assert shown_si_numbers(capsys.readouterr().out)["V0"] == "none"
    assert main(["show", "two-phase"]) == 0
    assert "[physical] converts" not in capsys.readouterr().out
