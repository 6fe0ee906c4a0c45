"""The stability picture: sigma_n against n at each R for the three models, and the most
unstable and neutral modes against R.

Left: sigma_n scaled by the base's own rate Rdot / R (Paterson's rigid value without surface
tension in an unbounded cell is then n - 1, for every R), one colour per R, one line style per
model; the reduced model's ill-posed modes have no point, and values beyond the frame are
drawn on its top edge. Right: the most unstable mode (filled) and the neutral mode (open) of
each model against R, among the modes computed; a mode at the edge of that range means "this
one or beyond" (drawn with a triangle at the edge). For the closed-form models (rigid, reduced)
the same is also read on a wide range of n (thin lines), with the reduced model's critical
mode n*, above which it is ill-posed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .result import MODELS, StabilityResult, write_csv

__all__ = ["characteristic_modes", "closed_form_curves", "plot_stability", "save_stability"]

_STYLE = {
    "full": dict(ls="-", marker="o", label="soft slab (full)"),
    "reduced": dict(ls="--", marker="s", label="front laws (reduced)"),
    "rigid": dict(ls=":", marker="^", label="rigid cell"),
}


def characteristic_modes(n, sigma) -> tuple[float | None, float | None]:
    """(most unstable n, neutral n) of one row of growth rates: the mode of largest sigma
    (None if none is defined), and where sigma first falls through zero past it, linear in n
    (None when it stays positive, or is undefined, over the modes given)."""
    n = np.asarray(n, dtype=float)
    s = np.array([np.nan if v is None else float(np.real(v)) for v in sigma])
    ok = np.isfinite(s)
    if not ok.any():
        return None, None
    k = int(np.argmax(np.where(ok, s, -np.inf)))
    for a in range(k, len(n) - 1):
        if ok[a] and ok[a + 1] and s[a] > 0 >= s[a + 1]:
            return float(n[k]), float(n[a] + (n[a + 1] - n[a]) * s[a] / (s[a] - s[a + 1]))
    return float(n[k]), None


def closed_form_curves(results: dict[str, StabilityResult], scene, n_max: int = 400) -> dict:
    """The ``wide`` argument of :func:`plot_stability`: the rigid and reduced closed forms on
    n = 1..n_max at each of their base states (the reduced one from its slopes in
    ``notes``)."""
    from .reduced import reduced_growth_rate, well_posed
    from .rigid import rigid_growth_rate

    n = np.arange(1, n_max + 1)
    b, Rout, out = scene.bubble, scene.cell.Rout, {}
    if "rigid" in results:
        rig = results["rigid"]
        out["rigid"] = lambda i: (n, rigid_growth_rate(n, rig.R[i], rig.Rdot[i], Rout, b.Gamma,
                                                       b.C, b.H), None)  # fmt: skip
    red = results.get("reduced")
    if red is not None and "slopes" in red.notes:

        def reduced(i):
            q0, dq, ddp = red.notes["slopes"][i]
            critical = well_posed(n, red.R[i], Rout, dq, ddp)[1]
            sigma = reduced_growth_rate(n, red.R[i], Rout, q0, dq, ddp, b.H)
            return n, sigma, critical if np.isfinite(critical) else None

        out["reduced"] = reduced
    return out


def save_stability(
    out: str | Path, scene, results: dict[str, StabilityResult], title: str | None = None
) -> list[Path]:
    """Write what ``femcell stability --out DIR`` writes for the three models' ``results``
    (model name -> result, all three): ``stability.csv``, ``stability_notes.json`` (the
    reduced model's critical modes and slopes) and ``stability.png``. Returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    csv = write_csv(out / "stability.csv", [results[m] for m in MODELS])
    notes = out / "stability_notes.json"
    notes.write_text(json.dumps({m: r.notes for m, r in results.items() if r.notes}, indent=1))
    wide = closed_form_curves(results, scene)
    title = (scene.name or "") if title is None else title
    png = plot_stability(results, out / "stability.png", title=title, wide=wide)
    return [Path(csv), notes, Path(png)]


def plot_stability(results: dict[str, StabilityResult], path: str | Path, title: str = "",
                   wide=None) -> Path:  # fmt: skip
    """Write the picture to ``path`` (PNG); ``wide`` maps a closed-form model's name to a
    function (R index -> (n, sigma) on a wide range of n) for the thin lines. Returns path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1.3, 1]})
    first = next(iter(results.values()))
    colors = plt.cm.viridis(np.linspace(0.0, 0.85, len(first.R)))
    top = _top(results)
    for model in MODELS:
        if model in results:
            _rates(ax, results[model], colors, top, _STYLE[model])
            _modes(bx, results[model], _STYLE[model])
    for model, curve in (wide or {}).items():
        _wide_modes(bx, first.R, curve, _STYLE[model], model)
    _legends(ax, first.R, colors)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_ylim(min(ax.get_ylim()[0], 0.0), top)
    ax.set_xlabel("azimuthal mode n")
    ax.set_ylabel(r"$\sigma_n\,R/\dot R$   (rigid, no H, $R_{out}\to\infty$: $n-1$)")
    ax.set_title("frozen-base growth rates", fontsize=10)
    if "reduced" in results and any(s is None for row in results["reduced"].sigma for s in row):
        ax.text(0.98, 0.03, "front laws: no point where ill-posed, "
                r"$q_{front}' + K_n\,\Delta p_{front}' \leq 0$;" "\n"
                r"$\blacktriangle$ on the top edge: beyond the frame", transform=ax.transAxes,
                ha="right", va="bottom", fontsize=8, color="0.3")  # fmt: skip
    bx.set_xlabel("front radius R")
    bx.set_ylabel("mode n")
    bx.set_title("most unstable (filled) and neutral (open) modes", fontsize=10)
    bx.set_ylim(0.0, 1.15 * _highest(bx, max(first.n)))
    bx.legend(fontsize=7, loc="upper left")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _scaled(result: StabilityResult, i: int) -> np.ndarray:
    return np.array(result.sigma_of(i)) * result.R[i] / result.Rdot[i]


def _top(results) -> float:
    """The frame's top: 1.25 times the largest scaled rate of the full and rigid models."""
    values = [_scaled(r, i) for m, r in results.items() if m != "reduced" for i in range(len(r.R))]
    values = np.concatenate(values) if values else np.array([1.0])
    return 1.25 * float(np.nanmax(values))


def _rates(ax, result, colors, top, style) -> None:
    for i in range(len(result.R)):
        y = _scaled(result, i)
        ax.plot(result.n, np.minimum(y, top), color=colors[i], ls=style["ls"],
                marker=style["marker"], ms=4)  # fmt: skip
        off = y > top
        if off.any():
            ax.plot(np.array(result.n)[off], np.full(off.sum(), top), ls="none", marker="^",
                    color=colors[i], ms=8, clip_on=False)  # fmt: skip


def _modes(bx, result, style) -> None:
    R = np.array(result.R)
    pairs = [characteristic_modes(result.n, row) for row in result.sigma]
    most = np.array([np.nan if m is None else m for m, _ in pairs])
    neutral = np.array([np.nan if c is None else c for _, c in pairs])
    bx.plot(R, most, ls=style["ls"], marker=style["marker"], color="k", label=style["label"])
    bx.plot(R, neutral, ls=style["ls"], marker=style["marker"], mfc="none", color="tab:red")
    edge = most == max(result.n)
    bx.plot(R[edge], most[edge], ls="none", marker=6, ms=12, color="0.4")


def _wide_modes(bx, R, curve, style, model) -> None:
    most, neutral, critical = [], [], []
    for i in range(len(R)):
        n, sigma, n_star = curve(i)
        m, c = characteristic_modes(n, sigma)
        most.append(np.nan if m is None or m == n[-1] else m)  # at the edge: no maximum
        neutral.append(np.nan if c is None else c)
        critical.append(np.nan if n_star is None else n_star)
    bx.plot(R, most, ls=style["ls"], lw=0.8, color="0.5", label=f"{model}, any n: most unstable")
    bx.plot(R, neutral, ls=style["ls"], lw=0.8, color="tab:red", label=f"{model}, any n: neutral")
    if np.isfinite(critical).any():
        bx.plot(R, critical, ls="-.", lw=1.2, color="tab:purple", label="reduced ill-posed above")


def _highest(bx, n_max: int) -> float:
    """The largest finite mode drawn in the right panel (at least the largest computed)."""
    values = [n_max]
    for line in bx.get_lines():
        y = np.asarray(line.get_ydata(), dtype=float)
        if np.isfinite(y).any():
            values.append(float(np.nanmax(y)))
    return max(values)


def _legends(ax, R, colors) -> None:
    from matplotlib.lines import Line2D

    lines = [Line2D([], [], color="k", ls=_STYLE[m]["ls"], marker=_STYLE[m]["marker"])
             for m in MODELS]  # fmt: skip
    first = ax.legend(lines, [_STYLE[m]["label"] for m in MODELS], fontsize=8, loc="upper left")
    ax.add_artist(first)
    ax.legend([Line2D([], [], color=c, lw=2) for c in colors], [f"R = {r:g}" for r in R],
              fontsize=8, loc="upper left", bbox_to_anchor=(0.0, 0.8))  # fmt: skip
