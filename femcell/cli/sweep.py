"""``femcell sweep SCENE --param KEY --values ...``: variants on an mpi4py.futures pool."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from . import EXIT_FAILED, EXIT_OK
from .common import add_scene, scene_from_args


def register(sub) -> None:
    q = sub.add_parser("sweep", help="run a scene for several values of one parameter")
    add_scene(q)
    q.add_argument("--param", required=True, metavar="SECTION.KEY", help="the swept parameter")
    q.add_argument("--values", required=True, metavar="V1,V2,...", help="comma-separated values")
    q.add_argument("--out", required=True, type=Path, help="sweep directory")
    q.add_argument("--workers", type=int, default=2, help="pool workers (default 2)")
    q.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    from ..config.toml_io import parse_override
    from ..studies.sweep import in_pool, relaunch_under_mpirun, sweep

    scene = scene_from_args(args)
    values = [parse_override(f"{args.param}={v.strip()}")[1] for v in args.values.split(",")]
    for v in values:  # every variant must be a valid scene before any worker starts
        scene.replace({args.param: v})
    if not in_pool():
        code = relaunch_under_mpirun(args.argv, args.workers)
        if code != 0:
            return code
        with open(args.out / "sweep.csv", newline="") as fh:
            failed = [row["value"] for row in csv.DictReader(fh) if row["outcome"] == "failed"]
        return EXIT_FAILED if failed else EXIT_OK
    result = sweep(scene, args.param, values, args.out, workers=args.workers)
    print(f"{len(result.rows)} variants; table in {result.table}", file=sys.stderr)
    return 0  # a non-zero exit here would make mpi4py.futures abort the whole job
