"""Wall time of `femcell stability two-phase --modes 2:12 --R 5,10,15` (issue 23's aim: under
30 s on this machine).

Runs the command --repeat times in a fresh process each (python -m femcell, from a neutral
directory), with time.perf_counter for the wall time and the children's CPU time from
resource.getrusage, the load average before and after each; the JIT caches are warmed by a
first run that is not counted. Writes benchmarks/results/stability_wall.json.

    .venv/bin/python benchmarks/stability_wall.py [--repeat 2] [--scene two-phase]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def once(cmd: list[str]) -> dict:
    load0 = os.getloadavg()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tempfile.gettempdir(),
                          env={**os.environ, "PYTHONPATH": str(ROOT)})  # fmt: skip
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"failed: {proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "load_before": load0, "load_after": os.getloadavg(),
            "json": json.loads(proc.stdout)}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="two-phase")
    p.add_argument("--modes", default="2:12")
    p.add_argument("--R", default="5,10,15")
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/stability_wall.json")
    args = p.parse_args()
    cmd = [sys.executable, "-m", "femcell", "stability", args.scene, "--modes", args.modes,
           "--R", args.R]  # fmt: skip
    once(cmd)  # warm the form compiler's and the mesh caches
    runs = [once(cmd) for _ in range(args.repeat)]
    for run in runs:
        print(f"wall {run['wall_s']:.1f} s, CPU {run['cpu_s']:.1f} s, load "
              f"{run['load_before'][0]:.1f} -> {run['load_after'][0]:.1f}")  # fmt: skip
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, cwd=ROOT).stdout.strip()  # fmt: skip
    source = {"commit": commit, "date": time.strftime("%Y-%m-%d %H:%M"),
              "machine": platform.node(), "cores": os.cpu_count()}  # fmt: skip
    out = {"source": source, "command": " ".join(cmd[1:]), "runs": runs}
    args.out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
