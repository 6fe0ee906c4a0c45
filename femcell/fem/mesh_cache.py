"""Slab meshes cached as gmsh's plain arrays, read back without importing gmsh.

Next to each cached ``slab-<key>.msh`` lies ``slab-<key>.npz``: the node coordinates, the
triangles and the tagged facets with their tags, exactly as dolfinx's ``gmshio`` extracts them
from the gmsh model. A run whose mesh is cached builds the dolfinx mesh from these arrays
(:func:`femcell.fem.compat.mesh_from_arrays`, the calls of ``gmshio.model_to_mesh``), so it
never imports gmsh (about 0.4 s on a quiet machine, more under load). The ``.msh`` stays the
cache's reference (ParaView, gmsh, older femcell read it); an ``.npz`` missing or unreadable is
made again from the gmsh model.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np

__all__ = ["arrays_path", "empty_arrays", "from_gmsh_model", "read_arrays", "write_arrays"]

_KEYS = ("x", "cells", "cell_values", "facets", "facet_values")
_TRIANGLE, _LINE = 2, 1  # gmsh element types


def arrays_path(msh: Path) -> Path:
    """Where the arrays of a cached ``.msh`` live."""
    return msh.with_suffix(".npz")


def from_gmsh_model(model) -> dict[str, np.ndarray]:
    """The arrays of the current gmsh model (gmsh initialised, the slab meshed or merged):
    what ``gmshio.model_to_mesh`` hands to dolfinx on the meshing rank."""
    import dolfinx.io.gmshio  # imports gmsh: only here, where a gmsh model exists

    topologies = dolfinx.io.gmshio.extract_topology_and_markers(model)
    return dict(
        x=dolfinx.io.gmshio.extract_geometry(model),
        cells=np.asarray(topologies[_TRIANGLE]["topology"], dtype=np.int64),
        cell_values=np.asarray(topologies[_TRIANGLE]["cell_data"], dtype=np.int32),
        facets=np.asarray(topologies[_LINE]["topology"], dtype=np.int64),
        facet_values=np.asarray(topologies[_LINE]["cell_data"], dtype=np.int32),
    )


def empty_arrays() -> dict[str, np.ndarray]:
    """The arrays a rank that does not mesh contributes (as ``model_to_mesh`` does)."""
    return dict(
        x=np.empty((0, 3)),
        cells=np.empty((0, 3), dtype=np.int32),
        cell_values=np.empty((0,), dtype=np.int32),
        facets=np.empty((0, 2), dtype=np.int32),
        facet_values=np.empty((0,), dtype=np.int32),
    )


def write_arrays(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write the arrays through a temporary file and ``os.replace`` (readers never see half a
    file; concurrent writers of the same mesh write the same bytes)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:6]}.npz")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **{k: arrays[k] for k in _KEYS})
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_arrays(path: Path) -> dict[str, np.ndarray] | None:
    """The cached arrays, or None when the file is missing or not a complete mesh."""
    try:
        with np.load(path) as data:
            arrays = {k: data[k] for k in _KEYS}
    except (OSError, KeyError, ValueError, EOFError):
        return None
    shapes_ok = (
        arrays["x"].ndim == 2
        and arrays["x"].shape[1] == 3
        and arrays["cells"].ndim == 2
        and arrays["cells"].shape[1] == 3
        and arrays["facets"].ndim == 2
        and arrays["facets"].shape[1] == 2
        and arrays["cells"].shape[0] == arrays["cell_values"].shape[0] > 0
        and arrays["facets"].shape[0] == arrays["facet_values"].shape[0] > 0
    )
    return arrays if shapes_ok else None
