"""The BLAS a run records in its summary."""

from __future__ import annotations

from pathlib import Path

import pytest

from femcell.io.environment import blas_info


def test_blas_info_names_the_loaded_library():
    info = blas_info()
    assert set(info) == {"library", "version", "threads", "path"}
    assert info["path"] is not None and Path(info["path"]).exists()
    assert info["library"] in ("openblas", "reference", "mkl", "blis")
    assert (info["library"] == "openblas") == ("openblas" in info["path"])


def test_blas_threads_can_be_limited():
    """Used to pass silently whenever the limit could not be checked. Now: the limit is set
    unless threadpoolctl is missing (then said so as a skip), and the BLAS then runs one
    thread, whichever library it is (the reference BLAS has only one)."""
    import importlib.util

    from femcell.io.environment import limit_blas_threads

    limited = limit_blas_threads(1)
    assert limited == (importlib.util.find_spec("threadpoolctl") is not None)
    if not limited:
        pytest.skip("threadpoolctl missing: the thread count is OPENBLAS_NUM_THREADS's")
    assert blas_info()["threads"] == 1
