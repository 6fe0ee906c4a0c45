"""Command line: ``femcell run|threshold|scenes|show|plot`` (also ``python -m femcell``).

Every command validates its input before any solver starts, so a bad scene or option ends in a
one-line error naming the field, never in a traceback from PETSc. Results go to ``--out``;
progress goes to stderr; machine-readable answers (threshold) go to stdout as JSON.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

__all__ = ["main"]


def _cell_overrides(args) -> list[str]:
    """--Rout and --planar as scene overrides, followed by the --set ones."""
    geometry = "planar" if args.planar else "axisymmetric"
    return [f"cell.Rout={args.Rout}", f"cell.geometry='{geometry}'", *(args.set or ())]


def _add_set(q, help="override a scene value (TOML syntax), repeatable"):
    q.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help=help)


def _scene(args):
    from .scene import load_scene

    return load_scene(args.scene, args.set or ())


def cmd_run(args) -> int:
    from mpi4py import MPI

    from .stepping import run

    scene = _scene(args)
    summary = run(scene, args.out, progress=not args.quiet, resume=args.resume)
    comm = MPI.COMM_WORLD
    if comm.rank == 0:
        print(
            f"{scene.name or args.scene}: {summary['outcome']} at t = {summary['t_final']:.6g}"
            f" after {summary['steps']} steps; results in {args.out}",
            file=sys.stderr,
        )
        if summary["message"]:
            print(f"  {summary['message']}", file=sys.stderr)
    if args.plots and comm.rank == 0:
        from .plotting import save_run_plots

        for path in save_run_plots(args.out, slab=comm.size == 1):
            print(f"  wrote {path}", file=sys.stderr)
    return 0 if summary["outcome"] != "failed" else 3


def cmd_threshold(args) -> int:
    from mpi4py import MPI

    from .scene import load_scene
    from .threshold import choking_threshold

    overrides = ["injection.law='single-phase'", *_cell_overrides(args)]
    scene = load_scene("single-phase", overrides)
    result = choking_threshold(
        scene, lo=args.lo, hi=args.hi, rtol=args.rtol, verbose=not args.quiet
    )
    if MPI.COMM_WORLD.rank == 0:
        out = result.as_dict()
        out["h_surface"] = scene.numerics.h_surface
        out["step_tol"] = scene.numerics.step_tol
        if not args.trials:
            out.pop("trials")
        print(json.dumps(out, indent=None if args.compact else 2))
    return 0


def cmd_sweep(args) -> int:
    from .scene import parse_override
    from .sweep import in_pool, relaunch_under_mpirun, sweep

    scene = _scene(args)
    values = [parse_override(f"{args.param}={v.strip()}")[1] for v in args.values.split(",")]
    for v in values:  # every variant must be a valid scene before any worker starts
        scene.replace({args.param: v})
    if not in_pool():
        code = relaunch_under_mpirun(args.argv, args.workers)
        if code != 0:
            return code
        with open(args.out / "sweep.csv", newline="") as fh:
            failed = [row["value"] for row in csv.DictReader(fh) if row["outcome"] == "failed"]
        return 3 if failed else 0
    rows = sweep(scene, args.param, values, args.out, workers=args.workers)
    print(f"{len(rows)} variants; table in {args.out / 'sweep.csv'}", file=sys.stderr)
    return 0  # a non-zero exit here would make mpi4py.futures abort the whole job


def cmd_quasisteady(args) -> int:
    from mpi4py import MPI

    from .quasisteady import boundary_gap, max_flux
    from .scene import load_scene

    overrides = _cell_overrides(args)
    scene = load_scene(args.scene, overrides)
    if args.target is not None:
        out = boundary_gap(scene, args.target, rtol=args.rtol)
    else:
        if args.gap is None:
            raise ValueError("quasisteady: give --gap G (Rout - R) or --target Q_over_Rout")
        out = max_flux(scene, args.gap)
        out.pop("slab")
        branch = out.pop("branch")
        if args.branch is not None and MPI.COMM_WORLD.rank == 0:
            a = branch.arrays()
            with open(args.branch, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["p_b", "Q", "Q_over_Rout", "b_min", "r_bmin"])
                for row in zip(a["p_b"], a["Q"], a["Q"] / args.Rout, a["b_min"], a["r_bmin"]):
                    w.writerow([repr(float(v)) for v in row])
    if MPI.COMM_WORLD.rank == 0:
        print(json.dumps(out, indent=2))
    return 0


def cmd_scenes(args) -> int:
    from .scene import bundled_scenes, load_scene

    for name in bundled_scenes():
        print(f"{name:16s} {load_scene(name).description}")
    return 0


def cmd_show(args) -> int:
    from .scene import scene_to_toml

    print(scene_to_toml(_scene(args)), end="")
    return 0


def cmd_plot(args) -> int:
    from .plotting import save_run_plots

    for path in save_run_plots(args.run, slab=not args.no_slab):
        print(path)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="femcell", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    def scene_args(q):
        q.add_argument("scene", help="a TOML file or a bundled scene name (see `femcell scenes`)")
        _add_set(q)

    q = sub.add_parser("run", help="run a scene in time")
    scene_args(q)
    q.add_argument("--out", required=True, type=Path, help="result directory")
    q.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.npz")
    q.add_argument("--plots", action="store_true", help="write PNG plots into DIR at the end")
    q.add_argument("--quiet", action="store_true", help="no progress lines")
    q.set_defaults(func=cmd_run)

    q = sub.add_parser("threshold", help="single-phase critical Q0 above which the cell chokes")
    q.add_argument("--Rout", type=float, required=True)
    q.add_argument("--planar", action="store_true", help="the 2-D Cartesian cell")
    q.add_argument("--lo", type=float, help="a steady Q0 (default Rout)")
    q.add_argument("--hi", type=float, help="a choking Q0 (default 2 Rout)")
    q.add_argument("--rtol", type=float, default=2e-3, help="relative bracket width")
    _add_set(q, "override a numerics/stopping value, repeatable")
    q.add_argument("--trials", action="store_true", help="include every run in the JSON")
    q.add_argument("--compact", action="store_true", help="JSON on one line")
    q.add_argument("--quiet", action="store_true")
    q.set_defaults(func=cmd_threshold)

    q = sub.add_parser("sweep", help="run a scene for several values of one parameter")
    scene_args(q)
    q.add_argument("--param", required=True, metavar="SECTION.KEY", help="the swept parameter")
    q.add_argument("--values", required=True, metavar="V1,V2,...", help="comma-separated values")
    q.add_argument("--out", required=True, type=Path, help="sweep directory")
    q.add_argument("--workers", type=int, default=2, help="pool workers (default 2)")
    q.set_defaults(func=cmd_sweep)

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
    _add_set(q, "override a scene value, repeatable")
    q.set_defaults(func=cmd_quasisteady)

    q = sub.add_parser("scenes", help="list the bundled scenes")
    q.set_defaults(func=cmd_scenes)

    q = sub.add_parser("show", help="print a scene (after overrides) as TOML")
    scene_args(q)
    q.set_defaults(func=cmd_show)

    q = sub.add_parser("plot", help="write the standard PNG plots of a run directory")
    q.add_argument("run", type=Path)
    q.add_argument("--no-slab", action="store_true", help="skip the slab field picture")
    q.set_defaults(func=cmd_plot)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as exc:  # bad input: say what, not where
        if os.environ.get("FEMCELL_DEBUG"):
            raise
        print(f"femcell {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
