"""What a stability analysis returns: :class:`StabilityResult`, its JSON and CSV."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["CSV_COLUMNS", "MODELS", "StabilityResult"]

#: The three models, in the order the picture draws them.
MODELS = ("full", "reduced", "rigid")
#: Columns of ``stability.csv``.
CSV_COLUMNS = ("model", "t", "R", "n", "sigma", "ln_amplification")


def _number(x):
    """A float for JSON/CSV, None for a value that does not exist (never NaN or inf)."""
    if x is None:
        return None
    x = float(getattr(x, "real", x))
    return x if math.isfinite(x) else None


@dataclass
class StabilityResult:
    """Growth rates sigma_n (frozen base, see docs/theory/stability.md) of one model.

    Attributes:
        model: "full" (the soft slab linearised), "reduced" (the travelling-wave front laws on
            a rigid outer region) or "rigid" (the classical Hele-Shaw cell, closed form).
        R, Rdot, t: the base front at each requested radius (this model's own base).
        n: the modes.
        sigma: sigma[i][j] for R[i], n[j]; None where the model is ill-posed (reduced).
        amplification: ln(zeta(t) / zeta(t0)) like sigma, integrated along the base run from
            the first radius (None when not computed or undefined).
        notes: what the model found beyond the numbers (e.g. the reduced model's critical mode).
        scene: the scene's name.
    """

    model: str
    R: list[float]
    Rdot: list[float]
    t: list[float]
    n: list[int]
    sigma: list[list[float | None]]
    amplification: list[list[float | None]] | None = None
    notes: dict = field(default_factory=dict)
    scene: str = ""

    def as_dict(self) -> dict:
        """The JSON the command prints: R, Rdot, t, n, sigma, model."""
        return {
            "R": [float(r) for r in self.R],
            "Rdot": [float(v) for v in self.Rdot],
            "t": [float(v) for v in self.t],
            "n": [int(k) for k in self.n],
            "sigma": [[_number(s) for s in row] for row in self.sigma],
            "model": self.model,
        }

    def to_json(self) -> str:
        return json.dumps(self.as_dict())

    def rows(self) -> list[dict]:
        """One row per (R, n): the CSV's columns."""
        out = []
        for i, R in enumerate(self.R):
            for j, n in enumerate(self.n):
                amp = None if self.amplification is None else self.amplification[i][j]
                out.append(
                    dict(
                        model=self.model, t=float(self.t[i]), R=float(R), n=int(n),
                        sigma=_number(self.sigma[i][j]), ln_amplification=_number(amp),
                    )
                )  # fmt: skip
        return out

    def sigma_of(self, i: int) -> list[float]:
        """The growth rates at R[i] with None as NaN (for plotting)."""
        return [float("nan") if s is None else float(getattr(s, "real", s)) for s in self.sigma[i]]


def write_csv(path: str | Path, results: list[StabilityResult]) -> Path:
    """``stability.csv``: the rows of every result (an empty field where a value does not
    exist: an ill-posed reduced mode, an amplification not computed)."""
    path = Path(path)
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for result in results:
            for row in result.rows():
                writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    return path
