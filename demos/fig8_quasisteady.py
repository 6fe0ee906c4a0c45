# # Paper Fig. 8: quasi-steady solutions and the choking boundary
"""Paper Fig. 8 (fig:chokesteady): quasi-steady solutions and the choking boundary, Rout = 20.

The front is held at R = Rout - gap and the bubble pressure p_b is raised from ~0 until the gap
nearly closes (b_min < 0.03), without surface tension (bundled ``two-phase`` scene, material
and numerics only), in the axisymmetric cell (solid) and the 2-D Cartesian cell (dash-dotted;
its Q is Rout times the flux per unit width, so Q/Rout means the same). Draws (a) Q/Rout
against p_b (log axis) and (b) Q/Rout against b_min for the gaps Rout - R = 1, 2, 3, 4, 6, 8,
12, 19.5, colour-coded by gap, and (c) the maximal Q/Rout against Rout - R for 15 gaps from
0.5 to 19.5, the plotted gaps marked in their colours (the legend of all panels), with the
single-phase threshold Q0_crit/Rout = 1.3657 dotted (the quasi-steady maximum on the
single-phase geometry; the time-dependent bisection of ``femcell threshold`` gives
1.3652-1.3656) and the Q/Rout = 1.45 boundary (bisection on the gap from the bracketing table
values to 0.5 %, then linear interpolation) marked. The table is written to ``qmax.csv``, the
plotted branches to ``branches.csv`` and the boundary to ``boundary.csv``, all in --out.

Resolution: once b_min is below ~0.1 the constriction sits within a few of the finest elements
at the rim (r_bmin > 19.96) and b_min(p_b) and Q(p_b) wobble from solution to solution (for
gaps <= 1.5, Q even turns up again near p_b ~ 1000); that tail is drawn faded and the asserts
on the branch shapes use b_min >= 0.1 only. Past its maximum Q declines slowly towards a
plateau: by at most ~4-5 % for gaps >= 2, but more near the rim (~9 % at gap 1, ~20 % at 0.5).

Crosses in (a): the paper marks "the values of p_b and Q/Rout at the various distances in the
time-evolving simulation" of Fig. 7(b, c), the incompressible ``choke`` run with Q0 = 29 =
1.45 Rout and Rinit = 11. With ``--rinit11 DIR`` (a finished run of that scene, e.g. from
``femcell run choke --set bubble.Rinit=11 --set numerics.h_surface=0.1 --out DIR``, or the
``no-st/Rinit=11`` run of demos/fig7_rinit_sweep.py) the run's (p_b, Q/Rout) at R = Rout - gap
are marked, for the plotted gaps the run passes through (its front starts at R = 11, so gaps
<= 9). The gas is incompressible, so the run's Q (the flux through the front) is Q0 = 29 at all
times and every cross sits at Q/Rout = 1.45; what varies is p_b. The comparison the paper
draws from them is between flow rates at equal p_b: the quasi-steady Q(p_b) at the cross's
p_b differs "small but noticeably" from the run's Q0, because the run is not steady (the bulge
is still growing, or relaxing, so the liquid volume changes and the flux is not uniform).
Those quasi-steady Q(p_b) are printed next to 1.45: here they are within 0.1 % at R = 14, ~7-10
% above at R = 16-19 (relaxing bulge) and ~14 % below at R = 12, just after the start.

    python demos/fig8_quasisteady.py [--h 0.1] [--fast] [--out out/fig8_quasisteady] [--rinit11 DIR]
                                     [--set SECTION.KEY=VALUE]

Ends with asserts on what the figure shows (paper section 4.1).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from common import add_set_option, demo_parser, finish_args
from matplotlib.lines import Line2D

from femcell import FluxStudy, RunResult, load, load_scene

GAPS_BRANCH = (1, 2, 3, 4, 6, 8, 12, 19.5)  # panels (a, b)
GAPS_TABLE = tuple(sorted({0.5, 1.5, 5, 7, 10, 14, 16, *GAPS_BRANCH}))  # panel (c)


@dataclass(frozen=True)
class Plan:
    """Which gaps are solved: the branches of (a, b), the table of (c), the boundary bracket."""

    branch: tuple = GAPS_BRANCH
    table: tuple = GAPS_TABLE
    rtol: float = 5e-3  # relative width of the final bracket of the boundary gap


# --fast: the gaps the claims name (1 and 19.5, the bracket 6-8 of the boundary), a coarser
# bracket; the plateau and monotonicity checks then run on these gaps.
FAST = Plan(branch=(1, 4, 8, 19.5), table=(1, 4, 6, 8, 19.5), rtol=5e-2)
GEOMETRIES = ("axisymmetric", "planar")
STYLE = {"axisymmetric": "-", "planar": "-."}
Q0_CRIT = 1.3657  # single-phase quasi-steady Q_max/Rout (time-dependent: 1.3652-1.3656)
TARGET = 1.45  # Q0/Rout of the choke scene, Fig. 7
B_RESOLVED = 0.1  # below this b_min the constriction sits in the last elements at the rim
PLATEAU = 0.95  # past its maximum (b_min >= B_RESOLVED), Q stays above this fraction of Q_max
PLATEAU_NEAR = {0.5: 0.75, 1: 0.88, 1.5: 0.92}  # the same for gaps < 2: a larger decline


def _scene(h: float, geometry: str, sets: list[str]):
    return load_scene(
        "two-phase", [f"numerics.h_surface={h}", f"cell.geometry='{geometry}'", *sets]
    )


def _table(scene, gaps) -> tuple[dict, FluxStudy]:
    """max_flux at every gap, one mesh for all; returns ({gap: result}, the study)."""
    out, study = {}, FluxStudy(scene)
    for g in gaps:
        result = study.max_flux(g)
        res = out[g] = {**result.to_dict(), "branch": result.branch}  # the branch: (a, b)
        print(
            f"  gap {g:5g}: Q_max/Rout = {res['Q_max_over_Rout']:.5f} at p_b = "
            f"{res['p_b_at_max']:8.3f}, b_min = {res['b_min_at_max']:.4f} "
            f"({res['solutions']} solutions, stop: {res['stop']}; {res['wall_s']:.1f} s)",
            flush=True,
        )
    return out, study


def _boundary(study: FluxStudy, table: dict, target: float, rtol: float) -> dict:
    """Gap at which Q_max/Rout = target: bisection inside the bracketing table gaps, then
    linear interpolation in the final bracket."""
    gaps = sorted(table)
    q = [table[g]["Q_max_over_Rout"] for g in gaps]
    pairs = [(a, b) for a, b, qa, qb in zip(gaps, gaps[1:], q, q[1:]) if qa > target >= qb]
    if not pairs:
        raise SystemExit(f"Q/Rout = {target}: not bracketed by the table {dict(zip(gaps, q))}")
    lo, hi = pairs[0]
    q_lo, q_hi = table[lo]["Q_max_over_Rout"], table[hi]["Q_max_over_Rout"]
    evals = []
    while (hi - lo) / hi > rtol:
        mid = 0.5 * (lo + hi)
        q_mid = study.max_flux(mid).Q_max_over_Rout
        evals.append((mid, q_mid))
        if q_mid > target:
            lo, q_lo = mid, q_mid
        else:
            hi, q_hi = mid, q_mid
    gap = lo + (q_lo - target) / (q_lo - q_hi) * (hi - lo)
    return dict(gap=gap, bracket=(lo, hi), evals=evals, first=pairs[0])


def _branch_checks(res: dict) -> dict:
    """Shape of one branch: rises to an interior maximum, then a plateau while b_min falls.

    Judged on the resolved part, b_min >= B_RESOLVED (see the module docstring).
    """
    a = res["branch"].arrays()
    Q, b, p = a["Q"], a["b_min"], a["p_b"]
    low = np.flatnonzero(b < B_RESOLVED)
    m = int(low[0]) if low.size else Q.size  # the resolved prefix is [:m]
    k = int(np.argmax(Q[:m]))
    return dict(
        k=k,
        m=m,
        n=Q.size,
        rises=bool(k > 0 and np.all(np.diff(Q[: k + 1]) > 0)),
        plateau=float(Q[k:m].min() / res["Q_max"]),  # the lowest Q past the maximum
        plateau_all=float(Q[k:].min() / res["Q_max"]),  # the same down to b_stop
        b_falls=bool(np.all(np.diff(b[:m]) < 0)),
        p_res=float(p[m - 1]),
        b_end=float(b[-1]),
        p_end=float(p[-1]),
        closed=res["stop"].startswith("b_min <"),
    )


def _draw_qmax(ax, tables: dict, bounds: dict, colour: dict, label: bool, plan) -> None:
    """Panel (c): Q_max/Rout against the gap, the threshold and the boundary."""
    for geo in GEOMETRIES:
        g = np.array(plan.table, dtype=float)
        q = np.array([tables[geo][x]["Q_max_over_Rout"] for x in plan.table])
        ax.plot(g, q, color="k", ls=STYLE[geo], lw=1.2, marker=".")
        for x in plan.branch:
            ax.plot(x, tables[geo][x]["Q_max_over_Rout"], "o", color=colour[x], ms=7)
    ax.axhline(Q0_CRIT, color="k", ls=":", lw=1.2)
    ax.axhline(TARGET, color="0.5", ls="--", lw=0.8)
    for geo, b in bounds.items():
        ax.plot(b["gap"], TARGET, "s", mfc="none", mec="r", ms=9, mew=1.5)
        if label:
            continue
        ax.annotate(
            f"{b['gap']:.2f}" + (" (planar)" if geo == "planar" else ""),
            (b["gap"], TARGET),
            xytext=(6, 6) if geo == "planar" else (-34, -16),
            textcoords="offset points",
            color="r",
            fontsize="small",
        )
    ax.grid(alpha=0.3)


def _rinit11(path: Path, h: float) -> RunResult:
    """The time-dependent choke run with Rinit = 11 (Fig. 7b, c), checked."""
    data = load(path)
    sc, outcome = data.scene, data.summary.get("outcome")
    name = str(sc.name or "") if sc is not None else ""
    if not name.startswith("choke") or sc.bubble.Rinit != 11 or sc.bubble.Gamma:
        raise SystemExit(f"--rinit11 {path}: scene {name!r} is not choke with Rinit = 11, no ST")
    if outcome not in ("escaped", "choked", "t_end", "steady"):
        raise SystemExit(f"--rinit11 {path}: not a finished run (outcome {outcome!r})")
    h_run = sc.numerics.h_surface
    if h_run != h:
        print(f"note: --rinit11 run has h_surface = {h_run:g}, this demo h = {h:g}")
    if not np.all(np.diff(data.series["R"]) > 0):
        raise SystemExit(f"--rinit11 {path}: R(t) not increasing")
    return data


def _write_csv(path: Path, header: list[str], rows) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow([repr(float(v)) if isinstance(v, float | np.floating) else v for v in row])


# ## Step 1: solve the quasi-steady problems
# For each geometry: the maximal flux at every gap of the table (one mesh for all), then the
# gap where Q_max/Rout = 1.45 by bisection.
def solve(args, plan: Plan) -> tuple[dict, dict, dict]:
    tables, bounds, wall = {}, {}, {}
    for geo in GEOMETRIES:
        t0 = time.perf_counter()
        scene = _scene(args.h, geo, args.set)
        print(f"{geo}: max_flux at {len(plan.table)} gaps, h = {args.h:g}")
        tables[geo], study = _table(scene, plan.table)
        t1 = time.perf_counter()
        bounds[geo] = _boundary(study, tables[geo], TARGET, plan.rtol)
        b = bounds[geo]
        print(
            f"  Q/Rout = {TARGET} boundary: gap {b['gap']:.4f} (bracket {b['bracket'][0]:.4f}"
            f" ... {b['bracket'][1]:.4f}; {len(b['evals'])} more solves, "
            f"{time.perf_counter() - t1:.1f} s)",
            flush=True,
        )
        wall[geo] = (t1 - t0, time.perf_counter() - t1)
    return tables, bounds, wall


# ## Step 2: write the tables (qmax.csv, branches.csv, boundary.csv)
def write_tables(args, tables: dict, bounds: dict, plan: Plan) -> None:
    Rout = tables["axisymmetric"][plan.table[0]]["Rout"]
    _write_csv(
        args.out / "qmax.csv",
        ["geometry", "gap", "R", "Q_max", "Q_max_over_Rout", "p_b_at_max", "b_min_at_max"]
        + ["solutions", "stop", "wall_s", "h_surface"],
        (
            [geo, float(g), r["R"], r["Q_max"], r["Q_max_over_Rout"], r["p_b_at_max"]]
            + [r["b_min_at_max"], r["solutions"], r["stop"], r["wall_s"], r["h_surface"]]
            for geo in GEOMETRIES
            for g, r in tables[geo].items()
        ),
    )
    _write_csv(
        args.out / "branches.csv",
        ["geometry", "gap", "p_b", "Q", "Q_over_Rout", "b_min", "r_bmin"],
        (
            [geo, float(g), *(float(v) for v in (p, q, q / Rout, b, rb))]
            for geo in GEOMETRIES
            for g in plan.branch
            for p, q, b, rb in zip(*tables[geo][g]["branch"].arrays().values(), strict=True)
        ),
    )
    _write_csv(
        args.out / "boundary.csv",
        ["geometry", "Q_over_Rout", "gap", "R", "gap_lo", "gap_hi", "h_surface"],
        (
            [geo, TARGET, b["gap"], Rout - b["gap"], *b["bracket"], args.h]
            for geo, b in bounds.items()
        ),
    )


# ## Step 3: draw the figure
# (a) Q/Rout against p_b, (b) against b_min for the branch gaps (crosses: the Rinit = 11 run),
# (c) Q_max/Rout against the gap with the single-phase threshold and the boundary.
def draw(args, tables: dict, bounds: dict, td, plan: Plan) -> tuple[Path, dict]:
    Rout = tables["axisymmetric"][plan.table[0]]["Rout"]
    fig, (ax_a, ax_b, ax_c) = plt.subplots(1, 3, figsize=(19, 6), layout="constrained")
    cmap = plt.get_cmap("viridis")
    colour = {g: cmap(0.9 * i / (len(plan.branch) - 1)) for i, g in enumerate(plan.branch)}
    for geo in GEOMETRIES:
        for g in plan.branch:
            a = tables[geo][g]["branch"].arrays()
            m = _branch_checks(tables[geo][g])["m"]
            for part, kw in (
                (slice(0, m), dict(lw=1.5)),
                (slice(m - 1, None), dict(lw=1.0, alpha=0.35)),  # the unresolved tail
            ):
                kw.update(color=colour[g], ls=STYLE[geo])
                ax_a.plot(a["p_b"][part], a["Q"][part] / Rout, **kw)
                ax_b.plot(a["b_min"][part], a["Q"][part] / Rout, **kw)
    crosses = {}
    if td is not None:
        s = td.series
        for g in plan.branch:
            R = Rout - g
            if s["R"][0] <= R <= s["R"][-1]:
                p, q = np.interp(R, s["R"], s["p_b"]), np.interp(R, s["R"], s["Q"])
                a = tables["axisymmetric"][g]["branch"].arrays()
                crosses[g] = (float(p), float(q / Rout), float(np.interp(p, a["p_b"], a["Q"])))
                ax_a.plot(p, q / Rout, "x", color=colour[g], ms=10, mew=2)
    ax_a.set_xscale("log")
    ax_a.set_xlabel("p_b")
    ax_a.set_title("(a) Q/Rout against p_b" + (" (x: Rinit = 11 run)" if crosses else ""))
    ax_b.set_xlim(0, 1)
    ax_b.set_xlabel("b_min")
    ax_b.set_title("(b) Q/Rout against b_min")

    q_near = max(t[g]["Q_max_over_Rout"] for t in tables.values() for g in plan.branch)
    ax_in = ax_c.inset_axes([0.3, 0.1, 0.67, 0.42])
    for ax in (ax_c, ax_in):
        _draw_qmax(ax, tables, bounds, colour, ax is ax_c, plan)
    ax_c.set_ylim(1.3, 1.1 * q_near)
    for g in plan.table:  # off the scale (the gaps nearer the rim than the plotted ones)
        q = tables["axisymmetric"][g]["Q_max_over_Rout"]
        if q > 1.1 * q_near:
            ax_c.annotate(
                f"gap {g:g}: {q:.2f}",
                (g, 1.1 * q_near),
                xytext=(20, -30),
                textcoords="offset points",
                arrowprops=dict(arrowstyle="->", lw=0.8),
                fontsize="small",
            )
    ax_in.set_xlim(plan.branch[2] - 0.5, Rout)
    ax_in.set_ylim(Q0_CRIT - 0.02, tables["planar"][plan.branch[2]]["Q_max_over_Rout"] + 0.02)
    ax_in.tick_params(labelsize="small")
    ax_c.set_xlabel("Rout - R")
    ax_c.set_title(f"(c) maximal Q/Rout (inset: zoom); squares: Q/Rout = {TARGET} boundary")
    handles = [
        Line2D([], [], color=colour[g], marker="o", label=f"Rout - R = {g:g}") for g in plan.branch
    ]
    handles += [Line2D([], [], color="k", ls=STYLE[geo], label=geo) for geo in GEOMETRIES]
    handles += [Line2D([], [], color="k", ls=":", label=f"single phase {Q0_CRIT}")]
    if crosses:
        handles += [Line2D([], [], color="k", ls="", marker="x", label="Rinit = 11 run, in (a)")]
    ax_c.legend(handles=handles, fontsize="small", loc="upper right")
    ax_c.set_xlim(0, Rout)
    for ax in (ax_a, ax_b, ax_c):
        ax.set_ylabel("Q / Rout" if ax is not ax_c else "Q_max / Rout")
        ax.grid(alpha=0.3)
    for ax in (ax_a, ax_b):
        ax.set_ylim(0, 1.05 * q_near)
    extra = "".join(f", {s}" for s in args.set)
    fig.suptitle(
        f"Quasi-steady solutions, Rout = {Rout:g}, no surface tension, h = {args.h:g}{extra}"
        f" (solid: axisymmetric, dash-dotted: planar; faded: b_min < {B_RESOLVED:g})"
    )
    png = args.out / "fig8_quasisteady.png"
    fig.savefig(png, dpi=100)
    print(f"wrote {png}")

    return png, crosses


# ## Step 4: the numbers behind the figure
def report(args, tables: dict, bounds: dict, wall: dict, crosses: dict, plan: Plan) -> dict:
    Rout = tables["axisymmetric"][plan.table[0]]["Rout"]
    checks = {geo: {g: _branch_checks(r) for g, r in tables[geo].items()} for geo in GEOMETRIES}
    print(
        f"branches (resolved part: b_min >= {B_RESOLVED}, solutions [:m] of n):\n"
        "    gap  geometry      Q_max/Rout  k_max  m/n     rises  b_min falls  "
        "min Q/Q_max past max (to b_stop)  p_b at b_min = 0.1  p_b_end"
    )
    for geo in GEOMETRIES:
        for g, c in checks[geo].items():
            print(
                f"  {g:5g}  {geo:12s}  {tables[geo][g]['Q_max_over_Rout']:.5f}     {c['k']:3d}"
                f"    {c['m']:3d}/{c['n']:<3d} {c['rises']!s:5s}  {c['b_falls']!s:5s}        "
                f"{c['plateau']:.4f} ({c['plateau_all']:.4f})"
                f"{'':18s}{c['p_res']:7.1f}            {c['p_end']:.1f}"
            )
    qa = {g: tables["axisymmetric"][g]["Q_max_over_Rout"] for g in plan.table}
    qp = {g: tables["planar"][g]["Q_max_over_Rout"] for g in plan.table}
    rel = {g: (qp[g] - qa[g]) / qa[g] for g in plan.table}
    print("Q_max/Rout: gap  axisymmetric  planar   (planar - axi)/axi")
    for g in plan.table:
        print(f"  {g:5g}  {qa[g]:.5f}       {qp[g]:.5f}  {rel[g]:+.4%}")
    far = (qa[19.5] - Q0_CRIT) / Q0_CRIT
    print(f"gap 19.5, axisymmetric: {qa[19.5]:.5f} vs single phase {Q0_CRIT}: {far:+.4%}")
    for geo, b in bounds.items():
        evals = ", ".join(f"{x:.4f}: {y:.5f}" for x, y in b["evals"])
        print(
            f"{geo}: Q/Rout = {TARGET} boundary at Rout - R = {b['gap']:.4f} (R = "
            f"{Rout - b['gap']:.4f}); table bracket {b['first']}, bisection {evals}"
        )
    if crosses:
        print(
            f"crosses (Rinit = 11 run {args.rinit11}): gap  R  p_b  Q/Rout  quasi-steady "
            "Q(p_b)/Rout, axisymmetric"
        )
        for g, (p, q, q_qs) in crosses.items():
            print(
                f"  {g:5g}  {Rout - g:6.2f}  {p:8.4f}  {q:.4f}  {q_qs / Rout:.4f} "
                f"({(q_qs / Rout - q) / q:+.2%})"
            )
    for geo, (t_tab, t_bnd) in wall.items():
        n = len(plan.table)
        print(f"{geo}: table {t_tab:.1f} s ({t_tab / n:.1f} s per gap), boundary {t_bnd:.1f} s")

    return dict(checks=checks, qa=qa, rel=rel, far=far)


# ## Step 5: check what the figure shows (paper section 4.1)
def check(tables: dict, bounds: dict, crosses: dict, numbers: dict, plan: Plan) -> None:
    checks, qa, rel, far = (numbers[k] for k in ("checks", "qa", "rel", "far"))
    Rout = tables["axisymmetric"][plan.table[0]]["Rout"]
    for geo in GEOMETRIES:
        for g, c in checks[geo].items():
            tag, res = f"{geo}, gap {g:g}", tables[geo][g]
            assert c["closed"], f"{tag}: branch ends before the gap closes ({res['stop']})"
            assert c["rises"] and c["k"] < c["m"] - 1, f"{tag}: Q rises to an interior maximum"
            assert c["b_falls"], f"{tag}: b_min keeps falling (down to {B_RESOLVED})"
            assert res["b_min_at_max"] > 3 * B_RESOLVED, f"{tag}: b_min falls on past the maximum"
            # Near the rim the decline past the maximum is larger (see the printout).
            want = PLATEAU if g >= 2 else PLATEAU_NEAR[g]
            assert c["plateau"] > want, f"{tag}: Q stays near Q_max ({c['plateau']:.4f})"
        q = [tables[geo][g]["Q_max_over_Rout"] for g in plan.table]
        assert np.all(np.diff(q) < 0), f"{geo}: Q_max/Rout decreases with the gap {q}"
    assert abs(far) < 0.005, f"gap 19.5 -> single-phase threshold ({far:+.4%})"
    near = {g: q for g, q in qa.items() if g < plan.table[-1]}
    assert all(q > Q0_CRIT for q in near.values()), f"the bubble raises the threshold {near}"
    g_axi = bounds["axisymmetric"]["gap"]
    assert 5.5 < g_axi < 6.5, f"Q/Rout = {TARGET} boundary near Rout - R = 6 ({g_axi:.4f})"
    # Near Q/Rout = 1.45 Q_max(gap) is flat, so the planar cell's 1.5 % more flux puts its
    # boundary ~0.8 further from the rim.
    g_pl = bounds["planar"]["gap"]
    assert g_axi < g_pl < g_axi + 1.0, f"planar boundary a little further out ({g_pl:.4f})"
    # Planar and axisymmetric agree well, best near the rim: the planar cell sustains slightly
    # more, the difference growing with the gap.
    assert abs(rel[1]) < 0.005, f"gap 1: planar vs axisymmetric {rel[1]:+.4%}"
    assert abs(rel[19.5]) < 0.04, f"gap 19.5: planar vs axisymmetric {rel[19.5]:+.4%}"
    assert all(r > 0 for r in rel.values()), "the planar cell sustains (slightly) more"
    assert abs(rel[1]) < abs(rel[19.5]) / 4, "the agreement is best near the rim"
    if crosses:
        assert all(abs(q - TARGET) < 1e-9 for _, q, _ in crosses.values()), "Q = Q0 = 29"
        off = {g: q_qs / Rout / q - 1 for g, (_, q, q_qs) in crosses.items()}
        assert all(abs(d) < 0.2 for d in off.values()), f"crosses near the curves {off}"


def main(argv=None) -> Path:
    ap = demo_parser(__doc__, "out/fig8_quasisteady")
    ap.add_argument(
        "--rinit11",
        type=Path,
        metavar="DIR",
        help="finished time-dependent choke run with bubble.Rinit=11: crosses in (a)",
    )
    add_set_option(ap)
    args = finish_args(ap, argv)
    plan = FAST if args.fast else Plan()
    t_start = time.perf_counter()
    tables, bounds, wall = solve(args, plan)
    td = _rinit11(args.rinit11, args.h) if args.rinit11 is not None else None
    write_tables(args, tables, bounds, plan)
    png, crosses = draw(args, tables, bounds, td, plan)
    numbers = report(args, tables, bounds, wall, crosses, plan)
    print(f"wall time {time.perf_counter() - t_start:.1f} s")
    check(tables, bounds, crosses, numbers, plan)
    return png


if __name__ == "__main__":
    main()
