"""``femcell threshold --Rout R``: the single-phase critical flux, by bisection on runs."""

from __future__ import annotations

from .common import add_set, cell_overrides


def register(sub) -> None:
    q = sub.add_parser("threshold", help="single-phase critical Q0 above which the cell chokes")
    q.add_argument("--Rout", type=float, required=True)
    q.add_argument("--planar", action="store_true", help="the 2-D Cartesian cell")
    q.add_argument("--lo", type=float, help="a steady Q0 (default Rout)")
    q.add_argument("--hi", type=float, help="a choking Q0 (default 2 Rout)")
    q.add_argument("--rtol", type=float, default=2e-3, help="relative bracket width")
    add_set(q, "override a numerics/stopping value, repeatable")
    q.add_argument("--trials", action="store_true", help="include every run in the JSON")
    q.add_argument("--compact", action="store_true", help="JSON on one line")
    q.add_argument("--quiet", action="store_true")
    q.set_defaults(func=cmd_threshold)


def cmd_threshold(args) -> int:
    from mpi4py import MPI

    from ..config.toml_io import load_scene
    from ..studies.threshold import choking_threshold

    overrides = ["injection.law='single-phase'", *cell_overrides(args)]
    scene = load_scene("single-phase", overrides)
    result = choking_threshold(
        scene, lo=args.lo, hi=args.hi, rtol=args.rtol, verbose=not args.quiet
    )
    if MPI.COMM_WORLD.rank == 0:
        print(result.to_json(trials=args.trials, indent=None if args.compact else 2))
    return 0
