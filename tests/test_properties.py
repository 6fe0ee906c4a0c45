"""Messages that say what the user did, and property-based checks (hypothesis) of the scene
and of resume: random valid scenes construct and round-trip through TOML and JSON, random
invalid ones are refused in one line naming the key, random kill times followed by a resume give
the uninterrupted series to 1e-10.

Docstrings of the explicit cases say what used to happen (reproduced on main before the fix).
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_resume import Crash, StopAfter

from femcell.cli import main
from femcell.config.scene import Scene
from femcell.config.schema import Bubble, Cell, Injection, Numerics, Output, Stopping
from femcell.config.toml_io import load_scene, scene_to_toml
from femcell.io.output import to_json
from femcell.io.results import load_run
from femcell.simulation import run

SECTIONS = {"cell": Cell, "injection": Injection, "bubble": Bubble}
SECTIONS.update(numerics=Numerics, stopping=Stopping, output=Output)
TEXT = st.characters(blacklist_categories=("Cs",))  # any character UTF-8 can hold
QUICK = settings(
    max_examples=40, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)

# --- explicit cases -------------------------------------------------------------------------


def one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_toml_syntax_error_names_the_file(tmp_path, capsys):
    """Used to: "Expected ']' at the end of a table declaration (at line 1, column 11)"
    without saying which file."""
    path = tmp_path / "bad.toml"
    path.write_text("[injection\nQ0 = 1\n")
    err = one_line_error(capsys, ["run", str(path), "--out", str(tmp_path / "o")])
    assert f"scene file {str(path)!r} is not valid TOML" in err and "line 1, column 11" in err


def test_empty_scene_file_is_refused(tmp_path, capsys):
    """Used to: an empty TOML file silently ran the default single-phase scene."""
    path = tmp_path / "empty.toml"
    path.write_text("")
    err = one_line_error(capsys, ["run", str(path), "--out", str(tmp_path / "o")])
    assert f"scene file {str(path)!r}: a scene must set at least injection.law" in err
    assert not (tmp_path / "o").exists()


def test_a_string_is_not_a_number(tmp_path, capsys):
    """Used to: a TOML string Q0 = "20" was accepted as the number 20."""
    path = tmp_path / "s.toml"
    path.write_text('[injection]\nlaw = "incompressible"\nQ0 = "20"\n')
    err = one_line_error(capsys, ["run", str(path), "--out", str(tmp_path / "o")])
    assert "injection.Q0 = '20': must be a number" in err
    with pytest.raises(ValueError, match="numerics.singular_subtraction = 'false': must be true"):
        Numerics(singular_subtraction="false")


def test_growth_is_checked_once_in_the_users_key(tmp_path, capsys):
    """Used to: numerics.growth = 5 passed the scene check (>= 1, no upper limit) and then
    failed in the mesh with "MeshParams.growth = 5.0 ... 1.0 < growth <= 3.0"."""
    for value in ("5", "1"):
        argv = ["run", "two-phase", "--set", f"numerics.growth={value}"]
        err = one_line_error(capsys, [*argv, "--out", str(tmp_path / "o")])
        assert f"numerics.growth = {float(value)!r}: must be > 1 and <= 3" in err
        assert "MeshParams" not in err
    assert not (tmp_path / "o").exists()


def test_summary_json_round_trips_infinity(tmp_path):
    """Used to: summary.json stored p_a = inf as the string "inf" (not a number when read
    back). It is now the JSON number 1e999, which every JSON parser reads as infinity."""
    scene = load_scene("two-phase", ["stopping.t_end=0.002", *KILL_SCENE[:2]])
    run(scene, tmp_path, progress=False)
    text = (tmp_path / "summary.json").read_text()
    assert '"p_a": 1e999' in text and '"inf"' not in text
    back = json.loads(text)["scene"]
    assert back["injection"]["p_a"] == math.inf
    assert Scene.from_dict(back) == Scene.from_dict(scene.to_dict())
    assert load_run(tmp_path).scene["injection"]["p_a"] == math.inf


def test_quasisteady_options_in_the_users_words(capsys):
    """Used to: `quasisteady --gap 25` said "R = -5.0: must be inside the cell"."""
    err = one_line_error(capsys, ["quasisteady", "--gap", "25"])
    assert "--gap = 25.0: must be > 0 and < cell.Rout = 20.0" in err
    assert "--target" in one_line_error(capsys, ["quasisteady"])
    assert "--target = -1: must be a number > 0" in one_line_error(
        capsys, ["quasisteady", "--target", "-1"]
    )


# --- random scenes ----------------------------------------------------------------------------


@st.composite
def valid_scenes(draw):
    """Scenes drawn inside every range, including the conditions between keys."""
    pos = st.floats(1e-3, 1e3, allow_nan=False)
    Rout = draw(st.floats(1.5, 500))
    law = draw(st.sampled_from(["single-phase", "incompressible", "syringe", "bottle"]))
    escape_gap = draw(st.floats(1e-3, 0.4 * Rout))
    h_max = draw(st.floats(max(0.01, Rout / 2000), 1.0))
    # at most ~2000 bottom edges: a mesh whose run fits in memory (femcell.fem.mesh_budget)
    h_surface = draw(st.floats(max(0.005, Rout / 2000), min(0.5, h_max)))
    dt_min = draw(st.floats(1e-9, 1e-3))
    dt_max = draw(st.floats(dt_min, 10.0))
    d = {
        "name": draw(st.text(TEXT, max_size=12)),
        "description": draw(st.text(TEXT, max_size=30)),
        "cell": {
            "Rout": Rout,
            "geometry": draw(st.sampled_from(["axisymmetric", "planar"])),
            "r_inlet": draw(st.floats(1e-3, 0.49 * Rout)),
        },
        "injection": {
            "law": law,
            "Q0": draw(st.floats(0, 1e3)),
            "p_a": draw(pos) if law in ("syringe", "bottle") else draw(st.just(math.inf) | pos),
            "V0": draw(st.none() | pos),
        },
        "bubble": {
            "Rinit": draw(st.floats(1e-3, Rout - escape_gap, exclude_max=True)),
            "Gamma": draw(st.floats(0, 100)),
            "C": draw(st.floats(0, 100)),
            "H": draw(st.floats(0, 10)),
        },
        "numerics": {
            "h_surface": h_surface,
            "h_rim": draw(st.none() | st.floats(min(2e-3, h_surface), h_surface)),
            "h_max": h_max,
            "growth": draw(st.floats(1.05, 3.0)),
            "dt_min": dt_min,
            "dt_max": dt_max,
            "dt_initial": draw(st.floats(dt_min, dt_max)),
            "step_tol": draw(pos),
            "solver": draw(st.sampled_from(["schur", "lu"])),
            "singular_subtraction": draw(st.booleans()),
            "snes_max_it": draw(st.integers(1, 50)),
            "max_retries": draw(st.integers(0, 20)),
        },
        "stopping": {
            "t_end": draw(pos),
            "b_choke": draw(st.floats(1e-3, 0.99)),
            "escape_gap": escape_gap,
            "steady_tol": draw(st.floats(0, 1)),
        },
        "output": {
            k: draw(st.integers(1 if k == "profiles_every" else 0, 100))
            for k in ("profiles_every", "fields_every", "checkpoint_every")
        },
    }
    return d


@QUICK
@given(valid_scenes())
def test_random_valid_scenes_round_trip_through_toml_and_json(d):
    scene = Scene.from_dict(d)
    text = scene_to_toml(scene)
    again = Scene.from_dict(tomllib.loads(text))
    assert again == scene and scene_to_toml(again) == text
    assert Scene.from_dict(json.loads(to_json(scene.to_dict(resolved=False)))) == scene
    resolved = scene.to_dict()  # as summary.json stores it: h_rim and V0 filled in
    assert Scene.from_dict(json.loads(to_json(resolved))).to_dict() == resolved


def invalid_values(default):
    """Values of the wrong type or below every key's range (all numeric keys are >= 0)."""
    if isinstance(default, bool):
        return st.sampled_from(["true", 1, 0.5, [True]])
    if isinstance(default, str):
        return st.sampled_from([3, 2.5, True, "no-such-choice"])
    if isinstance(default, dict):  # numerics.petsc: not a table, or not an option in it
        return st.sampled_from([3, "ksp_type", [1.0], {"-ksp_type": "gmres"}, {"a": [1]},
                                {"a": math.inf}, {"1a": 1}, {"a": {"b": 1}}])  # fmt: skip
    return st.one_of(
        st.floats(max_value=-1e-9, allow_nan=False, allow_infinity=False),
        st.sampled_from(["20", True, [1.0], math.nan, {"a": 1}]),
    )


@st.composite
def invalid_scenes(draw):
    d = draw(valid_scenes())
    section = draw(st.sampled_from(sorted(SECTIONS)))
    cls = SECTIONS[section]
    key = draw(st.sampled_from(cls.keys()))
    default = getattr(cls(), key)
    d[section][key] = draw(invalid_values(default if default is not None else 1.0))
    return d, f"{section}.{key}"


@QUICK
@given(invalid_scenes())
def test_random_invalid_scenes_are_refused_in_one_line_naming_the_key(case):
    d, key = case
    with pytest.raises(ValueError) as err:
        Scene.from_dict(d)
    message = str(err.value)
    assert "\n" not in message and key in message, (key, message)


# --- random kill times ------------------------------------------------------------------------

KILL_SCENE = [
    "numerics.h_surface=0.4",
    "numerics.h_max=0.4",
    "stopping.t_end=0.1",
    "output.fields_every=0",
]


def kill_and_resume(tmp_path, kill_step: int, checkpoint_every: int, reference) -> None:
    scene = load_scene("two-phase", [*KILL_SCENE, f"output.checkpoint_every={checkpoint_every}"])
    out = tmp_path / f"k{kill_step}-c{checkpoint_every}"
    try:
        run(scene, out, progress=False, observers=[StopAfter(kill_step, crash=True)])
    except Crash:
        pass
    if not (out / "checkpoint.npz").is_file():  # killed before the first checkpoint
        run(scene, out, progress=False)
    else:
        run(scene, out, progress=False, resume=True)
    series = load_run(out).series
    assert series["t"].size == reference["t"].size
    for key in ("t", "R", "Rdot", "p_b", "Q", "b_min"):
        diff = np.abs(series[key] - reference[key]) / np.maximum(1.0, np.abs(reference[key]))
        assert diff.max() < 1e-10, (key, kill_step, checkpoint_every)


@pytest.fixture(scope="module")
def kill_reference():
    return run(load_scene("two-phase", KILL_SCENE), None, progress=False).series


@settings(max_examples=3, deadline=None, database=None)
@given(kill_step=st.integers(1, 25), checkpoint_every=st.sampled_from([1, 3, 7]))
def test_random_kill_then_resume_gives_the_uninterrupted_series(
    tmp_path_factory, kill_reference, kill_step, checkpoint_every
):
    kill_and_resume(tmp_path_factory.mktemp("kill"), kill_step, checkpoint_every, kill_reference)


@pytest.mark.slow
@settings(max_examples=25, deadline=None, database=None)
@given(kill_step=st.integers(1, 29), checkpoint_every=st.integers(1, 12))
def test_random_kill_then_resume_many(
    tmp_path_factory, kill_reference, kill_step, checkpoint_every
):
    kill_and_resume(tmp_path_factory.mktemp("kill"), kill_step, checkpoint_every, kill_reference)
