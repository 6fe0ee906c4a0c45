"""``femcell run SCENE --out DIR``: a time-dependent run into a result directory.

The directory is checked before any solver starts (:mod:`femcell.io.rundir`): ``--out`` must be
a directory (or not exist), an existing run is replaced only with ``--overwrite`` and continued
only with ``--resume``, which takes the run's own ``DIR/scene.toml`` when no scene is given and
refuses a scene that differs from it. A finished run resumes to itself (nothing is computed).

SIGINT and SIGTERM end the current step, write a checkpoint and the outcome "interrupted", and
exit with 128 + the signal number (130, 143); a second signal exits at once (the rows written so
far stay whole, the summary says "interrupted", a resume restarts from the last checkpoint). A
signal during the set-up (before the first step) ends the command at once with one line. A run
whose outcome is "failed" (no step size converges, or a write failed, e.g. a full disk) exits
with 1, and so does its resume when the failure was at a step (recorded in the checkpoint:
nothing is computed).
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path

from . import EXIT_FAILED, EXIT_OK
from .arguments import out_dir
from .common import add_set


def register(sub) -> None:
    q = sub.add_parser("run", help="run a scene in time")
    q.add_argument(
        "scene",
        nargs="?",
        help="a TOML file or a bundled scene name (see `femcell scenes`); with --resume the"
        " default is the run's DIR/scene.toml",
    )
    add_set(q)
    q.add_argument("--out", required=True, type=out_dir, help="result directory")
    q.add_argument("--resume", action="store_true", help="continue the run in DIR")
    q.add_argument("--overwrite", action="store_true", help="replace the run in DIR")
    q.add_argument("--plots", action="store_true", help="write PNG plots into DIR at the end")
    q.add_argument(
        "--quiet", action="store_true", help="nothing on stderr unless something is wrong"
    )
    q.add_argument("--verbose", action="store_true", help="also the form compiler's JIT log")
    q.add_argument(
        "--model",
        choices=("full", "reduced"),
        default="full",
        help="reduced: the travelling-wave model of paper eq. tw_app (same series.csv)",
    )
    q.set_defaults(func=cmd_run)


def _scene(args):
    from ..config.toml_io import load_scene
    from ..config.validation import SceneError
    from ..io.rundir import stored_scene

    if args.scene is not None:
        return load_scene(args.scene, args.set or ())
    if not args.resume:
        raise SceneError("run: give a scene (a TOML file or a bundled name), or --resume")
    scene = stored_scene(args.out)
    return scene.replace(dict(_overrides(args.set or ()))) if args.set else scene


def _overrides(texts):
    from ..config.toml_io import parse_override

    return [parse_override(t) for t in texts]


def _report(name: str, result, ended_on_restore: bool, out: Path, stop) -> int:
    """The closing line: the answer on stdout, an interruption or failure on stderr; returns
    the exit status."""
    summary = result.summary
    si = summary.get("si")  # an SI scene: the writer recorded t_final in seconds too
    seconds = f" ({si['t_final_s']:.4g} s)" if si and "t_final_s" in si else ""
    where = f"at t = {summary['t_final']:.6g}{seconds} after {summary['steps']} steps"
    if ended_on_restore:  # killed after its final checkpoint: only recorded
        why = f": {summary['message']}" if summary.get("message") else ""
        print(
            f"femcell run: {out} had already ended ({result.outcome} {where}{why}) when it"
            " was stopped; outcome recorded, nothing computed",
            file=sys.stderr,
        )
        return EXIT_FAILED if result.outcome == "failed" else EXIT_OK
    if result.outcome == "interrupted":
        print(
            f"femcell run: {summary['message']} {where}; checkpoint written; continue with"
            f" `femcell run --out {out} --resume`",
            file=sys.stderr,
        )
        return stop.exit_status
    if result.outcome == "failed":
        print(f"femcell run: failed {where}: {summary['message']}", file=sys.stderr)
        return EXIT_FAILED
    print(f"{name}: {result.outcome} {where}; results in {out}")
    if summary.get("message"):
        print(f"  {summary['message']}", file=sys.stderr)
    return EXIT_OK


def _already_finished(out: Path, result, rank0: bool) -> int:
    """A resumed run that had finished: nothing to do (a failure at a step fails again)."""
    done = result.summary
    failed = done["outcome"] == "failed"  # at a step: the same step would fail again
    why = f": {done.get('message')}" if failed else ""
    if rank0:
        print(
            f"femcell run: {out} already finished ({done['outcome']} at t ="
            f" {done['t_final']:.6g} after {done['steps']} steps{why}); nothing to do",
            file=sys.stderr,
        )
    return EXIT_FAILED if failed else EXIT_OK


def _launcher_rank() -> int:
    """This process's MPI rank as the launcher tells it (the reduced model needs no mpi4py)."""
    import os

    for name in ("OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK"):
        if os.environ.get(name, "").isdigit():
            return int(os.environ[name])
    return 0


def _run_reduced(scene, out, quiet: bool) -> int:
    from ..studies.reduced import run_reduced

    summary = run_reduced(scene, out, quiet=quiet)
    print(
        f"{scene.name}: reduced model, {summary['outcome']} at t = {summary['t_final']:.6g}"
        f" after {summary['steps']} steps; results in {out}"
    )
    return EXIT_OK


def cmd_run(args) -> int:
    from ..io.rundir import check_out_dir

    check_out_dir(args.out, args.resume, args.overwrite)
    scene = _scene(args)
    if args.model == "reduced":  # no MPI, no FEM stack while the tables are cached
        return _run_reduced(scene, args.out, args.quiet) if _launcher_rank() == 0 else 0
    from ..mpi_start import serial_mpi_defaults

    serial_mpi_defaults()  # a serial run: MPI without its spawn daemon (see femcell.mpi_start)
    from mpi4py import MPI

    from ..fenics_start import import_ufl_ffcx
    from ..io.output import OutputError
    from ..simulation import Simulation

    if not scene.cell.rigid:  # a rigid cell imports no finite elements at all
        import_ufl_ffcx()  # before the build imports dolfinx: no pkg_resources (fenics_start)
    from .signals import SignalStop, setup_line

    rank0 = MPI.COMM_WORLD.rank == 0
    with SignalStop() as stop:
        try:  # a refused resume (RunDirError) is raised before anything is built or written
            sim = Simulation(
                scene,
                args.out,
                progress=False if args.quiet else None,
                resume=args.resume,
                observers=[stop],
            )
            if sim.already_finished:
                return _already_finished(args.out, sim.result(), rank0)
            stop.last_words = sim.writer.abandon  # a second signal: "interrupted", then exit
            result = sim.run()
        except OutputError as exc:
            if rank0:
                print(f"femcell run: failed: {exc}", file=sys.stderr)
            return EXIT_FAILED
        except KeyboardInterrupt as exc:  # a signal in set-up (SetupInterrupted), or SIGINT
            signum = getattr(exc, "signum", signal.SIGINT)  # while gmsh held SIGINT's default
            if rank0:
                print(setup_line(signum), file=sys.stderr)
            return 128 + signum
    name = scene.name or str(args.scene)
    code = _report(name, result, sim.ended_on_restore, args.out, stop) if rank0 else 0
    code = MPI.COMM_WORLD.bcast(code)
    if args.plots and rank0 and result.outcome != "failed":
        from ..io.plotting import save_run_plots

        for path in save_run_plots(args.out, slab=MPI.COMM_WORLD.size == 1):
            print(f"  wrote {path}")
    return code
