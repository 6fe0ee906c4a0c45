"""Scenes as TOML: bundled scenes, loading, CLI overrides, writing and the round trips.

The written text is what run directories store as scene.toml and what the resume check hashes:
test_written_toml_is_unchanged pins it for every bundled scene.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from importlib import resources

import pytest

from femcell.config.scene import PhysicalScene, Scene
from femcell.config.schema import Bubble, Cell, Injection, Numerics, Output, Stopping
from femcell.config.toml_io import (
    bundled_scenes,
    load_scene,
    parse_override,
    save_scene,
    scene_to_toml,
)
from femcell.config.validation import SceneError
from femcell.io.rundir import canonical_toml, scene_hash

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
    assert sorted(bundled_scenes()) == sorted([*EXPECTED, "experiment"])  # SI: below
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


@pytest.fixture(scope="module")
def experiment() -> PhysicalScene:
    return load_scene("experiment")


def test_physical_scene_toml_round_trip(experiment, tmp_path):
    text = scene_to_toml(experiment)
    table = tomllib.loads(text)["physical"]
    assert table["Q0"] == "450 ml/min" and table["Rout"] == "60 mm"  # written as given
    assert "Rout" not in tomllib.loads(text)["cell"]  # derived values are not repeated
    again = load_scene(save_scene(experiment, tmp_path / "exp.toml"))
    assert again == experiment and isinstance(again, PhysicalScene)
    assert scene_to_toml(again) == text
    # the resolved dict (as in summary.json) rebuilds the same scene values
    rebuilt = Scene.from_dict(experiment.to_dict())
    assert rebuilt.physical == experiment.physical and rebuilt.cell == experiment.cell


# SHA-256 (first 16 hex digits) of scene_to_toml, of the run directory's canonical scene.toml and
# the resume check's scene hash of each bundled scene, as written by femcell at d44bbec (before
# config/scene.py was split): run directories and resumes made then must stay readable. A
# deliberate change to a bundled scene or to the TOML writer updates these. Changed once since:
# the default numerics.solver "schur-kept" -> "condensed" (the only line that differs; a run
# directory of d44bbec says solver = "schur-kept": its resume, refused as "numerics.solver
# differs", takes --set numerics.solver=schur-kept).
WRITTEN = {
    "bottle": ("3267179c9136e151", "10fb41aacc8a51ff", "3d0d4b7f88b97378"),
    "choke": ("7dfbcd59e8940c8e", "967d46e30918d320", "fe04335fd8b05889"),
    "experiment": ("c38f75773dfa3a32", "15d0258b6386f3b1", "3bcdd0de247bf79c"),
    "near-choke": ("493cd0accb3e0000", "7314d834461e86a6", "e9b8fde0c3c38634"),
    "near-choke-bottle": ("056c488b4f0f8b7b", "0a8d23eb191f07a0", "bedf7f411adab8d2"),
    "single-phase": ("1ad5c1a69996ec66", "93fce8047a1ef43f", "7de1c0c66bb89589"),
    "syringe": ("ebb03af69165bd53", "426b1843f0083f9a", "60f9d2519f6358e5"),
    "two-phase": ("eca0e74516767d51", "3204479664171c2a", "959c0e1d74b3b541"),
    "two-phase-st": ("42a29244708dee23", "fcad336e0a20ba73", "20297beb7a732018"),
}


@pytest.mark.parametrize("name", sorted(WRITTEN))
def test_written_toml_is_unchanged(name):
    scene = load_scene(name)

    def digest(text):
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    got = (digest(scene_to_toml(scene)), digest(canonical_toml(scene)), scene_hash(scene)[:16])
    assert got == WRITTEN[name]
    assert sorted(WRITTEN) == bundled_scenes()
