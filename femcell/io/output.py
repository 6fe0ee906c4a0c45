"""What a run writes into its directory (read it back with :mod:`femcell.io.results`).

* ``series.csv``: ``t,R,Rdot,p_b,Q,b_min,r_bmin``, one row per accepted step.
* ``diagnostics.csv``: ``t,dt,newton_its,volume_error,Q_out`` plus the caller's extra columns.
* ``profiles.h5``: ``r`` (N,); growing ``t`` (n,), ``b``, ``p``, ``w`` (n, N) and, two-phase,
  ``R`` (n,), ``m`` (n, N); attributes ``scene`` (JSON), ``femcell_version``, ``two_phase``.
* ``fields.xdmf`` (+ ``.h5``, P2), ``fields_p1.xdmf`` (+ ``.h5``, P1 vertices): ``displacement``
  and ``solid_pressure`` over time, one grid per time; ``fields_final.vtu`` (+ ``.pvd``): the
  last state. The field files are written by :mod:`femcell.io.fields`.
* ``summary.json``: outcome ("running" while the run lives), t_final, steps, wall_s, scene, ...
  Written by :func:`to_json`: JSON has no infinity, so ``inf`` (``injection.p_a`` of the
  incompressible laws) is the number ``1e999`` and ``-inf`` is ``-1e999``, which JSON parsers
  (Python's ``json``, JavaScript's ``JSON.parse``) read back as infinities; NaN is ``null``.
* ``scene.toml``: the run's scene, canonical (:mod:`femcell.io.rundir`); a resume must match it.
* ``checkpoint.npz``: the caller's restart state plus ``scene_hash`` (:mod:`femcell.io.rundir`).

Numbers are written with ``repr`` (exact round trip), never NaN or inf, by rank 0 only (the
fields: collectively). A run killed at any moment leaves readable files: each CSV row is one
``write`` (a failed one is cut back, so a full disk leaves no partial row in either file), the
HDF5 and XDMF files are closed after every append and are only appended to when the disk has
room for the append (a write that fails inside HDF5 would corrupt the file), JSON and NPZ are
replaced atomically (``summary.json`` is overwritten in place if the disk is too full for a
copy). A write that fails raises :class:`OutputError` ("no space left on device writing ...");
after it the writer writes nothing but the final summary.

The safe writes themselves are :mod:`femcell.io.durable`'s; what the writer is given per step
(:class:`StepRecord`, :class:`Profile`) is the step engine's (:mod:`femcell.stepping.observers`),
written by the observer of :mod:`femcell.io.recorder`. ``load_checkpoint``, ``StepRecord``,
``Profile``, ``OutputError`` and ``to_json`` are re-exported here.
"""

from __future__ import annotations

import datetime
import errno
import io
import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from mpi4py import MPI

from femcell import __version__
from femcell.config.scene import Scene
from femcell.config.units import si_summary
from femcell.io.csv_rows import FINALS, final_values, start_csv
from femcell.io.durable import (
    OutputError,
    RowFiles,
    ensure_space,
    h5_errors,
    overwrite_in_place,
    replace_atomically,
)
from femcell.io.fields import append_run_fields, gather_fields, prune_run_fields, write_final_vtu
from femcell.io.jsonio import to_json
from femcell.io.results import SERIES_COLUMNS, complete_rows, load_checkpoint, read_csv
from femcell.io.rundir import KEPT_ROWS, SCENE_FILE, RunScene, clear_run_dir
from femcell.stepping.observers import Profile, StepRecord

if TYPE_CHECKING:  # h5py loads when profiles.h5 is first written
    import h5py

__all__ = [
    "DIAGNOSTICS_COLUMNS",
    "OUTCOMES",
    "OutputError",  # re-exported from femcell.io.durable
    "SERIES_COLUMNS",  # re-exported from femcell.io.results
    "Profile",  # re-exported from femcell.stepping.observers
    "RunWriter",
    "StepRecord",  # re-exported from femcell.stepping.observers
    "load_checkpoint",  # re-exported from femcell.io.results
    "to_json",  # re-exported from femcell.io.jsonio
]

DIAGNOSTICS_COLUMNS = ("t", "dt", "newton_its", "volume_error", "Q_out")
OUTCOMES = ("escaped", "diverged", "choked", "pinched", "steady", "t_end", "interrupted", "failed")


def _finite(what: str, value: Any) -> None:
    if not np.all(np.isfinite(np.asarray(value, dtype=float))):
        raise ValueError(f"{what} is not finite: {value!r}")


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


class RunWriter:
    """Writes a run's results into ``out_dir`` (formats: see the module docstring).

    Every rank calls every method with the same (replicated) data; rank 0 writes, and an error
    on rank 0 is raised on all ranks. ``write_fields`` and ``write_final_fields`` are collective
    over the mesh communicator. As a context manager, an exception escaping the ``with`` block
    finishes the run with outcome "failed" and the error message.

    Args:
        out_dir: The run directory (created if missing).
        comm: The communicator of the run (None: COMM_WORLD).
        scene: The run's scene: a :class:`~femcell.config.scene.Scene`, or its
            :class:`~femcell.io.rundir.RunScene` (the forms a run directory records, made once).
        r_nodes: Radii of the N bottom nodes the profiles live on.
        two_phase: Whether the run has a front (R, Rdot, m).
        diagnostics_extra: Names of extra ``diagnostics.csv`` columns (``StepRecord.extra``).
        resume: Continue an earlier run's files: rows and profiles with t > t_resume are dropped,
            so are fields written after t_resume; new output is appended.
        t_resume: The checkpoint's time; default ``load_checkpoint(out_dir)["t"]``, else keep all.
        kept_rows: Resuming: the checkpoint's copy of the rows up to it, by CSV file name
            (``checkpoint.npz``'s ``rows_series`` and ``rows_diagnostics``); the CSVs are
            rewritten from it (whatever the files hold), else cut back to ``t_resume``.
    """

    def __init__(
        self,
        out_dir: str | Path,
        comm: MPI.Comm | None,
        scene: Scene | RunScene,
        r_nodes: np.ndarray,
        two_phase: bool,
        diagnostics_extra: Sequence[str] = (),
        resume: bool = False,
        t_resume: float | None = None,
        kept_rows: Mapping[str, np.ndarray] | None = None,
    ):
        self.dir = Path(out_dir)
        self.comm = MPI.COMM_WORLD if comm is None else comm
        if isinstance(scene, Scene):
            scene = RunScene.of(scene)
        if not isinstance(scene, RunScene):
            raise TypeError(f"scene must be a Scene or a RunScene, got {type(scene).__name__}")
        self.scene = scene.data  # the JSON-ready dict of summary.json and profiles.h5
        self.scene_toml, self.scene_hash = scene.toml, scene.hash
        self.r = np.array(r_nodes, dtype=float)
        if self.r.ndim != 1 or self.r.size < 2 or not np.all(np.isfinite(self.r)):
            raise ValueError(f"r_nodes must be a 1-D array of finite radii, got {self.r!r}")
        self.two_phase = bool(two_phase)
        self.extra = tuple(map(str, diagnostics_extra))
        columns = (*DIAGNOSTICS_COLUMNS, *self.extra)
        bad = [c for c in self.extra if not c or set(c) & set(',"\n') or columns.count(c) > 1]
        if bad:
            raise ValueError(f"diagnostics_extra: bad or duplicate column names {bad}")
        self.steps, self.t_last, self._fields_t = 0, None, None  # _fields_t: last XDMF time
        self._t0, self._started, self._finished = time.perf_counter(), _now(), False
        self._files: RowFiles | None = None
        self._broken: OutputError | None = None  # the first failed write: nothing more is tried
        self._writing = False  # rank 0 is inside a write (a second signal waits for its end)
        self._after_write = None  # what abandon() deferred to the end of that write
        self._kept = dict(kept_rows or {}) if resume else {}
        self._rows: dict[str, list] = {"series.csv": [], "diagnostics.csv": []}  # as written
        if resume and t_resume is None and (self.dir / "checkpoint.npz").is_file():
            t_resume = load_checkpoint(self.dir).get("t")
        self.t_resume = (math.inf if t_resume is None else float(t_resume)) if resume else None
        self._on_root(self._open)
        state = (self.steps, self.t_last, self._fields_t)
        self.steps, self.t_last, self._fields_t = self.comm.bcast(state, root=0)

    @property
    def broken(self) -> bool:
        """Whether a write failed (after which the writer writes only the final summary)."""
        return self._broken is not None

    def _on_root(self, fn) -> None:
        """Run fn on rank 0; its exception is raised on every rank, so no rank waits forever.
        After an OutputError nothing more is written (the writer is broken)."""
        if self._broken is not None:
            raise self._broken
        error = None
        if self.comm.rank == 0:
            self._writing = True
            try:
                fn()
            except Exception as exc:
                error = exc
            finally:
                self._writing = False
                if self._after_write is not None:  # a second signal came during the write
                    self._after_write()  # ends the process
        if self.comm.size > 1:
            kind = None if error is None else isinstance(error, OutputError)
            kind, msg = self.comm.bcast((kind, None if error is None else str(error)))
            if error is None and msg is not None:
                error = OutputError(errno.EIO, msg) if kind else OSError(f"rank 0: {msg}")
        if isinstance(error, OutputError):
            self._broken = error
        if error is not None:
            raise error

    def _open(self) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        if self.t_resume is None:  # a new run: no stale checkpoint or fields of an older one
            clear_run_dir(self.dir)
        t_res = self.t_resume
        csvs = {
            "series.csv": SERIES_COLUMNS,
            "diagnostics.csv": (*DIAGNOSTICS_COLUMNS, *self.extra),
        }
        for name, columns in csvs.items():  # refuse a mismatched resume before changing a file
            path = self.dir / name
            kept = self._kept.get(name)
            if kept is not None and np.shape(kept)[1:] != (len(columns),):
                raise ValueError(
                    f"checkpoint's copy of {name} does not have {len(columns)} columns"
                )
            if kept is not None:
                continue  # rewritten from the checkpoint: the file's header does not matter
            header = complete_rows(path, False)[0] if t_res is not None and path.is_file() else None
            if header is not None and tuple(header) != columns:
                raise ValueError(f"{path}: header {header} does not match {list(columns)}")
        replace_atomically(self.dir / SCENE_FILE, self.scene_toml.encode())
        self._open_profiles()
        for name, columns in csvs.items():
            start_csv(self.dir / name, columns, t_res, self._kept.get(name))
        self._files = RowFiles([self.dir / name for name in csvs])
        self._csv_bytes = [(self.dir / name).stat().st_size for name in csvs]  # whole rows
        if t_res is not None:
            for name, columns in csvs.items():  # the rows kept, as the next checkpoint copies
                table = read_csv(self.dir / name)
                self._rows[name] = [tuple(float(table[c][i]) for c in columns)
                                    for i in range(table["t"].size)]  # fmt: skip
            kept = read_csv(self.dir / "series.csv")["t"]
            self.steps, self.t_last = kept.size, (float(kept[-1]) if kept.size else None)
            with h5_errors(self.dir / "fields.h5"):
                self._fields_t = prune_run_fields(self.dir, t_res)  # field files: io/fields.py
        self._write_summary({"outcome": "running"})

    def _open_profiles(self) -> None:
        import h5py

        path = self.dir / "profiles.h5"
        names = ["t", "b", "p", "w"] + (["R", "m"] if self.two_phase else [])
        if self.t_resume is not None and path.is_file():
            with h5_errors(path), h5py.File(path, "a") as f:
                if f["r"].shape != self.r.shape or not np.allclose(f["r"][:], self.r):
                    raise ValueError(
                        f"{path}: the stored profiles lie on {f['r'].shape[0]} film nodes, this"
                        f" run's mesh has {self.r.size} (other numerics.h_* or cell keys);"
                        " cannot resume"
                    )
                if sorted(set(f) - {"r"}) != sorted(names):
                    raise ValueError(f"{path}: datasets {sorted(f)} do not match this run")
                later = f["t"][:] > self.t_resume
                n = int(np.argmax(later)) if later.any() else later.size
                for name in names:
                    f[name].resize(n, axis=0)
                f.attrs["scene"] = json.dumps(self.scene)
            return
        N, rows = self.r.size, max(1, min(64, 2**16 // self.r.size))  # chunks <= 512 KiB
        with h5_errors(path), h5py.File(path, "w") as f:
            f["r"] = self.r
            for name in names:
                shape, chunks = ((0, N), (rows, N)) if name in "bpwm" else ((0,), (1024,))
                f.create_dataset(name, shape, "f8", maxshape=(None, *shape[1:]), chunks=chunks)
            f.attrs.update(scene=json.dumps(self.scene), femcell_version=__version__)
            f.attrs["two_phase"] = self.two_phase

    def _write_summary(self, summary: Mapping[str, Any]) -> None:
        data = {"outcome": None, "t_final": self.t_last, "steps": self.steps}
        data.update(wall_s=time.perf_counter() - self._t0, scene=self.scene)
        data.update(femcell_version=__version__, nprocs=self.comm.size, started=self._started)
        if self.t_resume is not None:
            data["resumed_from"] = self.t_resume
        data.update({"updated": _now(), **summary})
        data.update(si_summary(data))  # SI scenes: scales, numbers and t_final in seconds
        path, text = self.dir / "summary.json", (to_json(data) + "\n").encode()
        try:
            replace_atomically(path, text)
        except OutputError:
            if not path.is_file():
                raise
            overwrite_in_place(path, text)

    def write_step(self, rec: StepRecord) -> None:
        """Append one accepted step to ``series.csv`` and ``diagnostics.csv``.

        Raises:
            ValueError: A value is NaN or inf, the extra columns are not ``diagnostics_extra``,
                t does not increase, or a single-phase run has R or Rdot != 0.
        """
        for f in fields(rec):
            if f.name != "extra":
                _finite(f"StepRecord.{f.name}", getattr(rec, f.name))
        if set(rec.extra) != set(self.extra):
            raise ValueError(f"StepRecord.extra keys {sorted(rec.extra)} != {list(self.extra)}")
        for name in self.extra:
            _finite(f"StepRecord.extra[{name!r}]", rec.extra[name])
        if self.t_last is not None and not rec.t > self.t_last:
            raise ValueError(f"StepRecord.t = {rec.t!r} does not exceed the last t {self.t_last!r}")
        if not self.two_phase and (rec.R != 0 or rec.Rdot != 0):
            raise ValueError(f"single-phase run: R = {rec.R!r}, Rdot = {rec.Rdot!r} must be 0")
        if int(rec.newton_its) != rec.newton_its or rec.newton_its < 0:
            raise ValueError(f"StepRecord.newton_its = {rec.newton_its!r}: must be an int >= 0")
        series = [repr(float(getattr(rec, name))) for name in SERIES_COLUMNS]
        diag = [repr(float(getattr(rec, name))) for name in DIAGNOSTICS_COLUMNS]
        diag[2] = str(int(rec.newton_its))
        diag += [repr(float(rec.extra[name])) for name in self.extra]

        rows = (",".join(series) + "\n", ",".join(diag) + "\n")
        self._on_root(lambda: self._files.append(rows))  # a killed run keeps every row it accepted
        if self.comm.rank == 0:
            self._csv_bytes = [n + len(row.encode()) for n, row in zip(self._csv_bytes, rows)]
        self.steps, self.t_last = self.steps + 1, float(rec.t)
        self._rows["series.csv"].append(tuple(float(v) for v in series))
        self._rows["diagnostics.csv"].append(tuple(float(v) for v in diag))

    def write_profile(self, prof: Profile) -> None:
        """Append the film profiles at ``prof.t`` to ``profiles.h5``.

        Raises:
            ValueError: A value is NaN or inf, an array is not of shape (N,), or R and m are
                missing (two-phase) or given (single-phase).
        """
        import h5py

        values = {"t": prof.t, "b": prof.b, "p": prof.p, "w": prof.w}
        if self.two_phase:
            if prof.R is None or prof.m is None:
                raise ValueError("two-phase run: Profile.R and Profile.m are required")
            values.update(R=prof.R, m=prof.m)
        elif prof.R is not None or prof.m is not None:
            raise ValueError("single-phase run: Profile.R and Profile.m must be None")
        values = {k: np.asarray(v, dtype=float) for k, v in values.items()}
        for name, value in values.items():
            _finite(f"Profile.{name}", value)
            if value.shape != (() if name in "tR" else self.r.shape):
                raise ValueError(f"Profile.{name} has shape {value.shape}, not {self.r.shape}")

        path = self.dir / "profiles.h5"

        def write() -> None:
            with h5_errors(path), h5py.File(path, "a") as f:
                datasets = {name: f[name] for name in values}  # a lookup costs as much as a write
                n = datasets["t"].shape[0]
                ensure_space(path, _new_chunk_bytes(datasets, n))
                for name, value in values.items():
                    datasets[name].resize(n + 1, axis=0)
                    datasets[name][n] = value

        self._on_root(write)

    # --- slab fields: the file formats live in femcell.io.fields ---------------------------
    def _write_grid(self, name: str, grid, write) -> None:
        """Rank 0 writes the gathered grid with ``write()`` if the disk has room for about two
        copies of it (P2 and P1 series), else OutputError; HDF5 errors become OutputError."""

        def guarded() -> None:
            nbytes = sum(a.nbytes for a in (grid.points, grid.cells, *grid.point_data().values()))
            ensure_space(self.dir / name, 2 * nbytes)
            with h5_errors(self.dir / name):
                write()

        self._on_root(guarded)

    def write_fields(self, t: float, u, p_s) -> None:
        """Append u and p_s at time t to the field series (collective; see io/fields.py).

        A time already in the file (a resumed run rewriting its restart state) is skipped.

        Args:
            t: The time.
            u: The displacement, a vector Function (P2).
            p_s: The solid pressure, a scalar Function (P1).
        """
        _finite("t", t)
        if self._fields_t is not None and t <= self._fields_t:
            if t == self._fields_t:
                return
            raise ValueError(f"fields at t = {t!r} precede the last written t {self._fields_t!r}")
        grid = gather_fields(u, p_s)
        self._write_grid("fields.h5", grid, lambda: append_run_fields(self.dir, float(t), grid))
        self._fields_t = float(t)

    def write_final_fields(self, u, p_s, t: float | None = None) -> None:
        """Write u and p_s at P2 resolution to ``fields_final.vtu`` / ``.pvd`` (collective).

        Args:
            u: The displacement, a vector Function.
            p_s: The solid pressure.
            t: The time stamp (default: the last step's t, else 0).
        """
        t = (self.t_last or 0.0) if t is None else float(t)
        grid = gather_fields(u, p_s)
        self._write_grid("fields_final.vtu", grid, lambda: write_final_vtu(self.dir, grid, t))

    def checkpoint(self, state: Mapping[str, Any]) -> None:
        """Replace ``checkpoint.npz`` by ``state`` and refresh the "running" summary.

        Args:
            state: The restart state: names to numpy arrays or numbers.
        """
        arrays = {str(k): np.asarray(v) for k, v in state.items()}
        arrays["scene_hash"] = np.asarray(self.scene_hash)
        for name, key in KEPT_ROWS.items():  # a resume restores the CSVs from this copy
            width = len(SERIES_COLUMNS) if name == "series.csv" else len(DIAGNOSTICS_COLUMNS)
            width += 0 if name == "series.csv" else len(self.extra)
            arrays[key] = np.array(self._rows[name], dtype=float).reshape(-1, width)
        for key, arr in arrays.items():
            if arr.dtype == object:
                raise ValueError(f"checkpoint[{key!r}] = {state[key]!r}: not a numeric array")

        def write() -> None:
            buf = io.BytesIO()
            np.savez(buf, **arrays)
            replace_atomically(self.dir / "checkpoint.npz", buf.getvalue())
            self._write_summary({"outcome": "running"})

        self._on_root(write)

    def finish(self, summary: Mapping[str, Any]) -> None:
        """Close the files and write the final ``summary.json`` (a second call does nothing).

        Args:
            summary: At least ``outcome`` (one of OUTCOMES); extra JSON-able keys are kept, and
                given ``t_final``, ``steps``, ``wall_s`` override the writer's own, unless a
                write failed: then the step count and the final values are those of the last
                row written (what the files hold).
        """
        if self._finished:
            return
        if summary.get("outcome") not in OUTCOMES:
            raise ValueError(f"summary outcome = {summary.get('outcome')!r}: not in {OUTCOMES}")
        self._finished = True
        if self._broken is not None:  # the files end before the run did: say what they hold
            summary = {**summary, **self._as_written(summary)}

        def write() -> None:
            if self._files is not None:
                self._files.close()
            self._write_summary({**summary, "finished": _now()})

        self._broken = None  # the final summary is still worth a try on a full disk
        self._on_root(write)

    def _as_written(self, summary: Mapping[str, Any]) -> dict[str, Any]:
        """The summary's step count and final values as of the last row written (a failed write
        stopped the record before the run's last step)."""
        fixed = {"t_final": self.t_last, "steps": self.steps}
        return {**fixed, **final_values(self._rows["series.csv"], summary)}

    def abandon(self, message: str, then: Callable[[], None] | None = None) -> bool:
        """The process ends at once (a second signal during a step): on rank 0, cut the CSVs
        back to the rows counted (a pair of rows half-appended) and write the summary
        "interrupted" with ``message``, so that the record is not left "running" and a resume
        restarts from the last checkpoint. Never raises (the process is going anyway).

        If the signal came while rank 0 writes (an HDF5 append ended half-way leaves a file
        HDF5 cannot open) and ``then`` (the exit) is given, the record is ended and ``then``
        called when that write is done, and abandon returns False at once; True otherwise."""
        if self._writing and then is not None and self._after_write is None:

            def after_write() -> None:
                self.abandon(message)
                then()

            self._after_write = after_write
            return False
        self._after_write = None
        if self._finished or self.comm.rank != 0:
            return True
        self._finished = True
        try:
            names = ("series.csv", "diagnostics.csv")
            for name, size in zip(names, getattr(self, "_csv_bytes", ()), strict=False):
                os.truncate(self.dir / name, size)
            every = dict.fromkeys([*FINALS, "b_min_smallest"])  # as of the last row kept
            finals = final_values(self._rows["series.csv"][: self.steps], every)
            self._write_summary({"outcome": "interrupted", "message": message, **finals})
        except Exception:  # noqa: BLE001 (last words: nothing is left to report to)
            pass
        return True

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if not self._finished:
            message = "RunWriter closed without finish()"
            if exc_type is not None:
                message = f"{exc_type.__name__}: {exc}"
            try:
                self.finish({"outcome": "failed", "message": message})
            except Exception:
                if exc_type is None:
                    raise
        return False


def _new_chunk_bytes(datasets: Mapping[str, h5py.Dataset], n: int) -> int:
    """Bytes HDF5 allocates to append row n: a new chunk for every dataset whose last is full."""
    total = 4096
    for dataset in datasets.values():
        chunks = dataset.chunks
        if n % chunks[0] == 0:
            total += 8 * int(np.prod(chunks))
    return total
