"""Caches in the user's cache directory, bounded by least-recently-used eviction.

Used to: the mesh cache was written inside the source tree by default (``meshes/``, 12.8 MB
for one fine mesh) and grew without bound.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from mpi4py import MPI

from femcell.config import cache
from femcell.config.cache import KEEP_SECONDS, cache_limit, keep_bounded, prune, user_cache_dir
from femcell.fem.mesh import MeshParams, create_mesh

ROOT = Path(__file__).resolve().parents[2]


def test_the_folder_follows_femcell_cache_dir_then_xdg_then_home(monkeypatch, tmp_path):
    monkeypatch.delenv("FEMCELL_CACHE_DIR", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    assert user_cache_dir("meshes") == tmp_path / "home" / ".cache" / "femcell" / "meshes"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/ignored")  # the XDG specification's rule
    assert user_cache_dir("meshes") == tmp_path / "home" / ".cache" / "femcell" / "meshes"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert user_cache_dir("tables") == tmp_path / "xdg" / "femcell" / "tables"
    monkeypatch.setenv("FEMCELL_CACHE_DIR", str(tmp_path / "mine"))
    assert user_cache_dir("meshes") == tmp_path / "mine" / "meshes"


def test_default_mesh_cache_is_outside_the_source_tree(monkeypatch, tmp_path):
    monkeypatch.delenv("FEMCELL_MESH_CACHE", raising=False)
    monkeypatch.setenv("FEMCELL_CACHE_DIR", str(tmp_path / "cache"))
    in_tree = set((ROOT / "meshes").glob("slab-*")) if (ROOT / "meshes").is_dir() else set()
    params = MeshParams(Rout=3.0, h_surface=0.37, h_max=0.5)
    create_mesh(params, MPI.COMM_SELF)  # the default cache_dir
    assert [p.name for p in (tmp_path / "cache" / "meshes").glob("slab-*.msh")] == [
        f"slab-{params.key()}.msh"
    ]
    after = set((ROOT / "meshes").glob("slab-*")) if (ROOT / "meshes").is_dir() else set()
    assert after == in_tree


def entry(folder: Path, name: str, size: int, age: float) -> Path:
    path = folder / name
    path.write_bytes(b"x" * size)
    stamp = time.time() - age
    os.utime(path, (stamp, stamp))
    return path


def test_least_recently_used_entries_go_first(tmp_path):
    old = entry(tmp_path, "slab-a.msh", 400, age=3 * KEEP_SECONDS)
    older = entry(tmp_path, "slab-b.msh", 400, age=4 * KEEP_SECONDS)
    recent = entry(tmp_path, "slab-c.msh", 400, age=2 * KEEP_SECONDS)
    other = entry(tmp_path, "notes.txt", 10_000, age=9 * KEEP_SECONDS)  # not an entry
    removed = prune(tmp_path, 500, "slab-*")
    assert removed == [older, old]
    assert recent.exists() and other.exists()


def test_entries_in_use_stay_whatever_the_cap(tmp_path):
    fresh = entry(tmp_path, "slab-a.msh", 1000, age=1.0)
    stale_tmp = entry(tmp_path, ".slab-a.123.abcdef.msh", 10, age=7200.0)
    live_tmp = entry(tmp_path, ".slab-b.123.abcdef.msh", 10, age=1.0)
    assert prune(tmp_path, 0, "*") == []
    assert fresh.exists() and live_tmp.exists() and not stale_tmp.exists()


def test_use_marks_an_entry_and_its_siblings(tmp_path, monkeypatch):
    monkeypatch.setenv("FEMCELL_CACHE_MAX", "1K")
    msh = entry(tmp_path, "slab-a.msh", 600, age=3 * KEEP_SECONDS)
    npz = entry(tmp_path, "slab-a.npz", 300, age=3 * KEEP_SECONDS)
    other = entry(tmp_path, "slab-b.msh", 600, age=2 * KEEP_SECONDS)
    keep_bounded(msh, "slab-*")
    assert msh.exists() and npz.exists() and not other.exists()
    assert time.time() - msh.stat().st_mtime < KEEP_SECONDS


def test_the_cap(monkeypatch):
    monkeypatch.delenv("FEMCELL_CACHE_MAX", raising=False)
    assert cache_limit() == cache.DEFAULT_MAX_BYTES == 2**30
    for text, value in (("500M", 500 * 2**20), ("2G", 2 * 2**30), ("1234", 1234.0), ("0", 0.0)):
        monkeypatch.setenv("FEMCELL_CACHE_MAX", text)
        assert cache_limit() == value
    monkeypatch.setenv("FEMCELL_CACHE_MAX", "plenty")  # a cache never fails a run
    assert cache_limit() == cache.DEFAULT_MAX_BYTES
