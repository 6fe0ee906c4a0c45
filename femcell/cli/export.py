"""``femcell export RUN --format FMT [--si]``: a run's slab fields in another format (meshio)."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    from ..io.export import FORMATS

    q = sub.add_parser("export", help="write a run's slab fields in another format (meshio)")
    q.add_argument("run", type=Path, help="the run directory")
    q.add_argument("--format", required=True, choices=sorted(FORMATS), help="the file format")
    q.add_argument("--si", action="store_true", help="SI units; also series_si.csv")
    q.add_argument("--out", type=Path, help="output directory (default RUN/export-FORMAT[-si])")
    q.set_defaults(func=cmd_export)


def cmd_export(args) -> int:
    from ..config.validation import SceneError
    from ..io.run_result import load

    if not (args.run / "series.csv").is_file():
        raise SceneError(f"{str(args.run)!r} is not a run directory (no series.csv)")
    for path in load(args.run).export(args.format, args.out, si=args.si):
        print(path)
    return 0
