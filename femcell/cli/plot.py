"""``femcell plot DIR``: the standard PNG plots of a run directory."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    q = sub.add_parser("plot", help="write the standard PNG plots of a run directory")
    q.add_argument("run", type=Path)
    q.add_argument("--no-slab", action="store_true", help="skip the slab field picture")
    q.add_argument(
        "--animate",
        action="store_true",
        help="also animate the gap profile and the slab displacement over time",
    )
    q.add_argument("--format", choices=("gif", "mp4"), default="gif", help="animation format")
    q.set_defaults(func=cmd_plot)


def cmd_plot(args) -> int:
    from ..config.validation import SceneError
    from ..io.plotting import save_run_animations
    from ..io.run_result import load

    if not args.run.is_dir():
        raise SceneError(f"{str(args.run)!r} is not a run directory")
    what = ("series", "profiles") if args.no_slab else ("series", "profiles", "slab")
    for path in load(args.run).plot(what):
        print(path)
    if args.animate:
        for path in save_run_animations(args.run, args.format, slab=not args.no_slab):
            print(path)
    return 0
