"""``femcell quasisteady``: the largest quasi-steady flux with the front fixed near the rim."""

from __future__ import annotations

import math
from pathlib import Path

from ..config.validation import SceneError
from .common import add_set, cell_overrides


def register(sub) -> None:
    q = sub.add_parser(
        "quasisteady", help="quasi-steady maximum flux with the bubble front fixed at Rout - gap"
    )
    q.add_argument("--Rout", type=float, default=20.0)
    q.add_argument("--gap", type=float, help="distance Rout - R of the front from the rim")
    q.add_argument(
        "--target",
        type=float,
        metavar="Q_OVER_ROUT",
        help="instead: find the gap at which Q_max/Rout equals this",
    )
    q.add_argument("--planar", action="store_true", help="the 2-D Cartesian cell")
    q.add_argument(
        "--scene",
        default="two-phase",
        help="scene for the material and numerics (default two-phase)",
    )
    q.add_argument("--branch", type=Path, help="write the p_b continuation to this CSV")
    q.add_argument("--rtol", type=float, default=5e-3, help="gap tolerance for --target")
    add_set(q, "override a scene value, repeatable")
    q.set_defaults(func=cmd_quasisteady)


def check_args(args, Rout: float) -> None:
    """The options in the user's words (``--gap``, not the front radius R = Rout - gap)."""
    if (args.gap is None) == (args.target is None):
        raise SceneError(
            "quasisteady: give exactly one of --gap G (the front's distance Rout - R from the"
            " rim) or --target Q_OVER_ROUT"
        )
    if args.gap is not None and not (math.isfinite(args.gap) and 0 < args.gap < Rout):
        raise SceneError(
            f"--gap = {args.gap!r}: must be > 0 and < cell.Rout = {Rout!r} (the front sits at"
            " R = Rout - gap inside the cell; --Rout sets cell.Rout)"
        )
    if args.target is not None and not (math.isfinite(args.target) and args.target > 0):
        raise SceneError(f"--target = {args.target!r}: must be a flux Q_max/Rout > 0")
    if not 0 < args.rtol < 1:
        raise SceneError(f"--rtol = {args.rtol!r}: must be > 0 and < 1")


def target_bracket(Rout: float) -> tuple[float, float]:
    """Gaps bracketing the --target search: 1 and 15 for the paper's Rout = 20, inside the cell
    for a smaller one."""
    return min(1.0, Rout / 20), min(15.0, 0.75 * Rout)


def cmd_quasisteady(args) -> int:
    from mpi4py import MPI

    from ..config.toml_io import load_scene
    from ..studies.quasisteady import boundary_gap, max_flux, write_branch_csv

    scene = load_scene(args.scene, cell_overrides(args))
    check_args(args, scene.cell.Rout)
    if args.target is not None:
        lo, hi = target_bracket(scene.cell.Rout)
        result = boundary_gap(scene, args.target, lo=lo, hi=hi, rtol=args.rtol)
    else:
        result = max_flux(scene, args.gap)
        if args.branch is not None and MPI.COMM_WORLD.rank == 0:
            write_branch_csv(args.branch, result.branch, args.Rout)
    if MPI.COMM_WORLD.rank == 0:
        print(result.to_json())
    return 0
