"""The grid of a phase diagram: its two axes, and which of its points are valid scenes.

``--x KEY=a:b:n`` is an :class:`Axis` of ``np.linspace(a, b, n)``. A point whose scene fails
validation (Rinit at the rim, say) has the outcome :data:`INVALID`: it is drawn, never run and
never bisected against; a grid with no valid point is refused, as a malformed axis is.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ...config.scene import Scene
from ...config.toml_io import parse_override
from ...config.validation import SceneError

__all__ = [
    "Axis",
    "INVALID",
    "parse_axis",
    "check_axes",
    "grid_points",
    "scene_errors",
    "grid_errors",
    "invalid_lines",
]

#: The outcome of a point whose scene fails validation (e.g. Rinit at the rim): never run.
INVALID = "invalid"


@dataclass(frozen=True)
class Axis:
    """One parameter of the grid: ``key`` from ``lo`` to ``hi`` in ``n`` equal steps."""

    key: str
    lo: float
    hi: float
    n: int

    @property
    def values(self) -> list[float]:
        # 12 digits: 6 + 2 k, not 7.999999999999999 (the value names a directory)
        return [float(f"{v:.12g}") for v in np.linspace(self.lo, self.hi, self.n)]

    @property
    def short(self) -> str:
        return self.key.split(".")[-1]


def parse_axis(text: str, option: str = "--x") -> Axis:
    """``KEY=a:b:n`` -> :class:`Axis`; a one-line SceneError naming the option otherwise."""
    key, sep, spec = text.partition("=")
    parts = spec.split(":")
    if not sep or not key.strip() or len(parts) != 3:
        raise SceneError(f"{option} {text!r}: expected SECTION.KEY=a:b:n, e.g. bubble.Rinit=6:18:7")
    try:
        lo, hi = (float(parse_override(f"{key}={p}")[1]) for p in parts[:2])
        n = int(parts[2])
    except (TypeError, ValueError):
        raise SceneError(
            f"{option} {text!r}: a and b must be numbers and n an integer (a:b:n)"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise SceneError(
            f"{option} {key.strip()}={spec}: need finite a < b (got a = {lo}, b = {hi})"
        )
    if not 2 <= n <= 200:
        raise SceneError(f"{option} {key.strip()}={spec}: n = {n} must be >= 2 and <= 200")
    return Axis(key.strip(), lo, hi, n)


def check_axes(x: Axis, y: Axis) -> None:
    """Refuse two axes that vary the same key."""
    if x.key == y.key:
        raise SceneError(f"--x and --y both vary {x.key}: give two different keys")


def grid_points(x: Axis, y: Axis) -> list[tuple[float, float]]:
    """The grid's points (x, y), row by row: y outer, x inner."""
    return [(xv, yv) for yv in y.values for xv in x.values]


def scene_errors(
    scene: Scene, x: Axis, y: Axis, points: Iterable[tuple[float, float]]
) -> dict[tuple[float, float], str]:
    """The points of ``points`` whose scene fails validation, each with the one-line reason
    (the SceneError's message); the valid points are not in the result."""
    errors = {}
    for xv, yv in points:
        try:
            scene.replace({x.key: xv, y.key: yv})
        except SceneError as exc:
            errors[(xv, yv)] = str(exc)
    return errors


def grid_errors(scene: Scene, x: Axis, y: Axis) -> dict[tuple[float, float], str]:
    """:func:`scene_errors` of every grid point.

    Raises:
        SceneError: every grid point is invalid (nothing to draw).
    """
    grid = grid_points(x, y)
    errors = scene_errors(scene, x, y, grid)
    if len(errors) == len(grid):
        raise SceneError(
            f"every grid point is invalid: {'; '.join(dict.fromkeys(errors.values()))}"
        )
    return errors


def invalid_lines(errors: dict[tuple[float, float], str]) -> list[str]:
    """One line per distinct reason: how many points it made invalid, and the reason."""
    counts: dict[str, int] = {}
    for reason in errors.values():
        counts[reason] = counts.get(reason, 0) + 1
    return [f"{n} point(s) invalid: {reason}" for reason, n in counts.items()]
