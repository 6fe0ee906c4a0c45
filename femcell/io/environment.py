"""Which BLAS/LAPACK the process runs on (recorded in summary.json).

numpy's ``show_config()`` shows what numpy was *built* against (Debian's plain ``blas``), not
what the dynamic linker loaded through the libblas.so.3 alternative. threadpoolctl (Debian's
python3-threadpoolctl) inspects the loaded libraries and knows OpenBLAS, MKL and BLIS with
their thread counts; without it, or for the reference BLAS it does not recognise, the
library is read from the process's memory map.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["blas_info", "limit_blas_threads"]


def _mapped_blas() -> str | None:
    """Path of the loaded libblas/libopenblas shared object (Linux), else None."""
    try:
        lines = Path("/proc/self/maps").read_text().splitlines()
    except OSError:
        return None
    for line in lines:
        path = line.split()[-1] if line.split() else ""
        name = Path(path).name
        if name.startswith(("libopenblas", "libblas", "libmkl_rt", "libblis")):
            return str(Path(path).resolve())
    return None


def blas_info() -> dict:
    """{"library", "version", "threads", "path"} of the BLAS in use (None where unknown)."""
    import numpy  # noqa: F401 (loads the BLAS)

    try:
        from threadpoolctl import threadpool_info

        pools = [p for p in threadpool_info() if p.get("user_api") == "blas"]
    except ImportError:
        pools = []
    if pools:
        p = pools[0]
        return dict(
            library=p.get("internal_api"),
            version=p.get("version"),
            threads=p.get("num_threads"),
            path=p.get("filepath"),
        )
    path = _mapped_blas()
    library = None
    if path is not None:
        library = "openblas" if "openblas" in path else "reference" if "/blas/" in path else None
    return dict(
        library=library, version=None, threads=1 if library == "reference" else None, path=path
    )


def limit_blas_threads(n: int) -> bool:
    """Limit the BLAS to n threads (under MPI one per rank: 2 ranks x 2 threads on 2 cores
    oversubscribe). Returns False when threadpoolctl is missing (the limit is then the
    environment's, OPENBLAS_NUM_THREADS)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return False
    threadpool_limits(limits=n, user_api="blas")
    return True
