"""RunScene (femcell.io.rundir): a run's scene in every form its directory records, made once."""

from __future__ import annotations

import json

import pytest

from femcell.config.toml_io import load_scene
from femcell.io.jsonio import to_json
from femcell.io.rundir import RunScene, canonical_toml, scene_hash


@pytest.mark.parametrize("name", ["two-phase", "syringe", "experiment", "single-phase"])
def test_run_scene_is_the_forms_each_function_makes(name, tmp_path):
    scene = load_scene(name)
    forms = RunScene.of(scene)
    assert forms.toml == canonical_toml(scene)
    assert forms.hash == scene_hash(scene) == scene_hash(forms.scene)
    assert forms.data == json.loads(to_json(scene.to_dict()))
    path = tmp_path / "scene.toml"
    path.write_text(forms.toml)
    assert load_scene(path) == forms.scene  # the resolved scene is what scene.toml reads back
    assert forms.scene.to_dict() == scene.to_dict()
