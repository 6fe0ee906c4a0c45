"""Fixtures of the study tests."""

from __future__ import annotations

import logging

import pytest


@pytest.fixture(autouse=True)
def restore_root_log_filters():
    """Undo what an in-process ``femcell.cli.main()`` does to logging.

    main() calls ``femcell.io.progress.quiet_compilers``, which adds a filter (records below
    WARNING dropped) to every handler of the root logger, pytest's capture handlers among them.
    Those handlers live for the whole session, so the filter would silence the INFO records a
    later test's ``caplog`` expects (tests/test_band.py). The root handlers get their filters
    back as they were before the test.
    """
    root = logging.getLogger()
    before = {handler: list(handler.filters) for handler in root.handlers}
    yield
    for handler in root.handlers:
        if handler in before:
            handler.filters[:] = before[handler]
