"""Where femcell keeps what it can make again (meshes, tables), and how much of it.

Caches live in the user's cache directory, never in the source tree:

* ``$FEMCELL_CACHE_DIR/<kind>`` if that variable is set, else
* ``$XDG_CACHE_HOME/femcell/<kind>``, else ``~/.cache/femcell/<kind>`` (the XDG base
  directory specification's default).

``FEMCELL_MESH_CACHE`` (older) still names the mesh folder itself, and every ``cache_dir``
argument overrides both. Each cache folder is bounded: :func:`keep_bounded` marks an entry
used (its modification time) and, when the folder's entries exceed ``$FEMCELL_CACHE_MAX``
(default :data:`DEFAULT_MAX_BYTES`, 1 GiB, i.e. about 80 of the finest meshes the tests
make), removes the least recently used ones until it is back under the cap. An entry used
within the last :data:`KEEP_SECONDS` is never removed (another process may be reading it),
and neither are files that are not cache entries.

Pure Python (os and pathlib only).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

__all__ = [
    "DEFAULT_MAX_BYTES",
    "KEEP_SECONDS",
    "cache_limit",
    "keep_bounded",
    "prune",
    "user_cache_dir",
]

DEFAULT_MAX_BYTES = 2**30
#: Entries used this recently stay, whatever the cap (a run may be reading them).
KEEP_SECONDS = 600.0
#: Half-written temporary files (``.name.<pid>.<tag>.ext``) older than this are debris.
_STALE_TMP_SECONDS = 3600.0


def user_cache_dir(kind: str) -> Path:
    """The folder of one kind of cache (``"meshes"``, ``"tables"``); not created here."""
    root = os.environ.get("FEMCELL_CACHE_DIR")
    if root:
        return Path(root).expanduser() / kind
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and Path(xdg).is_absolute():  # the specification ignores a relative one
        return Path(xdg) / "femcell" / kind
    try:
        home = Path.home()
    except RuntimeError:  # no HOME and no password entry (some containers)
        home = Path(tempfile.gettempdir())
    return home / ".cache" / "femcell" / kind


def cache_limit() -> float:
    """The cap of each cache folder in bytes: ``$FEMCELL_CACHE_MAX`` (``"500M"``, ``"2G"``,
    a number of bytes; 0 keeps nothing beyond the entries in use) or 1 GiB."""
    text = os.environ.get("FEMCELL_CACHE_MAX", "").strip().upper().removesuffix("B")
    if not text:
        return float(DEFAULT_MAX_BYTES)
    scale = {"K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}.get(text[-1], 1)
    try:
        value = float(text[:-1] if scale > 1 else text) * scale
    except ValueError:
        return float(DEFAULT_MAX_BYTES)  # a cache is never a reason to fail a run
    return value if value >= 0 else float(DEFAULT_MAX_BYTES)


def prune(folder: Path, max_bytes: float, pattern: str = "*", now: float | None = None) -> list:
    """Remove the least recently used entries matching ``pattern`` until the rest take at
    most ``max_bytes``; entries used within :data:`KEEP_SECONDS` stay. Returns the removed
    paths. Errors (a file another process removed first) are ignored."""
    now = time.time() if now is None else now
    entries = []
    for path in Path(folder).glob(pattern):
        try:
            stat = path.stat()
        except OSError:
            continue
        if path.is_file():
            entries.append((stat.st_mtime, stat.st_size, path))
    for mtime, _, path in entries:  # debris of writers killed mid-write
        if path.name.startswith(".") and now - mtime > _STALE_TMP_SECONDS:
            path.unlink(missing_ok=True)
    entries = [e for e in entries if not e[2].name.startswith(".")]
    total = sum(size for _, size, _ in entries)
    removed = []
    for mtime, size, path in sorted(entries, key=lambda e: e[0]):
        if total <= max_bytes:
            break
        if now - mtime < KEEP_SECONDS:
            break  # everything left is newer still
        try:
            path.unlink()
        except OSError:
            continue
        total -= size
        removed.append(path)
    return removed


def keep_bounded(entry: Path, pattern: str = "*") -> None:
    """Mark ``entry`` (and its siblings of the same stem: a mesh's ``.msh`` and ``.npz``) used
    now, then :func:`prune` its folder to :func:`cache_limit`."""
    entry = Path(entry)
    folder = entry.parent
    if not folder.is_dir():
        return
    for sibling in folder.glob(f"{entry.stem}.*"):
        try:
            os.utime(sibling)
        except OSError:
            pass
    prune(folder, cache_limit(), pattern)
