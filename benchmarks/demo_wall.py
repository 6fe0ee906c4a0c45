"""Whole-process wall time of a demo and of the sweeps it reports (the Fig. 7 demo's aim in
issue 24: 17 runs on 2 workers in at most 90 s).

Runs ``python demos/NAME.py ARGS --out TMP`` once in a fresh process (meshes and kernels are
cached by earlier runs: run it twice for a warm figure), and records the wall and CPU seconds
(time.perf_counter, getrusage of the children), the demo's exit status, and each line it prints
as ``sweep of N variants: S s`` or ``wall time S s``. Writes benchmarks/results/demo_wall-NAME.json.

    .venv/bin/python benchmarks/demo_wall.py fig7_rinit_sweep
    .venv/bin/python benchmarks/demo_wall.py fig7_rinit_sweep --fast
"""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from meta import RESULTS, ROOT, Result, timed_run, tree_env  # noqa: E402

SWEEP = re.compile(r"sweep of (\d+) variants: ([0-9.]+) s")
WALL = re.compile(r"^wall time ([0-9.]+) s", re.M)


def main(argv: list[str] | None = None) -> Path:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        raise SystemExit(__doc__)
    name, extra = argv[0], argv[1:]
    result = Result("demo_wall", {"now": ROOT}, argv)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, str(ROOT / "demos" / f"{name}.py"), *extra, "--out", tmp]
        run = timed_run(cmd, tree_env(ROOT), cwd=ROOT / "demos", keep=0)
    text = run["stdout"] + run["stderr"]
    rows = [{"part": f"sweep of {n} variants", "wall s": float(s)} for n, s in SWEEP.findall(text)]
    reported = WALL.search(text)
    if reported:
        rows.append({"part": "the demo's own wall time", "wall s": float(reported.group(1))})
    rows.append({"part": "whole process", "wall s": run["wall_s"], "cpu s": run["cpu_s"]})
    title = " ".join([f"demos/{name}.py", *extra]) + f": wall time (exit {run['returncode']})"
    path = RESULTS / f"demo_wall-{name}.json"
    out = result.write(path, title, rows, columns=["part", "wall s", "cpu s"], output=text[-4000:])
    print(out)
    return out


if __name__ == "__main__":
    main()
