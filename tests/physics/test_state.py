"""The named coupled state and its layout: names map to positions, round trips are exact."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from femcell.physics.state import (
    SCALAR_NAMES,
    CoupledState,
    Scalars,
    StateLayout,
    scalar_index,
)


def test_layout_places_each_scalar_after_the_pressure():
    layout = StateLayout(7)
    assert layout.size == 7 + len(SCALAR_NAMES)
    s = Scalars(R=1.5, Rdot=-0.25, p_b=3.0, Q=4.5, dp=0.125)
    y = layout.pack(np.arange(7.0), s)
    np.testing.assert_array_equal(layout.pressure(y), np.arange(7.0))
    for name in SCALAR_NAMES:
        assert y[layout.index(name)] == getattr(s, name)
        assert layout.index(name) == 7 + scalar_index(name)
        assert layout.value(y, name) == getattr(s, name)
    assert layout.scalars(y) == s


def test_state_round_trips_through_the_vector():
    layout = StateLayout(4)
    rng = np.random.default_rng(1)
    y = rng.standard_normal(layout.size)
    w = rng.standard_normal(4)
    state = layout.state(y, 0.5, w)
    assert isinstance(state, CoupledState)
    np.testing.assert_array_equal(layout.vector(state), y)
    assert state.R == y[layout.index("R")] and state.dp == y[layout.index("dp")]
    assert state.Rdot == y[layout.index("Rdot")]
    assert state.p_b == y[layout.index("p_b")] and state.Q == y[layout.index("Q")]
    y[0] = 99.0  # the state holds a copy
    assert state.p[0] != 99.0


def test_scalars_are_frozen_and_checked():
    s = Scalars(R=2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.R = 3.0
    assert s.replace(Q=1.0) == Scalars(R=2.0, Q=1.0)
    np.testing.assert_array_equal(Scalars.from_array(s.to_array()).to_array(), s.to_array())
    with pytest.raises(ValueError, match="scalars"):
        Scalars.from_array([1.0, 2.0])
