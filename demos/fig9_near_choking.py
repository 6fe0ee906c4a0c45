# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: light
# ---

# # Paper Fig. 9 (fig:nearchoke): the near-choking regime of a compressible gas
#
# Gas is injected above the single-phase choking threshold, Q0/Rout = 1.5, 2 and 3 with
# Rout = 20, p_a = 1000, no surface tension, from a syringe pump (V0 = Rout^2/2, bundled scene
# ``near-choke``) and from a pressurised bottle (V0 = Rinit^2/2, ``near-choke-bottle``): six
# runs. An incompressible gas would choke at these fluxes (Fig. 7); the paper's claims
# (section 4.2) checked at the end:
#
# * no run chokes: the gas compresses so that Q stays at the largest flux the constricted cell
#   sustains while p_b rises and b_min keeps falling (femcell tells that creep from a collapse:
#   :mod:`femcell.stepping.choke`);
# * after the initial transient Q drops to about the single-phase threshold and then follows
#   the quasi-steady maximum Q_max(R) (from :mod:`femcell.studies.quasisteady`), whatever Q0 and
#   the injection law;
# * so R(t) is nearly the same for all six runs;
# * for Q0 just above the threshold (Q0 = 30) Q stops increasing as the bubble decompresses
#   before escaping; for larger Q0, Q and dR/dt diverge as R -> Rout (outcome ``diverged``).
#
# Usage:
#
#     python demos/fig9_near_choking.py [--h 0.1] [--out out/fig9_near_choking] [--reuse] [--set]
#                                       [--fast]
#
# ``--fast`` (the default test suite runs it) takes h = 0.2, the syringe and bottle at
# Q0 = 2 Rout only, and Q_max at three positions of the front.

# +
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from common import add_set_option  # noqa: E402

from femcell import FluxStudy, RunResult, Scene, load, load_scene, run  # noqa: E402

RATIOS = (1.5, 2.0, 3.0)  # Q0 / Rout
SCENES = {"syringe": "near-choke", "bottle": "near-choke-bottle"}
GAPS = (4.0, 6.0, 8.0, 10.0, 12.0)  # Rout - R where Q_max is computed: R = 8 ... 16
FAST_RATIOS, FAST_GAPS = (2.0,), (4.0, 8.0, 12.0)
R_RANGE = (8.0, 16.0)  # where Q(R) is compared with Q_max(R)
TIMES = (2.0, 4.0, 6.0)  # where the spread of R(t) is measured
FINAL = ("escaped", "diverged", "choked", "steady", "t_end")
# -

# ## Step 1: the six runs
#
# Each is a bundled scene with Q0 overridden, in its own directory (``--reuse`` keeps a
# finished run of the same scene). The scenes refine the clamped rim corner
# (``numerics.h_corner = 5e-5``): the constriction sits ~2.5/p_b from the corner with
# b_min ~ 9/p_b, and p_b reaches 10^3 - 10^4 here; at Q0 = 3 Rout the gap creeps below 1e-3
# before it reopens near the rim, so they lower the choke floor (``stopping.b_floor = 1e-4``).


# +
def finished(run_dir: Path, scene) -> bool:
    summary = run_dir / "summary.json"
    if not summary.is_file():
        return False
    old = json.loads(summary.read_text())
    try:  # read back through today's Scene: keys added since then take their defaults
        have = Scene.from_dict(old.get("scene") or {}).to_dict()
    except ValueError:
        return False
    return have == scene.to_dict() and old.get("outcome") in FINAL


def run_once(name: str, sets: list[str], run_dir: Path, reuse: bool) -> RunResult:
    scene = load_scene(name, [*sets, "output.profiles_every=10", "output.fields_every=0"])
    if not (reuse and finished(run_dir, scene)):
        t0 = time.perf_counter()
        summary = run(scene, run_dir, progress=False).summary
        print(
            f"  {run_dir.name}: {summary['outcome']} at t = {summary['t_final']:.4g}"
            f" ({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
    return load(run_dir)


# -

# ## Step 2: the quasi-steady maximum flux and the single-phase threshold
#
# Q_max(R) is the largest flux of a quasi-steady solution with the front fixed at R (paper
# Fig. 8c); the single-phase threshold is the same computation with the liquid injected
# through the needle (front at r_inlet). Both on the runs' mesh size; with ``--reuse`` they
# are kept in ``quasi_steady/`` (one file per value).


# +
def max_flux_cached(study: FluxStudy, gap: float, name: str, sets, cache: Path | None) -> float:
    """The study's Q_max at this gap, read from / kept in ``cache/name.json``."""
    path = None if cache is None else cache / f"{name}.json"
    if path is not None and path.is_file():
        data = json.loads(path.read_text())
        if data["sets"] == list(sets):
            return data["Q_max"]
    res = study.max_flux(gap)
    print(f"  {name}: Q_max = {res.Q_max:.4f} ({res.wall_s:.0f} s)", flush=True)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(dict(sets=list(sets), Q_max=res.Q_max)))
    return res.Q_max


def quasi_steady(sets: list[str], gaps, cache: Path | None = None):
    """(R, Q_max(R)) at the given gaps, sorted by R, and the single-phase threshold (each
    value kept in the ``cache`` folder, if given, and read back from it)."""
    scene = load_scene("two-phase", sets)
    study = FluxStudy(scene)  # one mesh (and slab factorisation) for every gap
    Q = [max_flux_cached(study, g, f"gap={g:g}", sets, cache) for g in gaps]
    single = load_scene("single-phase", sets)
    gap = single.cell.Rout - single.cell.r_inlet
    threshold = max_flux_cached(FluxStudy(single), gap, "single-phase", sets, cache)
    print(f"  single-phase threshold Q = {threshold:.4f} = {threshold / 20:.4f} Rout")
    R = scene.cell.Rout - np.array(gaps, dtype=float)
    order = np.argsort(R)
    return R[order], np.array(Q)[order], threshold


# ## Step 3: what each run shows
#
# The largest relative distance |Q - Q_max|/Q_max over R_RANGE (Q_max linear between the
# computed fronts) after the initial transient, which is over once Q, past its first maximum,
# has come down to within 5 % of Q_max(R); the smallest b_min; the outcome, the largest p_b;
# the wall time.


# +
def settled_from(d: RunResult, R_qs, Q_qs) -> int:
    """The first step after the initial transient (see above)."""
    s = d.series
    falling = np.flatnonzero(np.diff(s["Q"]) < 0)
    k = int(falling[0]) + 1 if falling.size else 0
    ok = np.flatnonzero(s["Q"][k:] <= 1.05 * np.interp(s["R"][k:], R_qs, Q_qs))
    return k + int(ok[0]) if ok.size else s["Q"].size


def facts(d: RunResult, R_qs, Q_qs) -> dict:
    s, m = d.series, d.summary
    first = settled_from(d, R_qs, Q_qs)
    lo, hi = max(R_RANGE[0], R_qs[0]), min(R_RANGE[1], R_qs[-1])
    sel = (np.arange(s["R"].size) >= first) & (s["R"] >= lo) & (s["R"] <= hi)
    Q_max = np.interp(s["R"][sel], R_qs, Q_qs)
    dist = float(np.max(np.abs(s["Q"][sel] - Q_max) / Q_max)) if np.any(sel) else float("nan")
    return dict(
        outcome=m["outcome"],
        dist=dist,
        R_settled=float(s["R"][min(first, s["R"].size - 1)]),
        b_min_min=float(s["b_min"].min()),
        p_b_max=float(s["p_b"].max()),
        Q_end=float(s["Q"][-1]),
        p_b_end=float(s["p_b"][-1]),
        R_end=float(s["R"][-1]),
        t_end=m["t_final"],
        steps=m["steps"],
        # the smallest step while the gap creeps (8 <= R <= 16): tiny steps here would be a
        # performance bug, not physics
        dt_creep=float(np.min(np.diff(s["t"])[(s["R"][1:] >= 8) & (s["R"][1:] <= 16)])),
        wall_s=m.get("wall_s", float("nan")),
    )


def R_spread(runs: dict, t: float) -> float:
    """max - min of R(t) over the runs that are still running at t (nan if fewer than 2)."""
    Rs = [
        np.interp(t, d.series["t"], d.series["R"]) for d in runs.values() if d.series["t"][-1] >= t
    ]
    return float(np.ptp(Rs)) if len(Rs) > 1 else float("nan")


def report(runs: dict, R_qs, Q_qs) -> dict:
    print(
        "  run                outcome    max|Q-Qmax|/Qmax (R>=)  min b_min  max p_b"
        "   Q_end   p_b_end   R_end   t_end  steps  dt_creep  wall_s"
    )
    table = {}
    for label, d in runs.items():
        f = table[label] = facts(d, R_qs, Q_qs)
        print(
            f"  {label:18s} {f['outcome']:9s}  {f['dist']:8.4f} ({f['R_settled']:5.2f})"
            f"        {f['b_min_min']:8.5f}  {f['p_b_max']:7.1f}  {f['Q_end']:7.2f}"
            f"  {f['p_b_end']:8.2f}  {f['R_end']:6.3f}  {f['t_end']:6.3f}  {f['steps']:5d}"
            f"  {f['dt_creep']:8.2e}  {f['wall_s']:6.0f}"
        )
    for t in TIMES:
        print(f"  spread of R(t) at t = {t:g}: {R_spread(runs, t):.4f}")
    return table


# -

# ## Step 4: the figure
#
# (a) Q, (b) p_b, (c) b_min against R, (d) R against t; syringe solid, bottle dashed, one colour
# per Q0. Panel (a) adds the quasi-steady Q_max(R) (dash-dotted) and the single-phase
# threshold (dotted).


# +
def draw(runs: dict, ratios, R_qs, Q_qs, threshold: float, path: Path) -> None:
    fig, ax = plt.subplots(2, 2, figsize=(12, 9), layout="constrained")
    (a, b), (c, d) = ax
    colours = dict(zip(RATIOS, ("tab:blue", "tab:orange", "tab:green"), strict=True))
    for (law, ratio), run_data in runs.items():
        s, ls = run_data.series, "-" if law == "syringe" else "--"
        label = f"{law}, Q0 = {ratio:g} Rout ({run_data.summary['outcome']})"
        kw = dict(color=colours[ratio], ls=ls, label=label)
        a.plot(s["R"], s["Q"], **kw)
        b.plot(s["R"], s["p_b"], **kw)
        c.plot(s["R"], s["b_min"], **kw)
        d.plot(s["t"], s["R"], **kw)
    a.plot(R_qs, Q_qs, "k-.", marker="o", ms=4, label="quasi-steady Q_max(R)")
    a.axhline(threshold, color="k", ls=":", label="single-phase threshold")
    a.set_ylim(0, 3.2 * 20)
    c.set_yscale("log")
    for axis, ylabel in ((a, "Q"), (b, "p_b"), (c, "b_min")):
        axis.set_xlabel("R")
        axis.set_ylabel(ylabel)
    d.set_xlabel("t")
    d.set_ylabel("R")
    for axis, tag in zip((a, b, c, d), "abcd", strict=True):
        axis.set_title(f"({tag})")
    a.legend(fontsize="small")
    fig.suptitle("Fig. 9: near-choking regime, Rout = 20, p_a = 1000")
    fig.savefig(path, dpi=120)
    plt.close(fig)


# -

# ## Step 5: the asserts


# +
def check(runs: dict, table: dict, threshold: float) -> None:
    for label, f in table.items():
        # Never choked, never failed: the bubble reaches the rim.
        assert f["outcome"] in ("escaped", "diverged"), (label, f)
        # After the transient Q follows the quasi-steady maximum.
        assert f["dist"] < 0.1, (label, f)
    for (law, ratio), d in runs.items():
        s = d.series
        mid = (s["R"] > 9.0) & (s["R"] < 11.0)
        # In the middle of the cell Q sits at about the single-phase threshold ...
        assert np.all(np.abs(s["Q"][mid] / threshold - 1) < 0.1), (law, ratio)
        # ... while p_b keeps rising (the gas compresses).
        assert np.all(np.diff(s["p_b"][mid]) > 0), (law, ratio)
        if ratio >= 2.0:  # pent-up pressure: Q and dR/dt diverge at the rim
            assert d.summary["outcome"] == "diverged", (law, ratio)
            # The gap fell below the paper's fixed 0.05 floor (which would have called a
            # choke) while the flux stayed finite. (At Q0 = 1.5 Rout it stays above: 0.09.)
            assert s["b_min"].min() < 0.05, (law, ratio)
    spreads = [R_spread(runs, t) for t in TIMES]
    assert all(not sp > 0.1 * 20 for sp in spreads), spreads  # R(t) nearly the same (10 % Rout)


# -

# ## Main


# +
def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description="Paper Fig. 9: the near-choking regime")
    ap.add_argument("--h", type=float, default=0.1, help="element size along the bottom")
    ap.add_argument("--out", type=Path, default=Path("out/fig9_near_choking"))
    ap.add_argument("--reuse", action="store_true", help="reuse finished runs in --out")
    ap.add_argument("--fast", action="store_true", help="h = 0.2, fewer runs (the test)")
    add_set_option(ap, " for every run and quasi-steady solve")
    args = ap.parse_args(argv)
    h = 0.2 if args.fast else args.h
    ratios, gaps = (FAST_RATIOS, FAST_GAPS) if args.fast else (RATIOS, GAPS)
    sets = [f"numerics.h_surface={h}", *args.set]
    t0 = time.perf_counter()

    print("runs:")
    runs = {}
    for law, name in SCENES.items():
        for ratio in ratios:
            d = args.out / f"{law}-Q0={ratio * 20:g}"
            runs[(law, ratio)] = run_once(
                name, [*sets, f"injection.Q0={ratio * 20}"], d, args.reuse
            )
    print("quasi-steady maximum flux:")
    cache = args.out / "quasi_steady" if args.reuse else None
    R_qs, Q_qs, threshold = quasi_steady(sets, gaps, cache)
    print("Fig. 9 runs:")
    labelled = {f"{law} Q0={ratio * 20:g}": d for (law, ratio), d in runs.items()}
    table = report(labelled, R_qs, Q_qs)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "fig9_near_choking.png"
    draw(runs, ratios, R_qs, Q_qs, threshold, path)
    check(runs, {lab: table[lab] for lab in labelled}, threshold)
    print(f"wrote {path} ({time.perf_counter() - t0:.0f} s); all checks passed")
    return path


if __name__ == "__main__":
    main()
# -
