"""Slab field files that ParaView, pyvista and meshio read whole.

* ``fields.xdmf`` + ``fields.h5``: the slab over time, **one grid per time** carrying both point
  fields, ``displacement`` (3-vector, z = 0) and ``solid_pressure``, at the P2 nodes on 6-node
  triangles (``Triangle_6``); ``fields_p1.xdmf`` is the same series on the P1 vertices (linear
  triangles) for readers without quadratic cells. Every grid names the same HDF5 mesh datasets
  directly, without XInclude: XInclude namespaces are read differently by the VTK XDMF readers
  of Debian 12 and 13 (VTK 9.1 / 9.3), while a plain DataItem reference is read by all of them.
* ``fields_final.vtu`` (and ``fields_final.pvd`` pointing to it): the final state, the same two
  P2 fields on one grid, written by meshio (VTU 1.0, which meshio itself reads back; dolfinx's
  VTU 2.2 it refuses).

The XDMF text is regenerated from the HDF5 contents after every append, so the pair is always
consistent and pruning a resumed run's later times never rewrites the XML through a parser
(which would rename namespaces). The fields are gathered to rank 0, which writes; the slab of
femcell is a 2-D mesh of a few thousand nodes, so the gather is cheap.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import h5py
import numpy as np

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


def xdmf_text(h5: h5py.File, h5name: str) -> str:
    """The XDMF 3 text describing every time stored in ``h5`` (sorted by time).

    Every grid references the mesh datasets ``/mesh/points`` and ``/mesh/cells`` directly.
    """
    points, cells = h5["mesh/points"], h5["mesh/cells"]
    topology = {6: "Triangle_6", 3: "Triangle"}[cells.shape[1]]
    mesh_xml = (
        f'<Topology TopologyType="{topology}" NumberOfElements="{cells.shape[0]}">'
        + _data_item(h5name, "/mesh/cells", cells.shape, "Int")
        + '</Topology><Geometry GeometryType="XYZ">'
        + _data_item(h5name, "/mesh/points", points.shape, "Float")
        + "</Geometry>"
    )
    steps = sorted(h5["steps"].items(), key=lambda kv: kv[1].attrs["t"])
    grids = []
    for key, group in steps:
        attrs = []
        for name in FIELD_NAMES:
            data = group[name]
            kind = "Vector" if data.ndim == 2 else "Scalar"
            attrs.append(
                f'<Attribute Name={quoteattr(name)} AttributeType="{kind}" Center="Node">'
                + _data_item(h5name, f"/steps/{key}/{name}", data.shape, "Float")
                + "</Attribute>"
            )
        t = repr(float(group.attrs["t"]))
        grids.append(
            f'<Grid Name="slab_{key}" GridType="Uniform"><Time Value="{t}"/>'
            + mesh_xml
            + "".join(attrs)
            + "</Grid>"
        )
    return (
        '<?xml version="1.0"?>\n<Xdmf Version="3.0"><Domain>'
        '<Grid Name="slab" GridType="Collection" CollectionType="Temporal">\n'
        + "\n".join(grids)
        + "\n</Grid></Domain></Xdmf>\n"
    )


def _replace_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class FieldSeries:
    """An XDMF/HDF5 time series of :class:`FieldGrid` on one fixed mesh (rank 0 only).

    Args:
        xdmf: The ``.xdmf`` path; the data go to the ``.h5`` beside it.
        p1: Store the vertex (P1) restriction instead of the P2 nodes.
    """

    def __init__(self, xdmf: str | Path, p1: bool = False):
        self.xdmf, self.p1 = Path(xdmf), p1
        self.h5 = self.xdmf.with_suffix(".h5")

    def times(self) -> list[float]:
        """The stored times, sorted (empty if there is no file)."""
        if not self.h5.is_file():
            return []
        with h5py.File(self.h5, "r") as f:
            return sorted(float(g.attrs["t"]) for g in f.get("steps", {}).values())

    def append(self, t: float, grid: FieldGrid) -> None:
        """Add the fields at time t (the first call writes the mesh); HDF5 closed after it."""
        grid = grid.p1() if self.p1 else grid
        new = not self.h5.is_file()
        with h5py.File(self.h5, "w" if new else "a") as f:
            if new:
                f["mesh/points"] = grid.points
                f["mesh/cells"] = grid.cells
                f.create_group("steps")
            elif f["mesh/points"].shape != grid.points.shape:
                raise ValueError(f"{self.h5}: the mesh changed; cannot append")
            key = f"{len(f['steps']):06d}"
            while key in f["steps"]:
                key = f"{int(key) + 1:06d}"
            group = f["steps"].create_group(key)
            for name, values in grid.point_data().items():
                group[name] = values
            group.attrs["t"] = float(t)  # last: a step without its time is not listed
            text = xdmf_text(f, self.h5.name)
        _replace_text(self.xdmf, text)

    def prune(self, t_keep: float) -> float | None:
        """Drop the times > t_keep (a resumed run) and incomplete steps; rewrite the XDMF.

        Returns:
            The last time left, or None.
        """
        if not self.h5.is_file():
            self.xdmf.unlink(missing_ok=True)
            return None
        with h5py.File(self.h5, "a") as f:
            for key in list(f.get("steps", {})):
                group = f["steps"][key]
                complete = "t" in group.attrs and all(n in group for n in FIELD_NAMES)
                if not complete or float(group.attrs["t"]) > t_keep:
                    del f["steps"][key]
            text = xdmf_text(f, self.h5.name)
            left = [float(g.attrs["t"]) for g in f["steps"].values()]
        _replace_text(self.xdmf, text)
        return max(left) if left else None


def write_final_vtu(out_dir: Path, grid: FieldGrid, t: float, stem: str = "fields_final") -> Path:
    """``<stem>.vtu`` (meshio, P2 triangles) and a ``<stem>.pvd`` naming it at time t."""
    import meshio

    vtu = out_dir / f"{stem}.vtu"
    mesh = meshio.Mesh(grid.points, [("triangle6", grid.cells)], point_data=grid.point_data())
    tmp = vtu.with_name(f".{vtu.stem}.{os.getpid()}.tmp.vtu")
    try:
        meshio.write(tmp, mesh, file_format="vtu")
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
    starts its series afresh rather than appending to a file it cannot extend.
    """
    lasts = []
    for series in run_series(out_dir):
        if series.h5.is_file():
            with h5py.File(series.h5, "r") as f:
                foreign = "steps" not in f or "mesh" not in f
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
