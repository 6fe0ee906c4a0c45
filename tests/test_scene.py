"""Scenes: validation messages, derived values, overrides, dict/TOML round trips, SI conversion."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from importlib import resources

import pytest

from femcell.config.scene import (
    Bubble,
    Cell,
    Injection,
    Numerics,
    Output,
    Scene,
    SceneError,
    Stopping,
    bundled_scenes,
    cell_volume,
    enclosed_volume,
    load_scene,
    parse_override,
    save_scene,
    scene_to_toml,
)
from femcell.config.units import PhysicalParameters, nondimensional, scene_from_physical

# The paper's preliminary experiment (fig:exp), SI units.
EXPERIMENT = PhysicalParameters(
    Rout=60e-3, b0=2e-3, d=15e-3, G=1.36e3, mu=0.72, gamma=63e-3, Q0=450e-6 / 60
)


def two_phase(**sections) -> Scene:
    return Scene(injection=Injection(law="incompressible"), **sections)


# --- validation ------------------------------------------------------------------------------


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


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: Injection(Q0=-1.0), "injection.Q0 = -1.0: must be >= 0"),
        (lambda: Cell(Rout=1.0), "cell.Rout = 1.0: must be > 1 and <= 500"),
        (lambda: Cell(Rout=501), "cell.Rout = 501.0: must be > 1 and <= 500"),
        (lambda: Cell(r_inlet=0.0), "cell.r_inlet = 0.0: must be > 0"),
        (lambda: Cell(Rout=4.0, r_inlet=2.0), "cell.r_inlet = 2.0: must be < 0.5 * cell.Rout"),
        (lambda: Cell(geometry="sphere"), "cell.geometry = 'sphere': must be one of"),
        (lambda: Injection(law="pump"), "'single-phase', 'incompressible', 'syringe', 'bottle'"),
        (lambda: Injection(p_a=0.0), "injection.p_a = 0.0: must be > 0"),
        (lambda: Injection(law="syringe"), "injection.p_a = inf: must be finite for"),
        (lambda: Injection(law="bottle", p_a=10, V0=0), "injection.V0 = 0.0: must be > 0"),
        (lambda: Injection(Q0="fast"), "injection.Q0 = 'fast': must be a number"),
        (lambda: Injection(Q0=True), "injection.Q0 = True: must be a number"),
        (lambda: Injection(Q0=math.nan), "injection.Q0 = nan: must be a number, not nan"),
        (lambda: Injection(Q0=math.inf), "injection.Q0 = inf: must be finite"),
        (lambda: Bubble(Rinit=0), "bubble.Rinit = 0.0: must be > 0"),
        (lambda: Bubble(Gamma=-0.1), "bubble.Gamma = -0.1: must be >= 0"),
        (lambda: Bubble(C=-1), "bubble.C = -1.0: must be >= 0"),
        (lambda: Bubble(H=-1), "bubble.H = -1.0: must be >= 0"),
        (
            lambda: Numerics(dt_initial=1.0),
            "numerics.dt_initial = 1.0: must be <= numerics.dt_max = 0.1",
        ),
        (
            lambda: Numerics(dt_initial=1e-8),
            "numerics.dt_initial = 1e-08: must be >= numerics.dt_min = 1e-07",
        ),
        (lambda: Numerics(h_rim=0.2), "numerics.h_rim = 0.2: must be <= numerics.h_surface"),
        (lambda: Numerics(h_surface=0.5), "numerics.h_surface = 0.5: must be <= numerics.h_max"),
        (lambda: Numerics(growth=0.9), "numerics.growth = 0.9: must be > 1 and <= 3"),
        (lambda: Numerics(solver="gmres"), "numerics.solver = 'gmres': must be one of"),
        (lambda: Numerics(snes_max_it=2.5), "numerics.snes_max_it = 2.5: must be an integer"),
        (lambda: Numerics(max_retries=-1), "numerics.max_retries = -1: must be >= 0"),
        (lambda: Numerics(singular_subtraction=1), "must be true or false"),
        (lambda: Stopping(t_end=0), "stopping.t_end = 0.0: must be > 0"),
        (lambda: Stopping(b_choke=1.0), "stopping.b_choke = 1.0: must be > 0 and < 1"),
        (lambda: Stopping(escape_gap=0), "stopping.escape_gap = 0.0: must be > 0"),
        (lambda: Stopping(steady_tol=-1), "stopping.steady_tol = -1.0: must be >= 0"),
        (
            lambda: Stopping(b_choke=0.01, b_floor=0.02),
            "stopping.b_floor = 0.02: must be <= stopping.b_choke = 0.01",
        ),
        (lambda: Stopping(collapse_ratio=1), "stopping.collapse_ratio = 1.0: must be > 1"),
        (lambda: Stopping(diverge_factor=0.5), "stopping.diverge_factor = 0.5: must be > 1"),
        (
            lambda: Numerics(h_rim=0.01, h_corner=0.02),
            "numerics.h_corner = 0.02: must be <= numerics.h_rim = 0.01",
        ),
        (lambda: Output(profiles_every=0), "output.profiles_every = 0: must be >= 1"),
        (lambda: Output(fields_every=-1), "output.fields_every = -1: must be >= 0"),
        (lambda: Scene(name=3), "name = 3: must be a string"),
    ],
)
def test_bad_values_name_field_value_and_range(make, message):
    with pytest.raises(ValueError) as err:
        make()
    assert message in str(err.value)


def test_values_are_normalised_to_the_field_types():
    assert Injection(Q0=29).Q0 == 29.0 and isinstance(Injection(Q0=29).Q0, float)
    assert Injection(p_a=math.inf).p_a == math.inf
    n = Numerics(snes_max_it=5.0, singular_subtraction=False, h_rim="none")
    assert n.snes_max_it == 5 and isinstance(n.snes_max_it, int)
    assert n.singular_subtraction is False and n.h_rim == n.h_surface / 4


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


def test_enclosed_and_cell_volume():
    assert enclosed_volume(3.0, 20.0, "axisymmetric") == 4.5
    assert enclosed_volume(3.0, 20.0, "planar") == 60.0
    assert cell_volume(20.0) == 200.0 and cell_volume(20.0, "planar") == 400.0
    with pytest.raises(ValueError, match="cell.geometry = 'cone'"):
        enclosed_volume(1.0, 2.0, "cone")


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


# --- TOML ------------------------------------------------------------------------------------

EXPECTED = {
    "single-phase": {"law": "single-phase", "Q0": 20.0, "t_end": 20.0},
    "two-phase": {"law": "incompressible", "Q0": 20.0, "Gamma": 0.0, "H": 0.0, "C": 0.0},
    "two-phase-st": {"law": "incompressible", "Gamma": 1.0, "H": 0.1 * math.pi / 4},
    "choke": {"law": "incompressible", "Q0": 29.0, "Rinit": 0.5, "t_end": 5.0},
    "syringe": {"law": "syringe", "Q0": 20.0, "p_a": 10.0, "V0": 200.0},
    "bottle": {"law": "bottle", "Q0": 20.0, "p_a": 10.0, "V0": 0.125},
    "near-choke": {"law": "syringe", "Q0": 40.0, "p_a": 1000.0, "V0": 200.0, "Gamma": 0.0},
    "near-choke-bottle": {"law": "bottle", "Q0": 40.0, "p_a": 1000.0, "V0": 0.125, "H": 0.0},
}


def test_bundled_scenes_are_listed_and_packaged():
    assert sorted(bundled_scenes()) == sorted([*EXPECTED, "experiment"])  # SI: test_units.py
    folder = resources.files("femcell") / "scenes"
    assert all((folder / f"{n}.toml").is_file() for n in EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bundled_scene_values(name):
    s = load_scene(name)
    assert s.name == name and "Fig." in s.description and "\n" not in s.description
    assert s.cell.Rout == 20.0
    got = {
        "law": s.injection.law,
        "Q0": s.injection.Q0,
        "p_a": s.injection.p_a,
        "V0": s.V0,
        "Rinit": s.bubble.Rinit,
        "Gamma": s.bubble.Gamma,
        "H": s.bubble.H,
        "C": s.bubble.C,
        "t_end": s.stopping.t_end,
    }
    for key, value in EXPECTED[name].items():
        assert got[key] == value, key
    if name == "two-phase-st":
        assert s.bubble.C == 0.1 / 12


def test_unknown_scene_name_lists_the_bundled_ones():
    with pytest.raises(ValueError, match="unknown scene 'chok'.*bundled scenes: bottle, choke"):
        load_scene("chok")
    with pytest.raises(SceneError, match="does not exist"):
        load_scene("/nonexistent/scene.toml")


def test_cli_overrides():
    s = load_scene(
        "choke",
        ["numerics.solver=lu", "injection.Q0 = 30", "numerics.singular_subtraction=false"],
    )
    assert (s.numerics.solver, s.injection.Q0, s.numerics.singular_subtraction) == (
        "lu",
        30.0,
        False,
    )
    assert load_scene("syringe", ["injection.p_a=inf", "injection.law=incompressible"]).V0 is None
    assert parse_override("description=two words") == ("description", "two words")
    assert parse_override('name="quoted"') == ("name", "quoted")
    assert parse_override("cell.geometry=planar") == ("cell.geometry", "planar")
    assert parse_override("injection.p_a=inf") == ("injection.p_a", math.inf)
    with pytest.raises(ValueError, match="expected section.key=value"):
        load_scene("choke", ["injection.Q0"])
    with pytest.raises(ValueError, match="allowed in \\[numerics\\]"):
        load_scene("choke", ["numerics.solvr=lu"])
    with pytest.raises(ValueError, match="numerics.snes_max_it = 'many': must be an integer"):
        load_scene("choke", ["numerics.snes_max_it=many"])


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_toml_round_trip_of_bundled_scenes(name, tmp_path):
    s = load_scene(name)
    assert load_scene(save_scene(s, tmp_path / "s.toml")) == s


def test_toml_round_trip_of_awkward_values(tmp_path):
    s = Scene(
        name='a "quoted" \\ name',
        description="line one\nline two\ttab, unicode \u03b3, control \x01 \x7f",
        cell=Cell(Rout=7.3, geometry="planar", r_inlet=0.1),
        injection=Injection(law="bottle", Q0=1 / 3, p_a=559.0, V0=1e-17),
        bubble=Bubble(Rinit=0.1, Gamma=0.1737, C=0.06396, H=0.1 * math.pi / 4),
        numerics=Numerics(h_rim=0.03, dt_min=1e-12, solver="lu", singular_subtraction=False),
        stopping=Stopping(t_end=1e16, steady_tol=0),
        output=Output(fields_every=0),
    )
    text = scene_to_toml(s)
    tomllib.loads(text)  # valid TOML
    assert load_scene(save_scene(s, tmp_path / "awkward.toml")) == s
    assert "p_a = inf" in scene_to_toml(Scene())
    assert "V0" not in scene_to_toml(Scene()) and "h_rim" not in scene_to_toml(Scene())


def test_toml_file_without_name_takes_its_stem(tmp_path):
    path = tmp_path / "my-run.toml"
    path.write_text('[injection]\nlaw = "incompressible"\nQ0 = 5\n')
    s = load_scene(path)
    assert (s.name, s.injection.Q0, s.two_phase) == ("my-run", 5.0, True)
    path.write_text("[injection]\nlaw = 3\n")
    with pytest.raises(ValueError, match="injection.law = 3: must be a string"):
        load_scene(str(path))


# --- SI conversion ---------------------------------------------------------------------------


def test_nondimensional_numbers_of_the_preliminary_experiment():
    nd = nondimensional(EXPERIMENT)
    assert nd["Rout"] == pytest.approx(4.0, rel=1e-12)
    assert nd["Q0"] == pytest.approx(7.11, rel=5e-3)
    assert nd["Gamma"] == pytest.approx(0.174, rel=5e-3)
    assert nd["C"] == pytest.approx(0.064, rel=5e-3)
    assert nd["p_a"] == pytest.approx(559, rel=5e-3)
    assert nd["Rinit"] == 0.5 and nd["V0"] is None
    ratio = EXPERIMENT.b0 / EXPERIMENT.d
    assert nd["Gamma"] == pytest.approx(ratio / (12 * nd["C"]), rel=1e-12)
    assert nd["Gamma"] == pytest.approx(4 / math.pi / ratio * nd["H"], rel=1e-12)


def test_scales_are_consistent():
    p = EXPERIMENT
    assert p.length_scale == p.d and p.gap_scale == p.b0
    assert p.pressure_scale == pytest.approx(p.G * p.b0 / p.d)
    assert p.time_scale == pytest.approx(12 * p.mu * p.d**3 / (p.G * p.b0**3))
    # A flux times a time is a volume, and the volume scale is 2 pi b0 d^2.
    assert p.flux_scale * p.time_scale == pytest.approx(p.volume_scale, rel=1e-12)
    assert p.Q0 / p.flux_scale == pytest.approx(p.nondimensional()["Q0"], rel=1e-12)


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


def test_physical_parameters_are_validated():
    with pytest.raises(ValueError, match="physical.b0 = -0.002: must be > 0"):
        dataclasses.replace(EXPERIMENT, b0=-2e-3)
    with pytest.raises(TypeError):
        PhysicalParameters(Rout=1.0)  # the SI quantities have no defaults


def test_petsc_table_validated_and_round_trips(tmp_path):
    options = {"ksp_type": "preonly", "snes_max_linear_solve_fail": 3, "ksp_view": True,
               "ksp_rtol": 1e-12}  # fmt: skip
    scene = Scene(numerics={"petsc": options})
    assert scene.numerics.petsc == options
    assert "[numerics.petsc]" not in scene_to_toml(Scene())
    again = load_scene(save_scene(scene, tmp_path / "p.toml"))
    assert again.numerics.petsc == options and again == scene
    assert Scene.from_dict(scene.to_dict()).numerics.petsc == options
    assert scene.replace({"numerics.petsc.ksp_type": "gmres"}).numerics.petsc["ksp_type"] == "gmres"
    for bad, message in [
        ({"-ksp_type": "cg"}, "numerics.petsc.-ksp_type: not a PETSc option name"),
        ({"ksp_rtol": math.inf}, "numerics.petsc.ksp_rtol = inf: must be finite"),
        ({"pc_type": ["lu"]}, "numerics.petsc.pc_type = ['lu']: must be a string, number"),
        ("lu", "numerics.petsc = 'lu': must be a table of PETSc options"),
    ]:
        with pytest.raises(SceneError, match=re.escape(message)):
            Numerics(petsc=bad)


def test_every_validation_error_is_a_scene_error():
    """The CLI tells bad input (exit 2) from failures by this type, not by the message."""
    for make in (
        lambda: Numerics(growth=1),
        lambda: Scene.from_dict({"gas": {}}),
        lambda: load_scene("chok"),
        lambda: parse_override("x"),
        lambda: Scene().replace({"numerics.tol": 1}),
    ):
        with pytest.raises(SceneError):
            make()


@pytest.mark.parametrize("integrator", ["be", "bdf2", None])
def test_presets_set_mesh_and_tolerances_and_explicit_keys_win(integrator):
    """Each integrator's presets (None: the scene names none, the default BDF2)."""
    from femcell.config.scene import BDF2_PRESETS, PRESETS

    table = PRESETS if integrator == "be" else BDF2_PRESETS
    named = [] if integrator is None else [f"numerics.integrator='{integrator}'"]
    fast = load_scene("two-phase", [*named, "numerics.preset='fast'"]).numerics
    assert (fast.h_surface, fast.step_tol, fast.dt_max) == tuple(
        table["fast"][k] for k in ("h_surface", "step_tol", "dt_max")
    )
    assert fast.h_rim == 0.25 * fast.h_surface  # h_rim still follows h_surface
    mixed = load_scene("two-phase", [*named, "numerics.preset='fast'", "numerics.h_surface=0.15"])
    assert mixed.numerics.h_surface == 0.15 and mixed.numerics.step_tol == fast.step_tol
    again = mixed.replace({"numerics.preset": "accurate"}).numerics
    assert again.h_surface == 0.15 and again.step_tol == table["accurate"]["step_tol"]
    default = load_scene("two-phase", named).numerics
    assert default.preset == "default" and default.h_surface == 0.1
    for scene in (load_scene("two-phase", [*named, "numerics.preset='fast'"]), mixed):
        assert Scene.from_dict(scene.to_dict(False)) == scene
        assert Scene.from_dict(scene.to_dict()) == scene
    with pytest.raises(SceneError, match="numerics.preset = 'quick'"):
        load_scene("two-phase", ["numerics.preset='quick'"])
