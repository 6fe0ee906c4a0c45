"""The gmsh mesh of a travelling-wave strip: the slab cut to -L_minus < x < L_plus, 0 < z < 1.

The strip lives in mesh coordinates r = x + L_minus in [0, L_minus + L_plus], so that the front
x = 0 sits at r = L_minus, a bottom vertex (the singular subtraction and the cut element of the
cell code expect the front inside [0, Rout]). The facet tags are those of :mod:`femcell.fem.mesh`:
BOTTOM (z = 0), TOP (z = 1), AXIS (the rear end x = -L_minus) and RIM (the front end
x = L_plus), so that :class:`femcell.fem.slab.Slab` takes it unchanged.

Sizes: ``h_front`` at the front point, growing like h_front + (growth - 1) rho with the distance
rho from it; within ``disc`` of it (the singular cut-off zone) at most ``h_surface``; along the
bottom ``h_surface`` (1 + |x| / spread), at most ``h_far``, growing with the height z at the
same rate; everywhere at most ``h_max``. Far from the front the solution
varies on the slab thickness or the (longer) decay length of the lubrication flow, so the far
bottom can be coarse, which keeps the number of bottom nodes (the size of the dense compliance)
small even for strips hundreds of thicknesses long.
"""

from __future__ import annotations

from dataclasses import dataclass

import dolfinx.io.gmshio  # 0.5.2's dolfinx.io does not import its gmshio submodule
import gmsh
from mpi4py import MPI

from .mesh import AXIS, BOTTOM, RIM, SLAB, TOP

__all__ = ["StripParams", "StripMesh", "create_strip"]


def _check(name: str, value, lo: float, hi: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"StripParams.{name} = {value!r} is not a number") from None
    if not (lo < v <= hi):
        raise ValueError(
            f"StripParams.{name} = {value!r} is out of range; allowed: {lo} < {name} <= {hi}"
        )
    return v


@dataclass(frozen=True)
class StripParams:
    """Geometry and size controls of the strip (non-dimensional, slab thickness 1).

    Attributes:
        L_minus: length behind the front (gas side), 1 < L_minus <= 1000.
        L_plus: length ahead of the front (liquid side), 1 < L_plus <= 1000.
        h_front: size at the front point, 0 < h_front <= h_surface.
        h_surface: size on the bottom next to the front, 0 < h_surface <= 0.5.
        h_far: largest size on the bottom, h_surface <= h_far <= 2.
        spread: distance over which the bottom size doubles, 0 < spread <= 100.
        growth: size ratio of neighbouring elements, 1 < growth <= 3.
        h_max: largest size anywhere, 0 < h_max <= 2.
        disc: radius around the front (the singular cut-off zone) meshed at h_surface or finer,
            0 < disc <= 5.
        core: half-width of the core around the front meshed independently of the lengths
            (so that changing L_minus, L_plus leaves the mesh there unchanged), 0 < core <= 100.
    """

    L_minus: float = 12.0
    L_plus: float = 12.0
    h_front: float = 0.01
    h_surface: float = 0.05
    h_far: float = 0.5
    spread: float = 3.0
    growth: float = 1.25
    h_max: float = 0.5
    disc: float = 0.6
    core: float = 24.0

    def __post_init__(self):
        for name, lo, hi in [
            ("L_minus", 1.0, 1000.0),
            ("L_plus", 1.0, 1000.0),
            ("h_surface", 0.0, 0.5),
            ("spread", 0.0, 100.0),
            ("growth", 1.0, 3.0),
            ("h_max", 0.0, 2.0),
            ("disc", 0.0, 5.0),
            ("core", 0.0, 100.0),
        ]:
            object.__setattr__(self, name, _check(name, getattr(self, name), lo, hi))
        object.__setattr__(self, "h_front", _check("h_front", self.h_front, 0.0, self.h_surface))
        h_far = _check("h_far", self.h_far, 0.0, 2.0)
        if h_far < self.h_surface:
            raise ValueError(f"StripParams.h_far = {h_far!r} must be >= h_surface")
        object.__setattr__(self, "h_far", h_far)

    @property
    def length(self) -> float:
        return self.L_minus + self.L_plus


@dataclass
class StripMesh:
    """A strip mesh, its facet tags and the parameters it was made from."""

    mesh: object
    facet_tags: object
    params: StripParams

    @property
    def front(self) -> float:
        """Mesh coordinate r of the front x = 0."""
        return self.params.L_minus


def _size_fields(p: StripParams) -> list[str]:
    k, xf = p.growth - 1.0, 0.0
    rho = f"sqrt((x - {xf!r}) * (x - {xf!r}) + y * y)"
    return [
        f"{p.h_front!r} + {k!r} * {rho}",
        # the cut-off disc of the subtracted singular solution keeps the surface size
        f"{p.h_surface!r} + {k!r} * 0.5 * (({rho} - {p.disc!r}) + abs({rho} - {p.disc!r}))",
        f"{p.h_surface!r} * (1 + abs(x - {xf!r}) / {p.spread!r}) + {k!r} * y",
        f"{p.h_far!r} + {k!r} * y",
        f"{p.h_max!r}",
    ]


def _build(p: StripParams) -> None:
    # A core [-core, core] around the front is its own surface, bounded by vertical lines whose
    # positions do not depend on L_minus, L_plus: its mesh is the same for any strip length, so
    # doubling the lengths (the truncation test) changes nothing near the front.
    # gmsh meshes in x (front at 0); the mesh is shifted to r = x + L_minus afterwards, so
    # that the core's coordinates, hence its triangulation, are the same bits for any lengths
    geo, x0, x1, xf = gmsh.model.geo, -p.L_minus, p.L_plus, 0.0
    cuts = [x for x in (-p.core, p.core) if x0 < x < x1]
    radii = sorted({x0, xf, x1, *cuts})
    bottom_pts = [geo.addPoint(r, 0.0, 0.0) for r in radii]
    top_pts = [geo.addPoint(r, 1.0, 0.0) for r in radii]
    bottom = [geo.addLine(a, b) for a, b in zip(bottom_pts[:-1], bottom_pts[1:], strict=True)]
    top = [geo.addLine(b, a) for a, b in zip(top_pts[:-1], top_pts[1:], strict=True)]
    walls = {
        r: geo.addLine(bp, tp)
        for r, bp, tp in zip(radii, bottom_pts, top_pts, strict=True)
        if r != xf
    }
    surfaces, start = [], 0
    for i in range(1, len(radii)):
        if radii[i] == xf and i < len(radii) - 1:  # the front vertex is not a surface boundary
            continue
        loop = [*bottom[start:i], walls[radii[i]], *top[start:i][::-1], -walls[radii[start]]]
        surfaces.append(geo.addPlaneSurface([geo.addCurveLoop(loop)]))
        start = i
    geo.synchronize()
    right, left = [walls[x1]], [walls[x0]]
    model = gmsh.model
    model.addPhysicalGroup(2, surfaces, SLAB)
    for tag, curves in {BOTTOM: bottom, TOP: top, RIM: right, AXIS: left}.items():
        model.addPhysicalGroup(1, curves, tag)
    fields = []
    for expr in _size_fields(p):
        fields.append(model.mesh.field.add("MathEval"))
        model.mesh.field.setString(fields[-1], "F", expr)
    size = model.mesh.field.add("Min")
    model.mesh.field.setNumbers(size, "FieldsList", fields)
    model.mesh.field.setAsBackgroundMesh(size)
    for name, value in {
        "Mesh.MeshSizeExtendFromBoundary": 0,
        "Mesh.MeshSizeFromPoints": 0,
        "Mesh.MeshSizeFromCurvature": 0,
        "Mesh.MeshSizeMax": p.h_max,
        "Mesh.Algorithm": 6,
    }.items():
        gmsh.option.setNumber(name, value)
    model.mesh.generate(2)


def create_strip(params: StripParams, comm: MPI.Comm = MPI.COMM_WORLD) -> StripMesh:
    """Mesh the strip with gmsh on rank 0 and distribute it over ``comm``.

    gmsh runs in a session of its own that is finalised before returning (strips are meshed in
    well under a second, so they are not cached).
    """
    if comm.rank == 0:
        gmsh.initialize(readConfigFiles=False)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("femcell-strip")
        try:
            _build(params)
        except Exception:
            gmsh.finalize()
            raise
    try:
        mesh, _, facet_tags = dolfinx.io.gmshio.model_to_mesh(gmsh.model, comm, 0, gdim=2)
    finally:
        if comm.rank == 0:
            gmsh.finalize()
    mesh.geometry.x[:, 0] += params.L_minus
    return StripMesh(mesh, facet_tags, params)
