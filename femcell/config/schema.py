"""The scene schema: its sections, every key's type, default, range and meaning, written once.

A scene is a tree of sections (cell, injection, bubble, numerics, stopping, output). All values
are non-dimensional (paper section 2.3: 12 mu = G = b0 = d = 1, pi -> 1/2 in fluxes and
volumes). Each section is a frozen dataclass of :func:`~femcell.config.validation.setting`
fields that validates itself on construction; the conditions that span sections are the
scene's (:class:`femcell.config.scene.Scene`). The mesh parameters
(:class:`femcell.fem.mesh.MeshParams`) share the specs of ``numerics`` and ``cell`` through
:func:`~femcell.config.validation.setting_like`, so a valid scene always meshes.

:func:`describe_keys` lists every key a scene file accepts (these sections, the
``[numerics.petsc]`` table and the SI ``[physical]`` table) with its range, default and meaning:
the documentation's table of scene keys is generated from it.

Pure Python (no dolfinx, PETSc or numpy), so that it imports instantly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from .geometry import GEOMETRIES, cell_volume, enclosed_volume
from .petsc_options import PETSC_DOC, PetscValue, check_petsc_options
from .presets import (
    BDF2_PRESETS,
    DEFAULT_INTEGRATOR,
    DT_UNCAPPED,
    INTEGRATORS,
    PRESET_TABLES,
    PRESETS,
)
from .units import PhysicalParameters
from .validation import KeyInfo, SceneError, Section, setting

__all__ = [
    "BDF2_PRESETS",
    "DEFAULT_INTEGRATOR",
    "DT_UNCAPPED",
    "FRONT_BAND_DEFAULT",
    "FRONT_BAND_MIN",
    "GEOMETRIES",
    "H_RIM_FRACTION",
    "INTEGRATORS",
    "LAWS",
    "PRESETS",
    "SECTIONS",
    "SOLVERS",
    "TOP_KEYS",
    "Bubble",
    "Cell",
    "Injection",
    "Numerics",
    "Output",
    "Stopping",
    "cell_volume",
    "check_petsc_options",
    "default_h_rim",
    "describe_keys",
    "enclosed_volume",
]

LAWS = ("single-phase", "incompressible", "syringe", "bottle")
SOLVERS = ("schur", "schur-kept", "schur-block", "lu", "condensed")
#: ``numerics.front_band`` of a scene that names none (README "The front band"): width 8 saves
#: 15-22% CPU on two-phase-st at the accuracy of the whole layer (benchmarks/front_band.py).
FRONT_BAND_DEFAULT = 8.0
#: The narrowest band that holds the subtraction's cut-off zone (radius 0.5 around the front)
#: with room to move before it is rebuilt (femcell.coupling.model.band_for).
FRONT_BAND_MIN = 3.0
#: The top-level keys of a scene, each with its meaning.
TOP_KEYS: dict[str, str] = {
    "name": "The scene's name; a scene file without one takes its file stem.",
    "description": "One line saying what the scene is (femcell scenes lists it).",
}


@dataclass(frozen=True)
class Cell(Section):
    """The cell: slab radius (aspect ratio) and geometry."""

    _section: ClassVar[str] = "cell"
    Rout: float = setting(20.0, gt=1, le=500, doc="Slab radius over slab thickness.")
    geometry: str = setting(
        "axisymmetric",
        str,
        choices=GEOMETRIES,
        doc="'axisymmetric' or 'planar' (a 2-D Cartesian strip of width Rout).",
    )
    r_inlet: float = setting(
        0.05,
        ge=1e-6,
        rule="< 0.5 * cell.Rout",
        below="it sets the element size at the axis",
        doc="Needle radius for single-phase injection; the pressure is uniform inside it.",
    )
    nu: float = setting(
        0.5,
        ge=0,
        le=0.5,
        doc="Poisson's ratio of the slab: 0.5 (the paper's incompressible elastomer) or less"
        " (a compressible one).",
    )
    rigid: bool = setting(
        False,
        bool,
        rule="axisymmetric cell.geometry",
        quiet_default=True,
        doc="A rigid cell (w = 0: no slab, no mesh), the classical Hele-Shaw cell: the baseline"
        " of the azimuthal stability analysis (femcell stability) and a fast model of its own.",
    )

    def _check(self) -> None:
        if self.r_inlet >= 0.5 * self.Rout:
            self._fail("r_inlet", f"must be < 0.5 * cell.Rout = {0.5 * self.Rout!r}")
        if self.rigid and self.geometry != "axisymmetric":
            self._fail("rigid", "a rigid cell is axisymmetric only (cell.geometry)")


@dataclass(frozen=True)
class Injection(Section):
    """How fluid is injected (paper eqs. flowrate_incomp, flowrate_comp, vinit)."""

    _section: ClassVar[str] = "injection"
    law: str = setting(
        "single-phase",
        str,
        choices=LAWS,
        doc="'single-phase' (liquid), 'incompressible' (gas, Q = Q0), 'syringe' or 'bottle'"
        " (compressible isothermal gas).",
    )
    Q0: float = setting(
        20.0,
        ge=0,
        le=1e5,
        above="a larger flux chokes any cell in its first step, beyond what Newton converges from",
        doc="Nominal injection flux.",
    )
    p_a: float = setting(
        math.inf,
        ge=1e-6,
        allow_inf=True,
        below="a smaller one compresses the gas to nothing",
        rule="finite for injection.law = 'syringe' or 'bottle'",
        doc="Atmospheric pressure; ignored by the incompressible laws.",
    )
    V0: float | None = setting(
        None,
        gt=0,
        le=1e12,
        optional=True,
        above="a larger volume is an incompressible gas: use injection.law = 'incompressible'",
        doc="Initial uncompressed gas volume; none: the cell volume (syringe) or the initial"
        " bubble volume (bottle). Ignored by the incompressible laws.",
    )

    def _check(self) -> None:
        if self.law in ("syringe", "bottle") and math.isinf(self.p_a):
            self._fail("p_a", f"must be finite for injection.law = {self.law!r}")


_JUMP_WHY = "a larger pressure jump closes the gap at the front at once, or overflows"


@dataclass(frozen=True)
class Bubble(Section):
    """The gas bubble and its front conditions (ignored for single-phase injection)."""

    _section: ClassVar[str] = "bubble"
    Rinit: float = setting(
        0.5,
        ge=1e-3,
        below="a smaller bubble lies inside the first film element",
        rule="< cell.Rout - stopping.escape_gap (gas laws)",
        doc="Initial bubble radius.",
    )
    Gamma: float = setting(
        0.0,
        ge=0,
        le=1e4,
        above=_JUMP_WHY,
        doc="Static capillary pressure parameter (jump 2 Gamma (1 + f2) / b).",
    )
    C: float = setting(
        0.0,
        ge=0,
        le=100,
        above="the film closure is fitted for Ca of order 1; far beyond, the front overflows",
        doc="Capillary-number factor of the film, Ca = C * dR/dt.",
    )
    H: float = setting(
        0.0,
        ge=0,
        le=1e2,
        above=_JUMP_WHY,
        doc="Azimuthal curvature term H / R of the pressure jump.",
    )


H_RIM_FRACTION = 0.25  # default h_rim / h_surface: the bulge at the clamped rim needs it


def default_h_rim(h_surface: float) -> float:
    """The rim element size used when ``numerics.h_rim`` is not given."""
    return H_RIM_FRACTION * h_surface


_MESH_WHY = "a finer size is beyond what gmsh meshes"
_ROUNDOFF_WHY = "a smaller tolerance is below round-off"
_ITERATION_WHY = "more only delays the failure it reports"


@dataclass(frozen=True)
class Numerics(Section):
    """Mesh sizes, time stepping and nonlinear-solver settings.

    ``preset`` fills in its keys (:data:`PRESETS`, and :data:`BDF2_PRESETS` for the BDF2
    integrator) when the section is read from a mapping (scene files, overrides); keys given
    explicitly win over the preset. ``petsc`` is the ``[numerics.petsc]`` table.
    """

    _section: ClassVar[str] = "numerics"
    h_surface: float = setting(
        0.1,
        ge=1e-4,
        le=(0.5, "h_max"),
        below=_MESH_WHY,
        rule="a mesh whose run fits in memory (femcell.fem.mesh_budget)",
        doc="Element size along the slab bottom.",
    )
    h_rim: float | None = setting(
        None,
        ge=1e-5,
        le="h_surface",
        below=_MESH_WHY,
        optional=True,
        doc="Element size at the rim; none: h_surface / 4 (the bulge next to the clamped rim"
        " narrows as the cell approaches choking).",
    )
    h_corner: float | None = setting(
        None,
        ge=1e-7,
        optional=True,
        below=_MESH_WHY,
        rule="<= numerics.h_rim",
        doc="Element size at the clamped rim corner (Rout, 0), graded geometrically away from"
        " it; none: h_rim / 10. A compressible gas near choking puts the constriction at"
        " ~2.5/p_b from the corner with b_min ~ 9/p_b, so large bubble pressures need it"
        " smaller.",
    )
    h_max: float = setting(0.25, gt=0, le=1, doc="Largest element size (slab interior).")
    growth: float = setting(
        1.25, gt=1, le=3, doc="Size ratio of neighbouring elements in the graded mesh."
    )
    dt_initial: float = setting(
        1e-3, ge="dt_min", le="dt_max", doc="First time step of the adaptive stepper."
    )
    dt_min: float = setting(
        1e-7,
        ge=1e-12,
        below="a shorter step is lost to round-off in t",
        doc="Smallest time step before the run gives up.",
    )
    dt_max: float = setting(
        0.1,
        gt=0,
        le=DT_UNCAPPED,
        ge="dt_min",
        doc="Largest time step; the BDF2 presets leave it uncapped (1e6): the error estimate"
        " bounds the step.",
    )
    step_tol: float = setting(
        5e-3,
        ge=1e-8,
        le=1e12,
        below="round-off in the error estimate would reject every step",
        doc="Target relative change / error per step (huge: every step dt_max).",
    )
    solver: str = setting(
        "condensed",
        str,
        choices=SOLVERS,
        doc="'condensed' (Newton on the film unknowns, the slab eliminated through its trace"
        " response: no back-substitution per iteration, the dense Schur LU kept),"
        " 'schur-kept' (block elimination reusing the slab factors, the dense Schur LU kept"
        " across iterations and steps), 'schur' (the Schur LU refactored every iteration),"
        " 'schur-block' ('schur-kept' with the singular columns and the residual in one"
        " multi-column back-substitution; opt-in) or 'lu' (monolithic MUMPS); all give the"
        " same series to solver tolerance.",
    )
    integrator: str = setting(
        DEFAULT_INTEGRATOR,
        str,
        choices=INTEGRATORS,
        doc="'be' (backward Euler, first order) or 'bdf2' (variable-step BDF2, second order;"
        " its first step is backward Euler), both with adaptive steps.",
    )
    singular_subtraction: bool = setting(
        True, bool, doc="Subtract the local singular solution at the pressure jump."
    )
    snes_rtol: float = setting(
        1e-9, ge=1e-15, lt=1, below=_ROUNDOFF_WHY, doc="Newton relative tolerance."
    )
    snes_atol: float = setting(
        1e-10,
        ge=0,
        le=1e-6,
        above="a larger one accepts steps Newton has not solved",
        doc="Newton absolute tolerance.",
    )
    snes_max_it: int = setting(
        12, int, ge=1, le=1000, above=_ITERATION_WHY, doc="Newton iteration limit per step."
    )
    max_retries: int = setting(
        8, int, ge=0, le=60, above=_ITERATION_WHY, doc="Step cuts before giving up."
    )
    petsc: dict[str, PetscValue] = field(default_factory=dict)
    front_band: float = setting(
        FRONT_BAND_DEFAULT,
        ge=0,
        le=1e3,
        rule=f'0 ("off") or >= {FRONT_BAND_MIN!r}',
        doc="Surface tension with singular subtraction only: width (slab thicknesses) of the"
        " band around the front where the slab mesh keeps its surface layer, rebuilt when the"
        " front nears one of its ends; 0 or 'off': the layer under the whole surface.",
    )
    preset: str = setting(
        "default",
        str,
        choices=tuple(PRESETS),
        doc="'fast', 'default' or 'accurate': mesh and tolerances in one word; keys given"
        " explicitly win over the preset.",
    )
    # Remembers that h_rim followed h_surface, so that overriding h_surface keeps it following.
    _h_rim_auto: bool = field(default=False, init=False, repr=False, compare=False)
    # The keys a preset may set that were not given (they came from the preset or the
    # defaults), so that raw() leaves them out and a changed preset (an override of
    # numerics.preset) sets them anew.
    _not_given: frozenset = field(default=frozenset(), init=False, repr=False, compare=False)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Numerics:
        """The section from a mapping, with the keys of its ``preset`` filled in first."""
        if not isinstance(values, Mapping):
            return super().from_mapping(values)  # the generic error
        preset = values.get("preset", "default")
        if not isinstance(preset, str) or preset not in PRESETS:
            raise SceneError(f"numerics.preset = {preset!r}: must be one of {tuple(PRESETS)}")
        integrator = values.get("integrator", DEFAULT_INTEGRATOR)  # checked with the section
        table = PRESET_TABLES.get(integrator, PRESETS) if isinstance(integrator, str) else PRESETS
        filled = {k: v for k, v in table[preset].items() if k not in values}
        section = super().from_mapping({**filled, **values})
        preset_keys = {k for t in PRESET_TABLES.values() for keys in t.values() for k in keys}
        object.__setattr__(section, "_not_given", frozenset(preset_keys - set(values)))
        return section

    def __post_init__(self) -> None:
        if isinstance(self.front_band, str) and self.front_band.strip().lower() == "off":
            object.__setattr__(self, "front_band", 0.0)
        super().__post_init__()

    def _check(self) -> None:
        object.__setattr__(self, "petsc", check_petsc_options("numerics.petsc", self.petsc))
        if 0 < self.front_band < FRONT_BAND_MIN:
            self._fail("front_band", f'must be 0 ("off") or >= {FRONT_BAND_MIN!r}')
        if self.h_rim is None:
            object.__setattr__(self, "h_rim", default_h_rim(self.h_surface))
            object.__setattr__(self, "_h_rim_auto", True)
        if self.h_corner is not None and self.h_corner > self.h_rim:
            self._fail("h_corner", f"must be <= numerics.h_rim = {self.h_rim!r}")

    def raw(self) -> dict[str, Any]:
        raw = self.resolved_raw()
        if self._h_rim_auto:
            raw["h_rim"] = None
        for key in self._not_given:
            del raw[key]
        return raw

    def resolved_raw(self) -> dict[str, Any]:
        """Every key with its value in use (the preset's included)."""
        raw = super().raw()
        raw["petsc"] = dict(self.petsc)
        return raw

    @classmethod
    def describe(cls) -> list[KeyInfo]:
        """The settings' rows, then one row for the ``[numerics.petsc]`` table."""
        allowed = "a string, integer, finite number or true/false; names of letters, digits, _"
        petsc = KeyInfo("numerics.petsc", "OPTION", "PETSc option value", None, allowed, PETSC_DOC)
        return [*super().describe(), petsc]


@dataclass(frozen=True)
class Stopping(Section):
    """When a run ends (paper section 2.3: escape and choke thresholds)."""

    _section: ClassVar[str] = "stopping"
    t_end: float = setting(20.0, gt=0, rule=">= numerics.dt_min", doc="Final time.")
    b_choke: float = setting(
        0.05,
        gt=0,
        lt=1,
        doc="With an imposed flux (single phase, incompressible gas) the cell chokes when"
        " min b drops below this; with compressible gas it only starts the collapse watch.",
    )
    escape_gap: float = setting(
        0.1,
        ge=1e-6,
        below="the front would meet the rim before it is seen to escape",
        doc="The bubble escapes when Rout - R drops below this.",
    )
    steady_tol: float = setting(
        1e-4,
        ge=0,
        le=1,
        doc="Outcome 'steady' once max |db/dt| stays below this (single-phase runs only: a"
        " moving front is never steady); 0 disables.",
    )
    b_floor: float = setting(
        1e-3,
        ge=1e-6,
        lt=1,
        below="no mesh resolves a thinner gap",
        le="b_choke",
        doc="Compressible gas: the cell chokes when min b drops below this, collapsing or not"
        " (the smallest gap the model and the rim mesh are trusted to resolve).",
    )
    collapse_ratio: float = setting(
        2.0,
        gt=1,
        le=1e6,
        doc="Compressible gas, min b below b_choke: the cell chokes when ln(min b) falls by at"
        " least ln 2, and by more than this times as much as in the equally long interval"
        " before (b_min accelerating towards zero in finite time).",
    )
    diverge_factor: float = setting(
        2.0,
        gt=1,
        le=1e6,
        doc="Compressible gas: the run ends 'diverged' when Q exceeds this times Q0 with"
        " p_b > 0 and Rout - R < diverge_gap.",
    )
    diverge_gap: float = setting(
        1.0,
        gt=0,
        le=1e3,
        doc="Compressible gas: the distance Rout - R to the rim within which a flux above"
        " diverge_factor * Q0 ends the run 'diverged'.",
    )


@dataclass(frozen=True)
class Output(Section):
    """How often results are written (counted in accepted steps)."""

    _section: ClassVar[str] = "output"
    profiles_every: int = setting(1, int, ge=1, doc="Film profiles every n steps.")
    fields_every: int = setting(
        10, int, ge=0, doc="Slab fields every n steps; 0 writes only the final state."
    )
    checkpoint_every: int = setting(
        20, int, ge=0, doc="Checkpoints every n steps; 0 writes only the final one."
    )


SECTIONS: dict[str, type[Section]] = {
    c._section: c for c in (Cell, Injection, Bubble, Numerics, Stopping, Output)
}


def describe_keys() -> list[KeyInfo]:
    """Every key a scene file accepts, with its kind, default, range and meaning.

    The rows are read off the same specifications that validate a scene: the top-level keys,
    then each section (``[numerics.petsc]`` after ``[numerics]``), then the SI ``[physical]``
    table (:class:`femcell.config.units.PhysicalParameters`), which stands for the
    non-dimensional values it determines.

    Returns:
        One :class:`~femcell.config.validation.KeyInfo` per key.
    """
    rows = [KeyInfo("", key, "string", "", "a string", doc) for key, doc in TOP_KEYS.items()]
    for section in SECTIONS.values():
        rows += section.describe()
    return rows + PhysicalParameters.describe()
