"""What a slab mesh will cost, estimated from its sizes before gmsh is called.

gmsh meshes the slab to the size field of :mod:`femcell.fem.mesh`: the smallest of h_max and,
for each refined set S (the bottom, its surface layer or band, the axis corner, the last unit
of the bottom before the rim, the rim corner, extra bands), ``h_S + k dist(x, S)`` with
``k = growth - 1``. A triangulation to a size field h has about ``CELLS_PER_AREA / h**2``
triangles per unit area and its bottom curve about ``1 / h`` edges per unit length, so

* bottom edges ``E ~ integral of 1 / h(r, 0) dr`` (gmsh meshes the curves first, to this
  integral), and the film has ``N = 2 E + 1`` P2 nodes;
* cells ``~ CELLS_PER_AREA * integral of h**-2 over the slab``, the integral bounded by the sum
  over the refined sets of their own integrals (each is exact alone; where two overlap the sum
  counts both, so the estimate errs on the large side).

The memory of a run is dominated by a few dense N x N matrices (the slab's compliance on the
bottom nodes, the film's Schur complement and its LU, the dense film Jacobian) and by the
slab's sparse LU, about proportional to the cells: ``bytes ~ BASE + DENSE_COPIES * 8 N**2 +
BYTES_PER_CELL * cells`` per MPI rank. The constants are calibrated against real meshes and
runs (tests/fem/test_mesh_budget.py checks cells and bottom edges against create_mesh on
several parameter sets within :data:`STATED_FACTOR`, and the memory against measured peaks).

:func:`check_budget` refuses (a :class:`~femcell.config.validation.SceneError`, exit 2) a mesh
whose estimate exceeds :func:`memory_limit`, naming the key that drives the cost; the scene
calls it on validation (:func:`check_scene`), so every command refuses before any work, and
:func:`femcell.fem.mesh.create_mesh` calls it for meshes built in code.

Pure Python (no gmsh, dolfinx or numpy): it runs while a scene is validated.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

from femcell.config.validation import SceneError

__all__ = [
    "BASE_BYTES",
    "BYTES_PER_CELL",
    "CELLS_PER_AREA",
    "DENSE_COPIES",
    "LAYER_THICKNESS",
    "MEASURED_PEAKS",
    "STATED_FACTOR",
    "MeshEstimate",
    "MeshSizes",
    "check_budget",
    "check_scene",
    "estimate",
    "memory_limit",
    "memory_of",
    "parse_bytes",
    "params_sizes",
    "scene_sizes",
]

#: Triangles per unit area of a gmsh frontal-Delaunay mesh of size 1 (an equilateral
#: triangle of side h has area sqrt(3)/4 h**2, so at most 4/sqrt(3) = 2.31).
CELLS_PER_AREA = 2.31
#: Dense N x N float64 matrices a run holds at once, and bytes per cell of the slab's operator
#: and sparse LU (peak RSS of short two-phase runs, MEASURED_PEAKS, fitted and rounded up).
DENSE_COPIES = 8.0
BYTES_PER_CELL = 12e3
#: The interpreter with dolfinx, PETSc and the forms loaded, before any mesh.
BASE_BYTES = 200e6
#: The peaks the memory model is fitted to: (cells, film nodes, peak RSS in bytes) of
#: ``femcell run two-phase`` to t = 1e-3 at h_surface 0.1, 0.05, 0.025 and (growth 3, h_max 1,
#: few cells for many film nodes) 0.0125; main at e72526e, dolfinx 0.5.2, serial, 2026-12-22.
MEASURED_PEAKS = (
    (2142, 479, 204.6 * 2**20),
    (4501, 939, 271.2 * 2**20),
    (9337, 1859, 490.5 * 2**20),
    (4224, 3693, 1099.4 * 2**20),
)
#: The estimate of cells and bottom edges is within this factor of gmsh's counts.
STATED_FACTOR = 1.5
#: Thickness of the surface layer a front with a pressure jump gets (the singular
#: subtraction's cut-off radius, femcell.physics.singular.RHO_MAX; a test pins them equal).
LAYER_THICKNESS = 0.5
#: Band ends are rounded outwards to this (femcell.coupling.model.BAND_QUANTUM); the scene's
#: estimate takes a band this much wider on each side.
_BAND_SLACK = 1.0
_QUADRATURE_POINTS = 24
#: The largest cells gmsh makes in the unit-thick slab whatever h_max allows (two across it).
_LARGEST_CELL = 0.5


@dataclass(frozen=True)
class MeshSizes:
    """The size controls of one slab mesh (as :class:`femcell.fem.mesh.MeshParams` resolves
    them), and for each the key a user sets, to name in a refusal."""

    Rout: float
    h_surface: float
    growth: float
    h_max: float
    h_rim: float
    h_corner: float
    h_axis: float
    bottom_points: tuple[float, ...] = ()
    bands: tuple[tuple[float, float, float], ...] = ()
    surface_layer: float = 0.0
    layer_band: tuple[float, float] | None = None
    keys: dict[str, str] = field(default_factory=dict)

    def key(self, name: str) -> str:
        """The user's name of a size (``numerics.h_surface``), else ``MeshParams.name``."""
        return self.keys.get(name, f"MeshParams.{name}")


@dataclass(frozen=True)
class MeshEstimate:
    """The estimated mesh and the memory one MPI rank of a run on it needs."""

    cells: float
    bottom_edges: float
    bytes: float
    #: The size whose refined set contributes most of the film nodes and cells.
    driver: str

    @property
    def film_nodes(self) -> float:
        """P2 nodes of the bottom line, the film's unknowns."""
        return 2 * self.bottom_edges + 1

    @property
    def slab_dofs(self) -> float:
        """Taylor-Hood P2/P1 dofs: 2 (vertices + edges) + vertices, ~4.5 per cell."""
        return 4.5 * self.cells


@dataclass(frozen=True)
class _Refined:
    """A refined set [a, b] x [0, top] (a point: a == b, top == 0) of size h, growing with
    distance; ``ends`` counts its ends inside the slab (the bottom's whole length has none)."""

    a: float
    b: float
    top: float
    h: float
    ends: int
    name: str


def _refined_sets(s: MeshSizes) -> list[_Refined]:
    R = s.Rout
    sets = []
    r0, r1 = (0.0, R) if s.layer_band is None else s.layer_band
    # the bottom: with the surface layer over [r0, r1], without it on either side
    sets.append(_Refined(r0, r1, s.surface_layer, s.h_surface, (r0 > 0) + (r1 < R), "h_surface"))
    if r0 > 0:
        sets.append(_Refined(0.0, r0, 0.0, s.h_surface, 1, "h_surface"))
    if r1 < R:
        sets.append(_Refined(r1, R, 0.0, s.h_surface, 1, "h_surface"))
    sets.append(_Refined(0.0, 0.0, 0.0, s.h_axis, 1, "h_axis"))
    sets.append(_Refined(max(R - 1.0, 0.0), R, 0.0, s.h_rim, 1, "h_rim"))
    sets.append(_Refined(R, R, 0.0, s.h_corner, 1, "h_corner"))
    for r0, r1, h in s.bands:
        sets.append(_Refined(r0, r1, 0.0, h, (r0 > 0) + (r1 < R), "bands"))
    return sets


def _log_quadrature(h: float, k: float, s_max: float, weight) -> float:
    """Integral over s in [0, s_max] of ``weight(s, h + k s) / (h + k s)**2`` (midpoint rule in
    u = ln(h + k s), where the integrand is smooth at every scale)."""
    if s_max <= 0:
        return 0.0
    u0, u1 = math.log(h), math.log(h + k * s_max)
    du = (u1 - u0) / _QUADRATURE_POINTS
    total = 0.0
    for i in range(_QUADRATURE_POINTS):
        g = math.exp(u0 + (i + 0.5) * du)  # h + k s
        total += weight((g - h) / k, g) / g  # ds / (h + k s)**2 = du / (k g)
    return total * du / k


def _area_integral(S: _Refined, k: float, h_max: float, Rout: float) -> float:
    """Integral of (h_S + k d)**-2 - h_max**-2 where positive, d = distance to S in the slab."""
    if S.h >= h_max:
        return 0.0
    reach = min((h_max - S.h) / k, Rout + 1.0)
    inside = (S.b - S.a) * S.top * (S.h**-2 - h_max**-2)
    free = max(1.0 - S.top, 0.0)  # height left above the set

    def weight(s: float, size: float) -> float:
        # the length of the curve d = s inside the slab, times 1 - (size / h_max)**2: the
        # integrand less the h_max**-2 every point of the slab already counts
        arc = s * math.asin(min(1.0, free / s)) if s > 0 else 0.0
        length = (S.b - S.a) * (s <= free) + S.ends * (S.top + arc)
        return length * (1.0 - (size / h_max) ** 2)

    return inside + _log_quadrature(S.h, k, reach, weight)


def _bottom_integral(S: _Refined, k: float, h_surface: float) -> float:
    """Edges the set adds to the bottom beyond R / h_surface: the integral of 1/h - 1/h_surface
    along the bottom where its size is below h_surface."""
    if S.h >= h_surface:
        return 0.0
    reach = (h_surface - S.h) / k
    per_end = math.log(h_surface / S.h) / k - reach / h_surface
    return (S.b - S.a) * (1 / S.h - 1 / h_surface) + S.ends * per_end


def estimate(sizes: MeshSizes) -> MeshEstimate:
    """The estimated cells, bottom edges and memory of the mesh of ``sizes``."""
    k, R = sizes.growth - 1.0, sizes.Rout
    try:
        sets = _refined_sets(sizes)
        edges = {S.name: _bottom_integral(S, k, sizes.h_surface) for S in sets}
        edges["h_surface"] = edges.get("h_surface", 0.0) + R / sizes.h_surface
        area, cap = {}, min(sizes.h_max, _LARGEST_CELL)
        for S in sets:
            area[S.name] = area.get(S.name, 0.0) + _area_integral(S, k, cap, R)
        bottom_edges = sum(edges.values()) + len(sizes.bottom_points)
        cells = CELLS_PER_AREA * (R / cap**2 + sum(area.values()))
        nodes = 2 * bottom_edges + 1
        memory = memory_of(cells, nodes)
    except (OverflowError, ZeroDivisionError, ValueError):
        return MeshEstimate(math.inf, math.inf, math.inf, "h_surface")
    cost = {name: DENSE_COPIES * 32.0 * edges.get(name, 0.0) * bottom_edges for name in edges}
    for name, a in area.items():
        cost[name] = cost.get(name, 0.0) + BYTES_PER_CELL * CELLS_PER_AREA * a
    driver = max(cost, key=cost.get) if cost else "h_surface"
    return MeshEstimate(cells, bottom_edges, memory, driver)


def memory_of(cells: float, film_nodes: float) -> float:
    """Peak bytes of one rank of a run on a mesh of ``cells`` with ``film_nodes`` film nodes."""
    return BASE_BYTES + DENSE_COPIES * 8.0 * film_nodes**2 + BYTES_PER_CELL * cells


def parse_bytes(text: str) -> float:
    """``"16G"``, ``"512M"``, ``"2.5e9"`` as bytes (K, M, G, T: powers of 1024)."""
    text = text.strip().upper().removesuffix("B")
    scale = {"K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}.get(text[-1:], 1)
    number = float(text[:-1] if scale > 1 else text)
    if not math.isfinite(number) or number <= 0:
        raise ValueError(f"not a positive size: {text!r}")
    return number * scale


def memory_limit() -> tuple[float, str]:
    """The memory a run may use on this machine, and where that figure comes from:
    ``$FEMCELL_MEMORY_LIMIT`` if set, else 80% of the physical memory (shared by the MPI
    ranks of this node)."""
    given = os.environ.get("FEMCELL_MEMORY_LIMIT")
    if given:
        try:
            return parse_bytes(given), "FEMCELL_MEMORY_LIMIT"
        except ValueError:
            raise SceneError(
                f"FEMCELL_MEMORY_LIMIT = {given!r}: must be a size such as 16G or 512M"
            ) from None
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return math.inf, "unknown physical memory"
    return 0.8 * total, "80% of the physical memory; FEMCELL_MEMORY_LIMIT sets it"


def _ranks_here() -> int:
    """MPI ranks of this run on this node, as the launcher tells (each holds the dense
    matrices)."""
    for name in ("OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS", "PMI_SIZE"):
        value = os.environ.get(name, "")
        if value.isdigit() and int(value) > 0:
            return int(value)
    return 1


def _gigabytes(n: float) -> str:
    return "inf" if not math.isfinite(n) else f"{n / 2**30:.3g} GiB"


def check_budget(sizes: MeshSizes) -> MeshEstimate:
    """The estimate of ``sizes``, refusing a mesh whose run would not fit in memory.

    Raises:
        SceneError: The estimated memory (per rank, times the ranks on this node) exceeds
            :func:`memory_limit`; the message names the key that drives the cost, the
            estimated cells and film nodes, and the memory against the limit.
    """
    est = estimate(sizes)
    limit, source = memory_limit()
    ranks = _ranks_here()
    if est.bytes * ranks <= limit:
        return est
    name = est.driver
    value = getattr(sizes, name, None) if name != "bands" else sizes.bands
    on = f" x {ranks} ranks" if ranks > 1 else ""
    raise SceneError(
        f"{sizes.key(name)} = {value!r}: the slab mesh would have ~{est.cells:.2g} cells and"
        f" ~{est.film_nodes:.2g} film nodes, needing ~{_gigabytes(est.bytes)}{on} of memory,"
        f" more than the {_gigabytes(limit)} allowed ({source}); use a coarser mesh"
        f" (larger {sizes.key(name)}) or a smaller {sizes.key('Rout')}"
    )


_SCENE_KEYS = {
    "Rout": "cell.Rout",
    "h_surface": "numerics.h_surface",
    "growth": "numerics.growth",
    "h_max": "numerics.h_max",
    "h_rim": "numerics.h_rim",
    "h_corner": "numerics.h_corner",
    "h_axis": "cell.r_inlet",
}


def scene_sizes(scene: Any) -> MeshSizes:
    """The largest mesh a scene asks for (its initial mesh, or any front band it moves to):
    the sizes of :func:`femcell.coupling.model.mesh_params`, with a front band taken a little
    wider than it can be."""
    num, cell, bubble = scene.numerics, scene.cell, scene.bubble
    Rout, h_rim = cell.Rout, num.h_rim
    sizes: dict[str, Any] = dict(h_axis=num.h_surface)
    if not scene.two_phase:
        sizes.update(bottom_points=(cell.r_inlet,), h_axis=min(num.h_surface, cell.r_inlet))
    jump = scene.two_phase and (bubble.Gamma > 0 or bubble.H > 0)
    if jump and num.singular_subtraction:
        sizes["surface_layer"] = LAYER_THICKNESS
        width = num.front_band + 2 * _BAND_SLACK
        if num.front_band and width < Rout:
            sizes["layer_band"] = (0.0, width)  # where it lies does not change the cost
    corner = h_rim / 10 if num.h_corner is None else num.h_corner
    return MeshSizes(
        Rout, num.h_surface, num.growth, num.h_max, h_rim, corner, keys=_SCENE_KEYS, **sizes
    )


def check_scene(scene: Any) -> MeshEstimate:
    """:func:`check_budget` of :func:`scene_sizes` (the scene's validation calls it)."""
    return check_budget(scene_sizes(scene))


def params_sizes(params: Any) -> MeshSizes:
    """The sizes of a :class:`femcell.fem.mesh.MeshParams`."""
    return MeshSizes(
        params.Rout,
        params.h_surface,
        params.growth,
        params.h_max,
        params.rim_size,
        params.corner_size,
        params.axis_size,
        tuple(params.bottom_points),
        tuple(params.bands),
        params.surface_layer,
        None if params.layer_band is None else tuple(params.layer_band),
    )
