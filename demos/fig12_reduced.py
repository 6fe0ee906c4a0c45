# # Paper Fig. 12: the reduced travelling-wave model against full simulations
"""Paper Fig. 12 (fig:twapp): the reduced travelling-wave model against full simulations.

Three cells Rout = 5, 10, 20 with Q0 = Rout, incompressible gas, Gamma = 0.1, H = 0.01 pi/4,
C = 1/12 (b0/d = 0.1). The full model is the time-dependent femcell run (read from
``--full DIR/Rout<R>/series.csv`` when present, run here otherwise); the reduced model is
paper eq. (tw_app) (:mod:`femcell.studies.reduced`) with the travelling-wave tables at
(Gamma, C) and the planar rim-bulge table, both cached under ``cache/``. Draws (a) Rdot and
(b) p_b against R, full (solid) and reduced (dashed), with the rigid no-film prediction
Rdot = Q0/R, p_b = Q0 ln(Rout/R) dotted, and (c) the outflow inferred from the full runs' R(t)
with the travelling-wave q_front (Q = q_front(Rdot) R) against the true Q = Q0.

Reports, per cell, the relative differences (mean and max over the middle half of the R range
of the run) of Rdot and p_b (reduced against full) and of the inferred Q (against Q0), the wall
time of the full run (from its summary.json) and of the reduced model, and the table-building
times. Writes ``comparison.json``, ``fig12_reduced.png`` and the reduced runs under --out.

    python demos/fig12_reduced.py [--fast] [--h 0.1] [--full out/fig12_full]
                                  [--out out/fig12_reduced] [--set SECTION.KEY=VALUE ...]

--fast: Rout = 5 only, h_surface = 0.2, the run stopped at t = 1, coarse tables.

Ends with asserts on what the figure shows: the reduced model follows the full one, films make
Rdot exceed the no-film prediction Q0/R, the inferred flux is close to Q0, and (full mode) the
agreement is best at Rout = 20.
"""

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

from femcell import bulge_table, front_table, infer_flux, load_scene, run, run_reduced  # noqa: E402

GAMMA, H, C = 0.1, 0.01 * np.pi / 4, 1 / 12


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fast", action="store_true")
    parser.add_argument("--h", type=float, default=0.1, help="h_surface of the full runs")
    parser.add_argument("--full", type=Path, default=Path("out/fig12_full"))
    parser.add_argument("--out", type=Path, default=Path("out/fig12_reduced"))
    parser.add_argument("--table-refine", type=float, default=1.0, help="travelling-wave mesh")
    parser.add_argument("--bulge-h", type=float, default=0.1, help="h_surface of the bulge table")
    add_set_option(parser, " for the full runs")
    return parser.parse_args(argv)


# ## Step 1: the full runs
# Each cell is the bundled ``two-phase-st`` scene at Q0 = Rout with the paper's Gamma, H and C,
# run by ``femcell.run`` (or reused from ``--full``).
def scene_for(Rout: float, h: float, t_end: float | None = None, extra=()):
    sets = [
        f"cell.Rout={Rout}",
        f"injection.Q0={Rout}",
        f"bubble.Gamma={GAMMA}",
        f"bubble.H={H}",
        f"bubble.C={C}",
        f"numerics.h_surface={h}",
    ]
    if t_end is not None:
        sets.append(f"stopping.t_end={t_end}")
    return load_scene("two-phase-st", [*sets, *extra])


#: what a stored full run must share with the requested case to be reused (older runs lack
#: later numerics options, which do not change the series beyond the step tolerance; the
#: integrator does: a run that names none was backward Euler's and is not reused for BDF2)
CASE_KEYS = {
    "cell": ("Rout", "geometry"),
    "injection": ("law", "Q0"),
    "bubble": ("Rinit", "Gamma", "C", "H"),
    "numerics": ("h_surface", "step_tol", "integrator"),
}


def reusable(scene, run_dir: Path) -> bool:
    """run_dir holds a finished run of this case (same CASE_KEYS)."""
    path = run_dir / "summary.json"
    if not path.is_file():
        return False
    stored, wanted = json.loads(path.read_text()).get("scene", {}), scene.to_dict()
    return all(
        stored.get(section, {}).get(k) == wanted[section][k]
        for section, keys in CASE_KEYS.items()
        for k in keys
    )


def full_run(scene, run_dir: Path) -> dict:
    """The full model's series (run now unless run_dir already holds a finished run of it)."""
    if not reusable(scene, run_dir):
        if (run_dir / "summary.json").is_file():
            raise SystemExit(f"fig12: {run_dir} holds a run of another case: move it or --full")
        print(f"fig12: full run into {run_dir} (minutes)", flush=True)
        run(scene, run_dir, progress=False)
    else:
        print(f"fig12: reusing the full run in {run_dir}", flush=True)
    series = np.genfromtxt(run_dir / "series.csv", delimiter=",", names=True)
    summary = json.loads((run_dir / "summary.json").read_text())
    return {"series": series, "wall_s": summary.get("wall_s", summary.get("wall_time"))}


# ## Step 2: the reduced model and the comparison
# ``femcell.front_table`` (the travelling-wave branch at (Gamma, C)) and ``femcell.bulge_table``
# (the rim bulge) feed ``femcell.run_reduced``; ``femcell.infer_flux`` reads Q back from the
# full runs' R(t). Differences are taken over the middle half of the R range.
def middle_half(R: np.ndarray) -> np.ndarray:
    lo, hi = R.min(), R.max()
    return (R >= lo + 0.25 * (hi - lo)) & (R <= lo + 0.75 * (hi - lo))


def relative(a, b):
    d = np.abs(a - b) / np.abs(b)
    return {"mean": float(np.mean(d)), "max": float(np.max(d))}


def compare(Rout, full, reduced_dir, front):
    s = full["series"]
    red = np.genfromtxt(reduced_dir / "series.csv", delimiter=",", names=True)
    mid = middle_half(s["R"]) & (s["R"] >= red["R"][0])
    full_csv = reduced_dir.parent / f"full_Rout{Rout:g}.csv"
    inferred = infer_flux(full_csv, front, reduced_dir / "inferred_flux_from_full.csv")
    return {
        "Rdot": relative(np.interp(s["R"][mid], red["R"], red["Rdot"]), s["Rdot"][mid]),
        "p_b": relative(np.interp(s["R"][mid], red["R"], red["p_b"]), s["p_b"][mid]),
        "Q_inferred": relative(inferred["Q_inferred"][mid], s["Q"][mid]),
        "R_range": [float(s["R"][mid].min()), float(s["R"][mid].max())],
        "inferred": inferred,
    }


# ## Step 3: draw the figure
def draw(results, path: Path):
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for Rout, res in results.items():
        s, red = res["full"]["series"], res["reduced"]
        (line,) = axes[0].plot(s["R"], s["Rdot"], label=f"Rout = {Rout:g}")
        c = line.get_color()
        axes[0].plot(red["R"], red["Rdot"], "--", c=c)
        axes[0].plot(s["R"], Rout / s["R"], ":", c=c)
        axes[1].plot(s["R"], s["p_b"], c=c)
        axes[1].plot(red["R"], red["p_b"], "--", c=c)
        axes[1].plot(s["R"], Rout * np.log(Rout / s["R"]), ":", c=c)
        axes[2].plot(s["R"], s["Q"], c=c)
        axes[2].plot(s["R"], res["cmp"]["inferred"]["Q_inferred"], "--", c=c)
    axes[0].set(xlabel="R", ylabel="Rdot", yscale="log", title="(a) full —, reduced --, Q0/R ⋯")
    axes[1].set(xlabel="R", ylabel="p_b", title="(b) full —, reduced --, Q0 ln(Rout/R) ⋯")
    axes[2].set(xlabel="R", ylabel="Q", title="(c) true —, inferred q_front(Rdot) R --")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ## Running it
# ``main`` builds (or reads) the tables, runs every cell, writes ``comparison.json`` and the
# picture, then checks.
def main(argv=None):
    args = parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    cells = (5.0,) if args.fast else (5.0, 10.0, 20.0)
    h = 0.2 if args.fast else args.h
    if args.fast:
        table_kw = dict(Rdot_max=20.0, step=1.0, refine=0.5)
    else:
        table_kw = dict(Rdot_max=40.0, step=1.0, refine=args.table_refine)
    t0 = time.perf_counter()
    front = front_table(GAMMA, C, **table_kw)
    bulge = bulge_table(h_surface=0.2 if args.fast else args.bulge_h)
    tables_s = time.perf_counter() - t0
    results, report = {}, {}
    for Rout in cells:
        scene = scene_for(Rout, h, 1.0 if args.fast else None, args.set)
        full = full_run(scene, (out / "fast" if args.fast else args.full) / f"Rout{Rout:g}")
        csv_copy = out / f"full_Rout{Rout:g}.csv"
        np.savetxt(
            csv_copy,
            full["series"],
            delimiter=",",
            header=",".join(full["series"].dtype.names),
            comments="",
        )
        t1 = time.perf_counter()
        summary = run_reduced(scene, out / f"reduced_Rout{Rout:g}", front, bulge)
        reduced_s = time.perf_counter() - t1
        red = np.genfromtxt(out / f"reduced_Rout{Rout:g}" / "series.csv", delimiter=",", names=True)
        cmp = compare(Rout, full, out / f"reduced_Rout{Rout:g}", front)
        results[Rout] = {"full": full, "reduced": red, "cmp": cmp}
        report[f"Rout={Rout:g}"] = {
            **{k: v for k, v in cmp.items() if k != "inferred"},
            "full_wall_s": full["wall_s"],
            "reduced_wall_s": reduced_s,
            "reduced_steps": summary["steps"],
        }
    report["tables_s"] = {
        "front_build": front.build_seconds,
        "bulge_build": bulge.build_seconds,
        "load_or_build_now": tables_s,
    }
    (out / "comparison.json").write_text(json.dumps(report, indent=2))
    print(json.dumps(report, indent=2))
    draw(results, out / "fig12_reduced.png")
    check(results, report, args.fast)


# ## Step 4: check what the figure shows
def check(results, report, fast: bool):
    for Rout, res in results.items():
        r = report[f"Rout={Rout:g}"]
        # --fast runs Rout = 5 to t = 1 only (1.3 < R < 2.7, near the centre, where the paper
        # finds the agreement worst: measured 19 % in Rdot, 12 % in Q): a looser bound
        assert r["Rdot"]["mean"] < (0.3 if fast else 0.1), ("reduced Rdot follows the run", r)
        assert r["Q_inferred"]["mean"] < (0.2 if fast else 0.1), ("inferred Q close to Q", r)
        s = res["full"]["series"]
        mid = middle_half(s["R"])
        assert np.all(s["Rdot"][mid] > Rout / s["R"][mid]), "films: the front outruns Q0/R"
    if not fast:
        errs = [report[f"Rout={R:g}"]["Rdot"]["mean"] for R in (5.0, 10.0, 20.0)]
        assert errs[2] < errs[0], ("agreement is best at Rout = 20", errs)


if __name__ == "__main__":
    main()
