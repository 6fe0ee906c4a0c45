"""``femcell run SCENE --out DIR``: a time-dependent run into a result directory."""

from __future__ import annotations

import sys
from pathlib import Path

from . import EXIT_FAILED, EXIT_OK
from .common import add_scene, scene_from_args


def register(sub) -> None:
    q = sub.add_parser("run", help="run a scene in time")
    add_scene(q)
    q.add_argument("--out", required=True, type=Path, help="result directory")
    q.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.npz")
    q.add_argument("--plots", action="store_true", help="write PNG plots into DIR at the end")
    q.add_argument(
        "--quiet", action="store_true", help="nothing on stderr unless something is wrong"
    )
    q.add_argument("--verbose", action="store_true", help="also the form compiler's JIT log")
    q.set_defaults(func=cmd_run)


def cmd_run(args) -> int:
    from mpi4py import MPI

    from ..config.units import si_summary
    from ..stepping.stepper import run

    scene = scene_from_args(args)
    summary = run(scene, args.out, progress=not args.quiet, resume=args.resume)
    comm = MPI.COMM_WORLD
    if comm.rank == 0:
        si = si_summary({"scene": scene.to_dict(), "t_final": summary["t_final"]}).get("si")
        seconds = f" ({si['t_final_s']:.4g} s)" if si else ""  # an SI scene: also in seconds
        failed = summary["outcome"] == "failed"  # the answer to stdout, a failure to stderr
        print(
            f"{scene.name or args.scene}: {summary['outcome']} at t = {summary['t_final']:.6g}"
            f"{seconds} after {summary['steps']} steps; results in {args.out}",
            file=sys.stderr if failed else sys.stdout,
        )
        if summary["message"]:
            print(f"  {summary['message']}", file=sys.stderr)
    if args.plots and comm.rank == 0:
        from ..io.plotting import save_run_plots

        for path in save_run_plots(args.out, slab=comm.size == 1):
            print(f"  wrote {path}")
    return EXIT_FAILED if summary["outcome"] == "failed" else EXIT_OK
