"""The femcell command line (``femcell COMMAND`` or ``python -m femcell COMMAND``).

Every command validates its input before any solver starts, so a bad scene or option ends in a
one-line error naming the field, never in a traceback from PETSc. Exit status: 0 success, 2 bad
input (a :class:`~femcell.config.validation.SceneError`, raised before any solver starts), 1 a run
that failed (any other error, or a run whose outcome is "failed"), reported with its message;
``FEMCELL_DEBUG=1`` shows the traceback instead. Results go to ``--out``; progress goes to
stderr; machine-readable answers (threshold) go to stdout as JSON.

Each command lives in a module of this package with a ``register(subparsers)`` function; adding
a command is a new module and one entry in ``COMMANDS``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

__all__ = ["main", "build_parser", "COMMANDS", "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
COMMANDS = (
    "run",
    "threshold",
    "sweep",
    "quasisteady",
    "scenes",
    "plot",
    "export",
    "wave",
    "infer_flux",
    "phase_diagram",
)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="femcell", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f".{name}", __name__).register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns its exit status (see the module docstring)."""
    from ..config.validation import SceneError

    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    from ..io.progress import quiet_compilers

    quiet_compilers(verbose=getattr(args, "verbose", False))  # JIT compiler log: --verbose only
    try:
        return args.func(args)
    except SceneError as exc:  # bad input: say what, not where
        if os.environ.get("FEMCELL_DEBUG"):
            raise
        print(f"femcell {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # the run itself failed: its message, without the traceback
        if os.environ.get("FEMCELL_DEBUG"):
            raise
        print(f"femcell {args.command}: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
