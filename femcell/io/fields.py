"""Slab field files that ParaView, pyvista and meshio read whole.

* ``fields.xdmf`` + ``fields.h5``: the slab over time, **one grid per time** carrying both point
  fields, ``displacement`` (3-vector, z = 0) and ``solid_pressure``, at the P2 nodes on 6-node
  triangles (``Triangle_6``); ``fields_p1.xdmf`` is the same series on the P1 vertices (linear
  triangles) for readers without quadratic cells. Every grid names the HDF5 datasets of its
  own mesh directly, without XInclude: XInclude namespaces are read differently by the VTK
  XDMF readers of Debian 12 and 13 (VTK 9.1 / 9.3), while a plain DataItem reference is read
  by all of them.

  A run with a moving front band (``numerics.front_band``) changes its slab mesh at every band
  move, so ``fields.h5`` holds **one mesh per band**: each distinct mesh once, the first in
  ``/mesh/{points,cells}`` (the layout of a single-mesh run, unchanged), the k-th later one in
  ``/mesh_<k>/{points,cells}``; the group ``/steps/<n>`` of each time names its mesh in the
  attribute ``mesh`` (k; absent in the files of an older femcell: mesh 0), and its XDMF grid
  carries its own Topology and Geometry pointing there (standard XDMF: a temporal collection
  of uniform grids, each with its own mesh).
* ``fields_final.vtu`` (and ``fields_final.pvd`` pointing to it): the final state, the same two
  P2 fields on one grid, in the VTU layout meshio writes (version 0.1, zlib-compressed
  binary), which meshio itself reads back (dolfinx's VTU 2.2 it refuses).

An append adds its grid to the XDMF text, which is regenerated from the HDF5 contents whenever
it does not list exactly the earlier times, so the pair stays consistent; pruning a resumed
run's later times never rewrites the XML through a parser (which would rename namespaces).
The fields are gathered to rank 0, which writes; the slab of femcell is a 2-D mesh of a few
thousand nodes, so the gather is cheap.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # h5py loads when a series is first read or written
    import h5py

__all__ = [
    "FIELD_NAMES",
    "FieldGrid",
    "FieldSeries",
    "gather_fields",
    "write_final_vtu",
    "xdmf_text",
]

FIELD_NAMES = ("displacement", "solid_pressure")
_P1_VERTICES = 3  # the first three nodes of a 6-node triangle are its vertices


@dataclass(frozen=True)
class FieldGrid:
    """The slab's P2 nodes with both fields, gathered on rank 0.

    Attributes:
        points: (N, 3) node coordinates (z = 0; x = r, y = z of the slab).
        cells: (M, 6) 6-node triangles in VTK / XDMF / meshio node order.
        displacement: (N, 3) u at the nodes (third component 0).
        solid_pressure: (N,) p_s interpolated to P2.
    """

    points: np.ndarray
    cells: np.ndarray
    displacement: np.ndarray
    solid_pressure: np.ndarray

    def p1(self) -> FieldGrid:
        """The same fields on the vertices alone, with 3-node triangles."""
        tri = self.cells[:, :_P1_VERTICES]
        used = np.unique(tri)
        renumber = np.full(self.points.shape[0], -1, dtype=np.int64)
        renumber[used] = np.arange(used.size)
        return FieldGrid(
            self.points[used],
            renumber[tri],
            self.displacement[used],
            self.solid_pressure[used],
        )

    def point_data(self) -> dict[str, np.ndarray]:
        return {"displacement": self.displacement, "solid_pressure": self.solid_pressure}


def _owned_p2(u, p_s):
    """This rank's owned P2 cells (global node numbers) and owned node coordinates and values."""
    import dolfinx

    from femcell.fem import compat

    mesh = u.function_space.mesh
    gdim, tdim = mesh.geometry.dim, mesh.topology.dim
    V, S = compat.lagrange_space(mesh, 2, (gdim,)), compat.lagrange_space(mesh, 2)
    u2, p2 = dolfinx.fem.Function(V), dolfinx.fem.Function(S)
    u2.interpolate(u)
    p2.interpolate(p_s)
    topology, _, x = compat.vtk_mesh(V)
    if not np.array_equal(x, S.tabulate_dof_coordinates()):
        raise RuntimeError("vector and scalar P2 spaces number their nodes differently")
    imap = S.dofmap.index_map
    n_owned = imap.size_local
    local = np.arange(n_owned + imap.num_ghosts, dtype=np.int32)
    to_global = np.asarray(imap.local_to_global(local))
    n_cells = mesh.topology.index_map(tdim).size_local
    cells = to_global[np.asarray(topology).reshape(-1, 7)[:n_cells, 1:]]
    disp = np.zeros((n_owned, 3))
    disp[:, :gdim] = u2.x.array.reshape(-1, gdim)[:n_owned]
    coords = np.zeros((n_owned, 3))
    coords[:, :gdim] = x[:n_owned, :gdim]
    return imap.size_global, cells, to_global[:n_owned], coords, disp, p2.x.array[:n_owned].copy()


def gather_fields(u, p_s) -> FieldGrid | None:
    """u and p_s at the P2 nodes of the whole mesh, as a :class:`FieldGrid` on rank 0 (None on
    the others); collective over the mesh communicator.

    Raises:
        ValueError: A value is not finite (on every rank; nothing is written).
    """
    from mpi4py import MPI

    comm = u.function_space.mesh.comm
    n_global, cells, nodes, coords, disp, pres = _owned_p2(u, p_s)
    bad = not (np.all(np.isfinite(disp)) and np.all(np.isfinite(pres)))
    if comm.allreduce(bad, op=MPI.LOR):
        raise ValueError("slab fields are not finite; nothing written")
    parts = comm.gather((cells, nodes, coords, disp, pres), root=0)
    if comm.rank != 0:
        return None
    points, displacement = np.zeros((n_global, 3)), np.zeros((n_global, 3))
    pressure = np.zeros(n_global)
    for _, idx, x, d, p in parts:
        points[idx], displacement[idx], pressure[idx] = x, d, p
    all_cells = np.concatenate([c for c, *_ in parts]).astype(np.int64)
    return FieldGrid(points, all_cells, displacement, pressure)


def _data_item(h5name: str, path: str, shape: tuple[int, ...], number: str) -> str:
    dims = " ".join(map(str, shape))
    precision = "8"
    return (
        f'<DataItem Dimensions="{dims}" NumberType="{number}" Precision="{precision}"'
        f' Format="HDF">{h5name}:{path}</DataItem>'
    )


def mesh_name(k: int) -> str:
    """The HDF5 group of the k-th mesh of a series: ``mesh`` (the only one of a single-mesh
    run, the name older files use), then ``mesh_1``, ``mesh_2`` ..."""
    return "mesh" if k == 0 else f"mesh_{k}"


def _mesh_index(name: str) -> int | None:
    """k for a group named by :func:`mesh_name`, None for any other name."""
    if name == "mesh":
        return 0
    tail = name.removeprefix("mesh_")
    return int(tail) if tail != name and tail.isdigit() and int(tail) > 0 else None


def _meshes(h5: h5py.File) -> dict[int, h5py.Group]:
    """The mesh groups with both datasets (an append cut short may leave one without)."""
    found = {_mesh_index(name): group for name, group in h5.items()}
    return {k: g for k, g in found.items() if k is not None and "points" in g and "cells" in g}


def _step_mesh(group: h5py.Group) -> int:
    return int(group.attrs.get("mesh", 0))


def _mesh_xml(h5: h5py.File, h5name: str, k: int) -> str:
    """The Topology and Geometry of mesh k, referencing its datasets directly."""
    name = mesh_name(k)
    points, cells = h5[f"{name}/points"], h5[f"{name}/cells"]
    topology = {6: "Triangle_6", 3: "Triangle"}[cells.shape[1]]
    return (
        f'<Topology TopologyType="{topology}" NumberOfElements="{cells.shape[0]}">'
        + _data_item(h5name, f"/{name}/cells", cells.shape, "Int")
        + '</Topology><Geometry GeometryType="XYZ">'
        + _data_item(h5name, f"/{name}/points", points.shape, "Float")
        + "</Geometry>"
    )


def _sorted_steps(h5: h5py.File) -> list[tuple[str, h5py.Group]]:
    return sorted(h5["steps"].items(), key=lambda kv: kv[1].attrs["t"])


_XDMF_HEAD = (
    '<?xml version="1.0"?>\n<Xdmf Version="3.0"><Domain>'
    '<Grid Name="slab" GridType="Collection" CollectionType="Temporal">\n'
)
_XDMF_TAIL = "\n</Grid></Domain></Xdmf>\n"


def _grid_xml(h5name: str, key: str, group: h5py.Group, mesh_xml: str) -> str:
    """One time's Grid: its time, its mesh's Topology and Geometry, its fields."""
    from html import escape  # (xml.sax.saxutils's quoteattr imports urllib.request: ~20 ms)

    attrs = []
    for name in FIELD_NAMES:
        data = group[name]
        kind = "Vector" if data.ndim == 2 else "Scalar"
        attrs.append(
            f'<Attribute Name="{escape(name)}" AttributeType="{kind}" Center="Node">'
            + _data_item(h5name, f"/steps/{key}/{name}", data.shape, "Float")
            + "</Attribute>"
        )
    t = repr(float(group.attrs["t"]))
    return (
        f'<Grid Name="slab_{key}" GridType="Uniform"><Time Value="{t}"/>'
        + mesh_xml
        + "".join(attrs)
        + "</Grid>"
    )


def xdmf_text(h5: h5py.File, h5name: str) -> str:
    """The XDMF 3 text describing every time stored in ``h5`` (sorted by time).

    Every grid references the datasets of its own mesh (``/mesh/points``, ``/mesh/cells`` or
    those of ``/mesh_<k>``) directly.
    """
    mesh_xml = {k: _mesh_xml(h5, h5name, k) for k in _meshes(h5)}
    grids = [
        _grid_xml(h5name, key, group, mesh_xml[_step_mesh(group)])
        for key, group in _sorted_steps(h5)
    ]
    return _XDMF_HEAD + "\n".join(grids) + _XDMF_TAIL


def _appended_text(xdmf: Path, h5: h5py.File, h5name: str, key: str) -> str:
    """The XDMF text after appending step ``key``: the file's text with one Grid more when it
    lists every earlier step and none later (a run's appends), else :func:`xdmf_text`.
    Rebuilding the whole text read every stored step's datasets: quadratic in a long run."""
    group = h5["steps"][key]
    old = xdmf.read_text() if xdmf.is_file() else ""
    listed = old.count('<Grid Name="slab_')
    last = old.rfind('<Time Value="')
    in_order = last >= 0 and float(old[last + 13 : old.index('"', last + 13)]) <= group.attrs["t"]
    if not (old.endswith(_XDMF_TAIL) and listed == len(h5["steps"]) - 1 and in_order):
        return xdmf_text(h5, h5name)
    grid = _grid_xml(h5name, key, group, _mesh_xml(h5, h5name, _step_mesh(group)))
    return old[: -len(_XDMF_TAIL)] + "\n" + grid + _XDMF_TAIL


def _replace_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class FieldSeries:
    """An XDMF/HDF5 time series of :class:`FieldGrid`, each time on its own mesh (rank 0 only).

    Consecutive times on the same mesh share its datasets; a time on a new mesh (a moved front
    band) stores that mesh once more (module docstring).

    Args:
        xdmf: The ``.xdmf`` path; the data go to the ``.h5`` beside it.
        p1: Store the vertex (P1) restriction instead of the P2 nodes.
    """

    def __init__(self, xdmf: str | Path, p1: bool = False):
        self.xdmf, self.p1 = Path(xdmf), p1
        self.h5 = self.xdmf.with_suffix(".h5")

    def times(self) -> list[float]:
        """The stored times, sorted (empty if there is no file)."""
        import h5py

        if not self.h5.is_file():
            return []
        with h5py.File(self.h5, "r") as f:
            return sorted(float(g.attrs["t"]) for g in f.get("steps", {}).values())

    def grids(self) -> list[tuple[float, FieldGrid]]:
        """Every stored time with its fields on its own mesh, sorted by time.

        Raises:
            ValueError: The file is not in this layout (an older femcell's).
        """
        import h5py

        with h5py.File(self.h5, "r") as f:
            if "steps" not in f:
                raise ValueError(f"{self.h5}: not a femcell field series (an older femcell?)")
            meshes = {k: (g["points"][()], g["cells"][()]) for k, g in _meshes(f).items()}
            out = []
            for _, group in _sorted_steps(f):
                points, cells = meshes[_step_mesh(group)]
                values = [group[name][()] for name in FIELD_NAMES]
                out.append((float(group.attrs["t"]), FieldGrid(points, cells, *values)))
        return out

    def append(self, t: float, grid: FieldGrid) -> None:
        """Add the fields at time t (with its mesh, unless stored already); HDF5 closed after."""
        import h5py

        grid = grid.p1() if self.p1 else grid
        new = not self.h5.is_file()
        with h5py.File(self.h5, "w" if new else "a") as f:
            steps = f.require_group("steps")
            k = _store_mesh(f, grid)
            key = f"{len(steps):06d}"
            while key in steps:
                key = f"{int(key) + 1:06d}"
            group = steps.create_group(key)
            for name, values in grid.point_data().items():
                group[name] = values
            group.attrs["mesh"] = k
            group.attrs["t"] = float(t)  # last: a step without its time is not listed
            text = _appended_text(self.xdmf, f, self.h5.name, key)
        _replace_text(self.xdmf, text)

    def prune(self, t_keep: float) -> float | None:
        """Drop the times > t_keep (a resumed run), incomplete steps and steps whose mesh is
        missing, then the meshes no step names any more; rewrite the XDMF.

        Returns:
            The last time left, or None.
        """
        import h5py

        if not self.h5.is_file():
            self.xdmf.unlink(missing_ok=True)
            return None
        with h5py.File(self.h5, "a") as f:
            steps, meshes = f.require_group("steps"), _meshes(f)
            for key in list(steps):
                group = steps[key]
                complete = "t" in group.attrs and all(n in group for n in FIELD_NAMES)
                if not complete or _step_mesh(group) not in meshes or group.attrs["t"] > t_keep:
                    del steps[key]
            used = {_step_mesh(g) for g in steps.values()}
            for name in [n for n in f if n != "steps" and _mesh_index(n) not in used]:
                if _mesh_index(name) is not None:  # also a mesh an append left incomplete
                    del f[name]
            text = xdmf_text(f, self.h5.name)
            left = [float(g.attrs["t"]) for g in steps.values()]
        _replace_text(self.xdmf, text)
        return max(left) if left else None


def _same_mesh(group: h5py.Group, grid: FieldGrid) -> bool:
    points, cells = group["points"], group["cells"]
    if points.shape != grid.points.shape or cells.shape != grid.cells.shape:
        return False
    return np.array_equal(points[()], grid.points) and np.array_equal(cells[()], grid.cells)


def _store_mesh(h5: h5py.File, grid: FieldGrid) -> int:
    """The index of the grid's mesh in ``h5``: the last time's mesh or another stored one if
    it is the same (a band that moved back), else the mesh written under a new index."""
    meshes = _meshes(h5)
    steps = _sorted_steps(h5)
    last = _step_mesh(steps[-1][1]) if steps else None
    for k in sorted(meshes, key=lambda k: k != last):  # the last time's mesh first
        if _same_mesh(meshes[k], grid):
            return k
    taken = [k for k in map(_mesh_index, h5) if k is not None]  # incomplete ones too
    k = max(taken) + 1 if taken else 0
    h5[f"{mesh_name(k)}/points"] = grid.points
    h5[f"{mesh_name(k)}/cells"] = grid.cells
    return k


def write_final_vtu(out_dir: Path, grid: FieldGrid, t: float, stem: str = "fields_final") -> Path:
    """``<stem>.vtu`` (P2 triangles) and a ``<stem>.pvd`` naming it at time t."""
    vtu = out_dir / f"{stem}.vtu"
    tmp = vtu.with_name(f".{vtu.stem}.{os.getpid()}.tmp.vtu")
    try:
        tmp.write_text(vtu_text(grid))
        os.replace(tmp, vtu)
    finally:
        tmp.unlink(missing_ok=True)
    pvd = (
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="1.0">\n<Collection>\n'
        f'<DataSet timestep="{float(t)!r}" part="0" file="{vtu.name}"/>\n'
        "</Collection>\n</VTKFile>\n"
    )
    _replace_text(out_dir / f"{stem}.pvd", pvd)
    return vtu


#: numpy kind -> (VTK type, the little-endian dtype written for it)
_VTK_TYPES = {"f": ("Float64", "<f8"), "i": ("Int64", "<i8"), "u": ("UInt8", "u1")}
_VTK_QUADRATIC_TRIANGLE = 22


def vtu_text(grid: FieldGrid) -> str:
    """The grid as a VTK XML UnstructuredGrid in the layout meshio writes (version 0.1, each
    array zlib-compressed, base64 with UInt32 headers), which VTK, ParaView, pyvista and meshio
    read. Written here rather than by meshio, whose import (every format and rich) cost ~0.1 s
    of every run's end."""
    n_cells = grid.cells.shape[0]
    arrays = {
        "connectivity": grid.cells.astype(np.int64).ravel(),
        "offsets": 6 * np.arange(1, n_cells + 1, dtype=np.int64),
        "types": np.full(n_cells, _VTK_QUADRATIC_TRIANGLE, dtype=np.uint8),
    }
    cells = "".join(_vtu_array(name, a) for name, a in arrays.items())
    point_data = "".join(_vtu_array(name, a) for name, a in grid.point_data().items())
    return (
        '<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1"'
        ' byte_order="LittleEndian" compressor="vtkZLibDataCompressor">\n<UnstructuredGrid>\n'
        f'<Piece NumberOfPoints="{grid.points.shape[0]}" NumberOfCells="{n_cells}">\n'
        f"<Points>{_vtu_array(None, grid.points)}</Points>\n<Cells>{cells}</Cells>\n"
        f"<PointData>{point_data}</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n"
    )


def _vtu_array(name: str | None, data: np.ndarray) -> str:
    """One DataArray: little-endian, compressed as one zlib block, the block header (blocks,
    block size, last block size, compressed size) and the data each base64-encoded."""
    import base64
    import zlib

    vtk_type, dtype = _VTK_TYPES[data.dtype.kind]
    data = np.ascontiguousarray(data, dtype=dtype)
    raw = data.tobytes()
    packed = zlib.compress(raw)
    header = np.array([1, len(raw), len(raw), len(packed)], dtype="<u4").tobytes()
    named = f' Name="{name}"' if name else ""
    if data.ndim == 2:  # (a scalar names none: meshio would read it as N x 1)
        named += f' NumberOfComponents="{data.shape[1]}"'
    return (
        f'<DataArray type="{vtk_type}"{named}'
        f' format="binary">{base64.b64encode(header).decode()}'
        f"{base64.b64encode(packed).decode()}</DataArray>"
    )


def run_series(out_dir: Path) -> tuple[FieldSeries, FieldSeries]:
    """The two series of a run directory: ``fields.xdmf`` (P2) and ``fields_p1.xdmf``."""
    return FieldSeries(out_dir / "fields.xdmf"), FieldSeries(out_dir / "fields_p1.xdmf", p1=True)


def append_run_fields(out_dir: Path, t: float, grid: FieldGrid) -> None:
    """Append the fields at time t to both series of a run directory (rank 0)."""
    for series in run_series(out_dir):
        series.append(t, grid)


def prune_run_fields(out_dir: Path, t_keep: float) -> float | None:
    """Cut both series of a run directory to t <= t_keep; the last time left in both, or None.

    Files in another layout (a run written by an older femcell) are removed: the resumed run
    starts its series afresh rather than appending to a file it cannot extend. (A file with
    ``/steps`` is this layout even without ``/mesh``: pruning may have dropped mesh 0.)
    """
    import h5py

    lasts = []
    for series in run_series(out_dir):
        if series.h5.is_file():
            with h5py.File(series.h5, "r") as f:
                foreign = "steps" not in f
            if foreign:
                series.h5.unlink()
        lasts.append(series.prune(t_keep))
    if None in lasts or len(set(lasts)) != 1:  # one series lost a step the other kept
        keep = min((t for t in lasts if t is not None), default=None)
        if keep is None:
            for series in run_series(out_dir):
                series.h5.unlink(missing_ok=True)
                series.xdmf.unlink(missing_ok=True)
            return None
        return min(series.prune(keep) or -np.inf for series in run_series(out_dir))
    return lasts[0]
