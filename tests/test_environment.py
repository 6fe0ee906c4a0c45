"""The BLAS a run records in its summary."""

from __future__ import annotations

from pathlib import Path

from femcell.io.environment import blas_info


def test_blas_info_names_the_loaded_library():
    info = blas_info()
    assert set(info) == {"library", "version", "threads", "path"}
    assert info["path"] is not None and Path(info["path"]).exists()
    assert info["library"] in ("openblas", "reference", "mkl", "blis")
    assert (info["library"] == "openblas") == ("openblas" in info["path"])


def test_blas_threads_can_be_limited():
    from femcell.io.environment import limit_blas_threads

    if limit_blas_threads(1) and blas_info()["library"] == "openblas":
        assert blas_info()["threads"] == 1
