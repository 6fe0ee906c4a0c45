"""The femcell command line (``femcell COMMAND`` or ``python -m femcell COMMAND``).

Every command validates its input before any solver starts, so a bad scene or option ends in a
one-line error naming the field, never in a traceback from PETSc. Exit status: 0 success, 2 bad
input (a :class:`~femcell.config.validation.SceneError`, raised before any solver starts), 1 a run
that failed (any other error, or a run whose outcome is "failed"), reported with its message;
``FEMCELL_DEBUG=1`` shows the traceback instead. Ctrl-C (SIGINT) before a run has begun
stepping ends the command with one line and status 130 (a run that steps stops between steps,
see ``femcell run``); a reader that closes stdout early (``femcell show x | head -1``) ends it
quietly with status 141 (128 + SIGPIPE), as Unix tools do. Results go to ``--out``; progress
goes to stderr; machine-readable answers (threshold) go to stdout as JSON.

Each command lives in a module of this package with a ``register(subparsers)`` function; adding
a command is a new module and one entry in ``COMMANDS``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import re
import signal
import sys

__all__ = [
    "main",
    "build_parser",
    "COMMANDS",
    "EXIT_OK",
    "EXIT_FAILED",
    "EXIT_BAD_INPUT",
    "SetupInterrupted",
    "note_setup_signal",
    "raise_pending",
    "inside_an_import",
    "exit_at_once",
]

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
    "stability",
)


class SetupInterrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM before a run steps (while femcell imports, checks or sets up);
    ``signum`` says which. The command ends with one line and 128 + signum."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


#: The signals taken before a run steps whose SetupInterrupted may have been lost: a handler's
#: exception raised inside a C extension's callback into Python (h5py's import logs through
#: ``logging``) is printed as "Exception ignored" and dropped, and the command would go on.
_PENDING: list[int] = []


def _interrupt(signum, frame):
    if inside_an_import(frame):
        exit_at_once(signum, f"femcell: interrupted ({signal.Signals(signum).name})")
    note_setup_signal(signum)
    raise SetupInterrupted(signum)


def inside_an_import(frame) -> bool:
    """Whether the signal landed while a module imports. An exception raised there comes out
    mangled by the C extension being initialised (numpy: "ImportError: PyCapsule_Import could
    not import module 'datetime'"; h5py: printed from its callback into ``logging`` and
    dropped), so the handler must not raise; an import writes nothing of ours, so ending the
    process there loses nothing."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def exit_at_once(signum: int, line: str) -> None:
    """Print the one line and end the process with 128 + signum (no unwinding). A form compile
    this process had claimed is handed back first (os._exit runs no atexit hook; the claim
    would make the next run wait for it)."""
    jit_cache = sys.modules.get("femcell.fem.jit_cache")  # loaded once anything compiled
    if jit_cache is not None:
        with contextlib.suppress(Exception):
            jit_cache.release_own_claims()
    with contextlib.suppress(OSError, ValueError):
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    os._exit(128 + signum)


def note_setup_signal(signum: int) -> None:
    """Record a signal taken before a run steps (:func:`raise_pending` raises it again)."""
    _PENDING.append(signum)


def raise_pending() -> None:
    """Raise again the SetupInterrupted of a signal whose exception a callback swallowed."""
    if _PENDING:
        raise SetupInterrupted(_PENDING[-1])


def _quiet_unraisable(hook_args) -> None:
    """Say nothing of a SetupInterrupted that a callback could not raise (it is pending)."""
    if not isinstance(hook_args.exc_value, SetupInterrupted):
        sys.__unraisablehook__(hook_args)


class BadArguments(Exception):
    """An argument argparse refused: ``prog`` and its message."""

    def __init__(self, prog: str, message: str):
        super().__init__(message)
        self.prog = prog


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose refusals are one line (no usage block), like every other bad
    input: ``femcell threshold: error: --rtol = 0: must be a number > 0 and < 1`` (``--help``
    shows the usage)."""

    def error(self, message: str):
        checked = _CHECKED.match(message)  # an argument type's refusal (femcell.cli.arguments)
        if checked:  # said as a scene key's is: "--rtol = 0: must be > 0 and < 1"
            option, what, value = checked.groups()
            message = f"{option} = {value or repr(value)}: must be {what}"
        raise BadArguments(self.prog, message)


# "argument --rtol: must be a number > 0 and < 1, got '0'" (argparse's words around ours)
_CHECKED = re.compile(r"^argument ([^:]+): must be (.*), got '(.*)'$", re.DOTALL)


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="femcell", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f".{name}", __name__).register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns its exit status (see the module docstring)."""
    # SIGTERM like Ctrl-C until a run takes the signals over (femcell.cli.signals): one line,
    # not a silent death, while the imports and the checks run
    previous = {}
    sys.unraisablehook = _quiet_unraisable
    defaults = {signal.SIGTERM: signal.SIG_DFL, signal.SIGINT: signal.default_int_handler}
    for signum, default in defaults.items():  # SIGINT too: Python's own raises inside imports
        if signal.getsignal(signum) == default:
            with contextlib.suppress(ValueError):  # not the main thread: leave it
                previous[signum] = signal.signal(signum, _interrupt)
    try:
        code = _main(argv)
        sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
        return code
    except KeyboardInterrupt as exc:
        _PENDING.clear()
        if os.environ.get("FEMCELL_DEBUG"):
            raise
        signum = getattr(exc, "signum", signal.SIGINT)
        print(f"femcell: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum
    except BrokenPipeError:
        # the reader went away: say nothing (it asked for no more), and keep the interpreter
        # from reporting the unflushed stdout at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    finally:
        sys.unraisablehook = sys.__unraisablehook__
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _main(argv: list[str] | None) -> int:
    from ..config.validation import SceneError

    try:
        args = build_parser().parse_args(argv)
    except BadArguments as exc:
        print(f"{exc.prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    args.argv = list(sys.argv[1:] if argv is None else argv)
    from ..io.progress import quiet_compilers

    quiet_compilers(verbose=getattr(args, "verbose", False))  # JIT compiler log: --verbose only
    try:
        raise_pending()  # a signal taken while the command's modules imported
        return args.func(args)
    except SceneError as exc:  # bad input: say what, not where
        if os.environ.get("FEMCELL_DEBUG"):
            raise
        print(f"femcell {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        raise  # not a failure of the command: main ends it quietly
    except Exception as exc:  # the run itself failed: its message, without the traceback
        if _PENDING:  # a signal in set-up that an extension turned into its own error
            raise SetupInterrupted(_PENDING[-1]) from None  # (ImportError: initialization failed)
        if os.environ.get("FEMCELL_DEBUG"):
            raise
        print(f"femcell {args.command}: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
