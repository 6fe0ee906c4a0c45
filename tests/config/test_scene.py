"""The Scene: defaults, the conditions across sections, derived values, overrides, dicts,
and the SI scene (PhysicalScene, scene_from_physical)."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from femcell.config.scene import PhysicalScene, Scene, scene_from_physical
from femcell.config.schema import Bubble, Cell, Injection
from femcell.config.toml_io import load_scene, scene_to_toml
from femcell.config.units import PhysicalParameters

# The paper's preliminary experiment (fig:exp), SI units.
EXPERIMENT = PhysicalParameters(
    Rout=60e-3, b0=2e-3, d=15e-3, G=1.36e3, mu=0.72, gamma=63e-3, Q0=450e-6 / 60
)


def two_phase(**sections) -> Scene:
    return Scene(injection=Injection(law="incompressible"), **sections)


@pytest.fixture(scope="module")
def experiment() -> PhysicalScene:
    return load_scene("experiment")


def test_defaults_are_valid_and_as_documented():
    s = Scene()
    assert (s.cell.Rout, s.cell.geometry, s.cell.r_inlet) == (20.0, "axisymmetric", 0.05)
    assert (s.injection.law, s.injection.Q0, s.injection.p_a) == ("single-phase", 20.0, math.inf)
    assert s.injection.V0 is None and s.V0 is None
    assert (s.bubble.Rinit, s.bubble.Gamma, s.bubble.C, s.bubble.H) == (0.5, 0.0, 0.0, 0.0)
    assert s.numerics.h_rim == 0.025 and s.numerics.solver == "condensed"
    assert s.numerics.singular_subtraction is True and s.numerics.snes_max_it == 12
    assert (s.stopping.t_end, s.stopping.b_choke, s.stopping.escape_gap) == (20.0, 0.05, 0.1)
    assert s.stopping.steady_tol == 1e-4
    assert (s.output.profiles_every, s.output.fields_every, s.output.checkpoint_every) == (
        1,
        10,
        20,
    )


def test_rinit_is_checked_against_the_rim_for_two_phase_only():
    with pytest.raises(ValueError, match=r"bubble.Rinit = 19.95: must be > 0 and < cell.Rout"):
        two_phase(bubble=Bubble(Rinit=19.95))
    two_phase(bubble=Bubble(Rinit=19.85))
    Scene(bubble=Bubble(Rinit=19.95))  # single-phase ignores the bubble
    with pytest.raises(ValueError, match="bubble.Rinit"):
        two_phase(bubble=Bubble(Rinit=5.0), cell=Cell(Rout=5.0))


def test_sections_may_be_given_as_mappings():
    s = Scene(cell={"Rout": 10}, injection={"law": "incompressible"})
    assert s.cell == Cell(Rout=10.0) and s.two_phase
    with pytest.raises(ValueError, match="unknown key.*cell.R_out.*allowed in \\[cell\\]"):
        Scene(cell={"R_out": 10})


# --- derived values --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "law, two, comp, V0",
    [
        ("single-phase", False, False, None),
        ("incompressible", True, False, None),
        ("syringe", True, True, 200.0),
        ("bottle", True, True, 0.125),
    ],
)
def test_law_properties_and_default_V0(law, two, comp, V0):
    s = Scene(injection=Injection(law=law, p_a=10.0))
    assert (s.two_phase, s.compressible, s.V0) == (two, comp, V0)


def test_V0_follows_geometry_and_explicit_value_wins():
    planar = {"cell.geometry": "planar", "injection.p_a": 10.0}
    assert load_scene("syringe").replace(planar).V0 == 400.0  # Rout * Rout
    assert load_scene("bottle").replace(planar).V0 == 10.0  # Rout * Rinit
    assert load_scene("bottle").with_updates(injection__V0=3.0).V0 == 3.0
    assert load_scene("two-phase").replace({"injection.V0": 3}).V0 is None


# --- overrides and dicts ---------------------------------------------------------------------


def test_replace_returns_a_new_validated_scene():
    s = load_scene("two-phase")
    t = s.replace({"injection.Q0": 29, "name": "faster", "stopping.t_end": 5})
    assert (t.injection.Q0, t.name, t.stopping.t_end) == (29.0, "faster", 5.0)
    assert s.injection.Q0 == 20.0 and s.name == "two-phase"
    assert s.with_updates(**{"injection.Q0": 29.0}).injection.Q0 == 29.0
    assert s.with_updates(injection__Q0=29.0).injection.Q0 == 29.0
    with pytest.raises(ValueError, match="injection.Q0 = -2.0"):
        s.replace({"injection.Q0": -2})
    with pytest.raises(ValueError, match="allowed in \\[injection\\]: law, Q0, p_a, V0"):
        s.replace({"injection.Q": 1})
    with pytest.raises(ValueError, match="unknown section 'gas'.*allowed: cell, injection"):
        s.replace({"gas.Q0": 1})
    with pytest.raises(ValueError, match="unknown key 'Q0'"):
        s.replace({"Q0": 1})


def test_derived_defaults_keep_following_their_sources():
    s = Scene()
    assert s.replace({"numerics.h_surface": 0.2}).numerics.h_rim == 0.05
    pinned = s.replace({"numerics.h_rim": 0.04})
    assert pinned.replace({"numerics.h_surface": 0.2}).numerics.h_rim == 0.04
    assert load_scene("syringe").replace({"cell.Rout": 10}).V0 == 50.0


def test_to_dict_is_jsonable_and_resolved():
    s = load_scene("syringe")
    d = s.to_dict()
    assert json.loads(json.dumps(d, allow_nan=False)) == d
    assert d["injection"]["V0"] == 200.0 and d["numerics"]["h_rim"] == 0.025
    assert Scene().to_dict()["injection"]["p_a"] == math.inf
    assert set(d) == {"name", "description", "cell", "injection", "bubble", "numerics"} | {
        "stopping",
        "output",
    }
    assert Scene.from_dict(d).V0 == s.V0
    raw = s.to_dict(resolved=False)
    assert raw["injection"]["V0"] is None and raw["numerics"]["h_rim"] is None
    assert Scene.from_dict(raw) == s
    assert Scene.from_dict(Scene().to_dict()) == Scene()


def test_from_dict_rejects_unknown_sections_and_keys():
    with pytest.raises(ValueError, match="unknown section.*'gas'.*allowed: name, description"):
        Scene.from_dict({"gas": {}})
    with pytest.raises(ValueError, match="numerics.tol.*allowed in \\[numerics\\]: h_surface"):
        Scene.from_dict({"numerics": {"tol": 1}})
    with pytest.raises(ValueError, match="\\[bubble\\] must be a table"):
        Scene.from_dict({"bubble": 3})


# --- SI scenes -------------------------------------------------------------------------------


def test_scene_from_physical():
    s = scene_from_physical(EXPERIMENT, numerics={"solver": "lu"}, name="exp")
    nd = EXPERIMENT.nondimensional()
    assert s.name == "exp" and s.injection.law == "syringe" and s.numerics.solver == "lu"
    assert s.cell.Rout == pytest.approx(4.0) and s.injection.Q0 == nd["Q0"]
    assert (s.bubble.Gamma, s.bubble.C, s.bubble.H) == (nd["Gamma"], nd["C"], nd["H"])
    assert s.injection.p_a == nd["p_a"] and s.V0 == 8.0  # the cell volume 4**2 / 2
    V0 = 2 * math.pi * EXPERIMENT.b0 * EXPERIMENT.d**2
    given = dataclasses.replace(EXPERIMENT, V0=3 * V0, Rinit=30e-3)
    s = scene_from_physical(given, law="bottle", stopping__t_end=2.0)
    assert s.V0 == pytest.approx(3.0) and s.bubble.Rinit == pytest.approx(2.0)
    assert s.stopping.t_end == 2.0


def test_physical_overrides_and_conflicts(experiment, tmp_path):
    s = experiment.replace({"physical.Q0": "300 ml/min", "numerics.h_surface": 0.2})
    assert s.injection.Q0 == pytest.approx(experiment.injection.Q0 * 300 / 450, rel=1e-12)
    assert s.numerics.h_surface == 0.2 and s.physical.given["Q0"] == "300 ml/min"
    assert load_scene("experiment", ["physical.Q0='300 ml/min'"]) == s.replace(
        {"numerics.h_surface": 0.1}
    )
    with pytest.raises(ValueError, match=r"injection.Q0 is set by .*override physical.Q0"):
        experiment.replace({"injection.Q0": 3.0})
    path = tmp_path / "both.toml"
    path.write_text(scene_to_toml(experiment) + "\n")
    text = path.read_text().replace("[cell]\n", "[cell]\nRout = 5.0\n")
    path.write_text(text)
    with pytest.raises(ValueError, match=r"cell.Rout = 5.0 is set by \[physical\]"):
        load_scene(path)
    with pytest.raises(ValueError, match=r"unknown key\(s\) physical.nu"):
        load_scene("experiment", ["physical.nu=0.495"])
    with pytest.raises(ValueError, match=r"\[physical\] needs physical.b0"):
        Scene.from_dict({"physical": {"Rout": 1, "d": 1, "G": 1, "mu": 1, "gamma": 1, "Q0": 1}})
