# # Paper Fig. 7: the proximity of the bubble to the rim
"""Paper Fig. 7 (fig:choke): the proximity of the bubble to the rim, Q0 = 29 = 1.45 Rout.

Incompressible gas injected just above the single-phase choking threshold (bundled ``choke``
scene) from several initial bubble radii Rinit, without and with surface tension (Gamma = 1,
H = 0.1 pi/4, C = 0.1/12), run as two ``femcell sweep`` commands over bubble.Rinit (two
variants at a time), plus the single-phase Q0 = 29 run for comparison. Draws (a) the gap b(r, t)
near the rim in time increments of 0.2 for Rinit = 0.5 with the single-phase profiles dashed,
(b, c) the same for Rinit = 11 during the constricting and the relaxing phase (split at the
minimum of b_min), and b_min against (d, f) t and (e, g) R for Rinit = 8, 10, 11, 12, 14, 16,
17, 18 without (d, e) and with (f, g) surface tension, the initial radii marked with circles.
``--boundary X`` adds the quasi-steady choking boundary R = X to (e) (dash-dotted; from
``femcell quasisteady``). Ends with asserts on what the figure shows (paper section 4.1).

    python demos/fig7_rinit_sweep.py [--h 0.1] [--fast] [--out out/fig7_rinit_sweep] [--reuse]
                                     [--workers 2] [--boundary X] [--set SECTION.KEY=VALUE]
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from common import add_set_option, demo_parser, finish_args, profile_at, run_scene, same_scene
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize

from femcell import RunResult, load, load_scene, plot_profiles

RINITS = (8, 10, 11, 12, 14, 16, 17, 18)  # the paper's panels (d-g)
FAST = {"no-st": (10, 11, 12), "st": (16, 17)}  # --fast: the variants either side of each edge
SMALL = 0.5  # panel (a); run in the no-ST sweep too
ST = ("bubble.Gamma=1.0", "bubble.H=0.07853981633974483", "bubble.C=0.008333333333333333")
DT = 0.2  # time increment of the profiles in (a-c)
R_LO = 15.0  # left end of the profile panels
R_COLLAPSE = 19.0  # where the escaping b_min(R) curves of (e) are compared
# The step tolerance of the runs without surface tension and of the single-phase run (a --set
# numerics.step_tol=... after it wins). Without surface tension Rinit = 11 is a near miss:
# converged, its smallest gap is 0.0675 (h = 0.1; 0.0636 at h = 0.2), 30% above the choke
# criterion 0.05, and BDF2 at the default step_tol (5e-3) chokes it, at 1e-3 and 2e-4 too;
# from 5e-5 down it escapes (0.0614, 0.0675, 0.0675 at 5e-5, 2e-5, 1e-5). Backward Euler
# escapes at its default but with a 5x too wide gap (0.32). The runs with surface tension keep
# the default: their edge is no near miss (h = 0.2: 16 chokes at t = 1.701, 1.713 and 17
# escapes with min b_min 0.145, 0.135 at step_tol 5e-3, 5e-5), and 5e-5 costs them 10x the
# steps. benchmarks/fig7_edge.py measures all this (docs/verification/paper.md).
EDGE_STEP_TOL = "numerics.step_tol=5e-5"


def _single(sets: list[str], run_dir: Path, reuse: bool) -> RunResult:
    """The single-phase Q0 = 29 run (in this process)."""
    return run_scene("single-phase", [*sets, "injection.Q0=29"], run_dir, reuse)


def _sweep(sets: list[str], values, out: Path, reuse: bool, workers: int) -> dict:
    """Run the choke scene for each Rinit (``femcell sweep``); returns {Rinit: RunResult}."""
    dirs = {v: out / f"Rinit={v:g}" for v in values}
    todo = list(values)
    if reuse:
        todo = []
        for v in values:
            scene = load_scene("choke", [*sets, f"bubble.Rinit={v}"])
            ok, why = same_scene(dirs[v], scene)
            if not ok:
                todo.append(v)
            print(f"  Rinit = {v:g}: {'reusing' if ok else 'running again'} ({why})")
    if todo:  # sweep.csv then lists only the variants of this call; the summaries hold all
        cmd = [sys.executable, "-m", "femcell", "sweep", "choke", "--param", "bubble.Rinit"]
        cmd += ["--values", ",".join(f"{v:g}" for v in todo), "--out", str(out)]
        cmd += [a for s in sets for a in ("--set", s)] + ["--workers", str(workers)]
        # The variables of an enclosing MPI job (this demo started under mpirun) would make
        # the sweep's own mpirun think it runs inside that job.
        env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env)
        print(f"  sweep of {len(todo)} variants: {time.perf_counter() - t0:.1f} s")
        if proc.returncode not in (0, 3):  # 3: a variant failed (reported below)
            raise SystemExit(f"femcell sweep exited with {proc.returncode}: {' '.join(cmd)}")
    return {v: load(d) for v, d in dirs.items()}


def _report(tag: str, runs: dict) -> None:
    print(f"{tag}:")
    print("  Rinit  outcome   t_final  R_final  min b_min (t, R)        b_min_final  steps  wall_s")
    for v, d in runs.items():
        s, m = d.series, d.summary
        j = int(np.argmin(s["b_min"]))
        print(
            f"  {v:5g}  {m['outcome']:8s}  {m['t_final']:7.4f}  {s['R'][-1]:7.3f}"
            f"  {s['b_min'][j]:.4f} ({s['t'][j]:.3f}, {s['R'][j]:6.3f})  {s['b_min'][-1]:11.4f}"
            f"  {m['steps']:5d}  {m['wall_s']:6.1f}"
        )
        if m["outcome"] == "failed":
            print(f"         FAILED: {m.get('message', '')}")


def _times(t0: float, t1: float) -> np.ndarray:
    """t0, t0 + DT, ... below t1, and t1."""
    ts = np.arange(t0, t1 - 0.25 * DT, DT)
    return np.append(ts, t1)


def _profiles(ax, data: RunResult, times, title: str) -> Normalize:
    """plot_profiles near the rim; returns the colour normalisation it used (time)."""
    plot_profiles(data, "b", times=times, r_range=(R_LO, data.profiles().r[-1]), ax=ax)
    t = data.profiles().t[[profile_at(data, ti) for ti in times]]
    ax.set_title(f"{title}, t = {t.min():.2f} ... {t.max():.2f}")
    return Normalize(t.min(), t.max() if t.max() > t.min() else t.min() + 1)


def _b_at(data: RunResult, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(r, b) at time t, linear in time between the stored profiles."""
    ts, b = data.profiles().t, data.profiles().b
    k = int(np.clip(np.searchsorted(ts, t), 1, ts.size - 1))
    w = float(np.clip((t - ts[k - 1]) / (ts[k] - ts[k - 1]), 0, 1))
    return data.profiles().r, (1 - w) * b[k - 1] + w * b[k]


def _bmin_at_R(data: RunResult, R: float) -> float:
    s = data.series
    return float(np.interp(R, s["R"], s["b_min"])) if s["R"][-1] >= R else float("nan")


# ## Step 1: simulate
# Two sweeps over Rinit (``femcell sweep``: two variants at a time), without and with surface
# tension, and the single-phase run at the same Q0 = 29. --fast runs the variants either side
# of each choke/escape boundary only.
def simulate(args) -> tuple[RunResult, dict, dict, RunResult]:
    mesh = f"numerics.h_surface={args.h}"
    h = [mesh, EDGE_STEP_TOL, *args.set]
    values = FAST if args.fast else {"no-st": RINITS, "st": RINITS}
    print("no surface tension:")
    nost = _sweep(h, (SMALL, *values["no-st"]), args.out / "no-st", args.reuse, args.workers)
    print("surface tension:")
    st = _sweep([mesh, *ST, *args.set], values["st"], args.out / "st", args.reuse, args.workers)
    single = _single(h, args.out / "single-phase", args.reuse)
    return nost.pop(SMALL), nost, st, single


# ## Step 2: draw the figure
# (a) b(r, t) near the rim every 0.2 for Rinit = 0.5 (single phase dashed), (b, c) Rinit = 11
# constricting and relaxing (split at the minimum of b_min), b_min against (d, f) t and (e, g)
# R without (d, e) and with (f, g) surface tension, the initial radii marked with circles.
def draw(small, nost: dict, st: dict, single, args) -> Path:
    r11 = nost[11]
    Rout = small.scene.cell.Rout
    rinits = sorted({*nost, *st})
    fig = plt.figure(figsize=(22, 10), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=(1, 1.05))
    ax_a, ax_b, ax_c = top.subplots(1, 3)
    ax_d, ax_e, ax_f, ax_g = bottom.subplots(1, 4)

    # (a) Rinit = 0.5 with the single-phase profiles at the same times dashed.
    times_a = _times(0.0, small.series["t"][-1])
    norm = _profiles(ax_a, small, times_a, "(a) b(r, t), Rinit = 0.5 (dashed: single phase)")
    colours = ScalarMappable(norm=norm, cmap="viridis")
    t_a = small.profiles().t[[profile_at(small, ti) for ti in times_a]]  # as drawn
    for ti in t_a[t_a <= single.profiles().t[-1]]:
        r1, b1 = _b_at(single, ti)
        ax_a.plot(r1, b1, "--", color=colours.to_rgba(ti), lw=1.0)
    # (b, c) Rinit = 11 split at the minimum of b_min.
    s11 = r11.series
    t_split = float(s11["t"][np.argmin(s11["b_min"])])
    _profiles(ax_b, r11, _times(0.0, t_split), "(b) Rinit = 11, constricting")
    _profiles(ax_c, r11, _times(t_split, s11["t"][-1]), "(c) Rinit = 11, relaxing")
    for ax in (ax_a, ax_b, ax_c):
        ax.set_ylim(0, 1.05)

    cmap = plt.get_cmap("turbo")
    colour = {v: cmap(0.05 + 0.9 * i / max(1, len(rinits) - 1)) for i, v in enumerate(rinits)}
    for runs, ax_t, ax_R, tag in ((nost, ax_d, ax_e, "no ST"), (st, ax_f, ax_g, "ST")):
        for v, d in runs.items():
            s, c = d.series, colour[v]
            failed = d.summary.get("outcome") == "failed"
            label = f"Rinit = {v:g}" + (" (FAILED)" if failed else "")
            lw = 2.2 if v == 11 and runs is nost else 1.3
            ax_t.plot(s["t"], s["b_min"], color=c, lw=lw, label=label)
            ax_R.plot(s["R"], s["b_min"], color=c, lw=lw, label=label)
            ax_R.plot(s["R"][0], s["b_min"][0], "o", mfc="none", mec=c, ms=8)
            if failed:
                for ax, x in ((ax_t, s["t"][-1]), (ax_R, s["R"][-1])):
                    ax.plot(x, s["b_min"][-1], "kx", ms=9)
        sps = single.series
        ax_t.plot(sps["t"], sps["b_min"], "k--", label="single phase")
        ax_t.set_title(f"({'d' if tag == 'no ST' else 'f'}) b_min(t), {tag}")
        ax_R.set_title(f"({'e' if tag == 'no ST' else 'g'}) b_min(R), {tag}")
    i11 = int(np.argmin(np.abs(s11["t"] - 3.0)))
    ax_d.annotate(
        "Rinit = 11",
        (s11["t"][i11], s11["b_min"][i11]),
        xytext=(10, -25),
        textcoords="offset points",
        arrowprops=dict(arrowstyle="-", lw=0.8),
    )
    if args.boundary is not None:
        ax_e.axvline(args.boundary, color="k", ls="-.", lw=1.2, label="quasi-steady boundary")
    for runs, ax, where in ((nost, ax_d, "lower right"), (st, ax_f, "lower left")):
        ax.set_xlabel("t")
        ax.set_xlim(0, max(d.series["t"][-1] for d in (single, *runs.values())))
        ax.legend(fontsize="small", loc=where)  # (e, g): the same colours, circles at Rinit
    for ax in (ax_e, ax_g):
        ax.set_xlabel("R")
        ax.set_xlim(min(rinits) - 0.5, Rout)
    if args.boundary is not None:
        ax_e.legend(handles=ax_e.lines[-1:], fontsize="small", loc="lower left")
    for ax in (ax_d, ax_e, ax_f, ax_g):
        ax.set_ylabel("b_min")
        ax.set_ylim(0, 1.05)
        ax.grid(alpha=0.3)
    extra = "".join(f", {s}" for s in args.set)
    fig.suptitle(f"Q0 = 29 = 1.45 Rout, incompressible gas, h = {args.h:g}{extra}")
    png = args.out / "fig7_rinit_sweep.png"
    fig.savefig(png, dpi=100)
    print(f"wrote {png}")

    return png


# ## Step 3: check what the figure shows
# The numbers are printed before the asserts, so a failing claim shows its context.
def report(small, nost: dict, st: dict, single) -> dict:
    """The tables of every run; returns the runs that failed (neither choked nor escaped)."""
    _report("no surface tension", {SMALL: small, **nost})
    _report("surface tension", st)
    _report("single phase, Q0 = 29", {0: single})
    return {
        f"{tag} Rinit = {v:g}": d.summary.get("message", "")
        for tag, runs in (("no ST", {SMALL: small, **nost}), ("ST", st))
        for v, d in runs.items()
        if d.summary.get("outcome") == "failed"
    }


def check_small_bubble(small, single) -> None:
    """(a): a small bubble (Rinit = 0.5) chokes the cell like the liquid alone, at t ~ 1.5."""
    t_sp = single.summary["t_final"]
    times_a = _times(0.0, small.series["t"][-1])
    t_a = small.profiles().t[[profile_at(small, ti) for ti in times_a]]  # as drawn
    common = t_a[t_a < t_a[-1]]  # the drawn profiles but the last, at the choke
    r2 = small.profiles().r
    rim = r2 >= R_LO
    dev = []
    for ti in common:
        r1, b1 = _b_at(single, ti)  # the meshes differ: compare on the two-phase nodes
        dev.append(np.abs(_b_at(small, ti)[1] - np.interp(r2, r1, b1))[rim].max())
        print(f"  t = {ti:.4f}: max |b - b_sp| on r >= {R_LO:g} {dev[-1]:.4f}")
    dev_max = max(dev)
    print(
        f"Rinit = 0.5 vs single phase: choke at t = {small.series['t'][-1]:.4f} vs {t_sp:.4f};"
        f" max |b - b_sp| on r >= {R_LO:g} up to t = {common[-1]:.3g}: {dev_max:.4f}"
    )
    assert small.summary["outcome"] == "choked" and single.summary["outcome"] == "choked"
    assert abs(small.series["t"][-1] - t_sp) < 0.05 * t_sp, "Rinit = 0.5 chokes like 1 phase"
    assert 1.3 < t_sp < 1.7, f"single phase chokes at t ~ 1.5 ({t_sp:.4f})"
    # The gap closes fast just before the choke, where the 1 % earlier choke of the two-phase
    # run shows as a larger difference at equal times.
    early = max(d for d, ti in zip(dev, common, strict=True) if ti <= 0.85 * t_sp)
    assert early < 0.02, f"Rinit = 0.5: near-rim profiles as in single phase ({early:.4f})"
    assert dev_max < 0.1, f"Rinit = 0.5: close to single phase up to the choke ({dev_max:.4f})"


def check_outcomes(nost: dict, st: dict, Rout: float) -> dict:
    """(d-g): chokes for Rinit <= 10 without and <= 16 with surface tension, else escapes;
    chokes at t ~ 1.5-2 with the front off the rim; escaping runs recover towards b = 1."""
    choked = {
        f"{tag} {v:g}": d
        for tag, runs in (("no ST", nost), ("ST", st))
        for v, d in runs.items()
        if d.summary.get("outcome") == "choked"
    }
    t_ch = {k: d.summary["t_final"] for k, d in choked.items()}
    if t_ch:
        print(f"choke times: {min(t_ch.values()):.4f} ... {max(t_ch.values()):.4f}")
    for tag, runs, last_choke in (("no ST", nost, 10), ("ST", st, 16)):
        for v, d in runs.items():
            if d.summary["outcome"] == "failed":
                continue  # neither choked nor escaped: reported by the last assert
            want = "choked" if v <= last_choke else "escaped"
            assert d.summary["outcome"] == want, f"{tag}, Rinit = {v}: {d.summary['outcome']}"
            if want == "escaped":
                b = d.series["b_min"]
                assert b.min() < 0.8, f"{tag}, Rinit = {v}: b_min first shrinks"
                assert b[-1] > 0.9, f"{tag}, Rinit = {v}: b_min returns towards 1 ({b[-1]:.3f})"
    for k, t in t_ch.items():
        assert 1.4 < t < 2.1, f"{k}: chokes at t ~ 1.5-2 ({t:.4f})"
        assert choked[k].series["R"][-1] < Rout - 1, f"{k}: chokes with the front off the rim"
    return choked


def check_near_miss(nost: dict, choked: dict, boundary: float | None) -> None:
    """(b, c, e): Rinit = 11 nearly chokes, constricting then relaxing; the later the start,
    the smaller the bulge; the escaping b_min(R) curves collapse near the rim."""
    s11 = nost[11].series
    t_split = float(s11["t"][np.argmin(s11["b_min"])])
    escaping = [v for v in (12, 14, 16, 18) if v in nost]
    at19 = {v: _bmin_at_R(nost[v], R_COLLAPSE) for v in escaping}
    spread = np.ptp(list(at19.values())) if at19 else float("nan")
    print(
        f"(e) b_min at R = {R_COLLAPSE:g}: "
        + ", ".join(f"Rinit {v}: {b:.4f}" for v, b in at19.items())
        + f"; spread {spread:.4f}"
    )
    # "nearly chokes": its smallest gap within twice the choke criterion (b_choke = 0.05)
    assert s11["b_min"].min() < 0.1, f"Rinit = 11 nearly chokes ({s11['b_min'].min():.3f})"
    lows = [d.series["b_min"].min() for v, d in sorted(nost.items()) if v >= 11]
    assert np.all(np.diff(lows) > 0), "no ST: the later the start, the smaller the bulge"
    assert 0.5 < t_split < s11["t"][-1] - 1, "(b, c): a constricting then a relaxing phase"
    assert all(np.isfinite(list(at19.values()))), f"(e) every escaping run passes R = 19: {at19}"
    assert len(at19) < 2 or spread < 0.01, f"(e) escaping curves collapse at R = 19: {at19}"
    if boundary is not None:
        ends = [d.series["R"][-1] for k, d in choked.items() if k.startswith("no ST")]
        R_choke = max(ends, default=0.0)
        print(f"(e) boundary R = {boundary:g}: no-ST chokes at R <= {R_choke:.3f}")
        assert R_choke < boundary, "(e) the no-ST runs choke before the boundary"


def main(argv=None) -> Path:
    ap = demo_parser(__doc__, "out/fig7_rinit_sweep")
    ap.add_argument("--workers", type=int, default=2, help="sweep workers (default 2)")
    ap.add_argument(
        "--boundary", type=float, metavar="X", help="quasi-steady choking boundary R = X, in (e)"
    )
    add_set_option(ap, " for every run")
    args = finish_args(ap, argv)
    t_start = time.perf_counter()
    small, nost, st, single = simulate(args)
    png = draw(small, nost, st, single, args)
    failed = report(small, nost, st, single)
    check_small_bubble(small, single)
    choked = check_outcomes(nost, st, small.scene.cell.Rout)
    check_near_miss(nost, choked, args.boundary)
    print(f"wall time {time.perf_counter() - t_start:.1f} s")
    # Last, so that the checks above cover every variant that did finish.
    assert not failed, f"solver failures (neither choked nor escaped): {failed}"
    return png


if __name__ == "__main__":
    main()
