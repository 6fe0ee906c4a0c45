"""The reduced model's tables: the travelling-wave front and the rim bulge, built once and cached.

``FrontTable``: q_front, dp_front (and the front's b_min) on a grid of Rdot from the
travelling-wave branch at (Gamma, C); ``BulgeTable``: dp_bulge and the bulge's b_min against
the flux per unit width Q / Rout, from quasi-steady solutions of a long planar cell (front far
from the rim, no surface tension), read off the pressure in the flat middle of the cell where
p = (Q / Rout)(Rout - r) + dp_bulge. Both are interpolated with monotone cubic (PCHIP)
splines (:mod:`.reduced_spline`) and cached on disk as .npz in the user's cache for tables
(``$FEMCELL_CACHE_DIR/tables``, else ``~/.cache/femcell/tables``: :mod:`femcell.config.cache`),
keyed by their parameters. The model that uses them is :mod:`femcell.studies.reduced`.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config.cache import user_cache_dir
from ..config.toml_io import load_scene
from ..config.validation import SceneError
from ..io.progress import ProgressBar
from ..mpi_start import launcher_size
from .reduced_spline import Spline

__all__ = [
    "CACHE_DIR",
    "BulgeTable",
    "FrontTable",
    "bulge_build_estimate",
    "bulge_table",
    "front_build_estimate",
    "front_table",
]


class _UserCache:
    """The default ``cache_dir``: the user's cache folder for tables, looked up when a table
    is needed (so a ``FEMCELL_CACHE_DIR`` set after import counts)."""

    def __repr__(self) -> str:
        return "CACHE_DIR"

    @staticmethod
    def folder() -> Path:
        return user_cache_dir("tables")


#: The default cache folder of the tables (``user_cache_dir("tables")`` when used).
CACHE_DIR = _UserCache()


def _folder(cache_dir) -> Path | None:
    """The folder a ``cache_dir`` argument names (None: no cache)."""
    if isinstance(cache_dir, _UserCache):
        return cache_dir.folder()
    return None if cache_dir is None else Path(cache_dir)


def _cache_file(kind: str, key: dict, cache_dir) -> Path | None:
    cache_dir = _folder(cache_dir)
    if cache_dir is None:
        return None
    digest = hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:12]
    return Path(cache_dir) / f"{kind}-{digest}.npz"


def _load_or_build(kind: str, key: dict, cache_dir, build, notice=None) -> dict:
    """The cached arrays, or ``build()`` them (after ``notice(path)``, which tells the user)."""
    path = _cache_file(kind, key, cache_dir)
    if path is not None and path.is_file():
        with np.load(path) as data:
            return {k: data[k] for k in data.files}
    ranks = launcher_size()
    if ranks > 1:  # the strip is serial, and MPI_Init on this rank alone would wait forever
        raise SceneError(
            f"the reduced model's {kind} table is not built yet, and a build runs on one"
            f" process, not {ranks}: run the same command once without mpirun"
        )
    if notice is not None:
        notice(path)
    t0 = time.perf_counter()
    arrays = build()
    arrays["build_seconds"] = np.array(time.perf_counter() - t0)
    if path is not None:  # through a temporary file: a reader never sees half a table
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.npz")
        try:
            np.savez(tmp, **arrays, key=np.array(json.dumps(key, sort_keys=True)))
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
    return arrays


@dataclass
class FrontTable:
    """q_front(Rdot), dp_front(Rdot) and the front's b_min, tabulated on increasing Rdot."""

    Gamma: float
    C: float
    Rdot: np.ndarray
    q: np.ndarray
    dp: np.ndarray
    b_min: np.ndarray
    build_seconds: float = 0.0

    def __post_init__(self):
        if np.any(np.diff(self.q) <= 0):
            raise ValueError("front table: q_front(Rdot) must increase (use a smaller Rdot_max)")
        self._q = Spline(self.Rdot, self.q)
        self._dp = Spline(self.Rdot, self.dp)
        self._b = Spline(self.Rdot, self.b_min)

    def q_front(self, Rdot):
        return self._q(Rdot)

    def dp_front(self, Rdot):
        return self._dp(Rdot)

    def front_b_min(self, Rdot):
        return self._b(Rdot)

    def speed(self, q: float) -> float:
        """Rdot with q_front(Rdot) = q (to round-off, on the forward interpolant)."""
        if not self.q[0] <= q <= self.q[-1]:
            raise ValueError(
                f"q = {q:g} is outside the front table [{self.q[0]:g}, {self.q[-1]:g}]"
            )
        return self._q.solve(q)

    def speed_and_slope(self, q: float) -> tuple[float, float]:
        """Rdot = q_front^-1(q) and its derivative 1 / q_front'(Rdot)."""
        r = self.speed(q)
        return r, 1.0 / self._q.derivative(r)

    def dp_front_and_slope(self, Rdot: float) -> tuple[float, float]:
        return self._dp.value_and_slope(Rdot)


def front_build_estimate(speeds: int, cache_dir=CACHE_DIR) -> float | None:
    """Wall seconds to build a front table of ``speeds`` solutions, from the measured rate of
    the front tables already built in ``cache_dir`` (the median of their build seconds per
    speed: the cost per speed hardly depends on the table's refine or range); None when none
    was built there yet (the progress bar's estimate, from the speeds solved so far, then is
    the first one)."""
    rates = _measured(
        cache_dir, "front", lambda d: float(d["build_seconds"]) / max(len(d["Rdot"]), 1)
    )
    return speeds * float(np.median(rates)) if rates else None


def bulge_build_estimate(h_surface: float, cache_dir=CACHE_DIR) -> float | None:
    """Wall seconds to build a bulge table at ``h_surface``, from the bulge tables already
    built in ``cache_dir``: the median of their build seconds, each scaled by
    (h / h_surface)^2.5 from its own h (the cost grows about like h_surface^-2.5); None when
    none was built there yet."""

    def scaled(data) -> float:
        h = float(json.loads(str(data["key"]))["h_surface"])
        return float(data["build_seconds"]) * (h / h_surface) ** 2.5

    times = _measured(cache_dir, "bulge", scaled)
    return float(np.median(times)) if times else None


def _measured(cache_dir, kind: str, measure) -> list[float]:
    """``measure(data)`` of every ``kind`` table built in ``cache_dir`` (a partial or foreign
    file is not a measurement and is skipped)."""
    folder, values = _folder(cache_dir), []
    for path in sorted(folder.glob(f"{kind}-*.npz")) if folder is not None else []:
        try:
            with np.load(path) as data:
                values.append(measure(data))
        except (OSError, KeyError, ValueError, TypeError):
            continue
    return values


def _duration(seconds: float) -> str:
    """Seconds under two minutes, else minutes (a build takes seconds to minutes)."""
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


def _estimate_text(seconds: float | None) -> str:
    """The notice's estimate: measured on earlier builds, or to be measured as it goes."""
    if seconds is None:
        return "time left measured as the speeds are solved"
    return f"about {_duration(seconds)} (measured on earlier builds)"


def _say(quiet: bool, text: str) -> None:
    if not quiet:
        print(f"femcell: {text}", file=sys.stderr, flush=True)


class _SpeedProgress(ProgressBar):
    """femcell's progress bar counting solved speeds (instead of time) with its own ETA.

    The time left is the measured time per speed since the first one (the static front,
    solved once the strip is meshed and factored) times the speeds still to solve: the strip's
    set-up is paid once, so counting it per speed would overstate the rest many times."""

    def __init__(self, total: int, quiet: bool):
        super().__init__(float(total), two_phase=False, quiet=quiet, every_s=30.0)
        self.done, self._t0, self._t_first = 0, time.perf_counter(), None

    def time_left(self) -> float | None:
        """Seconds left at the rate measured since the first speed; None before a second."""
        if self._t_first is None or self.done < 2:
            return None
        rate = (time.perf_counter() - self._t_first) / (self.done - 1)
        return rate * (self.t_end - self.done)

    def values(self, t, R, b_min, dt) -> dict[str, str]:
        left = self.time_left()
        shown = {"speeds": f"{self.done}/{self.t_end:.0f}", "Rdot": f"{R:.4g}"}
        return {
            **shown,
            "b_min": f"{b_min:.4f}",
            "left": "measuring" if left is None else _duration(left),
        }

    def solved(self, solution) -> None:
        self.done += 1
        if self.done == 1:
            self._t_first = time.perf_counter()
        self.update(float(self.done), solution.Rdot, solution.b_min, 0.0)

    def close(self, outcome: str | None = None) -> None:
        if self.enabled and not self.terminal and self.t_end > 0:  # a log's last line
            took = _duration(time.perf_counter() - self._t0)
            print(f"  {self.done} speeds solved in {took}", file=self.stream)
            self.t_end = 0.0  # once
        super().close(outcome)


def front_table(
    Gamma: float,
    C: float,
    Rdot_max: float = 60.0,
    Rdot_min: float = -2.0,
    step: float = 0.5,
    refine: float = 1.0,
    cache_dir=CACHE_DIR,
    quiet: bool = False,
) -> FrontTable:
    """The travelling-wave tables at (Gamma, C), built once (one strip) and cached.

    Building takes seconds to a minute (one strip: its compliance from one factorisation, the
    speeds continued on it with frozen-LU Newton–Krylov, :mod:`femcell.physics.frozen_lu`):
    unless ``quiet`` a one-line notice with the estimate (from the
    tables built before, :func:`front_build_estimate`) and the cache file, then a progress bar
    over the speeds with the time left from the speeds solved so far, go to stderr. A cached
    table is read silently.
    """
    key = dict(Gamma=Gamma, C=C, Rdot_max=Rdot_max, Rdot_min=Rdot_min, step=step, refine=refine)
    speeds = np.arange(Rdot_min, Rdot_max + 0.5 * step, step)
    count = np.union1d(speeds, [0.0]).size  # the branch always solves the static front too

    def notice(path):
        seconds = front_build_estimate(count, cache_dir)
        _say(
            quiet,
            f"building the travelling-wave front table (Gamma = {Gamma:g}, C = {C:g}, {count}"
            f" speeds from {Rdot_min:g} to {Rdot_max:g}, refine {refine:g}):"
            f" {_estimate_text(seconds)}, once; cached in {path}",
        )

    def build():
        from .travelling import strip_for, wave_branch  # the FEM stack, only to build

        with _SpeedProgress(count, quiet) as bar:
            params = strip_for(Rdot_max, C, refine=refine)
            br = wave_branch(speeds, Gamma, C, params=params, on_solution=bar.solved)
        return {
            k: br.column(c)
            for k, c in (("Rdot", "Rdot"), ("q", "q"), ("dp", "dp"), ("b_min", "b_min"))
        }

    a = _load_or_build("front", key, cache_dir, build, notice)
    # with films q_front has a maximum (the front peels the walls apart, m -> 1, paper §5.3):
    # faster fronts carry less flux, so Rdot(q) is taken on the rising part only
    end = int(np.argmax(a["q"])) + 1
    cols = [a[k][:end] for k in ("Rdot", "q", "dp", "b_min")]
    return FrontTable(Gamma, C, *cols, build_seconds=float(a["build_seconds"]))


@dataclass
class BulgeTable:
    """dp_bulge and the bulge's b_min against the flux per unit width q = Q / Rout."""

    q: np.ndarray
    dp: np.ndarray
    b_min: np.ndarray
    build_seconds: float = 0.0

    def __post_init__(self):
        self._dp = Spline(self.q, self.dp)
        self._b = Spline(self.q, self.b_min)
        self._q_max = float(self.q[-1])

    def dp_bulge(self, q):
        return self._dp(min(max(q, 0.0), self._q_max) if np.isscalar(q) else np.clip(q, 0, None))

    def dp_bulge_and_slope(self, q: float) -> tuple[float, float]:
        """dp_bulge and its derivative (zero where q is clipped to the table)."""
        if q <= 0.0 or q >= self._q_max:
            return self.dp_bulge(q), 0.0
        return self._dp.value_and_slope(q)

    def bulge_b_min(self, q):
        return self._b(min(max(q, 0.0), self._q_max) if np.isscalar(q) else np.clip(q, 0, None))


def bulge_table(
    h_surface: float = 0.1,
    Rout: float = 30.0,
    R: float = 5.0,
    b_stop: float = 0.2,
    cache_dir=CACHE_DIR,
    quiet: bool = False,
) -> BulgeTable:
    """dp_bulge(Q/Rout) from quasi-steady planar solutions with the front at R (no surface
    tension), read in the flat middle third of the liquid region. Building says so on stderr
    (unless ``quiet``) with the estimate of :func:`bulge_build_estimate` (from earlier builds)."""
    key = dict(h_surface=h_surface, Rout=Rout, R=R, b_stop=b_stop)

    def notice(path):
        seconds = bulge_build_estimate(h_surface, cache_dir)
        if seconds is None:
            estimate = "its time not measured here yet (this build measures it)"
        else:
            estimate = f"about {_duration(seconds)} (measured on earlier builds)"
        _say(
            quiet,
            f"building the rim-bulge table (h_surface = {h_surface:g}): {estimate}, once;"
            f" cached in {path}",
        )

    def build():
        from .quasisteady import pressure_branch, quasi_steady_model  # the FEM stack

        scene = load_scene(
            "two-phase",
            [f"cell.Rout={Rout}", "cell.geometry='planar'", f"numerics.h_surface={h_surface}"],
        )
        model = quasi_steady_model(scene, R)
        branch = pressure_branch(model, b_stop=b_stop, keep_profiles=True, max_change=0.02)
        r = branch.r
        mid = (r > R + (Rout - R) / 3) & (r < Rout - (Rout - R) / 3)
        q = np.array(branch.Q) / Rout
        dp = np.array(
            [
                np.mean(p[mid] - qi * (Rout - r[mid]))
                for qi, (_, _, p) in zip(q, branch.profiles, strict=True)
            ]
        )
        return {
            "q": np.concatenate([[0.0], q]),
            "dp": np.concatenate([[0.0], dp]),
            "b_min": np.concatenate([[1.0], branch.b_min]),
        }

    a = _load_or_build("bulge", key, cache_dir, build, notice)
    end = int(np.argmax(a["q"])) + 1  # past the largest flux (choking) the branch turns back
    # near the fold the pressure-continued branch can repeat a flux (steps in p_b whose Q
    # agree to round-off): keep the points where Q strictly increases, so Q -> dp is a function
    q = a["q"][:end]
    keep = np.concatenate([[True], q[1:] > np.maximum.accumulate(q)[:-1]])
    cols = [a[k][:end][keep] for k in ("q", "dp", "b_min")]
    return BulgeTable(*cols, build_seconds=float(a["build_seconds"]))
