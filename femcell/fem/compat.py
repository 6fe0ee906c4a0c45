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
- ``compile_once``, ``bind_cells``: one compiled form, bound to a new list of cells for its cell
  integral without compiling (or hashing the UFL form) again. 0.5.2 (Debian 12) has no entry
  point for it: ``bind_cells`` does what ``dolfinx.fem.form`` does after ``jit.ffcx_jit``, with
  new cell tags. 0.9.0 (Debian 13) has ``dolfinx.fem.compile_form`` and ``create_form`` with
  the integration entities of ``compute_integration_domains``.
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

import dataclasses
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
    "bind_cells",
    "cell_dofs",
    "compile_form",
    "compile_once",
    "CompiledOnce",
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


# dolfinx 0.9 makes a Form of a compiled form and integration entities (create_form); 0.5.2 only
# through dolfinx.fem.form, which hashes the UFL form and looks its kernel up on every call.
_HAS_CREATE_FORM = hasattr(dolfinx.fem, "create_form")


@dataclasses.dataclass(frozen=True)
class CompiledOnce:
    """A form compiled by :func:`compile_once`, to be bound to cells by :func:`bind_cells`.

    Args:
        mesh: the dolfinx Mesh of the form's arguments (the ufl domain's cargo is the C++ one).
        cell_id: the subdomain id of the form's cell integral.
        subdomains: the other integral types' subdomains, as ``dolfinx.fem.form`` passes them.
        build: makes the dolfinx Form of a complete ``subdomains`` dict.
    """

    mesh: object
    cell_id: int
    subdomains: dict
    build: functools.partial


def _subdomain_ids(form, integral_type: str) -> list:
    """The sorted subdomain ids of a UFL form's integrals of one type ("everywhere" left out)."""
    ids = set()
    for integral in form.integrals_by_type(integral_type):
        sid = integral.subdomain_id()
        ids.update(sid if isinstance(sid, tuple) else [sid])
    return sorted(ids - {"everywhere"})


def _integration_domains(mesh, integral_type: str, tags, ids) -> list:
    """0.9: [(id, entities)] of one integral type on its tags, as ``dolfinx.fem.form`` computes
    them (facets as (cell, local facet) pairs, owned entities only)."""
    if tags is None:
        return []
    kind = getattr(dolfinx.fem.IntegralType, integral_type)
    topology, tdim = mesh.topology, mesh.topology.dim
    topology.create_connectivity(tdim - 1, tdim)  # what facet integration entities need
    topology.create_connectivity(tdim, tdim - 1)
    domains = []
    for i in ids:
        entities = dolfinx.fem.compute_integration_domains(kind, topology, tags.find(i), tags.dim)
        domains.append((i, np.array(entities)))
    return domains


def compile_once(form) -> CompiledOnce:
    """Compile a UFL form with one cell integral ``dx(id)`` once, for :func:`bind_cells`.

    The cell integral's subdomain data is ignored (the cells are given to :func:`bind_cells`);
    the other integrals keep theirs, as compiled. Compiled with femcell's options
    (:func:`jit_kwargs`), the same kernel as :func:`compile_form` of the form. The form must
    have arguments (a vector or matrix form): their space gives the dolfinx Mesh.

    Raises:
        ValueError: if the form's cell integrals have no subdomain id or several.
        NotImplementedError: on 0.5.2 with a PETSc whose scalars are not float64.
    """
    ids = _subdomain_ids(form, "cell")
    if len(ids) != 1:
        raise ValueError(f"compile_once: one cell integral id expected, found {ids}")
    (domain,) = form.subdomain_data()
    data = form.subdomain_data()[domain]
    jit = jit_kwargs()[_JIT_KEYWORD]
    spaces = [arg.ufl_function_space() for arg in form.arguments()]
    mesh = spaces[0].mesh
    if _HAS_CREATE_FORM:
        options = {"scalar_type": dolfinx.default_scalar_type}
        with handing_back_claims():
            compiled = dolfinx.fem.compile_form(mesh.comm, form, options, jit)
        subdomains = {
            getattr(dolfinx.fem.IntegralType, name): _integration_domains(
                mesh, name, tags[0], _subdomain_ids(form, name)
            )
            for name, tags in data.items()
            if name != "cell"
        }
        # 0.9's Functions and Constants are the UFL coefficients and constants themselves
        build = functools.partial(
            dolfinx.fem.create_form,
            compiled,
            spaces,
            mesh,
            coefficient_map={c: c for c in form.coefficients()},
            constant_map={c: c for c in form.constants()},
        )
        return CompiledOnce(mesh, ids[0], subdomains, build)
    return _compile_once_052(form, mesh, ids[0], domain.ufl_cargo(), data, jit)


def _compile_once_052(form, mesh, cell_id: int, cpp_mesh, data: dict, jit: dict) -> CompiledOnce:
    """0.5.2: what ``dolfinx.fem.form`` does for a float64 form, the cell tags left open."""
    if np.dtype(PETSc.ScalarType) != np.float64:
        raise NotImplementedError("compile_once: written for real (float64) PETSc only")
    with handing_back_claims():
        ufcx_form, module, code = dolfinx.jit.ffcx_jit(
            mesh.comm, form, form_compiler_params={"scalar_type": "double"}, jit_params=jit
        )
    coefficients = form.coefficients()
    positions = ufcx_form.original_coefficient_position
    kinds = dolfinx.cpp.fem.IntegralType
    subdomains = {
        getattr(kinds, name): data.get(name)
        for name in ("exterior_facet", "interior_facet", "vertex")
    }
    formcls = type("Form", (dolfinx.fem.FormMetaClass, dolfinx.cpp.fem.Form_float64), {})
    build = functools.partial(
        formcls,
        ufcx_form,
        [arg.ufl_function_space()._cpp_object for arg in form.arguments()],
        [coefficients[positions[i]]._cpp_object for i in range(ufcx_form.num_coefficients)],
        [c._cpp_object for c in form.constants()],
        mesh=cpp_mesh,
        ffi=module.ffi,
        code=code,
    )
    return CompiledOnce(mesh, cell_id, subdomains, build)


def bind_cells(compiled: CompiledOnce, cells: np.ndarray):
    """The dolfinx Form of ``compiled`` with its cell integral on ``cells`` (local indices of
    owned cells) and its other integrals on their subdomains as compiled; no compilation.

    The cells are integrated in increasing order, as ``dolfinx.fem.form`` integrates the cells
    of a meshtags: the vectors are the same to the bit as those of :func:`compile_form` with
    the cells tagged by ``dolfinx.mesh.meshtags``.
    """
    cells = np.unique(np.asarray(cells, dtype=np.int32))
    mesh, cell_id = compiled.mesh, compiled.cell_id
    tdim = mesh.topology.dim
    if _HAS_CREATE_FORM:
        kind = dolfinx.fem.IntegralType.cell
        entities = dolfinx.fem.compute_integration_domains(kind, mesh.topology, cells, tdim)
        domain = [(cell_id, np.array(entities))]
        subdomains = {k: list(v) for k, v in compiled.subdomains.items()}  # create_form sorts them
        # create_form still walks the UFL form for its coefficients and constants (~0.4 ms a
        # form here, no hashing); its C++ creator that would skip that is not public in 0.9
    else:
        kind = dolfinx.cpp.fem.IntegralType.cell
        domain = dolfinx.mesh.meshtags(mesh, tdim, cells, np.full_like(cells, cell_id))
        subdomains = dict(compiled.subdomains)
    subdomains[kind] = domain
    return compiled.build(subdomains)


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
