"""The dolfinx-version helpers give the same spaces, vectors and values on either release."""

from __future__ import annotations

import dolfinx
import dolfinx.fem
import dolfinx.fem.petsc
import dolfinx.jit
import numpy as np
import pytest
import ufl
from mpi4py import MPI

from femcell.fem import compat
from femcell.fem.mesh import BOTTOM


@pytest.fixture
def mesh(rectangle_mesh):
    return rectangle_mesh(2.0, 4, 3)[0]


def test_lagrange_spaces(mesh):
    scalar, vector = compat.lagrange_space(mesh, 2), compat.lagrange_space(mesh, 2, (2,))
    # P2 on a 4 x 3 structured triangle mesh: (2*4 + 1) * (2*3 + 1) nodes
    assert scalar.dofmap.index_map.size_global == 9 * 7
    assert (scalar.dofmap.index_map_bs, vector.dofmap.index_map_bs) == (1, 2)
    assert vector.dofmap.index_map.size_global == 9 * 7
    f = dolfinx.fem.Function(scalar)
    f.interpolate(lambda x: x[0] ** 2 - 3 * x[0] * x[1])  # P2 holds it exactly
    x = scalar.tabulate_dof_coordinates()
    assert np.allclose(f.x.array, x[:, 0] ** 2 - 3 * x[:, 0] * x[:, 1], atol=1e-13)


def test_mixed_space_is_taylor_hood(mesh):
    W = compat.mixed_space(mesh)
    V, _ = W.sub(0).collapse()
    Q, _ = W.sub(1).collapse()
    assert V.dofmap.index_map.size_global * V.dofmap.index_map_bs == 2 * 9 * 7
    assert Q.dofmap.index_map.size_global == 5 * 4
    n = W.dofmap.index_map.size_global * W.dofmap.index_map_bs
    assert n == 2 * 9 * 7 + 5 * 4


def test_function_vector_is_the_function_storage(mesh):
    u = dolfinx.fem.Function(compat.lagrange_space(mesh, 1))
    vec = compat.function_vector(u)
    vec.set(2.5)
    assert np.all(u.x.array[: vec.getLocalSize()] == 2.5)
    u.x.array[0] = -1.0
    assert vec.getArray()[0] == -1.0


def test_vtk_mesh_matches_p2_nodes(mesh):
    V = compat.lagrange_space(mesh, 2)
    topology, cell_types, x = compat.vtk_mesh(V)
    n_cells = mesh.topology.index_map(2).size_local + mesh.topology.index_map(2).num_ghosts
    assert cell_types.size == n_cells
    assert topology.size == n_cells * 7  # a count then six nodes per quadratic triangle
    assert np.array_equal(x, V.tabulate_dof_coordinates())


def test_geometry_dofmap(mesh):
    cells = compat.geometry_dofmap(mesh)
    n_cells = mesh.topology.index_map(2).size_local + mesh.topology.index_map(2).num_ghosts
    assert cells.shape == (n_cells, 3)
    area = np.abs(np.cross(*np.diff(mesh.geometry.x[cells][:, :, :2], axis=1).swapaxes(0, 1)))
    total = mesh.comm.allreduce(area[: mesh.topology.index_map(2).size_local].sum(), op=MPI.SUM)
    assert total / 2 == pytest.approx(2.0, rel=1e-13)


def test_atan2_and_expression_interpolation(mesh):
    """atan2 of UFL coordinates, interpolated, equals numpy's at the nodes (all four quadrants)."""
    V = compat.lagrange_space(mesh, 1)
    X = ufl.SpatialCoordinate(mesh)
    f = dolfinx.fem.Function(V)
    compat.interpolate_expression(f, compat.atan2(X[1] - 0.5, X[0] - 1.0))
    x = V.tabulate_dof_coordinates()
    assert np.allclose(f.x.array, np.arctan2(x[:, 1] - 0.5, x[:, 0] - 1.0), atol=1e-14)


def test_compile_once_and_bind_cells_give_compile_forms_vectors(rectangle_mesh, monkeypatch):
    """A form compiled once and bound to a cell list assembles to the same bits as the form
    compiled on meshtags of those cells (a Function, a Constant and a bottom integral in it),
    and binding compiles nothing; the bound form reads the Constant's value at assembly."""
    mesh, facet_tags = rectangle_mesh(2.0, 4, 3)
    V = compat.lagrange_space(mesh, 1)
    f = dolfinx.fem.Function(V)
    f.interpolate(lambda x: 1 + x[0] * x[1])
    c = dolfinx.fem.Constant(mesh, 2.5)
    X, v = ufl.SpatialCoordinate(mesh), ufl.TestFunction(V)
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=facet_tags)(BOTTOM)

    def linear_form(tags=None):
        dx = ufl.Measure("dx", domain=mesh, subdomain_data=tags, metadata={"quadrature_degree": 3})
        return c * f * X[0] * v * dx(1) + f * v * ds

    compiled = compat.compile_once(linear_form())
    jit = dolfinx.jit.ffcx_jit
    calls = []
    monkeypatch.setattr(dolfinx.jit, "ffcx_jit", lambda *a, **k: calls.append(1) or jit(*a, **k))
    owned = mesh.topology.index_map(2).size_local
    for cells in (np.arange(0, owned, 3), np.arange(owned // 2, owned), np.array([5, 1, 5, 2])):
        calls.clear()
        bound = compat.bind_cells(compiled, cells)
        assert not calls
        cells = np.unique(cells).astype(np.int32)
        tags = dolfinx.mesh.meshtags(mesh, 2, cells, np.ones_like(cells))
        for value in (2.5, -4.0):
            c.value = value
            got = dolfinx.fem.petsc.assemble_vector(bound).array
            want = dolfinx.fem.petsc.assemble_vector(compat.compile_form(linear_form(tags)))
            assert np.array_equal(got, want.array)
    with pytest.raises(ValueError, match="one cell integral id"):
        compat.compile_once(f * v * ufl.dx)
