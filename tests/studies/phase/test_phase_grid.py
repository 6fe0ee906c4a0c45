"""The grid of a phase diagram: its axes (femcell.studies.phase.grid)."""

from __future__ import annotations

import pytest

from femcell.config.validation import SceneError
from femcell.studies.phase import (
    parse_axis,
)


@pytest.mark.parametrize(
    "spec, words",
    [
        ("bubble.Rinit", "expected SECTION.KEY=a:b:n"),
        ("bubble.Rinit=1:2", "expected SECTION.KEY=a:b:n"),
        ("bubble.Rinit=a:2:3", "must be numbers"),
        ("bubble.Rinit=1:2:x", "must be numbers"),
        ("bubble.Rinit=3:2:3", "need finite a < b"),
        ("bubble.Rinit=1:2:1", "n = 1"),
    ],
)
def test_parse_axis_rejects_bad_ranges(spec, words):
    with pytest.raises(SceneError, match=words):
        parse_axis(spec)
