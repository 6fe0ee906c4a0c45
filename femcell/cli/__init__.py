"""The femcell command line (``femcell COMMAND`` or ``python -m femcell COMMAND``).

Every command validates its input before any solver starts, so a bad scene or option ends in a
one-line error naming the field, never in a traceback from PETSc. Results go to ``--out``;
progress goes to stderr; machine-readable answers (threshold) go to stdout as JSON.

Each command lives in a module of this package with a ``register(subparsers)`` function; adding
a command is a new module and one entry in ``COMMANDS``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

__all__ = ["main", "build_parser", "COMMANDS"]

COMMANDS = ("run", "threshold", "sweep", "quasisteady", "scenes", "plot")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="femcell", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f".{name}", __name__).register(sub)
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
