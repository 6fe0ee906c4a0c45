# # Paper Fig. 11: travelling-wave fronts that leave residual films
"""Paper Fig. 11 (fig:twfilms): travelling-wave fronts that leave residual films (C > 0).

Top row: the gap b(x) for C = 1, Gamma = 0.01 at Rdot = 1, 10, 100 with the two residual films
of thickness m/2 drawn behind the front (x < 0, on each wall: from 0 up and from b down).
Bottom row: q(Rdot) (linear and log axes) and dp(Rdot) for three (C, Gamma) pairs of one fluid
at b0/d = 0.12. The pairs: the paper's scalings Gamma = d gamma / (G b0^2) and
C = G b0^3 / (12 d^2 gamma) give Gamma C = (b0/d) / 12, so one value of b0/d fixes the product
and the fluid (gamma / G) moves along Gamma = 0.01 / C; C = 0.1, 1, 10 (Gamma = 0.1, 0.01,
0.001) brackets the paper's C = 1, Gamma = 0.01 case by a decade each way.

Checks (paper §5.3): q = (1 - m) Rdot with m = f1(C Rdot) b(0); m grows with Rdot, so
q / Rdot falls, q < Rdot for every C > 0; dp with films is smaller in magnitude than without
(compare with C = 0 at Rdot = 10). Writes ``branches.csv``, ``profiles.csv``, ``fig11_films.png``
and ``report.json`` (the checks' deviations and the profiles' numbers) under --out.

    python demos/fig11_films.py [--fast] [--out out/fig11_films]

--fast: coarse strip, Rdot <= 10, C = 1 only.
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
from common import write_wave_branches, write_wave_profiles  # noqa: E402

from femcell import film_factor, strip_for, wave_branch  # noqa: E402

B0_OVER_D = 0.12


# ## Step 1: the branches
# Three (C, Gamma) pairs of one fluid (Gamma C = (b0/d) / 12), each on a strip sized for its
# fastest speed, and the no-film front at Rdot = 10 to compare dp with.
def pairs(fast: bool):
    Cs = (1.0,) if fast else (0.1, 1.0, 10.0)
    return [(C, B0_OVER_D / (12 * C)) for C in Cs]


def compute(fast: bool):
    Rdot_max = 10.0 if fast else 100.0
    refine = 0.5 if fast else 1.0
    grid = np.geomspace(0.1, Rdot_max, 12 if fast else 49)
    # rounded, so that a grid point within round-off of 1 or 10 does not appear twice
    speeds = np.unique(np.round(np.concatenate([grid, [1.0, 10.0, Rdot_max]]), 10))
    branches = {}
    for C, Gamma in pairs(fast):
        params = strip_for(Rdot_max, C, refine=refine)
        branches[(C, Gamma)] = wave_branch(speeds, Gamma, C, params=params)
    params0 = strip_for(10.0, refine=refine)
    no_film = wave_branch([10.0], B0_OVER_D / 12, 0.0, params=params0)
    return branches, no_film


# ## Step 2: draw the figure
# Top: b(x) at Rdot = 1, 10, 100 with the two films m/2 behind the front; bottom: q(Rdot) on
# linear and log axes and dp(Rdot).
def draw(branches, path: Path):
    fig = plt.figure(figsize=(15, 8))
    top = [fig.add_subplot(2, 3, i + 1) for i in range(3)]
    bottom = [fig.add_subplot(2, 3, i + 4) for i in range(3)]
    ref = branches.get((1.0, 0.01))
    for ax, Rdot in zip(top, (1.0, 10.0, 100.0), strict=True):
        sol = {s.Rdot: s for s in ref.solutions}.get(Rdot) if ref else None
        if sol is None:
            continue
        ax.plot(sol.x, sol.b, "k", lw=2)
        gas = sol.x <= 0
        ax.plot(sol.x[gas], np.full(gas.sum(), sol.m / 2), "b", lw=0.8)
        ax.plot(sol.x[gas], sol.b[gas] - sol.m / 2, "b", lw=0.8)
        ax.axvline(0, ls=":", c="k")
        ax.set(xlim=(-5, 10), ylim=(0, None), title=f"C = 1, Gamma = 0.01, Rdot = {Rdot:g}")
    for (C, Gamma), br in branches.items():
        label = f"C = {C:g}, Gamma = {Gamma:g}"
        for ax in bottom[:2]:
            ax.plot(br.column("Rdot"), br.column("q"), label=label)
        bottom[2].plot(br.column("Rdot"), br.column("dp"), label=label)
    r = np.geomspace(0.1, 100, 50)
    for ax in bottom[:2]:
        ax.plot(r, r, "k--", label="C = 0: q = Rdot")
        ax.set(xlabel="Rdot", ylabel="q")
    bottom[1].set(xscale="log", yscale="log")
    bottom[2].set(xlabel="Rdot", ylabel="dp", xscale="log")
    bottom[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ## Step 3: check what the figure shows
# q = (1 - m) Rdot with m = f1(C Rdot) b(0) (``femcell.film_factor``), q / Rdot falling with
# Rdot, and a smaller |dp| with films than without.
def front_gap(sol) -> float:
    return float(sol.b[np.argmin(np.abs(sol.x))])


def check(branches, no_film) -> dict:
    """The paper's statements (§5.3) as asserts; returns the measured deviations."""
    out = {}
    for (C, Gamma), br in branches.items():
        Rdot, q, m = br.column("Rdot"), br.column("q"), br.column("m")
        b0 = np.array([front_gap(s) for s in br.solutions])
        f1 = np.array([film_factor(C * r)[0] for r in Rdot])
        pos = Rdot > 0
        dev_q = float(np.max(np.abs(q - (1 - m) * Rdot)[pos] / Rdot[pos]))
        dev_m = float(np.max(np.abs(m - f1 * b0)))
        assert dev_m < 1e-12 and dev_q < 1e-9, (dev_m, dev_q)
        assert np.all(q[pos] < Rdot[pos]) and np.all(np.diff(m[pos]) > 0), "films thicken"
        assert np.all(np.diff(b0[pos]) > 0), "the gap at the front opens as Rdot grows"
        assert np.all(np.diff(q[pos] / Rdot[pos]) < 0), "q / Rdot falls as Rdot grows"
        out[f"C={C:g},Gamma={Gamma:.3g}"] = {
            "max |q - (1-m) Rdot| / Rdot": dev_q,
            "max |m - f1 b(0)|": dev_m,
            "q max": float(q.max()),
            "Rdot at q max": float(Rdot[np.argmax(q)]),
            "dp min": float(br.column("dp").min()),
            "Rdot at dp min": float(Rdot[np.argmin(br.column("dp"))]),
            "at Rdot max": {
                "Rdot": float(Rdot[-1]),
                "q/Rdot": float(q[-1] / Rdot[-1]),
                "m": float(m[-1]),
            },
        }
    # the paper compares Fig. 11f with Fig. 10c at Rdot = 10: films lower |dp| (C = 1 here,
    # against the same Gamma = 0.01 without films)
    dp_film = {s.Rdot: s.dp for s in branches[(1.0, 0.01)].solutions}[10.0]
    dp_nofilm = no_film.solutions[-1].dp
    assert abs(dp_film) < abs(dp_nofilm), (dp_film, dp_nofilm)
    out["dp at Rdot = 10, C = 1 against C = 0 (Gamma = 0.01)"] = [dp_film, dp_nofilm]
    return out


def profile_report(branches) -> dict:
    """The drawn profiles (C = 1, Gamma = 0.01): b(0), m, q, the widest gap, the narrowest
    gap ahead of the front (x > 0), dp and the kinematic front condition's residual."""
    ref = {s.Rdot: s for s in branches[(1.0, 0.01)].solutions}
    out = {}
    for Rdot in (1.0, 10.0, 100.0):
        s = ref.get(Rdot)
        if s is None:
            continue
        ahead = s.x > 0
        i_max, i_min = int(np.argmax(s.b)), int(np.argmin(np.where(ahead, s.b, np.inf)))
        out[f"Rdot={Rdot:g}"] = {
            "b(0)": front_gap(s),
            "m": s.m,
            "q": s.q,
            "dp": s.dp,
            "b_max, x": [float(s.b[i_max]), float(s.x[i_max])],
            "b_min ahead, x": [float(s.b[i_min]), float(s.x[i_min])],
            # the front condition on the profile itself (a one-sided P2 derivative of p),
            # independent of the identities q = (1 - m) Rdot, m = f1 b(0) the solver imposes
            "-b^2 p'(0+) / ((1 - f1) Rdot) - 1": s.bubble_pressure_slope()
            / ((1 - film_factor(Rdot)[0]) * Rdot)
            - 1,
        }
    return out


# ## Running it
def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fast", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("out/fig11_films"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    branches, no_film = compute(args.fast)
    write_wave_branches(args.out / "branches.csv", branches.values())
    ref = branches.get((1.0, 0.01))
    write_wave_profiles(
        args.out / "profiles.csv", [s for s in ref.solutions if s.Rdot in (1, 10, 100)]
    )
    draw(branches, args.out / "fig11_films.png")
    report = {"checks": check(branches, no_film), "profiles (C = 1, Gamma = 0.01)": {}}
    if (1.0, 0.01) in branches:
        report["profiles (C = 1, Gamma = 0.01)"] = profile_report(branches)
    report["seconds"] = time.perf_counter() - t0
    text = json.dumps(report, indent=2)
    (args.out / "report.json").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
