"""How many inputs the property tests draw in a run (hypothesis calls a test once per input).

Each property test calls :func:`count` once per drawn input; ``conftest.py`` here attaches the
test's total to its report (``drawn_inputs``), and ``tests/conftest.py`` prints the sum at the
end of the session (also under pytest-xdist: the reports travel to the controller).
"""

from __future__ import annotations

import collections

COUNTS: collections.Counter[str] = collections.Counter()
CURRENT = ["?"]  # the running test's node id (set by the conftest fixture)


def count() -> None:
    """One more input drawn by the running test."""
    COUNTS[CURRENT[0]] += 1
