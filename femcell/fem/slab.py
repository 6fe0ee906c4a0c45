"""The confined elastic slab: Taylor–Hood P2/P1, axisymmetric or planar, any Poisson ratio.

Non-dimensional (G = 1, slab thickness 1), in displacement–pressure form:

    -grad p_s + div(grad u + grad u^T) = 0,   div u + p_s / lambda = 0   in [0, Rout] x [0, 1],

lambda = 2 nu / (1 - 2 nu) (1/lambda = 0 at nu = 1/2: the paper's incompressible slab,
div u = 0); u = 0 on the top z = 1 and the rim r = Rout; u_r = 0 on the axis r = 0; on the
bottom z = 0 the fluid pressure p acts as a normal traction (sigma_zz = -p, sigma_rz = 0).
The pressure unknown is scaled, p_s = sqrt(2 nu) pi, so that the constraint row
-sqrt(2 nu) (q, div u) - (1 - 2 nu) (pi, q) stays symmetric and bounded for every
0 <= nu <= 1/2 (nu = 0 decouples pi = 0; nu = 1/2 is exactly the incompressible form, and as
nu -> 1/2 the mixed form does not lock). The operator is linear and independent of time, so it
is assembled and factored once per mesh; the coupled solver only ever changes the right-hand
side.

Three maps connect the slab to the 1-D film on its bottom line (see :mod:`femcell.fem.line`):

* the load map: nodal bottom loads -> right-hand side (``rhs``), and nodal pressures ->
  right-hand side through the weighted P2 mass matrix (``pressure_rhs``);
* the trace map: solution -> surface deflection w(r) = u_z(r, 0) at the bottom P2 nodes
  (``trace``), gathered on every rank;
* their composition, the compliance matrix C = T A^-1 T^T (``compliance``), the response of the
  bottom nodes to unit nodal loads, used for the block elimination in the coupled solver.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from . import compat
from .compliance import REDUNDANT_MAX_DOFS, BottomResponses, RedundantFactor
from .line import BottomLine
from .mesh import AXIS, BOTTOM, DEFAULT_CACHE, RIM, TOP, MeshParams, create_mesh
from .slab_forms import (
    bilinear_form,
    check_poisson_ratio,
    clamped_bcs,
    pressure_scale,
    strain,
    weighted_divergence,
)

__all__ = [
    "Slab",
    "SlabTimings",
    "check_poisson_ratio",
    "pressure_scale",
    "surface_deflection",
    "strain",
    "weighted_divergence",
]


@dataclass
class SlabTimings:
    """Wall times (s) of the set-up phases, for benchmarks (``assemble`` includes compiling the
    form, which the JIT cache makes quick after the first run)."""

    assemble: float = 0.0
    factor: float = 0.0
    compliance: float = 0.0
    extra: dict = field(default_factory=dict)


class _BottomDofs:
    """Where the bottom P2 nodes of u_z live in the distributed solution vector."""

    def __init__(self, W, facet_tags, planar: bool):
        comm = W.mesh.comm
        Wz = W.sub(0).sub(1)
        Vz, _ = Wz.collapse()
        fdim = W.mesh.topology.dim - 1
        w_dofs, vz_dofs = dolfinx.fem.locate_dofs_topological(
            (Wz, Vz), fdim, facet_tags.find(BOTTOM)
        )
        n_owned = W.dofmap.index_map.size_local * W.dofmap.index_map_bs
        owned = w_dofs < n_owned
        local = w_dofs[owned].astype(np.int32)
        r_local = Vz.tabulate_dof_coordinates()[vz_dofs[owned], 0]
        global_idx = W.dofmap.index_map.local_to_global(local).astype(np.int64)
        counts = np.array(comm.allgather(local.size))
        r_all = np.concatenate(comm.allgather(r_local))
        g_all = np.concatenate(comm.allgather(global_idx))
        order = np.argsort(r_all, kind="stable")
        self.line = BottomLine(r_all[order], planar=planar)
        self.global_index = g_all[order]  # PETSc index of each bottom node, node order
        # node id of each of this rank's owned bottom dofs, for scatter/gather
        node_of = np.empty_like(order)
        node_of[order] = np.arange(order.size)
        start = int(np.sum(counts[: comm.rank]))
        self.local = local
        self.local_nodes = node_of[start : start + local.size]
        self.counts = counts
        self.displs = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.node_of_gathered = node_of
        self.comm = comm

    def gather(self, x: PETSc.Vec) -> np.ndarray:
        """Owned bottom entries of x, gathered on every rank in node order."""
        return self.gather_array(x.getArray(readonly=True))

    def gather_array(self, local_values: np.ndarray) -> np.ndarray:
        """:meth:`gather` of this rank's rows of a vector given as an array."""
        mine = np.ascontiguousarray(local_values[self.local])
        gathered = np.empty(int(self.counts.sum()))
        self.comm.Allgatherv(mine, [gathered, self.counts, self.displs, MPI.DOUBLE])
        out = np.empty_like(gathered)
        out[self.node_of_gathered] = gathered
        return out


class Slab:
    """The factored slab operator and its bottom-line maps.

    Args:
        mesh: dolfinx mesh of [0, Rout] x [0, 1].
        facet_tags: facet tags with BOTTOM, TOP, RIM, AXIS (see :mod:`femcell.fem.mesh`).
        planar: the 2-D Cartesian cell instead of the axisymmetric one.
        quadrature_degree: quadrature of the bilinear form (the hoop term is rational in r).
        factorization: "lu" or "cholesky" (MUMPS LDL^T of the symmetric indefinite matrix).
        mesh_params: the parameters the mesh was made from (kept so that callers can tell
            whether this slab can be reused for another scene).
        clamped: facet tags where u = 0 (default the top and the rim).
        roller: facet tags where u_r = 0 only (default the axis).
        nu: Poisson's ratio, 0 <= nu <= 1/2 (default 1/2, incompressible).
        parallel_factor: on more than one rank, "redundant" (the whole matrix factored on
            every rank, :class:`~femcell.fem.compliance.RedundantFactor`), "distributed"
            (MUMPS over the ranks) or "auto" (redundant up to
            :data:`~femcell.fem.compliance.REDUNDANT_MAX_DOFS` dofs).
    """

    def __init__(
        self,
        mesh,
        facet_tags,
        planar: bool = False,
        quadrature_degree: int = 5,
        factorization: str = "lu",
        mesh_params: MeshParams | None = None,
        clamped: tuple[int, ...] = (TOP, RIM),
        roller: tuple[int, ...] = (AXIS,),
        nu: float = 0.5,
        parallel_factor: str = "auto",
    ):
        self.nu = check_poisson_ratio(nu)
        if factorization not in ("lu", "cholesky"):
            raise ValueError(f"factorization = {factorization!r}: must be 'lu' or 'cholesky'")
        self.mesh = mesh
        self.mesh_params = mesh_params
        self.facet_tags = facet_tags
        self.comm = mesh.comm
        self.planar = planar
        self.timings = SlabTimings()
        self.W = self._space(mesh)
        self.clamped, self.roller = tuple(clamped), tuple(roller)
        self.bcs = self._boundary_conditions(self.W, facet_tags)
        t0 = time.perf_counter()
        self.a = compat.compile_form(self._form(self.W, planar, quadrature_degree))
        self.A = dolfinx.fem.petsc.assemble_matrix(self.a, bcs=self.bcs)
        self.A.assemble()
        self.timings.assemble = time.perf_counter() - t0
        t0 = time.perf_counter()
        self.redundant_factor = None  # the whole matrix factored on every rank (parallel)
        self.ksp = None  # distributed MUMPS (serial, or beyond REDUNDANT_MAX_DOFS)
        if parallel_factor not in ("auto", "redundant", "distributed"):
            raise ValueError(
                f"parallel_factor = {parallel_factor!r}: 'auto', 'redundant' or 'distributed'"
            )
        if self.comm.size > 1 and (
            parallel_factor == "redundant"
            or (parallel_factor == "auto" and self.num_dofs <= REDUNDANT_MAX_DOFS)
        ):
            self.redundant_factor = RedundantFactor(self.A, factorization)
        else:
            self.ksp = self._factor(factorization)
        self.timings.factor = time.perf_counter() - t0
        self._bottom = _BottomDofs(self.W, facet_tags, planar)
        self.line = self._bottom.line
        self._responses: BottomResponses | None = None  # compliance (and rows), once made
        self._blocks: dict[int, tuple[PETSc.Mat, PETSc.Mat]] = {}  # dense RHS/solution, by width

    # -- what a slab of another kind (femcell.fem.slab_mode: one azimuthal mode) overrides ----
    def _space(self, mesh):
        """The Taylor–Hood space of the slab's unknowns (u_r, u_z; p_s)."""
        return compat.mixed_space(mesh)

    def _boundary_conditions(self, W, facet_tags) -> list:
        """The homogeneous Dirichlet conditions: clamped facets and rollers."""
        return clamped_bcs(W, facet_tags, self.clamped, self.roller)

    def _form(self, W, planar: bool, quadrature_degree: int):
        """The bilinear form of the slab operator."""
        return bilinear_form(W, planar, quadrature_degree, self.nu)

    # -- linear algebra ---------------------------------------------------------------------
    def _factor(self, factorization: str) -> PETSc.KSP:
        ksp = PETSc.KSP().create(self.comm)
        ksp.setOperators(self.A)
        ksp.setType("preonly")
        pc = ksp.getPC()
        if factorization == "cholesky":
            self.A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        pc.setType(factorization)
        pc.setFactorSolverType("mumps")
        pc.setFactorSetUpSolverType()
        F = pc.getFactorMatrix()
        F.setMumpsIcntl(14, 80)  # workspace headroom: Taylor–Hood fill-in is larger than estimated
        ksp.setUp()
        return ksp

    @property
    def factor_matrix(self) -> PETSc.Mat:
        """The MUMPS factor (this rank's whole-matrix one under :class:`RedundantFactor`)."""
        if self.redundant_factor is not None:
            return self.redundant_factor.factor_matrix
        return self.ksp.getPC().getFactorMatrix()

    @property
    def num_dofs(self) -> int:
        """Global number of slab unknowns (u_r, u_z, p_s)."""
        return self.A.getSize()[0]

    def create_vector(self) -> PETSc.Vec:
        return self.A.createVecRight()

    def solve(self, b: PETSc.Vec, x: PETSc.Vec | None = None) -> PETSc.Vec:
        """One back-substitution with the stored factors: x = A^-1 b."""
        if x is None:
            x = self.create_vector()
        if self.redundant_factor is not None:
            return self.redundant_factor.solve(b, x)
        self.ksp.solve(b, x)
        if self.ksp.getConvergedReason() < 0:  # a failed MUMPS solve must not go unnoticed
            raise RuntimeError(f"slab solve failed: KSP reason {self.ksp.getConvergedReason()}")
        return x

    def solve_block(self, rhs: list[PETSc.Vec]) -> np.ndarray:
        """A^-1 of several right-hand sides in one multi-RHS back-substitution (MUMPS walks its
        factors once for all columns: three columns cost about 1.5 single solves). Returns
        this rank's rows of the solutions as columns (n_local x len(rhs)). The columns agree
        with :meth:`solve` to round-off, not bitwise (blocked instead of vector kernels).
        """
        k = len(rhs)
        if self.redundant_factor is not None:
            local = np.column_stack([v.getArray(readonly=True) for v in rhs])
            return self.redundant_factor.solve_columns(local)
        if k not in self._blocks:
            B = self.dense_columns(k)
            self._blocks[k] = (B, B.duplicate())
        B, X = self._blocks[k]
        arr = B.getDenseArray()
        for j, v in enumerate(rhs):
            arr[:, j] = v.getArray(readonly=True)
        self.factor_matrix.matSolve(B, X)
        return X.getDenseArray()

    def dense_columns(self, k: int) -> PETSc.Mat:
        """A zero dense matrix of k columns with the slab's row layout (multi-RHS solves)."""
        n_local, n_global = self.A.getLocalSize()[0], self.num_dofs
        B = PETSc.Mat().createDense(((n_local, n_global), (PETSc.DECIDE, k)), comm=self.comm)
        B.setUp()
        B.getDenseArray()[:] = 0.0
        B.assemble()
        return B

    def trace_of(self, local_values: np.ndarray) -> np.ndarray:
        """:meth:`trace` of a solution given as this rank's rows (a column of
        :meth:`solve_block`)."""
        return self._bottom.gather_array(local_values)

    # -- bottom-line maps -------------------------------------------------------------------
    def rhs(self, nodal_load: np.ndarray, out: PETSc.Vec | None = None) -> PETSc.Vec:
        """Right-hand side with the given consistent nodal loads on the bottom u_z dofs.

        ``nodal_load[i]`` is the integral of the traction times the P2 basis function of node
        i (times the weight); Dirichlet entries (the rim corner) are zeroed.
        """
        b = self.create_vector() if out is None else out
        b.zeroEntries()
        arr = b.getArray()
        arr[self._bottom.local] = np.asarray(nodal_load)[self._bottom.local_nodes]
        dolfinx.fem.petsc.set_bc(b, self.bcs)
        return b

    def dirichlet_rhs(self, values: Callable, out: PETSc.Vec | None = None) -> PETSc.Vec:
        """Right-hand side with no load whose solution takes u = values(x) on the clamped facets.

        ``values`` maps points x (shape (3, n)) to u (shape (2, n)). The lifting uses the
        unconstrained form and the factored matrix has identity rows on the Dirichlet dofs, so
        ``solve`` of this vector is the slab's response to the prescribed boundary motion.
        """
        b = self.create_vector() if out is None else out
        b.zeroEntries()
        bcs = clamped_bcs(self.W, self.facet_tags, self.clamped, self.roller, values=values)
        dolfinx.fem.petsc.apply_lifting(b, [self.a], bcs=[bcs])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        dolfinx.fem.petsc.set_bc(b, bcs)
        return b

    def pressure_rhs(self, p_nodes: np.ndarray, out: PETSc.Vec | None = None) -> PETSc.Vec:
        """Right-hand side for a bottom pressure given by its P2 nodal values."""
        return self.rhs(self.line.mass_matrix @ np.asarray(p_nodes, dtype=float), out)

    @property
    def bottom_index(self) -> np.ndarray:
        """Global PETSc index of the u_z dof of every bottom node, in node order."""
        return self._bottom.global_index

    def load_matrix(self) -> sp.csr_matrix:
        """What :meth:`rhs` does, as a sparse matrix (owned slab rows x bottom nodes): a nodal
        load goes to its owned bottom u_z row; Dirichlet rows (the rim corner) get nothing."""
        bottom = self._bottom
        keep = np.ones(bottom.local.size, dtype=bool)
        for bc in self.bcs:
            dofs, n_owned = bc.dof_indices()
            keep &= ~np.isin(bottom.local, dofs[:n_owned])
        return sp.csr_matrix(
            (np.ones(keep.sum()), (bottom.local[keep], bottom.local_nodes[keep])),
            shape=(self.A.getLocalSize()[0], self.line.num_nodes),
        )

    def trace(self, x: PETSc.Vec) -> np.ndarray:
        """Surface deflection w = u_z(r, 0) at the bottom P2 nodes, on every rank."""
        return self._bottom.gather(x)

    def deflection(self, p_nodes: np.ndarray) -> np.ndarray:
        """w at the bottom nodes for a bottom pressure given at the same nodes."""
        return self.trace(self.solve(self.pressure_rhs(p_nodes)))

    def compliance(self, block: int = 32, first: int = 0) -> np.ndarray:
        """C = T A^-1 T^T (N x N, symmetric): w at node i per unit nodal load at node j.

        Computed once and kept (:class:`femcell.fem.compliance.BottomResponses`: N
        back-substitutions, ``block`` right-hand sides at a time; in parallel on every rank's
        copy of the whole matrix, the columns shared out).
        """
        if self._responses is None:
            self._set_responses(BottomResponses(self, None, block))
        return self._responses.C

    def bottom_responses(self, rows: np.ndarray, block: int = 32) -> BottomResponses:
        """The compliance with the rows ``rows`` (this rank's owned local dofs) of
        A^-1 T^T kept: its :meth:`~BottomResponses.apply` is T A^-1 b without a
        back-substitution for every b that vanishes off ``rows`` (A is symmetric). Made with
        the compliance's solves (the compliance is kept too)."""
        rows = np.asarray(rows, dtype=np.int32)
        kept = self._responses
        if kept is None or kept.rows is None or not np.array_equal(kept.rows, rows):
            self._set_responses(BottomResponses(self, rows, block))
        return self._responses

    def _set_responses(self, responses: BottomResponses) -> None:
        self._responses = responses
        self.timings.compliance = responses.seconds

    @property
    def bottom_dofs(self) -> _BottomDofs:
        """Where the bottom nodes' u_z dofs live (local indices, node numbers, gathers)."""
        return self._bottom

    @cached_property
    def _collapsed(self):
        """((V_u, dofs), (V_p, dofs)): the displacement and pressure spaces and their dofs in
        W, collapsed once (a collapse builds a dofmap: ~0.3 s under MPI at every output)."""
        return self.W.sub(0).collapse(), self.W.sub(1).collapse()

    def displacement(self, x: PETSc.Vec) -> tuple[dolfinx.fem.Function, dolfinx.fem.Function]:
        """(u, p_s) as collapsed dolfinx Functions (for output and plotting)."""
        w = dolfinx.fem.Function(self.W)
        x.copy(compat.function_vector(w))
        w.x.scatter_forward()
        (V, u_dofs), (Q, p_dofs) = self._collapsed
        u, p = dolfinx.fem.Function(V), dolfinx.fem.Function(Q)
        u.x.array[:] = w.x.array[u_dofs]  # what Function.collapse copies, without a new space
        p.x.array[:] = w.x.array[p_dofs]
        if self.nu != 0.5:
            p.x.array[:] *= pressure_scale(self.nu)  # the unknown is p_s / sqrt(2 nu)
        u.name, p.name = "displacement", "solid_pressure"
        return u, p


def surface_deflection(
    pressure: Callable[[np.ndarray], np.ndarray],
    Rout: float,
    *,
    planar: bool = False,
    nu: float = 0.5,
    comm: MPI.Comm = MPI.COMM_WORLD,
    cache_dir=DEFAULT_CACHE,
    **mesh_options,
) -> tuple[np.ndarray, np.ndarray]:
    """Static surface deflection w(r) of the slab under a bottom pressure load p(r).

    Args:
        pressure: vectorised callable p(r) (non-dimensional, scale G b0/d).
        Rout: slab radius in slab thicknesses.
        planar: solve the 2-D Cartesian slab instead of the axisymmetric one.
        nu: Poisson's ratio, 0 <= nu <= 1/2 (default 1/2, the incompressible slab).
        comm: MPI communicator (the answer is the same on every rank).
        cache_dir: where meshes are cached (None: no cache).
        **mesh_options: :class:`femcell.fem.mesh.MeshParams` fields (``h_surface``, ``growth``,
            ``h_max``, ``h_rim``, ...).

    Returns:
        (r, w): the bottom P2 node radii, sorted, and the deflection u_z(r, 0) there (scale b0;
        positive w widens the gap).
    """
    nu = check_poisson_ratio(nu)
    slab_mesh = create_mesh(MeshParams(Rout=Rout, **mesh_options), comm=comm, cache_dir=cache_dir)
    slab = Slab(
        slab_mesh.mesh, slab_mesh.facet_tags, planar=planar, mesh_params=slab_mesh.params, nu=nu
    )
    load = slab.line.load_from_function(pressure)
    w = slab.trace(slab.solve(slab.rhs(load)))
    return slab.line.r.copy(), w
