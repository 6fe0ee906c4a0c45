"""The stability picture: sigma_n against n at each R for the three models, and the most
unstable and neutral modes against R."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .result import MODELS, StabilityResult

__all__ = ["characteristic_modes", "plot_stability"]

_STYLE = {
    "full": dict(ls="-", marker="o", label="soft slab (full)"),
    "reduced": dict(ls="--", marker="s", label="front laws (reduced)"),
    "rigid": dict(ls=":", marker="^", label="rigid cell"),
}


def characteristic_modes(result: StabilityResult) -> tuple[list, list]:
    """(most unstable n, neutral n) at each R: the mode of largest sigma among those computed
    (None if none is defined), and where sigma first falls through zero past it, interpolated
    linearly in n (None when it stays positive, or is undefined, over the modes computed)."""
    n = np.array(result.n, dtype=float)
    most, neutral = [], []
    for i in range(len(result.R)):
        s = np.array(result.sigma_of(i))
        ok = np.isfinite(s)
        if not ok.any():
            most.append(None)
            neutral.append(None)
            continue
        k = int(np.nanargmax(np.where(ok, s, -np.inf)))
        most.append(float(n[k]))
        cross = None
        for a in range(k, len(n) - 1):
            if ok[a] and ok[a + 1] and s[a] > 0 >= s[a + 1]:
                cross = float(n[a] + (n[a + 1] - n[a]) * s[a] / (s[a] - s[a + 1]))
                break
        neutral.append(cross)
    return most, neutral


def plot_stability(results: dict[str, StabilityResult], path: str | Path, title: str = ""):
    """Write the picture to ``path`` (PNG); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [1.4, 1]})
    first = next(iter(results.values()))
    colors = plt.cm.viridis(np.linspace(0.0, 0.85, len(first.R)))
    for model in MODELS:
        result = results.get(model)
        if result is None:
            continue
        style = _STYLE[model]
        for i in range(len(result.R)):
            ax.plot(result.n, result.sigma_of(i), color=colors[i], ls=style["ls"],
                    marker=style["marker"], ms=4)  # fmt: skip
        most, neutral = characteristic_modes(result)
        _modes_panel(bx, result.R, most, neutral, style)
    _legends(ax, first.R, colors)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("azimuthal mode n")
    ax.set_ylabel(r"frozen-base growth rate $\sigma_n$")
    reduced = results.get("reduced")
    if reduced is not None and any(s is None for row in reduced.sigma for s in row):
        ax.text(0.02, 0.97, "front laws ill-posed where their curve is missing\n"
                r"($q_{front}' + K_n\,\Delta p_{front}' \leq 0$)", transform=ax.transAxes,
                va="top", fontsize=8, color="0.3")  # fmt: skip
    bx.set_xlabel("front radius R")
    bx.set_ylabel("mode n")
    bx.set_title("most unstable (filled) and neutral (open) modes", fontsize=10)
    bx.set_ylim(min(first.n) - 0.5, max(first.n) + 0.5)
    bx.legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _modes_panel(bx, R, most, neutral, style) -> None:
    ok = [m is not None for m in most]
    bx.plot(np.array(R)[ok], np.array([m for m in most if m is not None]), ls=style["ls"],
            marker=style["marker"], color="k", label=style["label"])  # fmt: skip
    cross = [(r, c) for r, c in zip(R, neutral) if c is not None]
    if cross:
        r, c = zip(*cross)
        bx.plot(r, c, ls=style["ls"], marker=style["marker"], mfc="none", color="tab:red")


def _legends(ax, R, colors) -> None:
    from matplotlib.lines import Line2D

    lines = [Line2D([], [], color="k", ls=_STYLE[m]["ls"], marker=_STYLE[m]["marker"])
             for m in MODELS]  # fmt: skip
    first = ax.legend(lines, [_STYLE[m]["label"] for m in MODELS], fontsize=8, loc="lower right")
    ax.add_artist(first)
    ax.legend([Line2D([], [], color=c, lw=2) for c in colors], [f"R = {r:g}" for r in R],
              fontsize=8, loc="center right")  # fmt: skip
