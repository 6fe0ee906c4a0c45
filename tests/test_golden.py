"""Golden series: every bundled scene at h_surface = 0.2 reproduces its stored series.

The files in ``tests/golden/`` were written by ``tests/golden/make_golden.py`` before the
core-structure refactor; a refactor must change no number, so every accepted step (its time,
step size, Newton count and the recorded scalars) must match to 1e-10 relative. A column is
compared relative to its largest magnitude (R, p_b, ... change sign or pass through zero).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).resolve().parent / "golden"
sys.path.insert(0, str(GOLDEN))

from make_golden import COLUMNS, golden_series  # noqa: E402

SCENES = sorted(p.stem for p in GOLDEN.glob("*.csv"))
RTOL = 1e-10


def test_every_bundled_scene_has_a_golden_file():
    import femcell

    assert SCENES == femcell.bundled_scenes()


@pytest.mark.parametrize("name", SCENES)
def test_series_reproduces_golden(name):
    stored = np.loadtxt(GOLDEN / f"{name}.csv", delimiter=",", ndmin=2)
    series, _ = golden_series(name)
    new = np.column_stack([series[k] for k in COLUMNS])
    assert new.shape == stored.shape, f"{name}: {len(new)} steps, golden {len(stored)}"
    for j, key in enumerate(COLUMNS):
        scale = max(np.max(np.abs(stored[:, j])), 1e-300)
        err = np.max(np.abs(new[:, j] - stored[:, j])) / scale
        assert err <= RTOL, f"{name}.{key}: relative difference {err:.3g}"
