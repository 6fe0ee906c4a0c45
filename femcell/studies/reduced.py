"""The reduced model built on the travelling wave (paper eq. tw_app, §5.4).

Far from the centre and the rim the cell is flat (long-wave, w = 0), the pressure harmonic, and
all the deformation sits in two local regions: the front, described by the travelling wave, and
the rim bulge, described by the single-phase rim solution. With the outflow Q:

    q_front(Rdot) = Q / R,     p_b = Q ln(Rout / R) + dp_bulge(Q / Rout) + dp_front(Rdot) + H / R

(the H / R term is the azimuthal curvature of the front condition, which the planar travelling
wave leaves out). Coupled to an injection law (Q = Q0, or the syringe / bottle laws of
:mod:`femcell.physics.gas`) this is an ODE for R(t): Q = Q0 gives Rdot = q_front^-1(Q0 / R)
directly; the compressible laws are stepped with backward Euler on (R, Q), using the laws' own
residuals.

Tables. ``FrontTable``: q_front, dp_front (and the front's b_min) on a grid of Rdot from the
travelling-wave branch at (Gamma, C); ``BulgeTable``: dp_bulge and the bulge's b_min against
the flux per unit width Q / Rout, from quasi-steady solutions of a long planar cell (front far
from the rim, no surface tension), read off the pressure in the flat middle of the cell where
p = (Q / Rout)(Rout - r) + dp_bulge. Both are interpolated with monotone cubic (PCHIP)
splines and cached on disk as .npz under ``cache/`` (git-ignored), keyed by their parameters.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import sys
import time
from bisect import bisect_right
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..config.scene import Scene
from ..config.toml_io import load_scene
from ..config.validation import SceneError
from ..io.progress import ProgressBar
from ..io.results import SERIES_COLUMNS
from ..physics.gas import Step, injection_law

__all__ = [
    "BulgeTable",
    "FrontTable",
    "CACHE_DIR",
    "bulge_table",
    "front_build_estimate",
    "front_table",
    "infer_flux",
    "reduced_series",
    "run_reduced",
    "step_equations",
]

CACHE_DIR = Path(__file__).resolve().parents[2] / "cache"


def _cache_file(kind: str, key: dict, cache_dir) -> Path | None:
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
    if notice is not None:
        notice(path)
    t0 = time.perf_counter()
    arrays = build()
    arrays["build_seconds"] = np.array(time.perf_counter() - t0)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **arrays, key=np.array(json.dumps(key, sort_keys=True)))
    return arrays


class _Spline:
    """A PCHIP interpolant evaluated at scalars in plain Python (scipy's per-call overhead is
    ~50 times the arithmetic, and the reduced model evaluates its tables ~10^4 times)."""

    def __init__(self, x: np.ndarray, y: np.ndarray):
        pchip = PchipInterpolator(x, y)
        self.vector = pchip
        self.knots = [float(v) for v in pchip.x]
        self.coef = [tuple(float(c) for c in col) for col in pchip.c.T]
        self.values = [float(v) for v in y]  # at the knots
        self.last = len(self.coef) - 1

    def _piece(self, x: float):
        i = min(max(bisect_right(self.knots, x) - 1, 0), self.last)
        return self.coef[i], x - self.knots[i]

    def __call__(self, x):
        if not isinstance(x, float) and not np.isscalar(x):
            return self.vector(x)
        (a, b, c, d), h = self._piece(float(x))
        return ((a * h + b) * h + c) * h + d

    def derivative(self, x: float) -> float:
        (a, b, c, _), h = self._piece(float(x))
        return (3 * a * h + 2 * b) * h + c

    def value_and_slope(self, x: float) -> tuple[float, float]:
        (a, b, c, d), h = self._piece(x)
        return ((a * h + b) * h + c) * h + d, (3 * a * h + 2 * b) * h + c

    def solve(self, y: float) -> float:
        """The x with spline(x) = y, for increasing knot values (a PCHIP interpolant is then
        monotone on every piece): the piece from the knot values, then Newton on its cubic,
        kept inside the piece by bisection. Exact to round-off, with no inverse table."""
        i = min(max(bisect_right(self.values, y) - 1, 0), self.last)
        a, b, c, d = self.coef[i]
        lo, hi = 0.0, self.knots[i + 1] - self.knots[i]
        target = y - d
        h = hi * target / (self.values[i + 1] - self.values[i])  # the chord
        for _ in range(60):
            f = ((a * h + b) * h + c) * h - target
            slope = (3 * a * h + 2 * b) * h + c
            if f > 0:
                hi = h
            else:
                lo = h
            nxt = h - f / slope if slope > 0 else 0.5 * (lo + hi)
            if not lo <= nxt <= hi:
                nxt = 0.5 * (lo + hi)
            if abs(nxt - h) <= 4e-16 * (abs(self.knots[i]) + abs(nxt)) or f == 0.0:
                return self.knots[i] + nxt
            h = nxt
        return self.knots[i] + h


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
        self._q = _Spline(self.Rdot, self.q)
        self._dp = _Spline(self.Rdot, self.dp)
        self._b = _Spline(self.Rdot, self.b_min)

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


#: wall seconds per speed of a front table: 597 s for the 43 speeds of the refine-1, Rdot <= 40
#: table (564 s at refine 0.5: the cost hardly depends on refine), measured on the shared 2-core
#: machine under a load of ~20; a rough figure for the notice, the progress bar corrects it
SECONDS_PER_SPEED = 14.0


def front_build_estimate(speeds: int) -> float:
    """Rough wall seconds to build a front table of ``speeds`` solutions (see above)."""
    return speeds * SECONDS_PER_SPEED


def _say(quiet: bool, text: str) -> None:
    if not quiet:
        print(f"femcell: {text}", file=sys.stderr, flush=True)


class _SpeedProgress(ProgressBar):
    """femcell's progress bar counting solved speeds (instead of time) with its own ETA."""

    def __init__(self, total: int, quiet: bool):
        super().__init__(float(total), two_phase=False, quiet=quiet, every_s=30.0)
        self.done, self._t0 = 0, time.perf_counter()

    def values(self, t, R, b_min, dt) -> dict[str, str]:
        elapsed = time.perf_counter() - self._t0
        left = elapsed / max(self.done, 1) * (self.t_end - self.done)
        shown = {"speeds": f"{self.done}/{self.t_end:.0f}", "Rdot": f"{R:.4g}"}
        return {**shown, "b_min": f"{b_min:.4f}", "left": f"{left / 60:.1f} min"}

    def solved(self, solution) -> None:
        self.done += 1
        self.update(float(self.done), solution.Rdot, solution.b_min, 0.0)

    def close(self, outcome: str | None = None) -> None:
        if self.enabled and not self.terminal and self.t_end > 0:  # a log's last line
            minutes = (time.perf_counter() - self._t0) / 60
            print(f"  {self.done} speeds solved in {minutes:.1f} min", file=self.stream)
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

    Building takes minutes (see :func:`front_build_estimate`): unless ``quiet`` a one-line
    notice with the estimate and the cache file, then a progress bar over the speeds, go to
    stderr. A cached table is read silently.
    """
    key = dict(Gamma=Gamma, C=C, Rdot_max=Rdot_max, Rdot_min=Rdot_min, step=step, refine=refine)
    speeds = np.arange(Rdot_min, Rdot_max + 0.5 * step, step)
    count = np.union1d(speeds, [0.0]).size  # the branch always solves the static front too

    def notice(path):
        minutes = front_build_estimate(count) / 60
        _say(
            quiet,
            f"building the travelling-wave front table (Gamma = {Gamma:g}, C = {C:g}, {count}"
            f" speeds from {Rdot_min:g} to {Rdot_max:g}, refine {refine:g}): about"
            f" {minutes:.0f} min, once; cached in {path}",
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
        self._dp = _Spline(self.q, self.dp)
        self._b = _Spline(self.q, self.b_min)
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
    (unless ``quiet``) with an estimate: ~30 s at h_surface 0.2, ~3 min at 0.1 (measured, loaded
    machine; the cost grows like h_surface^-2.5)."""
    key = dict(h_surface=h_surface, Rout=Rout, R=R, b_stop=b_stop)

    def notice(path):
        seconds = 30.0 * (0.2 / h_surface) ** 2.5
        _say(
            quiet,
            f"building the rim-bulge table (h_surface = {h_surface:g}): about {seconds:.0f} s,"
            f" once; cached in {path}",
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


@dataclass
class ReducedParams:
    Rout: float
    Rinit: float
    H: float
    t_end: float


def _pressure(front: FrontTable, bulge: BulgeTable, p: ReducedParams, R, Q, Rdot):
    return Q * np.log(p.Rout / R) + bulge.dp_bulge(Q / p.Rout) + front.dp_front(Rdot) + p.H / R


def _row(front, bulge, p, t, R, Q, Rdot, pb):
    bf, bb = float(front.front_b_min(Rdot)), float(bulge.bulge_b_min(Q / p.Rout))
    return (t, R, Rdot, pb, Q, min(bf, bb), R if bf < bb else p.Rout)


def step_equations(front, bulge, p, law, step: Step, R0: float, R1: float, Q1: float):
    """The step equations, R1 - R0 = dt q_front^-1(Q1 / R_mid) and the injection law's
    residual at (R1, Q1), with their exact Jacobian; also Rdot and p_b at the step's end.

    Returns:
        ``(F, J, (Rdot1, p_b1))`` with F a pair, J its 2 x 2 Jacobian with respect to (R1, Q1).
    """
    R_mid = 0.5 * (R0 + R1)
    V_mid, dV_mid = front.speed_and_slope(Q1 / R_mid)
    V1, dV1 = front.speed_and_slope(Q1 / R1)
    dpf, dpf_dV = front.dp_front_and_slope(V1)
    dpb, dpb_dq = bulge.dp_bulge_and_slope(Q1 / p.Rout)
    log = math.log(p.Rout / R1)
    pb = Q1 * log + dpb + dpf + p.H / R1
    pb_R = -Q1 / R1 - p.H / R1**2 - dpf_dV * dV1 * Q1 / R1**2
    pb_Q = log + dpb_dq / p.Rout + dpf_dV * dV1 / R1
    G, G_Q, G_pb = law.residual(Q1, pb, step)
    F = (R1 - R0 - step.dt * V_mid, G)
    J = (
        (1.0 + 0.5 * step.dt * dV_mid * Q1 / R_mid**2, -step.dt * dV_mid / R_mid),
        (G_pb * pb_R, G_Q + G_pb * pb_Q),
    )
    return F, J, (V1, pb)


def _solve_step(system, R: float, Q: float, tol: float = 1e-12, max_it: int = 30):
    """Newton's method on the two step equations (2 x 2, solved by Cramer's rule)."""
    for _ in range(max_it):
        (f1, f2), ((a, b), (c, d)), _ = system(R, Q)
        det = a * d - b * c
        dR, dQ = (b * f2 - d * f1) / det, (c * f1 - a * f2) / det
        R, Q = R + dR, Q + dQ
        if abs(dR) <= tol * (1 + abs(R)) and abs(dQ) <= tol * (1 + abs(Q)):
            return R, Q, system(R, Q)[2]
    raise RuntimeError(f"reduced model: the step equations did not converge at R = {R:g}")


def reduced_series(
    front: FrontTable,
    bulge: BulgeTable,
    law,
    p: ReducedParams,
    dR: float = 0.05,
    R_stop: float | None = None,
    rel: float = 0.02,
) -> list[tuple]:
    """Rows (SERIES_COLUMNS) of the reduced model from R = Rinit to R_stop (escape).

    Each step solves R1 - R0 = dt q_front^-1(Q1 / R_mid), R_mid = (R0 + R1)/2, together with
    the injection law's own residual, whose Q1 is the exact volume change over the step: in
    the rigid limit (q_front = Rdot) R1^2 - R0^2 = 2 Q1 dt, so the bubble volume follows the
    gas volume exactly. Steps of min(dR, rel R) in R.
    """
    R_stop = p.Rout - 0.1 if R_stop is None else R_stop
    R, t = p.Rinit, 0.0
    Q = law.outflow(0.0, Step(0.0, 1.0, 0.0)) if not law.compressible else 0.0
    if Q > front.q[-1] * R:  # faster than the table: start where Q / R enters it (rigid clock)
        R = Q / front.q[-1] * (1 + 1e-9)
        t = (R * R - p.Rinit**2) / (2 * Q)
    Rdot = front.speed(Q / R) if Q > 0 else 0.0
    pb = float(_pressure(front, bulge, p, R, Q, Rdot)) if Q > 0 else 0.0
    rows = (
        [_row(front, bulge, p, t, R, Q, Rdot, pb)]
        if Q > 0
        else [(0.0, R, 0.0, 0.0, 0.0, 1.0, p.Rout)]
    )
    dt = 1e-4
    while R < R_stop - 1e-9 and t < p.t_end:
        h = min(dR, rel * R, R_stop - R)
        dt = min(h / max(Rdot, 1e-12), 1.25 * dt)  # the cap lets a compressed start build up
        system = partial(step_equations, front, bulge, p, law, Step(t, dt, pb), R)
        R, Q, (Rdot, pb) = _solve_step(system, R + dt * Rdot, max(Q, 1e-9))
        t += dt
        rows.append(_row(front, bulge, p, t, R, Q, Rdot, pb))
    return rows


def run_reduced(
    scene: Scene,
    out_dir,
    front: FrontTable | None = None,
    bulge: BulgeTable | None = None,
    dR: float = 0.05,
    quiet: bool = False,
) -> dict:
    """``femcell run SCENE --model reduced``: series.csv and summary.json into ``out_dir``.

    The tables not given are read from the cache or built (minutes; a notice and a progress
    bar on stderr unless ``quiet``)."""
    if scene.cell.nu != 0.5:
        # a compressible slab deflects under the far-field pressure ramp itself (w = p / (lambda
        # + 2)), so there is no translation-invariant front for the travelling-wave tables
        raise SceneError(
            f"cell.nu = {scene.cell.nu!r}: the reduced (travelling-wave) model needs the"
            " incompressible slab, cell.nu = 0.5"
        )
    b = scene.bubble
    front = front or front_table(b.Gamma, b.C, quiet=quiet)
    bulge = bulge or bulge_table(quiet=quiet)
    p = ReducedParams(scene.cell.Rout, b.Rinit, b.H, scene.stopping.t_end)
    t0 = time.perf_counter()
    rows = reduced_series(front, bulge, injection_law(scene.injection, scene.V0), p, dR=dR)
    wall = time.perf_counter() - t0
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "series.csv").open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(SERIES_COLUMNS)
        writer.writerows([[repr(float(v)) for v in row] for row in rows])
    escaped = rows[-1][1] >= scene.cell.Rout - 0.1 - 1e-9
    summary = {
        "model": "reduced",
        "outcome": "escaped" if escaped else "t_end",
        "t_final": rows[-1][0],
        "steps": len(rows) - 1,
        "wall_s": wall,
        "table_build_s": {"front": front.build_seconds, "bulge": bulge.build_seconds},
        "scene": scene.to_dict(),
        "parameters": asdict(p),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def infer_flux(series_csv, front: FrontTable, out_csv=None) -> dict:
    """Q(t) = q_front(Rdot) R from a measured R(t) (series.csv, or a two-column t, R file).

    Rdot is the series' own column when present, else the derivative of R(t) (central
    differences). Writes t, R, Rdot, Q_inferred and, when the series has it, Q_true.
    """
    data = np.genfromtxt(series_csv, delimiter=",", names=True)
    names = data.dtype.names
    t, R = data[names[0]], data[names[1]]
    Rdot = data["Rdot"] if "Rdot" in names else np.gradient(R, t)
    Q_inf = front.q_front(np.clip(Rdot, front.Rdot[0], front.Rdot[-1])) * R
    Q_true = data["Q"] if "Q" in names else np.full_like(t, np.nan)
    out_csv = Path(out_csv or Path(series_csv).with_name("inferred_flux.csv"))
    with out_csv.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(("t", "R", "Rdot", "Q_inferred", "Q_true"))
        for row in zip(t, R, Rdot, Q_inf, Q_true, strict=True):
            writer.writerow([repr(float(v)) for v in row])
    return {"path": str(out_csv), "t": t, "R": R, "Q_inferred": Q_inf, "Q_true": Q_true}
