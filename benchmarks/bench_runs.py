"""Wall time of whole runs (``femcell.run(scene, progress=False)``, in memory) of bundled scenes.

Compares source trees: each ``--root`` is put first on PYTHONPATH of a fresh interpreter that
times ``--repeat`` runs of each scene with time.perf_counter (after one untimed run that
meshes and warms the caches). Roots are interleaved run by run, so that a change in the
machine's load affects all of them alike; the table gives the minimum and the median.

    .venv/bin/python benchmarks/bench_runs.py --root . --root /path/to/other/checkout \\
        --scene two-phase --scene single-phase --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

_TIMER = r"""
import json, sys, time
import femcell
name, cache = sys.argv[1], sys.argv[2]
scene = femcell.load_scene(name)
t0 = time.perf_counter()
result = femcell.run(scene, None, progress=False, cache_dir=cache)
wall = time.perf_counter() - t0
summary = result if isinstance(result, dict) else result.summary  # a tree before RunResult
print(json.dumps(dict(wall=wall, steps=summary["steps"], outcome=summary["outcome"])))
"""


def time_run(root: Path, scene: str, cache: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run(
        [sys.executable, "-c", _TIMER, scene, cache],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", action="append", type=Path, required=True)
    ap.add_argument("--scene", action="append", default=None)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    scenes = args.scene or ["two-phase", "single-phase"]
    roots = [r.resolve() for r in args.root]
    with tempfile.TemporaryDirectory() as cache:
        walls = {(str(r), s): [] for r in roots for s in scenes}
        steps = {}
        for scene in scenes:
            for root in roots:  # untimed: meshing and first-import costs
                time_run(root, scene, cache)
            for _ in range(args.repeat):
                for root in roots:
                    res = time_run(root, scene, cache)
                    walls[(str(root), scene)].append(res["wall"])
                    print(f"  {scene} {root}: {res['wall']:.2f} s", file=sys.stderr, flush=True)
                    steps[(str(root), scene)] = (res["steps"], res["outcome"])
    print(f"{'scene':14s} {'root':40s} {'min s':>8s} {'median s':>9s}  steps outcome")
    for (root, scene), w in walls.items():
        n, outcome = steps[(root, scene)]
        print(
            f"{scene:14s} {root[-40:]:40s} {min(w):8.2f} {statistics.median(w):9.2f}"
            f"  {n:5d} {outcome}"
        )


if __name__ == "__main__":
    main()
