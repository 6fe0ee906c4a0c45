"""What a run shows while it runs: a progress bar on a terminal, and nothing else unless asked.

* :class:`ProgressBar` observes accepted steps: on a terminal a tqdm bar of t against t_end with
  R (two-phase), b_min, the step size and tqdm's ETA; when stderr is not a terminal (a log file,
  a pipe, CI) one plain line every ``every_s`` seconds instead; nothing with ``quiet``.
* :class:`ProgressPrinter`: what a run shows when stderr is not a terminal (a log, a notebook):
  a header and then one line at most every few seconds.
* :func:`quiet_compilers` keeps the form compiler's JIT chatter (``INFO:root: running build_ext``
  and the gcc command lines that setuptools logs while FFCx compiles a form) off stderr unless
  ``verbose``: ffcx installs a root logging handler and setuptools lowers the root level to
  INFO for every compilation, so the level cannot be set once; a filter on the handlers drops
  the records below WARNING instead. Warnings and errors still show, and so do femcell's own
  loggers (``femcell.*``) at whatever level they are set to: the filter stays on the handlers
  for the life of the process (pytest's capture handlers among them), and must not silence
  the INFO records a caller asked for with ``logging.getLogger("femcell...").setLevel``.

Only rank 0 shows anything; the other ranks get a bar that does nothing.
"""

from __future__ import annotations

import logging
import math
import shutil
import sys
import time
from typing import IO, Any

from ..stepping.observers import AcceptedStep, RunObserver, RunStart

__all__ = ["ProgressBar", "ProgressPrinter", "quiet_compilers"]


class _CompilerChatter(logging.Filter):
    """Drops records below WARNING unless they come from a femcell logger."""

    def filter(self, record: logging.LogRecord) -> bool:
        ours = record.name == "femcell" or record.name.startswith("femcell.")
        return ours or record.levelno >= logging.WARNING


_FILTER = _CompilerChatter()


def quiet_compilers(verbose: bool = False) -> None:
    """Drop log records below WARNING (the JIT's compiler lines) from the root handlers.

    With ``verbose`` the filter is removed again and the root logger shows INFO records.
    Safe to call more than once; installs the stderr handler ffcx would install anyway.
    """
    root = logging.getLogger()
    if not root.handlers:
        logging.basicConfig()  # what ffcx does on import; doing it first keeps one handler
    for handler in root.handlers:
        handler.removeFilter(_FILTER)
        if not verbose:
            handler.addFilter(_FILTER)
    if verbose:
        root.setLevel(logging.INFO)


def _is_terminal(stream: IO[str]) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):  # closed or not a real stream
        return False


class ProgressBar:
    """An observer of accepted steps showing t against t_end (see the module docstring).

    Args:
        t_end: The final time of the run (the bar's total).
        two_phase: Show the front radius R.
        quiet: Show nothing.
        stream: Where to show it (default stderr).
        rank: The MPI rank; only rank 0 shows anything.
        t_start: The time the run starts from (a resumed run: the checkpoint's).
        every_s: Seconds between plain lines when ``stream`` is not a terminal.
        terminal: Force the bar on (True) or off (False); default: ``stream.isatty()``.
    """

    def __init__(
        self,
        t_end: float,
        two_phase: bool,
        *,
        quiet: bool = False,
        stream: IO[str] | None = None,
        rank: int = 0,
        t_start: float = 0.0,
        every_s: float = 10.0,
        terminal: bool | None = None,
    ):
        self.stream = sys.stderr if stream is None else stream
        self.t_end, self.two_phase, self.every_s = float(t_end), two_phase, every_s
        self.enabled = not quiet and rank == 0
        self.terminal = _is_terminal(self.stream) if terminal is None else terminal
        self.steps, self._last_line, self._shown = 0, -math.inf, ""
        self._bar: Any = None
        if self.enabled and self.terminal:
            from tqdm import tqdm

            columns = shutil.get_terminal_size((100, 24)).columns
            self._bar = tqdm(
                total=self.t_end,
                initial=min(float(t_start), self.t_end),
                file=self.stream,
                ncols=columns if columns >= 60 else 100,
                bar_format="{desc} {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]",
                leave=True,
            )

    def values(self, t: float, R: float, b_min: float, dt: float) -> dict[str, str]:
        """The numbers shown beside the bar (t against t_end first)."""
        shown = {"t": f"{t:.4g}/{self.t_end:.4g}"}
        shown.update({"R": f"{R:.4g}"} if self.two_phase else {})
        shown.update(b_min=f"{b_min:.4f}", dt=f"{dt:.2e}")
        return shown

    def update(self, t: float, R: float, b_min: float, dt: float) -> None:
        """One accepted step at time t (front radius R, smallest gap b_min, step dt)."""
        if not self.enabled:
            return
        self.steps += 1
        shown = self.values(t, R, b_min, dt)
        if self._bar is not None:
            self._bar.n = min(float(t), self.t_end)
            self._shown = " ".join(f"{k}={v}" for k, v in shown.items())
            self._bar.set_description_str(self._shown, refresh=False)
            self._bar.refresh()
            return
        now = time.perf_counter()
        if now - self._last_line >= self.every_s:
            self._last_line = now
            fields = "  ".join(f"{k}={v}" for k, v in shown.items())
            print(f"  step {self.steps:5d}  {fields}", file=self.stream)
            self.stream.flush()

    # The run-observer protocol of femcell.stepping (every method optional there).
    def on_start(self, start: RunStart) -> None:
        """Before the first step: a header above the bar, and the bar at the start time (a
        resumed run starts where its checkpoint was)."""
        if self._bar is None:
            return
        self._bar.write(
            f"femcell: {start.scene.name or 'scene'}: {start.slab_dofs} slab dofs,"
            f" {start.film_nodes} film nodes",
            file=self.stream,
        )
        self._bar.n = min(float(start.t), self.t_end)
        self._bar.refresh()

    def on_step(self, step: Any) -> None:
        """After an accepted step: an object with a ``record`` (t, R, b_min, dt), or the
        record itself."""
        record = getattr(step, "record", step)
        self.update(record.t, record.R, record.b_min, record.dt)

    def stop_requested(self) -> None:
        return None

    def on_finish(self, summary: dict[str, Any]) -> None:
        """Once at the end: the bar stays on screen, labelled with the outcome."""
        self.close(summary.get("outcome"))

    def close(self, outcome: str | None = None) -> None:
        """End the bar (it stays on screen, labelled with the outcome)."""
        if self._bar is not None:
            if outcome:
                self._bar.set_description_str(f"{outcome}: {self._shown}", refresh=False)
            self._bar.close()
            self._bar = None

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ProgressPrinter(RunObserver):
    """A header and then a progress line at most every ``every_s`` seconds (rank 0, stderr).

    Args:
        setup_s: Wall time of the set-up (mesh, slab, factorisation), for the header.
    """

    def __init__(self, setup_s: float, every_s: float = 2.0, stream=None):
        self.setup_s, self.every_s = setup_s, every_s
        self.stream = sys.stderr if stream is None else stream
        self.last = 0.0

    def on_start(self, start: RunStart) -> None:
        self.active = start.comm.rank == 0
        self.two_phase = start.two_phase
        self.print(
            f"femcell: {start.scene.name or 'scene'}: {start.slab_dofs} slab dofs, "
            f"{start.film_nodes} film nodes, set-up {self.setup_s:.2f} s"
        )

    def on_step(self, step: AcceptedStep) -> None:
        now = time.perf_counter()
        if not (step.final or now - self.last > self.every_s):
            return
        self.last, rec = now, step.record
        front = f" R={rec.R:.4g}" if self.two_phase else ""
        self.print(
            f"  step {step.index:5d}  t={rec.t:.5g}  dt={rec.dt:.2e}  b_min={rec.b_min:.4f}"
            f"{front}  p_b={rec.p_b:.5g}  Q={rec.Q:.4g}  newton={rec.newton_its}"
        )

    def print(self, line: str) -> None:
        if self.active:
            print(line, file=self.stream, flush=True)
