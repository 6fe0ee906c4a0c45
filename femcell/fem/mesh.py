"""The gmsh mesh of the elastic slab (r, z) in [0, Rout] x [0, 1], graded towards z = 0.

The bottom z = 0 carries the film model and gets the finest elements, finer still next to the
clamped rim corner (Rout, 0) where the bulge forms; sizes grow linearly with the distance from the
refined set, h(d) = h_local + (growth - 1) d, so neighbouring elements differ by the factor
``growth``, up to ``h_max``. Meshes are cached as ``slab-<key>.msh`` (binary MSH 4.1) in the
user's cache directory, with the arrays a later run reads without gmsh (:mod:`.mesh_cache`).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import re
import signal
import sys
import threading
import uuid
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from dolfinx.mesh import Mesh, compute_midpoints
from mpi4py import MPI

from femcell.config.cache import keep_bounded, user_cache_dir
from femcell.config.schema import Cell, Numerics, default_h_rim
from femcell.config.validation import SceneError, Spec, check_value, setting_like, validate_fields

from . import compat, mesh_cache
from .mesh_budget import check_budget, params_sizes

__all__ = [
    "AXIS",
    "BOTTOM",
    "DEFAULT_CACHE",
    "RIM",
    "SLAB",
    "TOP",
    "MeshParams",
    "SlabMesh",
    "bottom_sizes",
    "build_gmsh_model",
    "create_mesh",
]


def _gmsh():
    """The gmsh module, imported on first use (a run whose mesh is cached never imports it).

    Importing gmsh (4.8) resets SIGINT to SIG_DFL: Ctrl-C would kill a run without any
    cleanup, so the handler it displaced is put back.
    """
    first = "gmsh" not in sys.modules
    import gmsh

    main = threading.current_thread() is threading.main_thread()
    if first and main and getattr(gmsh, "oldsig", None):
        if signal.getsignal(signal.SIGINT) == signal.SIG_DFL:
            signal.signal(signal.SIGINT, gmsh.oldsig)
    return gmsh


@functools.lru_cache(maxsize=1)
def _gmsh_version() -> str:
    """gmsh's version (a part of every mesh key), read from its API module's source so that a
    cached mesh is found without importing gmsh; imported only if that line is not found."""
    spec = importlib.util.find_spec("gmsh")
    if spec is not None and spec.origin and spec.origin.endswith(".py"):
        found = re.search(r'^GMSH_API_VERSION = "([^"]+)"', Path(spec.origin).read_text(), re.M)
        if found:
            return found.group(1)
    return _gmsh().__version__


SLAB = 1  #: cell tag of the slab
BOTTOM, TOP, RIM, AXIS = 1, 2, 3, 4  #: facet tags: z = 0, z = 1, r = Rout, r = 0
# The user's cache (femcell.config.cache), resolved again at each use: stands for "the default".
DEFAULT_CACHE = user_cache_dir("meshes")
_REVISION = 2  # bump when build_gmsh_model changes, to invalidate cached meshes


# Spec of the mesh-only sizes; the ones a scene sets share its specs (written once, there).
_SIZE = Spec(float, gt=0.0, le="h_surface")


def _checked(where: str, value: Any, spec: Spec, **bounds: float) -> float:
    """``value`` checked against ``spec`` with the given numeric bounds filled in."""
    return float(check_value(where, value, replace(spec, **bounds)))


@dataclass(frozen=True)
class MeshParams:
    """Size controls of the slab mesh (non-dimensional, slab thickness 1).

    ``Rout``, ``h_surface``, ``growth``, ``h_max`` and ``h_rim`` take their defaults and ranges
    from the scene's ``cell.Rout`` and ``numerics`` (:mod:`femcell.config.schema`); use
    :meth:`from_scene` to build the parameters a scene asks for. Bad values raise
    :class:`~femcell.config.validation.SceneError` naming ``MeshParams.field``.

    Attributes:
        Rout: Slab radius (as ``cell.Rout``).
        h_surface: Element size along the bottom z = 0 (as ``numerics.h_surface``).
        growth: Size ratio of neighbouring elements away from the refined lines.
        h_max: Largest element size.
        h_rim: Size on the bottom within 1 of the rim; default
            :func:`~femcell.config.schema.default_h_rim` (h_surface / 4); <= h_surface.
        h_corner: Size at the clamped rim corner (Rout, 0), graded geometrically away from it:
            the elastic field is singular there and a closing bulge is pinned next to it;
            default h_rim / 10; 0 < h_corner <= h_rim.
        h_axis: Size at the axis corner (0, 0); default h_surface; 0 < h_axis <= h_surface.
        bottom_points: Radii in (0, Rout) where the bottom must have a mesh vertex.
        bands: Extra bottom refinement (r0, r1, h): size h on r in [r0, r1], 0 <= r0 < r1 <= Rout,
            0 < h <= h_surface.
        surface_layer: Thickness 0 <= surface_layer < 1 of a layer above the bottom that keeps
            the size h_surface before the grading starts; the singular subtraction at a bubble
            front needs its cut-off zone (a half-disc of radius ~0.5) resolved.
        layer_band: (r0, r1) with 0 <= r0 < r1 <= Rout: the surface layer only above r in
            [r0, r1] (a band that follows the front); None: above the whole bottom. The size on
            the bottom itself is h_surface either way, so the bottom vertices (the film's line)
            are the same with and without it (gmsh meshes the curves first).
    """

    Rout: float = setting_like(Cell, "Rout")
    h_surface: float = setting_like(Numerics, "h_surface")
    growth: float = setting_like(Numerics, "growth")
    h_max: float = setting_like(Numerics, "h_max")
    h_rim: float | None = setting_like(Numerics, "h_rim")
    h_axis: float | None = field(default=None, metadata={"spec": replace(_SIZE, optional=True)})
    h_corner: float | None = field(
        default=None, metadata={"spec": Spec(float, gt=0.0, le="rim_size", optional=True)}
    )
    bottom_points: tuple[float, ...] = ()
    bands: tuple[tuple[float, float, float], ...] = ()
    surface_layer: float = field(default=0.0, metadata={"spec": Spec(float, ge=0.0, lt=1.0)})
    layer_band: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        validate_fields(self, "MeshParams")
        R = self.Rout
        inside = Spec(float, gt=0.0, lt=R)
        pts = [check_value(f"MeshParams.bottom_points[{i}]", r, inside) for i, r in
               enumerate(self.bottom_points)]  # fmt: skip
        object.__setattr__(self, "bottom_points", tuple(sorted(set(pts))))
        bands = []
        for i, band in enumerate(self.bands):
            where = f"MeshParams.bands[{i}]"
            if len(band) != 3:
                raise SceneError(f"{where} = {band!r}: must be a triple (r0, r1, h)")
            r0 = _checked(f"{where}.r0", band[0], Spec(float), ge=0.0, le=R)
            r1 = _checked(f"{where}.r1", band[1], Spec(float), gt=r0, le=R)
            bands.append((r0, r1, _checked(f"{where}.h", band[2], _SIZE, le=self.h_surface)))
        object.__setattr__(self, "bands", tuple(sorted(bands)))
        if self.layer_band is not None:
            object.__setattr__(self, "layer_band", self._checked_layer_band())

    def _checked_layer_band(self) -> tuple[float, float]:
        where, band = "MeshParams.layer_band", self.layer_band
        if np.ndim(band) != 1 or len(band) != 2:
            raise SceneError(f"{where} = {band!r}: must be a pair (r0, r1)")
        r0 = _checked(f"{where}.r0", band[0], Spec(float), ge=0.0, lt=self.Rout)
        r1 = _checked(f"{where}.r1", band[1], Spec(float), gt=r0, le=self.Rout)
        if not self.surface_layer:
            raise SceneError(f"{where} = {band!r}: needs a surface_layer > 0")
        return r0, r1

    @classmethod
    def from_numerics(cls, numerics: Numerics, Rout: float, **extra: Any) -> MeshParams:
        """The mesh sizes a scene's ``numerics`` ask for, on a slab of radius ``Rout``;
        ``extra`` sets the mesh-only fields (bottom_points, h_axis, surface_layer, ...)."""
        return cls(
            Rout=Rout,
            h_surface=numerics.h_surface,
            growth=numerics.growth,
            h_max=numerics.h_max,
            h_rim=numerics.h_rim,
            h_corner=numerics.h_corner,
            **extra,
        )

    @property
    def rim_size(self) -> float:
        """The effective ``h_rim`` (default :func:`~femcell.config.schema.default_h_rim`)."""
        return default_h_rim(self.h_surface) if self.h_rim is None else self.h_rim

    @property
    def corner_size(self) -> float:
        """The effective ``h_corner`` (default h_rim / 10)."""
        return self.rim_size / 10 if self.h_corner is None else self.h_corner

    @property
    def axis_size(self) -> float:
        """The effective ``h_axis`` (default h_surface)."""
        return self.h_surface if self.h_axis is None else self.h_axis

    def key(self) -> str:
        """A short hash of the resolved parameters, the gmsh version and the mesher revision."""
        data = [self.Rout, self.h_surface, self.growth, self.h_max, self.rim_size, self.corner_size]
        data += [self.axis_size, self.bottom_points, self.bands, _gmsh_version(), _REVISION]
        if self.surface_layer:  # appended only when used, so existing cache keys stay valid
            data.append(self.surface_layer)
        if self.layer_band is not None:  # likewise
            data.append(list(self.layer_band))
        return hashlib.sha1(json.dumps(data).encode()).hexdigest()[:12]


@dataclass(frozen=True)
class SlabMesh:
    """A distributed slab mesh with its tags (cells: SLAB; facets: BOTTOM, TOP, RIM, AXIS)."""

    mesh: Mesh
    cell_tags: Any  # MeshTags (its class name differs between dolfinx versions)
    facet_tags: Any
    params: MeshParams


@contextmanager
def _options(values: dict[str, float]) -> Iterator[None]:
    """Set gmsh number options, restoring the previous values afterwards."""
    gmsh = _gmsh()
    old = {name: gmsh.option.getNumber(name) for name in values}
    try:
        for name, value in values.items():
            gmsh.option.setNumber(name, value)
        yield
    finally:
        for name, value in old.items():
            gmsh.option.setNumber(name, value)


def _gmsh_initialized() -> bool:
    gmsh = _gmsh()
    if hasattr(gmsh, "isInitialized"):  # gmsh >= 4.11
        return bool(gmsh.isInitialized())
    # gmsh 4.8: before the first initialize the API answers [] silently; after finalize it raises;
    # an initialised session always holds at least one (possibly unnamed) model.
    try:
        with _quiet_stderr():  # a finalised session logs "not initialized" to fd 2 (Terminal=1)
            return len(gmsh.model.list()) > 0
    except Exception:
        return False


@contextmanager
def _quiet_stderr() -> Iterator[None]:
    sys.stderr.flush()
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


@contextmanager
def _gmsh_session() -> Iterator[None]:
    """A fresh current gmsh model, in our own session or in one the caller had initialised."""
    gmsh = _gmsh()
    owner = not _gmsh_initialized()
    if owner:
        gmsh.initialize(readConfigFiles=False)
        gmsh.option.setNumber("General.Terminal", 0)
    previous = gmsh.model.getCurrent()
    name = f"femcell-slab-{uuid.uuid4().hex[:8]}"
    gmsh.model.add(name)
    verbose = 1 if os.environ.get("FEMCELL_GMSH_VERBOSE") else 0
    try:
        with _options({"General.Terminal": verbose}):
            yield
    finally:
        if owner:
            gmsh.option.setNumber("General.Terminal", 0)  # keep later session probes silent
            gmsh.finalize()
        else:
            gmsh.model.setCurrent(name)
            gmsh.model.remove()
            gmsh.model.setCurrent(previous)


def _size_expression(params: MeshParams) -> list[str]:
    """MathEval size formulas h_local + (growth - 1) * distance, one per refined set."""
    k = params.growth - 1.0

    def box(r0: float, r1: float, h: float, top: float | None = None) -> str:
        # distance to [r0, r1] x [0, top] (top None: the segment [r0, r1] x {0}):
        # dx = max(|x - c| - w, 0), dy = max(y - top, 0), written with abs for MathEval
        c, w = 0.5 * (r0 + r1), 0.5 * (r1 - r0)
        a, dy2 = f"(abs(x - {c!r}) - {w!r})", "y * y"
        if top is not None:
            b = f"(y - {top!r})"
            dy2 = f"0.25 * ({b} + abs{b}) * ({b} + abs{b})"
        return f"{h!r} + {k!r} * sqrt(0.25 * ({a} + abs{a}) * ({a} + abs{a}) + {dy2})"

    R, band = params.Rout, params.layer_band
    # with a band the layer is the box over it, and elsewhere the plain grading from the bottom
    graded = params.surface_layer if band is None else 0.0
    above = f"(y - {graded!r})"  # height above the surface layer, if positive
    exprs = [f"{params.h_surface!r} + {k!r} * 0.5 * ({above} + abs{above})", f"{params.h_max!r}"]
    if band is not None:
        exprs.append(box(*band, params.h_surface, top=params.surface_layer))
    exprs.append(box(0.0, 0.0, params.axis_size))
    exprs.append(box(R - 1.0, R, params.rim_size))
    # the clamped rim corner: an elastic corner singularity, and the bulge closes right there
    exprs.append(box(R, R, params.corner_size))
    exprs += [box(r0, r1, h) for r0, r1, h in params.bands]
    return exprs


def build_gmsh_model(params: MeshParams) -> None:
    """Build the slab geometry, physical groups, size field and 2-D mesh in the current model.

    The caller must have initialised gmsh. Meshing options are restored after the mesh is made.

    Args:
        params: The mesh parameters.
    """
    gmsh = _gmsh()
    geo, R = gmsh.model.geo, params.Rout
    radii = (0.0, *params.bottom_points, R)
    bottom_pts = [geo.addPoint(r, 0.0, 0.0) for r in radii]
    p_rim_top, p_axis_top = geo.addPoint(R, 1.0, 0.0), geo.addPoint(0.0, 1.0, 0.0)
    bottom = [geo.addLine(a, b) for a, b in zip(bottom_pts[:-1], bottom_pts[1:], strict=True)]
    rim = geo.addLine(bottom_pts[-1], p_rim_top)
    top = geo.addLine(p_rim_top, p_axis_top)
    axis = geo.addLine(p_axis_top, bottom_pts[0])
    surface = geo.addPlaneSurface([geo.addCurveLoop([*bottom, rim, top, axis])])
    geo.synchronize()

    model = gmsh.model
    model.addPhysicalGroup(2, [surface], SLAB)
    model.setPhysicalName(2, SLAB, "slab")
    groups = {BOTTOM: ("bottom", bottom), TOP: ("top", [top]), RIM: ("rim", [rim])}
    for tag, (label, curves) in {**groups, AXIS: ("axis", [axis])}.items():
        model.addPhysicalGroup(1, curves, tag)
        model.setPhysicalName(1, tag, label)

    field = model.mesh.field
    sizes = []
    for expr in _size_expression(params):
        sizes.append(field.add("MathEval"))
        field.setString(sizes[-1], "F", expr)
    size = field.add("Min")
    field.setNumbers(size, "FieldsList", sizes)
    field.setAsBackgroundMesh(size)

    options = {
        "Mesh.MeshSizeExtendFromBoundary": 0,  # only the field sets the size
        "Mesh.MeshSizeFromPoints": 0,
        "Mesh.MeshSizeFromCurvature": 0,
        "Mesh.MeshSizeMax": params.h_max,
        "Mesh.Algorithm": 6,  # Frontal-Delaunay
        "Mesh.ElementOrder": 1,
    }
    with _options(options):
        model.mesh.generate(2)


def _cache_path(params: MeshParams, cache_dir: str | Path | None) -> Path | None:
    if cache_dir is DEFAULT_CACHE:
        cache_dir = os.environ.get("FEMCELL_MESH_CACHE") or user_cache_dir("meshes")
    if cache_dir is None:
        return None
    path = Path(cache_dir) / f"slab-{params.key()}.msh"
    keep_bounded(path, "slab-*")  # marks it used; the folder stays under its cap (LRU)
    return path


def _write_atomic(path: Path) -> None:
    """Write the current gmsh mesh to ``path`` through a temporary file and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    gmsh = _gmsh()
    # unique per process; ends in .msh because gmsh picks the format from the suffix
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:6]}.msh")
    try:
        with _options({"Mesh.Binary": 1, "Mesh.MshFileVersion": 4.1, "Mesh.SaveAll": 0}):
            gmsh.write(str(tmp))
        if not tmp.is_file() or tmp.stat().st_size == 0:
            raise OSError(f"gmsh could not write {tmp}")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def create_mesh(
    params: MeshParams,
    comm: MPI.Comm = MPI.COMM_WORLD,
    cache_dir: str | Path | None = DEFAULT_CACHE,
    rank: int = 0,
) -> SlabMesh:
    """Mesh the slab with gmsh on ``rank`` and distribute it over ``comm``.

    Args:
        params: The mesh parameters.
        comm: The communicator of the dolfinx mesh.
        cache_dir: Folder of cached ``slab-<key>.msh`` files (created if missing, kept under a
            size cap by least-recently-used eviction: :mod:`femcell.config.cache`); the
            default is the user's cache (``$FEMCELL_CACHE_DIR/meshes``, else
            ``$XDG_CACHE_HOME/femcell/meshes`` or ``~/.cache/femcell/meshes``), or
            ``$FEMCELL_MESH_CACHE`` if set; None disables caching.
        rank: The rank of ``comm`` that runs gmsh.

    Returns:
        The distributed mesh with its cell and facet tags.

    Raises:
        SceneError: The mesh would not fit in memory (:mod:`femcell.fem.mesh_budget`),
            refused before gmsh is called.
    """
    check_budget(params_sizes(params))
    path = comm.bcast(_cache_path(params, cache_dir) if comm.rank == rank else None, root=rank)
    arrays = None
    if compat.MESH_FROM_ARRAYS:  # a cached mesh is read without gmsh
        if comm.rank == rank and path is not None and path.is_file():
            arrays = mesh_cache.read_arrays(mesh_cache.arrays_path(path))
        if comm.bcast(arrays is not None, root=rank):
            return _distributed(comm, rank, arrays, params)
    with _gmsh_session() if comm.rank == rank else nullcontext():
        error = None
        if comm.rank == rank:
            try:
                arrays = _mesh_with_gmsh(params, path)
            except Exception as exc:
                error = exc
        # Collective from here on: ranks that are not meshing must not wait forever on a failure.
        failed = comm.bcast(None if error is None else f"{type(error).__name__}: {error}", rank)
        if error is not None:
            raise error
        if failed:
            raise RuntimeError(f"mesh generation failed on rank {rank}: {failed}")
        if not compat.MESH_FROM_ARRAYS:
            import dolfinx.io.gmshio  # 0.5.2's dolfinx.io does not import its gmshio submodule

            mesh, cell_tags, facet_tags = dolfinx.io.gmshio.model_to_mesh(
                _gmsh().model, comm, rank, gdim=2
            )
            return SlabMesh(mesh, cell_tags, facet_tags, params)
    return _distributed(comm, rank, arrays, params)


def _mesh_with_gmsh(params: MeshParams, path: Path | None) -> dict | None:
    """Mesh (or merge the cached ``.msh``) in the current gmsh model; the model's arrays,
    written next to the ``.msh`` (None where dolfinx reads the gmsh model itself)."""
    gmsh = _gmsh()
    if path is not None and path.is_file():
        gmsh.merge(str(path))
    else:
        build_gmsh_model(params)
        if path is not None:
            _write_atomic(path)
    if not compat.MESH_FROM_ARRAYS:
        return None
    arrays = mesh_cache.from_gmsh_model(gmsh.model)
    if path is not None:
        mesh_cache.write_arrays(mesh_cache.arrays_path(path), arrays)
    return arrays


def _distributed(comm: MPI.Comm, rank: int, arrays: dict | None, params: MeshParams) -> SlabMesh:
    """The dolfinx mesh of gmsh's arrays (held by ``rank``), distributed over ``comm``."""
    if comm.rank != rank:
        arrays = mesh_cache.empty_arrays()
    mesh, cell_tags, facet_tags = compat.mesh_from_arrays(
        comm,
        arrays["cells"],
        arrays["x"],
        arrays["cell_values"],
        arrays["facets"],
        arrays["facet_values"],
    )
    return SlabMesh(mesh, cell_tags, facet_tags, params)


def bottom_sizes(slab: SlabMesh) -> tuple[np.ndarray, np.ndarray]:
    """(r_mid, h): the midpoint radii and lengths of the slab mesh's bottom edges, one entry
    per edge of the global mesh, gathered on all ranks, sorted by radius."""
    mesh, tags = slab.mesh, slab.facet_tags
    mesh.topology.create_connectivity(1, 0)
    # dolfinx 0.9's compute_midpoints of vertices needs vertex-to-cell connectivity
    mesh.topology.create_connectivity(0, mesh.topology.dim)
    owned = mesh.topology.index_map(1).size_local
    facets = tags.indices[(tags.values == BOTTOM) & (tags.indices < owned)]
    vertices = mesh.topology.connectivity(1, 0).array.reshape(-1, 2)[facets]
    x = compute_midpoints(mesh, 0, vertices.ravel()).reshape(-1, 2, 3)
    r_mid = np.concatenate(mesh.comm.allgather(x[:, :, 0].mean(axis=1)))
    h = np.concatenate(mesh.comm.allgather(np.linalg.norm(x[:, 1] - x[:, 0], axis=1)))
    order = np.argsort(r_mid, kind="stable")
    return r_mid[order], h[order]
