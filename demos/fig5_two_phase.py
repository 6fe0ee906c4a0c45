# # Paper Fig. 5(c-j): incompressible gas injection, with and without films
"""Paper Fig. 5(c-j): incompressible gas injection, Q0 = Rout = 20, with and without films.

The claims checked (paper section 3.2): the bubble radius follows the rigid cell
R^2 = Rinit^2 + 2 Q0 t closely; with surface tension the residual films take up part of the gap
and the bubble reaches the rim sooner; the bubble pressure rises, peaks and falls, lying
slightly above the rigid Q0 ln(Rout/R) (bulge-limited) and higher with the capillary jump;
b_min first decreases (to the single-phase bulge without surface tension, further with it) and
then recovers towards 1 as the front nears the rim; behind the front the cell relaxes to b = 1;
with surface tension the gap is expanded just behind the front and constricted ahead of it.

Runs the bundled ``two-phase`` (no surface tension) and ``two-phase-st`` (Gamma = 1,
H = 0.1 pi/4, C = 0.1/12) scenes until the bubble escapes, plus ``single-phase`` for (i).

    python demos/fig5_two_phase.py [--h 0.1] [--fast] [--out out/fig5_two_phase] [--reuse]
                                   [--single-phase out/fig5_single_phase/run]
"""

from __future__ import annotations

import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from common import demo_parser, finish_args, profile_at, run_label, run_scene

import femcell
from femcell import RunResult, plot_profiles, rigid_bubble_radius, rigid_pressure

TIMES = (0.05, 0.25, 1.0, 2.5, 4.5, 7.0, 9.0)
LABELS = {"two-phase": "no surface tension", "two-phase-st": "surface tension"}


def _profile_near_R(data: RunResult, R: float) -> int:
    """Index of the stored profile whose front is nearest R."""
    return int(np.argmin(np.abs(data.profiles().R - R)))


# ## Step 1: simulate
# Both gas scenes run until the bubble escapes; the single-phase run (or --single-phase DIR) is
# the comparison of panel (i).
def simulate(args) -> tuple[RunResult, RunResult, RunResult]:
    h = [f"numerics.h_surface={args.h}"]
    nost, st = (run_scene(name, h, args.out / name, args.reuse) for name in LABELS)
    if args.single_phase is not None:
        single = femcell.load(args.single_phase)
        if single.profiles().R is not None:
            raise SystemExit(f"--single-phase {args.single_phase}: not a single-phase run")
    else:
        single = run_scene("single-phase", h, args.out / "single-phase", args.reuse)
    return nost, st, single


def _numbers(data: RunResult) -> tuple[float, float, float]:
    scene = data.scene
    return scene.cell.Rout, scene.bubble.Rinit, scene.injection.Q0


# ## Step 2: draw the figure
# (c, e) b(r, t) and (d, f) p(r, t) at several times (dotted: the front R(t); thin lines in
# (e): the residual films), (g) R(t), (h) p_b(t), (i) b_min(t), (j) b_min against R, with the
# rigid-cell R^2 = Rinit^2 + 2 Q0 t and p_b = Q0 ln(Rout/R) dotted.
def draw(nost: RunResult, st: RunResult, single: RunResult, png: Path) -> Path:
    runs = {"two-phase": nost, "two-phase-st": st}
    Rout, Rinit, Q0 = _numbers(nost)
    fig, axes = plt.subplots(2, 4, figsize=(22, 9), layout="constrained")
    (ax_c, ax_d, ax_e, ax_f), (ax_g, ax_h, ax_i, ax_j) = axes
    for data, ax_b, ax_p, tag in ((nost, ax_c, ax_d, "cd"), (st, ax_e, ax_f, "ef")):
        plot_profiles(data, "b", times=TIMES, ax=ax_b)
        plot_profiles(data, "p", times=TIMES, ax=ax_p)
        films = "; thin: films" if run_label(data) == "two-phase-st" else ""
        ax_b.set_title(f"({tag[0]}) gap b(r, t), {LABELS[run_label(data)]} (dotted: front{films})")
        ax_p.set_title(f"({tag[1]}) pressure p(r, t), {LABELS[run_label(data)]}")
    b_hi = max(d.profiles().b.max() for d in runs.values())
    p_hi = max(d.profiles().p[profile_at(d, TIMES[1]) :].max() for d in runs.values())
    for ax in (ax_c, ax_e):
        ax.set_ylim(0, 1.05 * b_hi)
    for ax in (ax_d, ax_f):
        ax.set_ylim(0, 1.1 * p_hi)

    t_rigid = np.linspace(0, max(d.series["t"][-1] for d in runs.values()), 400)
    R_rigid = rigid_bubble_radius(t_rigid, Q0, Rinit)
    keep = R_rigid < Rout
    for data in runs.values():
        s, label = data.series, LABELS[run_label(data)]
        ax_g.plot(s["t"], s["R"], label=label)
        ax_h.plot(s["t"], s["p_b"], label=label)
        ax_i.plot(s["t"], s["b_min"], label=label)
        ax_j.plot(s["R"], s["b_min"], label=label)
    ax_g.plot(t_rigid[keep], R_rigid[keep], "k:", label="rigid cell")
    ax_h.plot(t_rigid[keep], rigid_pressure(R_rigid[keep], Q0, Rout), "k:", label="rigid cell")
    ax_h.set_ylim(0, 1.25 * max(d.series["p_b"].max() for d in runs.values()))
    ax_i.plot(single.series["t"], single.series["b_min"], "k--", label="single phase")
    ax_i.set_xlim(0, t_rigid[-1])
    panels = ((ax_g, "t", "R", "(g) bubble radius"), (ax_h, "t", "p_b", "(h) bubble pressure"))
    panels += ((ax_i, "t", "b_min", "(i) minimum gap"), (ax_j, "R", "b_min", "(j) b_min vs R"))
    for ax, x, y, title in panels:
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    fig.savefig(png, dpi=110)
    print(f"wrote {png}")

    return png


# ## Step 3: check what the figure shows
# The numbers are printed before the asserts, so a failing claim shows its context.
def check_front(nost: RunResult, st: RunResult, single: RunResult) -> None:
    """R(t) against the rigid cell and the films; p_b against Q0 ln(Rout/R) and the jump."""
    runs = {"two-phase": nost, "two-phase-st": st}
    Rout, Rinit, Q0 = _numbers(nost)
    # What the figure shows (paper section 3.2). The numbers are printed first.
    sn, ss = nost.series, st.series
    Rr_n = rigid_bubble_radius(sn["t"], Q0, Rinit)
    Rr_s = rigid_bubble_radius(ss["t"], Q0, Rinit)
    late = sn["R"] >= Rout / 2
    dev = np.abs(sn["R"] - Rr_n) / Rout
    rel = np.abs(sn["R"] / Rr_n - 1)
    print(f"outcomes: {nost.summary['outcome']}, {st.summary['outcome']}")
    print(
        f"R, no ST: max |R - R_rigid| / Rout = {dev.max():.4f}; max |R / R_rigid - 1| = "
        f"{rel.max():.4f} at t = {sn['t'][np.argmax(rel)]:.3g} (R = {sn['R'][np.argmax(rel)]:.3g}),"
        f" {rel[late].max():.4f} for R >= Rout/2"
    )
    deficit = Q0 * sn["t"] + Rinit**2 / 2 - sn["R"] ** 2 / 2  # gas held by the inflated gap
    print(f"  gas volume in the inflated gap (R^2 deficit / 2): max {deficit.max():.3g}")
    common = ss["t"] <= sn["t"][-1]
    R_n_at_s = np.interp(ss["t"], sn["t"], sn["R"])
    faster = ss["R"] > R_n_at_s
    t_cross = ss["t"][np.flatnonzero(~faster & common)].max(initial=0.0)
    dev_s = np.abs(ss["R"] - Rr_s) / Rout
    print(
        f"R, ST: escapes at t = {ss['t'][-1]:.4g} vs {sn['t'][-1]:.4g} without; R_st > R_nost for"
        f" t > {t_cross:.3g}; R_st / R_rigid - 1 at the end {ss['R'][-1] / Rr_s[-1] - 1:+.4f};"
        f" max |R - R_rigid| / Rout = {dev_s.max():.4f}"
    )
    for data in runs.values():
        p = data.series["p_b"]
        i = int(np.argmax(p))
        print(
            f"p_b, {run_label(data)}: {p[0]:.4g} -> max {p[i]:.4g} at t = {data.series['t'][i]:.3g}"
            f" (R = {data.series['R'][i]:.3g}) -> {p[-1]:.4g}"
        )
    rigid_n = rigid_pressure(sn["R"], Q0, Rout)
    above = sn["p_b"] > rigid_n
    frac = np.sum(np.diff(sn["t"]) * above[1:]) / (sn["t"][-1] - sn["t"][0])
    upto = late & (sn["R"] <= Rout - 0.5)
    offset = (sn["p_b"] - rigid_n)[upto]
    r1 = single.profiles().r
    mid = (r1 > 10) & (r1 < 16)
    sp_offset = (single.profiles().p[-1][mid] - rigid_pressure(r1[mid], Q0, Rout)).min()
    print(
        f"p_b, no ST, vs Q0 ln(Rout/R): above over {frac:.3f} of the run (below only for R <"
        f" {sn['R'][~above].max(initial=0):.3g}); offset for Rout/2 <= R <= Rout - 0.5 in"
        f" [{offset.min():.3g}, {offset.max():.3g}] (single-phase steady offset {sp_offset:.3g})"
    )
    jump_t = ss["p_b"][common] - np.interp(ss["t"][common], sn["t"], sn["p_b"])
    inR = (ss["R"] >= sn["R"][0]) & (ss["R"] <= sn["R"][-1])
    jump_R = ss["p_b"][inR] - np.interp(ss["R"][inR], sn["R"], sn["p_b"])
    print(
        f"p_b, ST - no ST: at equal t in [{jump_t.min():.3g}, {jump_t.max():.3g}],"
        f" at equal R in [{jump_R.min():.3g}, {jump_R.max():.3g}]"
    )
    for data in runs.values():
        assert data.summary["outcome"] == "escaped", (run_label(data), data.summary["outcome"])
    # R follows the rigid cell closely on the scale of the figure. Not within 3 % at early
    # times: the gap around the small bubble inflates and holds a gas volume of O(1), which
    # is a large fraction of R^2 / 2 while R is small (converged in h and dt).
    assert dev.max() < 0.03, f"R(t) follows the rigid cell: {dev.max():.4f} Rout"
    assert rel[late].max() < 0.03, f"within 3 % once R >= Rout/2: {rel[late].max():.4f}"
    # Residual films take up part of the gap, so the same Q0 pushes the front faster.
    assert ss["t"][-1] < sn["t"][-1], "with films the bubble reaches the rim sooner"
    assert t_cross < 0.05 * ss["t"][-1], f"R_st > R_nost except at the start (t <= {t_cross})"
    assert ss["R"][-1] > Rr_s[-1] and dev_s.max() < 0.05, "slightly ahead of the rigid cell"
    for data in runs.values():
        p = data.series["p_b"]
        i = int(np.argmax(p))
        assert 0 < i < p.size - 1, f"{run_label(data)}: p_b rises, then falls"
        assert max(p[0], p[-1]) < 0.5 * p[i], f"{run_label(data)}: p_b peaks well inside the run"
    assert frac > 0.75, f"p_b above Q0 ln(Rout/R) over most of the run ({frac:.3f})"
    assert 0 < offset.min() and offset.max() < sp_offset, "slightly above, bulge-limited"
    assert jump_t.min() > 0 and jump_R.min() > 0, "capillary jump: p_b larger with ST"


def check_gap(nost: RunResult, st: RunResult, single: RunResult) -> None:
    """b_min against the single-phase bulge, its recovery, and the gap around the front."""
    runs = {"two-phase": nost, "two-phase-st": st}
    Rout = _numbers(nost)[0]
    bmins = {}
    for data in runs.values():
        b = data.series["b_min"]
        j = int(np.argmin(b))
        name = run_label(data)
        bmins[name] = (b[0], j, b[j], data.series["R"][j], b[-1], b.size)
        print(
            f"b_min, {name}: {b[0]:.4f} -> min {b[j]:.4f} at t = {data.series['t'][j]:.3g}"
            f" (R = {data.series['R'][j]:.3g}) -> {b[-1]:.4f}"
        )
    sp_bmin = single.series["b_min"][-1]
    print(f"b_min, single phase: final {sp_bmin:.4f} ({single.summary.get('outcome')})")
    r = nost.profiles().r
    front = {}
    for data in runs.values():
        k = _profile_near_R(data, 10.0)
        R, b = data.profiles().R[k], data.profiles().b[k]
        name = run_label(data)
        front[name] = (np.interp(R - 0.3, r, b), np.interp(R + 0.3, r, b))
        print(
            f"front, {name}: R = {R:.3f} (t = {data.profiles().t[k]:.3g}):"
            f" b(R - 0.3) = {front[name][0]:.4f}, b(R + 0.3) = {front[name][1]:.4f}"
        )
    k = _profile_near_R(nost, 15.0)
    behind = (r > 2) & (r < nost.profiles().R[k] - 3)
    flat = np.abs(nost.profiles().b[k][behind] - 1).max()
    print(f"no ST, R = {nost.profiles().R[k]:.3f}: max |b - 1| on 2 < r < R - 3 = {flat:.4f}")

    for label, (b0, j, bj, _, bend, n) in bmins.items():
        assert 0 < j < n - 1 and b0 > bj + 0.1, f"{label}: b_min first decreases"
        assert bend > bj + 0.1 and bend > 0.9, f"{label}: b_min recovers towards 1 at the rim"
    b_nost, b_st = bmins["two-phase"], bmins["two-phase-st"]
    assert abs(b_nost[2] - sp_bmin) < 0.02, "no ST: the bulge reaches the single-phase state"
    assert b_st[2] < b_nost[2] and b_st[3] > 0.9 * Rout, "ST: the bulge grows near the rim"
    assert flat < 0.03, "no ST: the cell relaxes to b = 1 behind the front"
    (nb, na), (sb, sa) = front["two-phase"], front["two-phase-st"]
    assert sb > nb and sa < na, "ST: gap expanded just behind the front, constricted ahead"


def main(argv=None) -> Path:
    ap = demo_parser(__doc__, "out/fig5_two_phase")
    ap.add_argument("--single-phase", type=Path, metavar="DIR", help="existing single-phase run")
    args = finish_args(ap, argv)
    t_start = time.perf_counter()
    nost, st, single = simulate(args)
    png = draw(nost, st, single, args.out / "fig5_two_phase.png")
    check_front(nost, st, single)
    check_gap(nost, st, single)
    print(f"wall time {time.perf_counter() - t_start:.1f} s")
    return png


if __name__ == "__main__":
    main()
