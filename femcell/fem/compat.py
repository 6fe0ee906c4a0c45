"""Every dolfinx-version-specific call femcell makes, in one place.

femcell is written against dolfinx 0.5.2 (Debian 12). Newer releases renamed a handful of entry
points (``dolfinx.plot.vtk_mesh``, ``basix.ufl`` elements, ``Function.x.petsc_vec``, gmshio's
``MeshData`` return value); porting femcell to them should need changes in this module alone.
"""

from __future__ import annotations

import dolfinx
import dolfinx.fem.petsc
import dolfinx.io
import dolfinx.io.gmshio  # 0.5.2's dolfinx.io does not import its gmshio submodule
import dolfinx.plot
import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

DOLFINX_VERSION = tuple(int(v) for v in dolfinx.__version__.split(".")[:2])

__all__ = [
    "DOLFINX_VERSION",
    "assemble_matrix",
    "assemble_scalar",
    "assemble_vector",
    "apply_lifting",
    "set_bc",
    "function_vector",
    "lagrange_space",
    "mixed_space",
    "model_to_mesh",
    "form",
    "vtk_file",
    "tabulate_dof_coordinates",
    "interpolate_expression",
    "vtk_mesh",
    "xdmf_file",
    "owned_size",
]


def model_to_mesh(model, comm: MPI.Comm, rank: int = 0, gdim: int = 2):
    """Convert the gmsh model living on ``rank`` into (mesh, cell_tags, facet_tags) on ``comm``.

    (0.5.2's ``gmshio.read_from_msh`` is broken — it returns an undefined name — so cached
    ``.msh`` files are merged into a gmsh model by the caller and converted here.)
    """
    out = dolfinx.io.gmshio.model_to_mesh(model, comm, rank, gdim=gdim)
    return out[0], out[1], out[2]


def lagrange_space(mesh, degree: int, shape: tuple[int, ...] = ()):
    """A continuous Lagrange space, scalar or vector-valued."""
    if shape:
        element = ufl.VectorElement("Lagrange", mesh.ufl_cell(), degree, dim=shape[0])
    else:
        element = ufl.FiniteElement("Lagrange", mesh.ufl_cell(), degree)
    return dolfinx.fem.FunctionSpace(mesh, element)


def mixed_space(mesh, vector_degree: int = 2, scalar_degree: int = 1):
    """The Taylor–Hood mixed space [P(vector_degree)]^2 x P(scalar_degree)."""
    cell = mesh.ufl_cell()
    element = ufl.MixedElement(
        [
            ufl.VectorElement("Lagrange", cell, vector_degree),
            ufl.FiniteElement("Lagrange", cell, scalar_degree),
        ]
    )
    return dolfinx.fem.FunctionSpace(mesh, element)


def form(ufl_form, **kwargs):
    """Compile a UFL form."""
    return dolfinx.fem.form(ufl_form, **kwargs)


def assemble_matrix(a, bcs=()):
    """Assemble a bilinear form into an assembled PETSc matrix (Dirichlet rows: identity)."""
    A = dolfinx.fem.petsc.assemble_matrix(a, bcs=list(bcs))
    A.assemble()
    return A


def assemble_vector(L, out: PETSc.Vec | None = None) -> PETSc.Vec:
    """Assemble a linear form; ghost contributions are summed into their owners."""
    if out is None:
        b = dolfinx.fem.petsc.assemble_vector(L)
    else:
        with out.localForm() as loc:
            loc.set(0.0)
        dolfinx.fem.petsc.assemble_vector(out, L)
        b = out
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    return b


def assemble_scalar(M, comm: MPI.Comm) -> float:
    """Assemble a functional and sum it over the ranks of ``comm``."""
    return comm.allreduce(dolfinx.fem.assemble_scalar(M), op=MPI.SUM)


def apply_lifting(b: PETSc.Vec, a, bcs) -> None:
    """Lift non-homogeneous Dirichlet values into ``b`` (and sum ghosts)."""
    dolfinx.fem.petsc.apply_lifting(b, [a], bcs=[list(bcs)])
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)


def set_bc(b: PETSc.Vec, bcs) -> None:
    """Write Dirichlet values into ``b``."""
    dolfinx.fem.petsc.set_bc(b, list(bcs))


def function_vector(u: dolfinx.fem.Function) -> PETSc.Vec:
    """The PETSc vector (with ghosts) behind a Function."""
    return u.vector


def owned_size(V) -> int:
    """Number of degrees of freedom of V owned by this rank (block size included)."""
    return V.dofmap.index_map.size_local * V.dofmap.index_map_bs


def vtk_mesh(V_or_mesh):
    """(topology, cell_types, geometry) arrays for a pyvista UnstructuredGrid."""
    return dolfinx.plot.create_vtk_mesh(V_or_mesh)


def xdmf_file(comm: MPI.Comm, path: str, mode: str = "w"):
    """An XDMF file (ParaView reads it) for meshes and P1 functions."""
    return dolfinx.io.XDMFFile(comm, str(path), mode)


def vtk_file(comm: MPI.Comm, path: str, mode: str = "w"):
    """A VTK (.pvd) file; keeps higher-order Lagrange functions at their own degree."""
    return dolfinx.io.VTKFile(comm, str(path), mode)


def interpolate_expression(f: dolfinx.fem.Function, expr) -> None:
    """Interpolate a UFL expression into f (0.5: interpolation_points() is a method; later
    releases made it a property)."""
    points = f.function_space.element.interpolation_points
    points = points() if callable(points) else points
    f.interpolate(dolfinx.fem.Expression(expr, points))


def tabulate_dof_coordinates(V) -> np.ndarray:
    """Coordinates (n, 3) of the dofs of a (collapsed, scalar) space, ghosts included."""
    return V.tabulate_dof_coordinates()
