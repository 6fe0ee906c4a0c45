"""Numbers derived from a scene for `femcell show` (the printing: tests/cli/test_scenes.py)."""

from __future__ import annotations

import pytest

from femcell.config.derived import CHOKING_Q_OVER_ROUT, derived_numbers, si_numbers
from femcell.config.toml_io import load_scene


def test_si_numbers_are_the_conversion_of_the_physical_table():
    scene = load_scene("experiment")
    converted = scene.physical.nondimensional()  # V0 not given: None, the scene resolves it
    numbers = si_numbers(scene)
    assert list(numbers) == ["Rout", "Q0", "Gamma", "C", "H", "p_a", "V0", "Rinit", "t_end"]
    for name, value in converted.items():
        assert numbers[name] == (scene.V0 if name == "V0" else value), name
    assert numbers["V0"] == pytest.approx(8.0)  # the syringe default, the cell volume


def test_derived_numbers_by_kind_of_scene():
    plain = derived_numbers(load_scene("single-phase"))
    assert plain == {"Q0_over_Rout": 1.0, "choking_threshold_Q0_over_Rout": CHOKING_Q_OVER_ROUT}
    syringe = derived_numbers(load_scene("syringe"))
    assert syringe["V0"] == 200.0 and syringe["compressibility"] == pytest.approx(
        4 * 20 * 200 / (20**2 * 10)
    )
    si = derived_numbers(load_scene("experiment"))
    assert si["t_end_s"] == pytest.approx(60.0, rel=1e-12)
    assert si["nondimensional"] == si_numbers(load_scene("experiment"))
