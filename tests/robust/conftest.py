"""Attach each property test's count of drawn inputs to its report (see drawn.py)."""

from __future__ import annotations

import drawn
import pytest


@pytest.fixture(autouse=True)
def _count_drawn_inputs(request):
    drawn.CURRENT[0] = request.node.nodeid
    yield
    n = drawn.COUNTS.pop(request.node.nodeid, 0)
    if n:
        request.node.user_properties.append(("drawn_inputs", n))
