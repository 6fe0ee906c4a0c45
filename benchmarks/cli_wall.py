"""Wall time of one ``femcell run`` command, paired across source trees.

Each ``--root`` is put first on PYTHONPATH of a fresh interpreter (the same one for every root)
that runs ``python -m femcell run SCENE --out DIR --quiet --overwrite``; one untimed run per root
first (meshes and form caches), then ``--repeat`` rounds in which every root runs once, in turn,
so that a change of the machine's load affects them alike. The wall time of each process is
time.perf_counter around it, its CPU time (user + system) the change of the children's rusage
(less sensitive to a loaded machine than the wall time). Prints a JSON report: per root the
times and their median, and the ratio of each root's median to the first root's; ``uptime``
before and after states the load.

    .venv/bin/python benchmarks/cli_wall.py --root /work/base --root . --repeat 5 \\
        --json benchmarks/results/cli_wall_two-phase.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def one_run(root: Path, scene: str, out: Path, sets: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one command."""
    env = dict(os.environ, PYTHONPATH=str(root), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "femcell", "run", scene, "--out", str(out), "--quiet"]
    cmd += ["--overwrite", *(a for s in sets for a in ("--set", s))]
    cpu0, t0 = _children_cpu(), time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0, _children_cpu() - cpu0


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def _commit(root: Path) -> str:
    out = subprocess.run(
        ["git", "-C", str(root), "rev-parse", "--short", "HEAD"], text=True, capture_output=True
    )
    return out.stdout.strip()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--root", action="append", type=Path, required=True)
    p.add_argument("--scene", default="two-phase")
    p.add_argument("--set", action="append", default=[], help="scene overrides")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--json", type=Path)
    args = p.parse_args()
    roots = [r.resolve() for r in args.root]
    load_before = _uptime()
    times: dict[str, list[float]] = {str(r): [] for r in roots}
    cpu: dict[str, list[float]] = {str(r): [] for r in roots}
    with tempfile.TemporaryDirectory() as tmp:
        outs = {r: Path(tmp) / f"run{k}" for k, r in enumerate(roots)}
        for r in roots:  # warm-up: meshes, JIT-compiled forms
            one_run(r, args.scene, outs[r], args.set)
        for _ in range(args.repeat):
            for r in roots:
                wall, used = one_run(r, args.scene, outs[r], args.set)
                times[str(r)].append(wall)
                cpu[str(r)].append(used)
    medians = {r: statistics.median(t) for r, t in times.items()}
    cpu_medians = {r: statistics.median(t) for r, t in cpu.items()}
    first, cpu_first = medians[str(roots[0])], cpu_medians[str(roots[0])]
    report = dict(
        date=datetime.date.today().isoformat(),
        machine=platform.node(),
        command=f"femcell run {args.scene} --out DIR --quiet --overwrite"
        + "".join(f" --set {s}" for s in args.set),
        roots={str(r): _commit(r) for r in roots},
        load_before=load_before,
        load_after=_uptime(),
        times_s=times,
        median_s=medians,
        ratio_to_first=[medians[str(r)] / first for r in roots],
        cpu_s=cpu,
        cpu_median_s=cpu_medians,
        cpu_ratio_to_first=[cpu_medians[str(r)] / cpu_first for r in roots],
    )
    text = json.dumps(report, indent=2)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
