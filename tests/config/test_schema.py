"""The scene schema: the sections' validation messages, presets, the PETSc table, and
describe_keys() (every key's kind, default, range and meaning, read off the same specs)."""

from __future__ import annotations

import dataclasses
import inspect
import math
import re

import pytest

from femcell.config.scene import Scene
from femcell.config.schema import (
    BDF2_PRESETS,
    PRESETS,
    SECTIONS,
    TOP_KEYS,
    Bubble,
    Cell,
    Injection,
    Numerics,
    Output,
    Stopping,
    cell_volume,
    describe_keys,
    enclosed_volume,
)
from femcell.config.toml_io import load_scene, save_scene, scene_to_toml
from femcell.config.units import PhysicalParameters
from femcell.config.validation import KeyInfo, SceneError

# --- validation ------------------------------------------------------------------------------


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


# --- derived values --------------------------------------------------------------------------


def test_enclosed_and_cell_volume():
    assert enclosed_volume(3.0, 20.0, "axisymmetric") == 4.5
    assert enclosed_volume(3.0, 20.0, "planar") == 60.0
    assert cell_volume(20.0) == 200.0 and cell_volume(20.0, "planar") == 400.0
    with pytest.raises(ValueError, match="cell.geometry = 'cone'"):
        enclosed_volume(1.0, 2.0, "cone")


# --- the PETSc table and the presets ---------------------------------------------------------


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


@pytest.mark.parametrize("integrator", ["be", "bdf2", None])
def test_presets_set_mesh_and_tolerances_and_explicit_keys_win(integrator):
    """Each integrator's presets (None: the scene names none, the default BDF2)."""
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


# --- describe_keys: the documentation's table of keys ----------------------------------------


def spec_fields():
    """(section, key, Spec) of every section field that carries a Spec."""
    return [
        (name, f.name, f.metadata["spec"])
        for name, cls in SECTIONS.items()
        for f in dataclasses.fields(cls)
        if "spec" in f.metadata
    ]


def test_describe_keys_lists_every_key_once_with_a_doc():
    rows = describe_keys()
    dotted = [row.dotted for row in rows]
    assert len(dotted) == len(set(dotted))
    expected = {*TOP_KEYS, "numerics.petsc.OPTION"}
    expected |= {f"{name}.{key}" for name, cls in SECTIONS.items() for key in cls.keys()}
    expected |= {f"physical.{key}" for key in PhysicalParameters.keys()}
    assert set(dotted) == expected - {"numerics.petsc"}  # the table is its own row
    assert all(isinstance(row, KeyInfo) and row.doc.strip() and row.allowed for row in rows)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rows[0].doc = "changed"


def test_describe_keys_defaults_are_what_a_scene_gets():
    scene = Scene()
    for row in describe_keys():
        if row.section in SECTIONS and row.default is not None:
            assert getattr(getattr(scene, row.section), row.key) == row.default, row.dotted
    table = {row.dotted: row for row in describe_keys()}
    assert table["numerics.dt_max"].default == BDF2_PRESETS["default"]["dt_max"]  # BDF2's
    assert table["numerics.h_rim"].default is None  # follows h_surface
    assert table["injection.p_a"].default == math.inf and table["physical.p_a"].default == 101325
    assert table["physical.Q0"].default is None and "required" in table["physical.Q0"].allowed
    assert table["name"].section == "" and table["numerics.petsc.OPTION"].section == (
        "numerics.petsc"
    )


def test_describe_keys_allowed_reads_like_the_errors():
    table = {row.dotted: row for row in describe_keys()}
    assert table["cell.Rout"].allowed == "> 1 and <= 500"
    assert table["numerics.h_rim"].allowed == "> 0 and <= numerics.h_surface; or none"
    assert table["injection.law"].allowed == (
        "one of 'single-phase', 'incompressible', 'syringe', 'bottle'"
    )
    assert table["numerics.singular_subtraction"].allowed == "true or false"
    assert table["output.profiles_every"].kind == "integer"
    assert table["physical.Q0"].allowed.startswith(">= 0; required")
    assert "ml/min" in table["physical.Q0"].allowed and "mm" in table["physical.Rout"].allowed


def violating(op: str, bound: float, kind: type) -> float:
    """A value just on the wrong side of ``op bound``."""
    step = 1 if kind is int else 1e-9 * max(1.0, abs(bound))
    return {">": bound, "<": bound, ">=": bound - step, "<=": bound + step}[op]


# Every numeric bound of every field (bounds naming another field are checked in
# test_bad_values_name_field_value_and_range).
NUMERIC_BOUNDS = [
    (section, key, op, bound, spec.kind)
    for section, key, spec in spec_fields()
    for op, bound in spec.bounds()
    if not isinstance(bound, str)
]


@pytest.mark.parametrize(
    "section, key, op, bound, kind",
    NUMERIC_BOUNDS,
    ids=[f"{s}.{k}{op}{b}" for s, k, op, b, _ in NUMERIC_BOUNDS],
)
def test_every_listed_bound_is_enforced(section, key, op, bound, kind):
    bad = violating(op, float(bound), kind)
    assert (
        f"{op} {bound!r}"
        in {row.dotted: row for row in describe_keys()}[f"{section}.{key}"].allowed
    )
    with pytest.raises(SceneError, match=rf"^{re.escape(f'{section}.{key} = ')}"):
        Scene().replace({f"{section}.{key}": bad})


# For each rule a section or the scene checks in code: a scene breaking it.
RULE_VIOLATIONS = {
    "cell.r_inlet": {"cell.Rout": 4.0, "cell.r_inlet": 2.0},
    "injection.p_a": {"injection.law": "syringe"},
    "bubble.Rinit": {"injection.law": "incompressible", "bubble.Rinit": 19.95},
    "numerics.h_corner": {"numerics.h_rim": 0.01, "numerics.h_corner": 0.02},
    "numerics.front_band": {"numerics.front_band": 2.0},
}


def test_every_listed_rule_is_enforced():
    ruled = {f"{section}.{key}" for section, key, spec in spec_fields() if spec.rule}
    assert ruled == set(RULE_VIOLATIONS)
    for dotted, overrides in RULE_VIOLATIONS.items():
        with pytest.raises(SceneError, match=rf"^{re.escape(dotted)} = "):
            Scene().replace(overrides)


def test_section_docstrings_list_the_settings_docs():
    doc = inspect.getdoc(Cell)
    assert "Attributes:\n    Rout: Slab radius over slab thickness." in doc
    for cls in SECTIONS.values():
        documented = inspect.getdoc(cls).split("Attributes:")[1]
        assert all(f"    {key}: " in documented for key in cls.keys() if key != "petsc")
    assert "t_end: Final time [s]" in inspect.getdoc(PhysicalParameters)
