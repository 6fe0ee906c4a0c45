"""`make demo` is safe to run twice (the README's promise): its femcell command, read from the
Makefile, run twice into the same folder, ends 0 both times and leaves one whole run."""

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def demo_command() -> list[str]:
    """The demo target's recipe line, as arguments after ``$(PY)``."""
    text = (REPO / "Makefile").read_text()
    recipe = re.search(r"^demo:.*\n\t(.+)$", text, flags=re.MULTILINE)
    assert recipe, "no demo target in the Makefile"
    words = shlex.split(recipe.group(1))
    assert words[0] == "$(PY)", words
    return words[1:]


def test_make_demo_runs_twice_into_the_same_folder(tmp_path):
    args = demo_command()
    out = args.index("--out") + 1
    args[out] = str(tmp_path / Path(args[out]).name)
    args = [a for a in args if a != "--plots"]  # the plots are not what is tested here
    args += ["--set", "stopping.t_end=0.003", "--set", "numerics.h_surface=0.2", "--quiet"]
    for attempt in (1, 2):
        done = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=REPO)
        assert done.returncode == 0, (attempt, done.stderr)
    summary = json.loads((Path(args[out]) / "summary.json").read_text())
    rows = (Path(args[out]) / "series.csv").read_text().splitlines()[1:]
    assert summary["outcome"] == "t_end" and summary["steps"] == len(rows)
