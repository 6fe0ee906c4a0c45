"""What differs between the dolfinx releases femcell runs on, and nothing else.

femcell is tested on Debian 12 (dolfinx 0.5.2, basix 0.5, UFL 2022.2) and Debian 13 (dolfinx
0.9.0, basix 0.9, UFL 2024.2); see ``make test-debian12`` / ``make test-debian13``. Each helper
picks its branch by whether the newer entry point exists, not by version number:

- ``lagrange_space``, ``mixed_space``: elements are ``ufl.FiniteElement``, ``VectorElement`` and
  ``MixedElement`` in 0.5.2 (Debian 12), ``basix.ufl.element(..., shape=)`` and
  ``basix.ufl.mixed_element`` in 0.9.0 (Debian 13); the space is built by
  ``dolfinx.fem.FunctionSpace(mesh, element)`` in 0.5.2, ``dolfinx.fem.functionspace`` in 0.9.0.
- ``function_vector``: ``Function.vector`` (0.5.2), ``Function.x.petsc_vec`` (0.9.0).
- ``vtk_mesh``: ``dolfinx.plot.create_vtk_mesh`` (0.5.2), ``dolfinx.plot.vtk_mesh`` (0.9.0).
- ``geometry_dofmap``: ``Geometry.dofmap`` is an AdjacencyList in 0.5.2 (``.array`` flat), a
  (cells, nodes) array in 0.9.0; ``cell_dofs``: ``DofMap.list`` likewise.
- ``jit_kwargs``: the form compiler's options are ``jit_params`` in 0.5.2 and ``jit_options`` in
  0.9.0 (for ``form``, the function space and ``Expression``); femcell passes its wait for a
  form another process is compiling (:mod:`femcell.fem.jit_cache`). ``compile_form`` is
  ``dolfinx.fem.form`` with them.
- ``atan2``: ``ufl.atan_2`` in UFL 2022.2 (Debian 12), ``ufl.atan2`` in UFL 2024.2 (Debian 13).
- ``mesh_from_arrays``: a triangle mesh and its cell and facet tags from gmsh's arrays without
  importing gmsh (0.5.2's ``gmshio`` imports it at module import), with exactly the calls of
  0.5.2's ``gmshio.model_to_mesh``, so that a mesh read back from the array cache is the one
  gmsh's model gives. Written and tested for 0.5.2 only (:data:`MESH_FROM_ARRAYS`); elsewhere
  the mesh cache reads its gmsh files through gmsh as before.

Everything else femcell calls (forms, PETSc assembly, ``set_bc``, gmshio's ``model_to_mesh``,
``tabulate_dof_coordinates``, ``Expression`` with ``element.interpolation_points()``) has the
same signature on both and is called directly. One exception is the same on both releases and
stays here only until its caller (femcell/coupling/model.py) calls dolfinx itself:
``interpolate_expression``.
"""

from __future__ import annotations

import functools
import importlib.util
import inspect

import dolfinx
import dolfinx.jit
import dolfinx.plot
import numpy as np
import ufl
from petsc4py import PETSc

from .jit_cache import (
    JIT_WAIT_S,
    handing_back_claims,
    install_claim_guard,
    set_aside_stale_claims,
)

# basix 0.9 builds UFL elements in basix.ufl (UFL 2024.2 has no element classes of its own);
# basix 0.5 has no such module.
_HAS_BASIX_UFL = importlib.util.find_spec("basix.ufl") is not None
if _HAS_BASIX_UFL:
    import basix.ufl

__all__ = [
    "atan2",
    "cell_dofs",
    "compile_form",
    "function_vector",
    "geometry_dofmap",
    "interpolate_expression",
    "jit_kwargs",
    "lagrange_space",
    "mesh_from_arrays",
    "MESH_FROM_ARRAYS",
    "mixed_space",
    "vtk_mesh",
]


# every compile of this process, femcell's or dolfinx's own (the mesh's coordinate element)
install_claim_guard()

_JIT_KEYWORD = (
    "jit_options"
    if "jit_options" in inspect.signature(dolfinx.fem.form).parameters
    else "jit_params"
)


def _jit_cache_dir() -> str:
    if hasattr(dolfinx.jit, "get_options"):
        return dolfinx.jit.get_options()["cache_dir"]
    return dolfinx.jit.get_parameters()["cache_dir"]


@functools.cache
def _set_aside_stale_claims_once() -> None:
    set_aside_stale_claims(_jit_cache_dir())  # once per process, before its first compile


def jit_kwargs() -> dict:
    """The keyword argument that hands dolfinx femcell's compiler options."""
    _set_aside_stale_claims_once()
    return {_JIT_KEYWORD: {"timeout": JIT_WAIT_S}}


def compile_form(form):
    """``dolfinx.fem.form`` with femcell's compiler options (:func:`jit_kwargs`)."""
    with handing_back_claims():
        return dolfinx.fem.form(form, **jit_kwargs())


def _function_space(mesh, element):
    with handing_back_claims():
        if hasattr(dolfinx.fem, "functionspace"):
            return dolfinx.fem.functionspace(mesh, element, **jit_kwargs())
        return dolfinx.fem.FunctionSpace(mesh, element, **jit_kwargs())


def _cell_name(mesh) -> str:
    """The cell as basix names it ("triangle")."""
    return dolfinx.cpp.mesh.to_string(mesh.topology.cell_type)


def _lagrange_element(mesh, degree: int, shape: tuple[int, ...] = ()):
    if _HAS_BASIX_UFL:
        return basix.ufl.element("Lagrange", _cell_name(mesh), degree, shape=shape or None)
    if shape:
        return ufl.VectorElement("Lagrange", mesh.ufl_cell(), degree, dim=shape[0])
    return ufl.FiniteElement("Lagrange", mesh.ufl_cell(), degree)


def lagrange_space(mesh, degree: int, shape: tuple[int, ...] = ()):
    """A continuous Lagrange space, scalar or vector-valued."""
    return _function_space(mesh, _lagrange_element(mesh, degree, shape))


def mixed_space(
    mesh, vector_degree: int = 2, scalar_degree: int = 1, components: int | None = None
):
    """The Taylor–Hood mixed space [P(vector_degree)]^c x P(scalar_degree), with c the
    geometric dimension, or ``components`` (three for one azimuthal mode on the (r, z) mesh)."""
    gdim = mesh.geometry.dim if components is None else components
    parts = [
        _lagrange_element(mesh, vector_degree, (gdim,)),
        _lagrange_element(mesh, scalar_degree),
    ]
    element = basix.ufl.mixed_element(parts) if _HAS_BASIX_UFL else ufl.MixedElement(parts)
    return _function_space(mesh, element)


def function_vector(u: dolfinx.fem.Function) -> PETSc.Vec:
    """The PETSc vector (with ghosts) behind a Function."""
    return u.x.petsc_vec if hasattr(u.x, "petsc_vec") else u.vector


def vtk_mesh(V_or_mesh):
    """(topology, cell_types, geometry) arrays for a pyvista UnstructuredGrid."""
    if hasattr(dolfinx.plot, "vtk_mesh"):
        return dolfinx.plot.vtk_mesh(V_or_mesh)
    return dolfinx.plot.create_vtk_mesh(V_or_mesh)


def interpolate_expression(f: dolfinx.fem.Function, expr) -> None:
    """Interpolate a UFL expression into f (the same on both releases; see the module docstring)."""
    points = f.function_space.element.interpolation_points()
    with handing_back_claims():
        compiled = dolfinx.fem.Expression(expr, points, **jit_kwargs())
    f.interpolate(compiled)


def geometry_dofmap(mesh) -> np.ndarray:
    """The geometry nodes of each cell, as a (cells, nodes per cell) array."""
    dofmap = mesh.geometry.dofmap
    if isinstance(dofmap, np.ndarray):
        return dofmap
    return dofmap.array.reshape(dofmap.num_nodes, -1)


def cell_dofs(V) -> np.ndarray:
    """The dofs of each local cell of a function space, as a (cells, dofs per cell) array of
    local vector indices (block size expanded)."""
    dofmap = V.dofmap
    cells = dofmap.list if isinstance(dofmap.list, np.ndarray) else dofmap.list.array
    bs = dofmap.index_map_bs
    cells = np.asarray(cells).reshape(-1, dofmap.dof_layout.num_dofs)
    if bs == 1:
        return cells
    return (cells[:, :, None] * bs + np.arange(bs)).reshape(cells.shape[0], -1)


def atan2(y, x):
    """UFL's two-argument arctangent (``atan_2`` in UFL 2022.2, ``atan2`` in UFL 2024.2)."""
    return ufl.atan2(y, x) if hasattr(ufl, "atan2") else ufl.atan_2(y, x)


#: Whether :func:`mesh_from_arrays` is available (dolfinx 0.5.2, see the module docstring).
MESH_FROM_ARRAYS = not _HAS_BASIX_UFL and hasattr(dolfinx.cpp.io, "distribute_entity_data")

_GMSH_TRIANGLE, _GMSH_LINE = 2, 1  # gmsh's element type ids of a 3-node triangle and 2-node line


def mesh_from_arrays(comm, cells, x, cell_values, facets, facet_values, gdim: int = 2):
    """(mesh, cell_tags, facet_tags) of a first-order triangle mesh given as gmsh arrays on one
    rank (0-based node numbers in gmsh's order, empty arrays on the other ranks), distributed
    over ``comm`` as 0.5.2's ``gmshio.model_to_mesh`` distributes a gmsh model.

    Raises:
        NotImplementedError: on a dolfinx without :data:`MESH_FROM_ARRAYS`.
    """
    if not MESH_FROM_ARRAYS:
        raise NotImplementedError("mesh_from_arrays: written for dolfinx 0.5.2 only")
    from dolfinx import cpp
    from dolfinx.mesh import create_mesh, meshtags_from_entities

    cell = ufl.Cell("triangle", geometric_dimension=gdim)
    scalar = ufl.FiniteElement("Lagrange", cell, 1, variant="equispaced")
    domain = ufl.Mesh(ufl.VectorElement(scalar))
    cell_type = cpp.mesh.to_type(str(domain.ufl_cell()))
    cells = np.asarray(cells)[:, cpp.io.perm_gmsh(cell_type, 3)]
    mesh = create_mesh(comm, cells, np.asarray(x)[:, :gdim], domain)
    tdim = mesh.topology.dim
    entities, values = cpp.io.distribute_entity_data(mesh._mesh, tdim, cells, cell_values)
    mesh.topology.create_connectivity(tdim, 0)
    adj = cpp.graph.AdjacencyList_int32(entities)
    cell_tags = meshtags_from_entities(mesh, tdim, adj, values.astype(np.int32))
    cell_tags.name = "Cell tags"
    facet_type = cpp.mesh.cell_entity_type(cell_type, tdim - 1, 0)
    facets = np.asarray(facets)[:, cpp.io.perm_gmsh(facet_type, 2)]
    entities, values = cpp.io.distribute_entity_data(mesh._mesh, tdim - 1, facets, facet_values)
    mesh.topology.create_connectivity(tdim - 1, tdim)
    adj = cpp.graph.AdjacencyList_int32(entities)
    facet_tags = meshtags_from_entities(mesh, tdim - 1, adj, values.astype(np.int32))
    facet_tags.name = "Facet tags"
    return mesh, cell_tags, facet_tags
