"""The BLAS a run records in its summary, and the one-thread limit a run sets."""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from pathlib import Path

import pytest

from femcell.io.environment import blas_info, limit_blas_threads


def test_blas_info_names_the_loaded_library():
    info = blas_info()
    assert set(info) == {"library", "version", "threads", "path"}
    assert info["path"] is not None and Path(info["path"]).exists()
    assert info["library"] in ("openblas", "reference", "mkl", "blis")
    assert (info["library"] == "openblas") == ("openblas" in info["path"])


def mapped_openblas() -> ctypes.CDLL:
    """The OpenBLAS this process runs on, found in its memory map (not through threadpoolctl,
    which does the limiting under test). The set-up makes it the BLAS: the Makefile installs
    libopenblas0-pthread and its ``blas`` target checks the libblas.so.3 alternative."""
    import numpy  # noqa: F401 (loads the BLAS)

    maps = Path("/proc/self/maps").read_text().split()
    found = sorted({p for p in maps if Path(p).name.startswith("libopenblas")})
    assert found, "this process runs no OpenBLAS: `make setup` installs it (see `make blas`)"
    return ctypes.CDLL(found[0])


def check_limit(limit: Callable[[int], bool]) -> None:
    """``limit(1)`` takes OpenBLAS from two threads to one, as OpenBLAS itself reports; and
    what summary.json records (blas_info) says one. The count is restored afterwards."""
    openblas = mapped_openblas()
    before = openblas.openblas_get_num_threads()
    openblas.openblas_set_num_threads(2)
    try:
        assert openblas.openblas_get_num_threads() == 2, "OpenBLAS would not take 2 threads"
        assert limit(1), "limit_blas_threads needs threadpoolctl: `make setup` installs it"
        threads = openblas.openblas_get_num_threads()
        assert threads == 1, f"the BLAS limit left OpenBLAS on {threads} threads"
        assert blas_info()["threads"] == 1
    finally:
        openblas.openblas_set_num_threads(before)


def test_blas_threads_can_be_limited():
    """Used to pass silently without OpenBLAS or threadpoolctl (both part of the set-up), and
    then to skip without threadpoolctl. Now the limit must act, seen from OpenBLAS's own
    openblas_get_num_threads, starting from two threads so that a limit that does nothing
    fails."""
    check_limit(limit_blas_threads)


def test_the_thread_check_fails_when_the_limit_does_nothing():
    with pytest.raises(AssertionError, match="left OpenBLAS on 2 threads"):
        check_limit(lambda n: True)
    with pytest.raises(AssertionError, match="needs threadpoolctl"):
        check_limit(lambda n: False)
