"""Property-based: every scene value, inside and beyond its range, gives a documented answer.

The keys come from :func:`femcell.config.schema.describe_keys` (a key added to the schema is
drawn without touching this file), their ranges from the same specifications that validate
a scene. For each drawn case the command line must answer with its documented exit status
(femcell.cli: 0 done, 1 the run failed, 2 bad input in one line) and never a traceback:

* validation (``femcell show SCENE --set ...``, in-process): status 0 or 2; 2 whenever a value
  lies outside its own range or type; a shown scene reads back as the same scene;
* real runs on tiny meshes (``femcell run``, few examples): status 0, 1 or 2, and the run
  directory holds a true record (run_records.py): no NaN, rows = steps, the summary's final
  values are the series' last.

Hypothesis runs derandomized with fixed example counts (``--hypothesis-show-statistics``
prints how many inputs each test drew).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import tomllib
from dataclasses import fields

import drawn
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from run_records import record_problems

from femcell.cli import main
from femcell.config.scene import Scene
from femcell.config.schema import SECTIONS, describe_keys
from femcell.config.toml_io import bundled_scenes, load_scene
from femcell.config.validation import Spec

VALIDATION = settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
RUNS = settings(
    max_examples=6,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],  # capsys: read per input
)
KEYS = [row for row in describe_keys() if row.section]  # name/description: any text is fine
NON_DIMENSIONAL = [s for s in bundled_scenes() if "physical" not in load_scene(s).to_dict()]
WRONG_TYPES = ["text", True, [1.0], {"a": 1}]
HUGE = [1e300, -1e300, 10**30, 5e-324, -5e-324, math.inf, -math.inf, math.nan, 0, -1]


def spec_of(section: str, key: str) -> Spec | None:
    """The specification behind a described key (None: the PETSc table, physical keys)."""
    cls = SECTIONS.get(section)
    if cls is None:
        return None
    (f,) = [f for f in fields(cls) if f.name == key]
    return f.metadata.get("spec")


def numeric_bounds(spec: Spec) -> list[tuple[str, float]]:
    return [(op, float(b)) for op, b in spec.bounds() if not isinstance(b, str)]


def within(spec: Spec, value) -> bool:
    """Whether ``value`` meets the key's own type and numeric bounds (not rules between keys,
    which a scene may still break)."""
    if spec.optional and value is None:
        return True
    if spec.kind in (bool, str):
        ok = type(value) is spec.kind
        return ok and (spec.choices is None or value in spec.choices)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if spec.kind is int and not float(value).is_integer():
        return False
    if value != value or (math.isinf(value) and not spec.allow_inf):
        return False
    ops = {">": float.__gt__, ">=": float.__ge__, "<": float.__lt__, "<=": float.__le__}
    return all(ops[op](float(value), b) for op, b in numeric_bounds(spec))


def values_for(spec: Spec) -> st.SearchStrategy:
    """Values across the range (log-uniform between its ends), on and just beyond each bound,
    far beyond it, and of the wrong type."""
    if spec.choices is not None:
        return st.sampled_from([*spec.choices, "no-such-choice", "", *WRONG_TYPES])
    if spec.kind is bool:
        return st.sampled_from([True, False, "true", 1, 0.5])
    if spec.kind is str:
        return st.text(max_size=8) | st.sampled_from(WRONG_TYPES[1:])
    edges = [b for _, b in numeric_bounds(spec)]
    near = [v for b in edges for v in (b, b * (1 - 1e-9) - 1e-12, b * (1 + 1e-9) + 1e-12)]
    lo = min([b for op, b in numeric_bounds(spec) if op in (">", ">=")], default=0.0)
    hi = max([b for op, b in numeric_bounds(spec) if op in ("<", "<=")], default=1e6)
    inside = st.floats(max(lo, 1e-12), max(hi, 1e-12))
    if lo > 0 and hi / lo > 100:  # log-uniform: every decade of a wide range
        inside = st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e)
    if spec.kind is int:
        ints = st.integers(int(lo) - 2, int(min(hi, 1e6)) + 2)
        return ints | st.sampled_from([*map(int, edges), 2**63, -(2**63), 10**30, 2.5, "3"])
    extra = [None] if spec.optional else []
    return inside | st.sampled_from([*near, *HUGE, *WRONG_TYPES, *extra])


def toml_value(value) -> str:
    """``value`` as the TOML text of an override (a value TOML cannot hold stays text)."""
    if value is None:
        return "'none'"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return {math.inf: "inf", -math.inf: "-inf"}.get(
            value, "nan" if value != value else repr(value)
        )
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(map(toml_value, value)) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    return str(value)


NUMBERED = [row for row in KEYS if spec_of(row.section, row.key) is not None]


@st.composite
def overrides(draw):
    """1 to 3 keys of a scene set to drawn values: (scene, [(dotted, value, spec)])."""
    scene = draw(st.sampled_from(NON_DIMENSIONAL))
    rows = draw(st.lists(st.sampled_from(NUMBERED), min_size=1, max_size=3, unique_by=str))
    chosen = []
    for row in rows:
        spec = spec_of(row.section, row.key)
        chosen.append((row.dotted, draw(values_for(spec)), spec))
    return scene, chosen


DOTTED = re.compile(r"\b(cell|injection|bubble|numerics|stopping|output|physical)\.\w+")


def cli(argv: list[str]) -> tuple[int, str, str]:
    """``femcell ARGV`` in-process: exit status, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def shown_scene(text: str) -> Scene:
    return Scene.from_dict(tomllib.loads(text))


@VALIDATION
@given(overrides())
def test_scene_values_across_and_beyond_every_range(case):
    drawn.count()
    scene, chosen = case
    argv = ["show", scene]
    for dotted, value, _ in chosen:
        argv += ["--set", f"{dotted}={toml_value(value)}"]
    code, out, err = cli(argv)
    assert "Traceback" not in err and code in (0, 2), (code, err)
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and err.startswith("femcell show: error: ")
        assert DOTTED.search(err), err  # names a key
    else:
        assert err == ""
        assert all(within(spec, value) for _, value, spec in chosen), chosen
        assert shown_scene(out) == load_scene(scene, argv[3::2])


PHYSICAL = {row.key: row for row in describe_keys() if row.section == "physical"}


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(
    key=st.sampled_from(sorted(PHYSICAL)),
    value=st.sampled_from([*HUGE, "60 mm", "1 atm", "450 ml/min", "3 parsecs", "", "-2 mm", "x"]),
)
def test_physical_values_across_and_beyond_every_range(key, value):
    """The SI table of the experiment scene: any value gives 0 or a one-line 2."""
    drawn.count()
    code, out, err = cli(["show", "experiment", "--set", f"physical.{key}={toml_value(value)}"])
    assert "Traceback" not in err and code in (0, 2), (code, err)
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and DOTTED.search(err), err


# --- real runs on tiny meshes ---------------------------------------------------------------

TINY = ["numerics.h_surface=0.4", "numerics.h_max=0.4", "cell.Rout=4", "stopping.t_end=0.02"]
TINY += ["output.fields_every=0", "output.checkpoint_every=3"]
PHYSICS = [r for r in NUMBERED if r.section in ("injection", "bubble", "cell") and r.key != "Rout"]


@st.composite
def tiny_runs(draw):
    """A two-phase or single-phase scene on a tiny mesh with 1-2 physics keys drawn inside
    their range or on a bound."""
    scene = draw(st.sampled_from(["single-phase", "two-phase", "two-phase-st", "syringe"]))
    sets = list(TINY)
    if scene != "single-phase":
        sets.append("bubble.Rinit=1.0")
    for row in draw(st.lists(st.sampled_from(PHYSICS), min_size=1, max_size=2, unique_by=str)):
        spec = spec_of(row.section, row.key)
        value = draw(values_for(spec).filter(lambda v, s=spec: within(s, v) and v is not None))
        sets.append(f"{row.dotted}={toml_value(value)}")
    return scene, sets


@RUNS
@given(tiny_runs())
def test_tiny_runs_end_in_a_documented_status_with_a_true_record(tmp_path_factory, capsys, case):
    drawn.count()
    scene, sets = case
    out = tmp_path_factory.mktemp("run") / "run"
    code = main(
        ["run", scene, *sum((["--set", s] for s in sets), []), "--out", str(out), "--quiet"]
    )
    err = capsys.readouterr().err
    assert "Traceback" not in err and code in (0, 1, 2), (code, err)
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and not out.exists(), err
        return
    assert record_problems(out) == [], sets
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["outcome"] == "failed") == (code == 1), summary["outcome"]
