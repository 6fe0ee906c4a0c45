"""The validation engine: SceneError (the CLI's exit status 2), the allowed-values text and the
docstrings made from the specs."""

from __future__ import annotations

import pytest

from femcell.config.scene import Scene
from femcell.config.schema import Numerics
from femcell.config.toml_io import load_scene, parse_override
from femcell.config.validation import SceneError, Spec, allowed_text, with_attributes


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


def test_allowed_text_states_bounds_choices_rules_and_none():
    assert allowed_text(Spec(float, gt=0, le=(0.5, "h_max")), "numerics") == (
        "> 0 and <= 0.5 and <= numerics.h_max"
    )
    assert allowed_text(Spec(str, choices=("a", "b")), "s") == "one of 'a', 'b'"
    assert allowed_text(Spec(float), "s") == "a number"
    assert allowed_text(Spec(int, ge=1), "s") == ">= 1"
    assert allowed_text(Spec(bool), "s") == "true or false"
    assert allowed_text(Spec(float, gt=0, allow_inf=True), "s") == "> 0 (inf allowed)"
    assert allowed_text(Spec(float, gt=0, optional=True, rule="< s.x"), "s") == (
        "> 0; < s.x; or none"
    )


def test_with_attributes_appends_the_docs():
    doc = with_attributes("Title.\n\n    More.\n    ", [("a", "The a."), ("b", "")])
    assert doc == "Title.\n\n    More.\n\n    Attributes:\n        a: The a.\n"
    assert with_attributes(None, [("a", "x")]) is None
    assert with_attributes("Title.", []) == "Title."
