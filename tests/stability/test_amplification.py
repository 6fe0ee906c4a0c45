"""The cumulative amplification along the run against the frozen-base growth rates."""

from __future__ import annotations

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.stability.api import stability


@pytest.mark.slow
def test_amplification_follows_the_frozen_rate_where_the_base_is_slow():
    """Without surface tension, from R = 5 to 10 (two-phase at h 0.2): the integrated
    ln(zeta(t) / zeta(t0)) and the integral of the frozen sigma_n agree to 5% for n = 2, 8
    (docs/theory/stability.md section 4.7), and the amplitude grows monotonically."""
    scene = load_scene("two-phase", ["numerics.h_surface=0.2"])
    radii = [5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
    r = stability(scene, [2, 8], R=radii, amplification=True)
    sigma, t = np.array(r.sigma), np.array(r.t)
    integral = np.cumsum(0.5 * (sigma[1:] + sigma[:-1]) * np.diff(t)[:, None], axis=0)
    amplification = np.array(r.amplification)[1:]
    assert np.all(np.diff(np.array(r.amplification), axis=0) > 0)
    assert np.max(np.abs(amplification - integral) / integral) < 0.05
