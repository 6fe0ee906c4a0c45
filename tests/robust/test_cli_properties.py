"""Property-based: every command's arguments are checked before any work.

For each command of ``femcell`` (read off its argument parser, so a new command or option is
drawn without touching this file) the test draws arguments, good and bad: numbers (0, negative,
nan, inf, huge, text), paths (missing folders, files where folders are wanted, unwritable,
empty), choices, run directories that are not runs. The places where work begins (a model,
a strip mesh, a table, a worker pool, a picture, an export) are replaced by a stub that
records being reached. Then:

* the exit status is 0, 1 or 2 and stderr holds no traceback; a 2 is one line;
* an argument the oracle below calls bad gives 2, and no work was reached;
* when work was reached, every argument was good (the command checked nothing after it began).
"""

from __future__ import annotations

import argparse
import contextlib
import io
from pathlib import Path

import drawn
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import femcell.cli as cli

SETTINGS = settings(
    max_examples=200,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


class WorkReached(Exception):
    """Raised by the stubs: the command began its work."""


#: Where work begins, as module attribute paths (replaced by a stub that raises WorkReached).
WORK = [
    ("femcell.coupling.model", "Model.from_scene"),
    ("femcell.fem.strip", "create_strip"),
    ("femcell.studies.reduced", "front_table"),
    ("femcell.studies.reduced", "bulge_table"),
    ("femcell.studies.reduced", "run_reduced"),
    ("femcell.studies.sweep", "relaunch_under_mpirun"),
    ("femcell.studies.sweep", "sweep"),
    ("femcell.io.plotting", "save_run_plots"),
    ("femcell.io.plotting", "save_run_animations"),
    ("femcell.io.export", "export_run"),
]


@pytest.fixture(scope="module")
def stubs():
    """Install the stubs for this module's tests; yields the list of reached places."""
    import importlib

    reached, saved = [], []
    for module_name, attr in WORK:
        module = importlib.import_module(module_name)
        owner, name = (module, attr) if "." not in attr else (
            getattr(module, attr.split(".")[0]), attr.split(".")[1])  # fmt: skip
        original = owner.__dict__[name]

        def stub(*args, _where=f"{module_name}.{attr}", **kwargs):
            reached.append(_where)
            raise WorkReached(_where)

        setattr(owner, name, classmethod(stub) if isinstance(original, classmethod) else stub)
        saved.append((owner, name, original))
    yield reached
    for owner, name, original in saved:
        setattr(owner, name, original)


def make_places(root: Path) -> None:
    """Paths of every kind an argument may name, made afresh for each drawn case (``@`` in a
    drawn argument stands for ``root``)."""
    run = root / "a-run"
    run.mkdir()
    (run / "summary.json").write_text('{"outcome": "t_end", "steps": 1, "t_final": 0.1}')
    (run / "series.csv").write_text("t,R,Rdot,p_b,Q,b_min,r_bmin\n0.1,1,1,1,1,1,1\n")
    (root / "not-a-run").mkdir()
    (root / "a-file.txt").write_text("x")
    (root / "latin1.toml").write_bytes(b'name = "caf\xe9"\n[injection]\nlaw = "incompressible"\n')


def number_values(kind) -> list[str]:
    if kind is float:
        return ["1", "2.5", "0", "-1", "1e-9", "nan", "inf", "-inf", "1e300", "x", ""]
    return ["1", "2", "0", "-1", "1000000", "2.5", "x"]


PATHS = ["@/new.csv", "@/missing-folder/x.csv", "@/a-file.txt", "@/a-file.txt/under",
         "@/not-a-run", "@/a-run", "@/new-folder", "", "/proc/femcell-x"]  # fmt: skip


def option_values(action: argparse.Action) -> list[str] | None:
    """Values to draw for an option (None: a flag)."""
    if action.nargs == 0:
        return None
    if action.choices is not None:
        return [*map(str, action.choices), "bogus"]
    if action.type in (float, int):
        return number_values(action.type)
    name = getattr(action.type, "__name__", "")
    if name in ("finite", "positive", "fraction", "nonnegative") or name.startswith("like_"):
        return number_values(float)  # like_KEY: a number in the range of a scene key
    if action.type is not None and action.type.__name__ in ("count", "workers"):
        return number_values(int)
    if action.dest == "set":
        return ["stopping.t_end=0.01", "injection.Q0=-1", "nope.key=1", "numerics.h_surface=1e-3"]
    if action.dest == "sweep":
        return ["-5:20:3", "1:2:0", "a:b:c", "nan:1:2", "0:1:1"]
    if action.dest in ("values",):
        return ["1,2", "1,x", "", "-1,2"]
    if action.dest == "param":
        return ["injection.Q0", "nope.key", "bubble.Rinit"]
    return PATHS


def positional_values(dest: str) -> list[str]:
    if dest == "scene":
        return ["two-phase", "single-phase", "no-such-scene", "@/latin1.toml", "@/not-a-run",
                "@/a-file.txt"]  # fmt: skip
    return ["@/a-run", "@/not-a-run", "@/nowhere", "@/a-file.txt"]


def commands() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


COMMANDS = commands()


@st.composite
def invocations(draw):
    name = draw(st.sampled_from(sorted(COMMANDS)))
    argv = [name]
    for action in COMMANDS[name]._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        if not action.option_strings:  # positional
            if action.nargs == "?" and draw(st.booleans()):
                continue
            argv.append(draw(st.sampled_from(positional_values(action.dest))))
            continue
        if not action.required and draw(st.integers(0, 2)) == 0:
            continue
        values = option_values(action)
        if values is None:
            argv.append(action.option_strings[0])
        else:
            argv.append(f"{action.option_strings[0]}={draw(st.sampled_from(values))}")
    return argv


NOT_NUMBERS = {"nan", "inf", "-inf", "x", ""}
NOT_DIRS = {"", "/proc/femcell-x", "@/a-file.txt", "@/a-file.txt/under"}  # as output folders
NOT_FILES = {
    "",
    "/proc/femcell-x",
    "@/a-file.txt/under",
    "@/missing-folder/x.csv",
    "@/not-a-run",
    "@/a-run",
}  # fmt: skip  (as files to write)
NOT_SCENES = {"no-such-scene", "@/latin1.toml", "@/not-a-run", "@/a-file.txt"}
NOT_RUNS = {"@/not-a-run", "@/nowhere", "@/a-file.txt"}
#: Options taking one number: any non-number is bad, and so are these values.
NUMBERS = {
    "--Rout": {"0", "-1", "1e-9", "1e300"},
    "--rtol": {"0", "-1", "1e300"},
    "--gap": {"0", "-1", "1e300"},
    "--target": {"0", "-1", "1e300"},
    "--lo": {"-1", "1e300"},
    "--hi": {"-1", "1e300"},
    "--Gamma": {"-1", "1e300"},
    "--C": {"-1", "1e300"},
    "--refine": {"0", "-1", "1e300"},
    "--workers": {"0", "-1", "2.5", "1000000"},
    "--Rdot": set(),
}
#: Other options: their bad values.
OTHERS = {
    "--confirm-step-tol": {"0", "-1", *NOT_NUMBERS},
    "--sweep": {"1:2:0", "a:b:c", "nan:1:2"},
    "--values": {"1,x", ""},
    "--param": {"nope.key"},
    "--set": {"injection.Q0=-1", "nope.key=1", "numerics.h_surface=1e-3"},
    "--x": {"injection.Q0=1:2:0", "nope.k=1:2:2"},
    "--y": {"injection.Q0=1:2:0", "nope.k=1:2:2"},
    "--report-at": {"injection.Q0=x"},
    "--scene": NOT_SCENES,
}
FILE_OPTIONS = {("wave", "--out"), ("wave", "--profiles"), ("quasisteady", "--branch"),
                ("infer-flux", "--out")}  # fmt: skip
DIR_OPTIONS = {
    ("run", "--out"),
    ("sweep", "--out"),
    ("export", "--out"),
    ("phase-diagram", "--out"),
}


def bad(argv: list[str]) -> str | None:
    """The first argument the oracle knows to be bad, or None (None says nothing: the command
    may still refuse for a reason the oracle does not model)."""
    command = argv[0]
    for arg in argv[1:]:
        option, given, value = arg.partition("=")
        if not option.startswith("--"):  # a positional: the scene or the run directory
            if command in ("run", "sweep", "show", "phase-diagram") and arg in NOT_SCENES:
                return arg
            if command in ("plot", "export", "infer-flux") and arg in NOT_RUNS:
                return arg
        elif given and (
            (command, option) in FILE_OPTIONS
            and value in NOT_FILES
            or (command, option) in DIR_OPTIONS
            and value in NOT_DIRS
            or option in NUMBERS
            and value in NUMBERS[option] | NOT_NUMBERS
            or value in OTHERS.get(option, ())
            or value == "bogus"
        ):
            return arg
    return None


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(argv)
        except SystemExit as exc:  # --help, or a command's own exit
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def test_every_command_and_option_is_drawn():
    """The commands the parser knows are the ones drawn (a new one joins by itself)."""
    assert {"run", "threshold", "sweep", "wave", "plot", "export", "infer-flux"} <= set(COMMANDS)


@pytest.mark.usefixtures("stubs")
@SETTINGS
@given(data=st.data())
def test_arguments_are_checked_before_any_work(stubs, tmp_path_factory, data):
    drawn.count()
    case = data.draw(invocations())
    root = tmp_path_factory.mktemp("case")
    make_places(root)
    argv = [a.replace("@", str(root)) for a in case]
    stubs.clear()
    code, _, err = run_cli(argv)
    assert "Traceback" not in err, (argv, err)
    worked = bool(stubs)
    assert code in (0, 1, 2) or worked, (argv, code, err)
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and not worked, (argv, err)
    culprit = bad(case)
    if culprit is not None:
        assert code == 2 and not worked, (argv, culprit, code, err)
