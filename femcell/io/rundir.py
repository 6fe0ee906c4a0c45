"""Run-directory integrity: may a run start here, may it resume, and from which state.

A run directory records which scene it belongs to, so that a resume cannot silently continue a
different problem:

* ``scene.toml``: the run's scene as canonical TOML (every key explicit, resolved defaults
  included), written when the run starts. ``femcell run --out D --resume`` without a scene
  argument continues with it.
* ``checkpoint.npz`` carries ``scene_hash``: the SHA-256 of the canonical TOML of the keys that
  decide the solution, i.e. every key except ``name``, ``description``, ``output.*`` (what is
  written, not what is computed) and ``stopping.t_end`` (a run may be continued to a later end
  time; its earlier steps do not depend on it).

A resume is refused, before any file is touched, when the directory holds no run, the
checkpoint is missing or unreadable, or the given scene differs from the run's in any other key
(the message names the first differing key). A finished run (escaped, choked, pinched, steady,
or t_end not extended) resumes to itself: nothing is computed or rewritten. So does a run that
failed at a step: its final checkpoint records the failure (``end_outcome``), and the same
scene would fail the same step again. A run that failed writing (a full disk) has no such
checkpoint and resumes from its last one.

Pure Python and numpy (no MPI, no dolfinx): the CLI checks a directory before any solver starts.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from femcell.config.scene import Scene
from femcell.config.toml_io import load_scene, scene_to_toml
from femcell.config.validation import SceneError
from femcell.io.jsonio import to_json
from femcell.io.record_check import record_problem
from femcell.io.results import load_checkpoint, load_summary

__all__ = [
    "FINISHED",
    "RUN_FILES",
    "SCENE_FILE",
    "ResumePoint",
    "RunDirError",
    "RunScene",
    "canonical_toml",
    "check_out_dir",
    "check_resume",
    "clear_run_dir",
    "finished_summary",
    "first_difference",
    "scene_hash",
    "stored_scene",
]

SCENE_FILE = "scene.toml"
# Files whose presence makes a directory a run directory (an --out without --resume or
# --overwrite must not replace them).
RUN_FILES = ("summary.json", "series.csv", "checkpoint.npz", SCENE_FILE)
# What a run writes, removed by --overwrite (nothing else in the directory is touched).
_OUTPUT_GLOBS = (
    *RUN_FILES,
    "diagnostics.csv",
    "profiles.h5",
    "fields.xdmf",
    "fields.h5",
    "fields_p1.xdmf",
    "fields_p1.h5",
    "fields_final*",
    ".*.tmp",
)
FINISHED = ("escaped", "diverged", "choked", "pinched", "steady", "t_end")
_FREE_KEYS = ("name", "description", "output", "stopping.t_end")  # may change on resume


class RunDirError(SceneError):
    """A run directory that cannot be used as asked (bad input: exit status 2, like a bad
    scene, and raised before any solver starts)."""


def _flatten(scene: Scene) -> dict[str, Any]:
    """``section.key`` -> value of the resolved scene, in the scene's key order."""
    return _flatten_dict(scene.to_dict(resolved=True))


def _flatten_dict(resolved: Mapping[str, Any]) -> dict[str, Any]:
    """``section.key`` -> value of a resolved scene dict, in its key order."""
    flat: dict[str, Any] = {}
    for key, value in resolved.items():
        if isinstance(value, dict):
            flat.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            flat[key] = value
    return flat


def _decisive(key: str) -> bool:
    return not any(key == free or key.startswith(f"{free}.") for free in _FREE_KEYS)


def canonical_toml(scene: Scene) -> str:
    """The scene as TOML with every value explicit (``h_rim`` and ``V0`` resolved)."""
    return scene_to_toml(Scene.from_dict(scene.to_dict(resolved=True)))


def scene_hash(scene: Scene) -> str:
    """SHA-256 (hex) of the canonical TOML of the keys that decide the solution."""
    return _hash(_flatten(scene))


def _hash(flat: Mapping[str, Any]) -> str:
    kept = {
        k: dict(sorted(v.items())) if isinstance(v, dict) else v  # PETSc options: any order
        for k, v in flat.items()
        if _decisive(k)
    }
    text = "\n".join(f"{k} = {v!r}" for k, v in kept.items())
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class RunScene:
    """A run's scene in every form its directory records, made once from the scene.

    Attributes:
        scene: The scene with every default resolved (``h_rim``, ``V0``): what ``scene.toml``
            reads back to.
        toml: Its canonical TOML, ``scene.toml`` (:func:`canonical_toml`).
        hash: The hash of its decisive keys, ``checkpoint.npz``'s ``scene_hash``
            (:func:`scene_hash`).
        data: Its JSON-ready dict, the ``scene`` of ``summary.json`` and ``profiles.h5``.
    """

    scene: Scene
    toml: str
    hash: str
    data: dict[str, Any]

    @classmethod
    def of(cls, scene: Scene) -> RunScene:
        """The forms of ``scene``, from one resolved dict of it."""
        resolved = scene.to_dict(resolved=True)
        digest = _hash(_flatten_dict(resolved))
        canonical = Scene.from_dict(resolved)
        return cls(canonical, scene_to_toml(canonical), digest, json.loads(to_json(resolved)))


def first_difference(scene: Scene, stored: Scene) -> str | None:
    """The first decisive key in which ``scene`` differs from ``stored``, as a message."""
    mine, theirs = _flatten(scene), _flatten(stored)
    for key, value in theirs.items():
        if _decisive(key) and mine[key] != value:
            return f"{key} = {mine[key]!r} differs from the run's {value!r}"
    if scene.stopping.t_end < stored.stopping.t_end:
        return (
            f"stopping.t_end = {scene.stopping.t_end!r} is earlier than the run's"
            f" {stored.stopping.t_end!r}"
        )
    return None


def check_out_dir(out: Path, resume: bool, overwrite: bool) -> None:
    """Refuse an ``--out`` that is a file or lies under one, an existing run directory without
    ``--resume`` or ``--overwrite``, and a ``--resume`` into a directory holding no run."""
    out = Path(out)
    for parent in (out, *out.parents):
        if parent.exists() and not parent.is_dir():
            where = "is a file" if parent == out else f"lies under the file {parent}"
            raise RunDirError(f"--out {out}: {where}; give a directory")
    if resume and overwrite:
        raise RunDirError("--resume and --overwrite exclude each other")
    existing = [name for name in RUN_FILES if (out / name).exists()]
    if resume and not existing:
        raise RunDirError(f"--resume: {out} holds no run (no {', '.join(RUN_FILES)})")
    if existing and not (resume or overwrite):
        raise RunDirError(
            f"--out {out} already holds a run ({', '.join(existing)}): add --resume to continue"
            " it or --overwrite to replace it"
        )


def clear_run_dir(out: Path) -> None:
    """Remove what a run writes from ``out`` (only those files, never the directory)."""
    for pattern in _OUTPUT_GLOBS:
        for path in Path(out).glob(pattern):
            if path.is_file():
                path.unlink()


def stored_scene(out: Path) -> Scene:
    """The scene a run directory belongs to (``scene.toml``)."""
    path = Path(out) / SCENE_FILE
    if not path.is_file():
        raise RunDirError(f"{path}: missing, so the run's scene is unknown; cannot resume")
    return load_scene(path)


def _summary(out: Path) -> dict:
    """``summary.json`` (empty if missing); a damaged one refuses the resume: it alone says
    whether the run had finished."""
    try:
        return load_summary(out)
    except (OSError, ValueError) as exc:
        raise RunDirError(
            f"{exc}; cannot tell whether the run had finished, so it cannot resume (start it"
            " again with --overwrite)"
        ) from None


def finished_summary(out: Path, scene: Scene | None = None) -> dict | None:
    """The summary of a finished run in ``out`` (None while it is running, failed, interrupted,
    or ends at t_end and ``scene`` extends t_end)."""
    summary = _summary(out)
    if summary.get("outcome") not in FINISHED:
        return None
    if summary["outcome"] == "t_end" and scene is not None:
        t_final = summary.get("t_final")
        if t_final is not None and scene.stopping.t_end > t_final * (1 + 1e-12):
            return None
    return summary


def _checkpoint(out: Path) -> dict[str, Any]:
    path = Path(out) / "checkpoint.npz"
    if not path.is_file():
        raise RunDirError(
            f"{path}: missing (the run stopped before its first checkpoint); start it again"
            " with --overwrite"
        )
    if path.stat().st_size == 0:
        raise RunDirError(f"{path}: empty (0 bytes), not a checkpoint; cannot resume")
    try:
        ck = load_checkpoint(out)
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise RunDirError(f"{path}: unreadable or truncated checkpoint ({exc})") from None
    if "scene_hash" not in ck or "t" not in ck:
        raise RunDirError(f"{path}: not a femcell checkpoint (no scene_hash or t)")
    if not math.isfinite(float(ck["t"])):
        raise RunDirError(f"{path}: checkpoint time {ck['t']!r} is not finite")
    return ck


@dataclass(frozen=True)
class ResumePoint:
    """Where a resume starts: the checkpoint, or (``finished``) the summary of a finished run,
    which resumes to itself."""

    checkpoint: dict[str, Any] | None
    finished: dict[str, Any] | None = None


#: The checkpoint's copy of the rows up to it (``RunWriter.checkpoint``), by CSV file: a
#: resume rewrites the CSVs from it, so a cut, damaged or deleted CSV is restored.
KEPT_ROWS = {"series.csv": "rows_series", "diagnostics.csv": "rows_diagnostics"}


def _check_record(out: Path, ck: dict[str, Any], stored: Scene, columns) -> None:
    """Refuse a record the resume could not make whole: what came before the checkpoint must
    be on disk (the profiles, the slab fields), or in the checkpoint (the CSV rows)."""
    import numpy as np

    steps = int(ck.get("steps", -1))
    if steps < 0:
        raise RunDirError(f"{Path(out) / 'checkpoint.npz'}: not a femcell checkpoint (no steps)")
    for name, key in KEPT_ROWS.items():
        rows = ck.get(key)
        if rows is None:
            continue
        if np.ndim(rows) != 2 or len(rows) != steps or (steps and rows[-1][0] != ck["t"]):
            raise RunDirError(
                f"{Path(out) / 'checkpoint.npz'}: its copy of {name} does not end at its"
                f" step {steps}; cannot resume"
            )
    unkept = {n: c for n, c in (columns or {}).items() if KEPT_ROWS[n] not in ck}
    out_ = stored.output
    kept = ck.get(KEPT_ROWS["series.csv"])
    times = () if kept is None else [row[0] for row in kept]
    problem = record_problem(
        out, steps, float(ck["t"]), unkept, out_.profiles_every, out_.fields_every, times
    )
    if problem is not None:
        raise RunDirError(
            f"{Path(out)}: {problem}, which a resume from the checkpoint cannot recompute;"
            " cannot resume (start it again with --overwrite)"
        )


def check_resume(out: Path, scene: Scene, columns=None) -> ResumePoint:
    """Everything a resume needs, checked before any file is written.

    Args:
        out: The run directory.
        scene: The scene to continue with.
        columns: The header of each CSV file the run writes (``{"series.csv": (...), ...}``);
            None: the CSV rows are not checked.

    Raises:
        RunDirError: No run, ``scene`` differs from the run's, a damaged ``summary.json``, or
            (unless the run is finished) no or a corrupt checkpoint, or a record before the
            checkpoint that is damaged and not kept in the checkpoint.
    """
    stored = stored_scene(out)
    diff = first_difference(scene, stored)
    if diff is not None:
        raise RunDirError(
            f"--resume: {diff} ({Path(out) / SCENE_FILE}); resume without a scene argument,"
            " or start a new run (another --out, or --overwrite)"
        )
    done = finished_summary(out, scene)
    if done is not None:
        return ResumePoint(None, done)
    ck = _checkpoint(out)
    if ck["scene_hash"] != scene_hash(stored):
        raise RunDirError(
            f"{Path(out) / 'checkpoint.npz'}: written for another scene than"
            f" {Path(out) / SCENE_FILE} (scene_hash differs); cannot resume"
        )
    summary = _summary(out)
    if "end_outcome" in ck and summary.get("outcome") == ck["end_outcome"]:
        return ResumePoint(None, summary)  # failed at a step, and recorded so
    _check_record(out, ck, stored, columns)
    return ResumePoint(ck)
