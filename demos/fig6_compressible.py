# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: light
# ---

# # Paper Fig. 6 (fig:compress): compressible gas below the choking threshold
#
# Gas is injected at the nominal flux Q0 = Rout = 20 (below the single-phase threshold
# ~1.37 Rout) without surface tension, from a syringe pump (V0 = Rout^2/2) or from a
# pressurised bottle (V0 = Rinit^2/2), for four values of the atmospheric pressure p_a, and
# compared with incompressible gas (Q = Q0, the limit p_a -> infinity). The paper's claims
# (section 3.3) checked at the end:
#
# * large p_a follows the incompressible run;
# * as p_a falls the flux Q starts far below Q0 while the gas compresses, p_b reaches a maximum
#   and then falls as the liquid is displaced;
# * if overpressure remains when the bubble reaches the rim, Q diverges (femcell's outcome
#   ``diverged``, see :mod:`femcell.stepping.choke`);
# * for larger compressibility the bubble reaches the rim later;
# * the compressibility number C = 4 Q0 V0/(Rout^2 p_a) separates the syringe runs whose flux
#   diverges (C > 1) from those that do not (C <~ 1): a sweep over p_a spanning C = 0.2 ... 5.
#
# Usage:
#
#     python demos/fig6_compressible.py [--h 0.1] [--out out/fig6_compressible] [--reuse]
#                                       [--fast] [--set SECTION.KEY=VALUE ...]
#
# ``--fast`` (the default test suite runs it) takes h = 0.2 and the syringe only, at the two
# values of p_a that give C = 0.5 and C = 2 (either side of C = 1), and checks what those runs
# can show.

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

from femcell import RunResult, Scene, load, load_scene, run  # noqa: E402

P_AS = (1000.0, 100.0, 10.0, 3.0)  # Fig. 6: four atmospheric pressures, both laws
C_SWEEP = (0.2, 0.5, 1.0, 2.0, 5.0)  # compressibility numbers of the syringe sweep
FAST_P_AS = (80.0, 20.0)  # C = 0.5 and 2: the same runs serve the sweep
FAST_C = (0.5, 2.0)
FINAL = ("escaped", "diverged", "choked", "steady", "t_end")  # else run again
LAWS = ("syringe", "bottle")
R_ESCAPE = 19.0  # the escape time is the time the front gets here (see step 2)
# -

# ## Step 1: the runs
#
# Every run is one bundled scene with overrides, written to its own directory under ``--out``
# (``--reuse`` keeps a finished run of the same scene). Profiles are stored every 10 steps and
# slab fields only at the end: this figure needs the scalar series.


# +
def scene_for(name: str, sets: list[str]):
    return load_scene(name, [*sets, "output.profiles_every=10", "output.fields_every=0"])


def finished(run_dir: Path, scene) -> bool:
    """Whether run_dir holds a finished run of exactly this scene."""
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
    scene = scene_for(name, sets)
    if not (reuse and finished(run_dir, scene)):
        t0 = time.perf_counter()
        summary = run(scene, run_dir, progress=False).summary
        print(
            f"  {run_dir.name}: {summary['outcome']} at t = {summary['t_final']:.4g}"
            f" ({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
    return load(run_dir)


def p_a_of(C: float, Q0: float = 20.0, V0: float = 200.0, Rout: float = 20.0) -> float:
    """The p_a that gives the syringe compressibility number C = 4 Q0 V0 / (Rout^2 p_a)."""
    return 4 * Q0 * V0 / (Rout**2 * C)


# -

# ## Step 2: what each run shows
#
# Per run: the compressibility number, the outcome, the largest p_b and when, the escape time
# (the time the front reaches R = 19, one slab thickness from the rim: every run gets there,
# whether it ends ``escaped`` at Rout - R = 0.1 or ``diverged`` within that last thickness),
# and Q, p_b at the end.


# +
def t_at_R(d: RunResult, R: float) -> float:
    s = d.series
    return float(np.interp(R, s["R"], s["t"])) if s["R"][-1] >= R else float("nan")


def facts(d: RunResult) -> dict:
    s, m = d.series, d.summary
    i = int(np.argmax(s["p_b"]))
    return dict(
        C=m.get("compressibility_number"),
        outcome=m["outcome"],
        p_b_max=float(s["p_b"][i]),
        t_p_b_max=float(s["t"][i]),
        t_escape=t_at_R(d, R_ESCAPE),
        t_final=m["t_final"],
        Q_end=float(s["Q"][-1]),
        p_b_end=float(s["p_b"][-1]),
        b_min_min=float(s["b_min"].min()),
        wall_s=m.get("wall_s", float("nan")),
    )


def report(title: str, runs: dict) -> None:
    print(title)
    print(
        "  run                C      outcome    max p_b (at t)     t(R=19)    t_final"
        "     Q_end    p_b_end   min b_min  wall_s"
    )
    for label, d in runs.items():
        f = facts(d)
        C = "   -  " if f["C"] is None else f"{f['C']:6.3g}"
        print(
            f"  {label:16s} {C}  {f['outcome']:9s} {f['p_b_max']:8.3f} ({f['t_p_b_max']:6.3f})"
            f"  {f['t_escape']:9.4f}  {f['t_final']:7.4f}  {f['Q_end']:8.2f}  {f['p_b_end']:8.3f}"
            f"  {f['b_min_min']:9.4f}  {f['wall_s']:6.0f}"
        )


# -

# ## Step 3: the figure
#
# Left column the syringe, right column the bottle; rows R, Q, p_b and b_min against t. The
# incompressible run is the black dashed curve in every panel.


# +
def draw(runs: dict, incompressible: RunResult, p_as, path: Path) -> None:
    fig, axes = plt.subplots(4, 2, figsize=(12, 14), sharex="col", layout="constrained")
    cmap = plt.get_cmap("viridis")
    keys = ("R", "Q", "p_b", "b_min")
    for j, law in enumerate(LAWS):
        for k, p_a in enumerate(p_as):
            d = runs.get((law, p_a))
            if d is None:
                continue
            colour = cmap(0.85 * k / max(len(p_as) - 1, 1))
            label = f"p_a = {p_a:g} ({d.summary['outcome']})"
            for i, key in enumerate(keys):
                axes[i, j].plot(d.series["t"], d.series[key], color=colour, label=label)
        for i, key in enumerate(keys):
            s = incompressible.series
            axes[i, j].plot(s["t"], s[key], "k--", lw=1.2, label="incompressible")
            axes[i, j].set_ylabel(key)
        axes[0, j].set_title(f"({'ab'[j]}) {law}")
        axes[1, j].set_yscale("log")
        axes[-1, j].set_xlabel("t")
        axes[0, j].legend(fontsize="small")
    fig.suptitle("Fig. 6: compressible gas, Q0 = Rout = 20, no surface tension")
    fig.savefig(path, dpi=120)
    plt.close(fig)


# -

# ## Step 4: the asserts
#
# What the figure shows, in numbers (paper section 3.3).


# +
def check(runs: dict, incompressible: RunResult, p_as, sweep: dict) -> None:
    inc = facts(incompressible)
    for law in LAWS:
        laws = [(p_a, runs[(law, p_a)]) for p_a in p_as if (law, p_a) in runs]
        if not laws:
            continue
        f = {p_a: facts(d) for p_a, d in laws}
        for p_a in f:
            assert f[p_a]["outcome"] in ("escaped", "diverged"), (law, p_a, f[p_a])
        # A large p_a (C < 0.1) follows the incompressible run (escape time to 1 %).
        big = max(f)
        if f[big]["C"] < 0.1:
            assert abs(f[big]["t_escape"] / inc["t_escape"] - 1) < 0.01, (law, f[big], inc)
        # For larger compressibility the bubble reaches the rim later (to 0.1 %: for weak
        # compression the escape time is the incompressible one, p_b ~ 0 at the rim).
        order = sorted(f, reverse=True)  # p_a falling
        for a, b in zip(order[:-1], order[1:], strict=True):
            assert f[b]["t_escape"] > f[a]["t_escape"] * (1 - 1e-3), (law, a, b)
        assert f[order[-1]]["t_escape"] > 1.05 * inc["t_escape"], (law, f[order[-1]])
        # Strong compression: Q starts far below Q0, p_b peaks well before the end, and the
        # overpressure left at the rim makes the flux diverge.
        small = runs[(law, order[-1])]
        assert small.series["Q"][0] < 0.5 * 20.0
        assert f[order[-1]]["t_p_b_max"] < 0.8 * f[order[-1]]["t_final"]
        assert f[order[-1]]["outcome"] == "diverged"
    # The compressibility number separates diverging from escaping syringe runs.
    for C, d in sweep.items():
        outcome = d.summary["outcome"]
        if C > 1.2:
            assert outcome == "diverged", (C, outcome)
        elif C < 0.8:
            assert outcome == "escaped", (C, outcome)
            assert d.series["Q"][-1] < 1.5 * 20.0  # Q stays of order Q0 at the rim


# -

# ## Main


# +
def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description="Paper Fig. 6: compressible gas, Q0 = Rout = 20")
    ap.add_argument("--h", type=float, default=0.1, help="element size along the bottom")
    ap.add_argument("--out", type=Path, default=Path("out/fig6_compressible"))
    ap.add_argument("--reuse", action="store_true", help="reuse finished runs in --out")
    ap.add_argument("--fast", action="store_true", help="h = 0.2, fewer runs (the test)")
    add_set_option(ap, " for every run")
    args = ap.parse_args(argv)
    h = 0.2 if args.fast else args.h
    p_as, cs = (FAST_P_AS, FAST_C) if args.fast else (P_AS, C_SWEEP)
    laws = LAWS[:1] if args.fast else LAWS
    sets = [f"numerics.h_surface={h}", *args.set]
    out = args.out
    t0 = time.perf_counter()

    print("incompressible, syringe and bottle at Q0 = Rout = 20:")
    incompressible = run_once("two-phase", sets, out / "incompressible", args.reuse)
    runs = {}
    for law in laws:
        for p_a in p_as:
            d = out / f"{law}-p_a={p_a:g}"
            runs[(law, p_a)] = run_once(law, [*sets, f"injection.p_a={p_a}"], d, args.reuse)
    print("syringe sweep over the compressibility number:")
    sweep = {}
    for C in cs:
        p_a = p_a_of(C)
        if ("syringe", p_a) in runs:  # already run for the figure
            sweep[C] = runs[("syringe", p_a)]
            continue
        d = out / f"syringe-C={C:g}"
        sweep[C] = run_once("syringe", [*sets, f"injection.p_a={p_a}"], d, args.reuse)

    report(
        "Fig. 6 runs:",
        {"incompressible": incompressible}
        | {f"{law} p_a={p_a:g}": d for (law, p_a), d in runs.items()},
    )
    report(
        "compressibility sweep (syringe, Q0 = Rout = 20, V0 = 200):",
        {f"C={C:g} p_a={p_a_of(C):.4g}": d for C, d in sweep.items()},
    )
    out.mkdir(parents=True, exist_ok=True)
    path = out / "fig6_compressible.png"
    draw(runs, incompressible, p_as, path)
    check(runs, incompressible, p_as, sweep)
    print(f"wrote {path} ({time.perf_counter() - t0:.0f} s); all checks passed")
    return path


if __name__ == "__main__":
    main()
# -
