"""The quasi-steady choking boundary of a phase diagram (femcell.studies.phase.quasisteady)."""

from __future__ import annotations

from phase_fakes import SCENE, X

from femcell.config.toml_io import load_scene
from femcell.studies.phase import (
    parse_axis,
    quasisteady_applies,
)


def test_the_quasisteady_boundary_applies_only_to_its_case():
    y = parse_axis("injection.Q0=26:30:3")
    assert quasisteady_applies(SCENE, X, y) is None
    assert quasisteady_applies(SCENE, y, X) is None
    assert "surface tension" in quasisteady_applies(SCENE.replace({"bubble.Gamma": 1.0}), X, y)
    bottle = load_scene("choke", ["injection.law=bottle", "injection.p_a=1.0"])
    assert "incompressible" in quasisteady_applies(bottle, X, y)
    assert "keys" in quasisteady_applies(SCENE, X, parse_axis("cell.Rout=20:30:2"))


def test_quasisteady_rows_are_reused_only_for_the_same_scene(tmp_path):
    from femcell.studies.phase import read_quasisteady, write_quasisteady

    rows = [
        dict(gap=6.0, R=14.0, Q_max=29.1, stop="b_min < 0.03", wall_s=3.0),
        dict(gap=8.0, R=12.0, error="RuntimeError: no solution"),
    ]
    path = tmp_path / "quasisteady.csv"
    write_quasisteady(path, SCENE, rows)
    assert read_quasisteady(path, SCENE) == {6.0: rows[0]}  # the failed one is tried again
    assert read_quasisteady(path, SCENE.replace({"cell.Rout": 25.0})) == {}
    assert read_quasisteady(tmp_path / "none.csv", SCENE) == {}
