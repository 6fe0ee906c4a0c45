"""Scenes: every parameter of one femcell run, validated, with TOML I/O and SI conversion.

A :class:`Scene` is a frozen tree of sections (cell, injection, bubble, numerics, stopping,
output). All values are non-dimensional (paper section 2.3: 12 mu = G = b0 = d = 1, pi -> 1/2
in fluxes and volumes). Every section validates itself on construction and the scene checks
the conditions that span sections; bad input raises a :class:`SceneError` (a ``ValueError``)
naming ``section.key``, the value and the allowed range. Every default and range is written
once, here: the mesh parameters (:class:`femcell.fem.mesh.MeshParams`) share the specs of
``numerics`` and ``cell`` through :func:`setting_like`, so a valid scene always meshes.

This module is pure Python (no dolfinx, PETSc or numpy) so that it imports instantly.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

__all__ = [
    "check_table",
    "GEOMETRIES",
    "LAWS",
    "SOLVERS",
    "INTEGRATORS",
    "PRESETS",
    "BDF2_PRESETS",
    "DT_UNCAPPED",
    "H_RIM_FRACTION",
    "SECTIONS",
    "Bubble",
    "Cell",
    "Injection",
    "Numerics",
    "Output",
    "Scene",
    "SceneError",
    "Section",
    "Spec",
    "Stopping",
    "bundled_scenes",
    "cell_volume",
    "check_petsc_options",
    "check_value",
    "default_h_rim",
    "enclosed_volume",
    "load_scene",
    "parse_override",
    "save_scene",
    "scene_to_toml",
    "setting",
    "setting_like",
    "validate_fields",
]

GEOMETRIES = ("axisymmetric", "planar")
LAWS = ("single-phase", "incompressible", "syringe", "bottle")
SOLVERS = ("schur", "schur-kept", "schur-block", "lu", "condensed")
#: Time integrators (``numerics.integrator``, :mod:`femcell.physics.integrator`).
INTEGRATORS = ("be", "bdf2")
#: Accuracy presets (``numerics.preset``): the numerics keys each sets; keys given explicitly
#: in the scene or on the command line override them. "default" is the plain defaults. The
#: measured error and time of each are in the README ("Speed and accuracy") and
#: benchmarks/speed_accuracy.py.
PRESETS: dict[str, dict[str, Any]] = {
    "fast": dict(h_surface=0.2, step_tol=2e-2, dt_max=0.5),
    "default": {},
    "accurate": dict(step_tol=1e-3),  # the time step dominates the error (README)
}
#: dt_max of a BDF2 run: longer than any run, i.e. no cap; the step is bounded by its error
#: estimate (and t_end) alone. The events need none: choke and escape shorten the step that
#: crosses them onto the threshold, and the steady test looks at the rate over one step.
DT_UNCAPPED = 1e6
#: The presets of ``numerics.integrator = "bdf2"`` (same keys; the README's speed-accuracy
#: table shows what each reaches).
BDF2_PRESETS: dict[str, dict[str, Any]] = {
    "fast": dict(h_surface=0.2, step_tol=2e-2, dt_max=DT_UNCAPPED),
    "default": dict(step_tol=5e-3, dt_max=DT_UNCAPPED),
    "accurate": dict(step_tol=1e-3, dt_max=DT_UNCAPPED),
}
#: The integrator of a scene that names none: BDF2 reaches backward Euler's accuracy in far
#: fewer steps (README "Speed and accuracy"); ``numerics.integrator = "be"`` keeps BE.
DEFAULT_INTEGRATOR = "bdf2"
_PRESET_TABLES = {"be": PRESETS, "bdf2": BDF2_PRESETS}
#: ``numerics.front_band`` of a scene that names none (README "The front band"): width 8 saves
#: 15-22% CPU on two-phase-st at the accuracy of the whole layer (benchmarks/front_band.py).
FRONT_BAND_DEFAULT = 8.0
#: The narrowest band that holds the subtraction's cut-off zone (radius 0.5 around the front)
#: with room to move before it is rebuilt (femcell.coupling.model.band_for).
FRONT_BAND_MIN = 3.0
_NONE_WORDS = ("", "none", "null")


# --- Errors, field specifications and the generic validation they drive --------------------------


class SceneError(ValueError):
    """Bad input: a scene value, key or file, or a command-line option standing for one.

    Raised only while input is read and validated, before any solver starts; the command line
    reports it in one line and exits with status 2. Any other exception is a failure of the run
    itself (exit status 1).
    """


Bound = float | str  # a number, or the name of another field of the same section
Bounds = Bound | tuple[Bound, ...]


@dataclass(frozen=True)
class Spec:
    """Type and allowed range of one field.

    A bound may name another field of the same section (``le="h_surface"``), and one operator
    may carry several bounds (``le=(0.5, "h_max")``); bounds naming fields are checked once
    every field has its type.
    """

    kind: type
    gt: Bounds | None = None
    ge: Bounds | None = None
    lt: Bounds | None = None
    le: Bounds | None = None
    choices: tuple[str, ...] | None = None
    optional: bool = False
    allow_inf: bool = False

    def bounds(self) -> list[tuple[str, Bound]]:
        """The (operator, bound) pairs that are set, in the order gt, ge, lt, le."""
        pairs = [(">", self.gt), (">=", self.ge), ("<", self.lt), ("<=", self.le)]
        return [
            (op, b)
            for op, bs in pairs
            if bs is not None
            for b in (bs if isinstance(bs, tuple) else (bs,))
        ]


def check_table(section: str, values: Any, allowed: Sequence[str]) -> None:
    """Refuse a TOML table that is not a mapping or has keys outside ``allowed``."""
    if not isinstance(values, Mapping):
        raise SceneError(f"[{section}] must be a table of keys, got {values!r}")
    unknown = sorted(set(values) - set(allowed))
    if unknown:
        raise SceneError(
            f"unknown key(s) {', '.join(f'{section}.{k}' for k in unknown)}; "
            f"allowed in [{section}]: {', '.join(allowed)}"
        )


def setting(default: Any, kind: type = float, **spec: Any) -> Any:
    """A dataclass field carrying its :class:`Spec` (validated by :func:`validate_fields`)."""
    return field(default=default, metadata={"spec": Spec(kind, **spec)})


def setting_like(section: type, name: str) -> Any:
    """A dataclass field with the same default and :class:`Spec` as ``section.name``, so that
    another class (e.g. the mesh parameters) shares the range instead of restating it."""
    (f,) = [f for f in fields(section) if f.name == name]
    return field(default=f.default, metadata=f.metadata)


_KINDS = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}
_OPS = {">": float.__gt__, ">=": float.__ge__, "<": float.__lt__, "<=": float.__le__}


def _convert(value: Any, kind: type) -> Any:
    """``value`` as ``kind`` (int -> float, 2.0 -> 2), else None.

    Strict on purpose: a string is never a number or a boolean (a TOML ``Q0 = "20"`` is a typo
    to report, not to guess), and a bool is never a number. Infinity is the TOML/float ``inf``.
    """
    if isinstance(value, bool) or kind in (bool, str):  # (bool is a subclass of int)
        return value if type(value) is kind else None
    if kind is float and isinstance(value, (int, float)):
        return float(value)
    if kind is int and (isinstance(value, int) or isinstance(value, float) and value.is_integer()):
        return int(value)
    return None


def check_value(where: str, value: Any, spec: Spec) -> Any:
    """``value`` normalised to the field's type and checked against its numeric bounds and
    choices (bounds naming other fields are left to :func:`validate_fields`)."""

    def bad(why: str) -> SceneError:
        return SceneError(f"{where} = {value!r}: {why}")

    if spec.optional and (
        value is None or (isinstance(value, str) and value.strip().lower() in _NONE_WORDS)
    ):
        return None
    converted = _convert(value, spec.kind)
    if converted is None:
        raise bad(f"must be {_KINDS[spec.kind]}")
    if converted != converted:  # nan
        raise bad("must be a number, not nan")
    if isinstance(converted, float) and math.isinf(converted) and not spec.allow_inf:
        raise bad("must be finite")
    value = converted
    if spec.choices is not None and value not in spec.choices:
        raise bad("must be one of " + ", ".join(repr(c) for c in spec.choices))
    numeric = [(op, b) for op, b in spec.bounds() if not isinstance(b, str)]
    if any(not _OPS[op](float(value), float(b)) for op, b in numeric):
        raise bad("must be " + " and ".join(f"{op} {b!r}" for op, b in numeric))
    return value


def validate_fields(obj: Any, prefix: str) -> None:
    """Normalise and range-check every field of the (frozen) dataclass ``obj`` that carries a
    :class:`Spec`; errors name ``prefix.field``. Bounds naming another attribute of ``obj``
    are checked after all types are settled."""
    specs = [(f.name, f.metadata["spec"]) for f in fields(obj) if "spec" in f.metadata]
    for name, spec in specs:
        value = check_value(f"{prefix}.{name}", getattr(obj, name), spec)
        object.__setattr__(obj, name, value)
    for name, spec in specs:
        value = getattr(obj, name)
        for op, other in spec.bounds():
            if value is None or not isinstance(other, str) or getattr(obj, other) is None:
                continue
            if not _OPS[op](float(value), float(getattr(obj, other))):
                raise SceneError(
                    f"{prefix}.{name} = {value!r}: must be {op} "
                    f"{prefix}.{other} = {getattr(obj, other)!r}"
                )


class Section:
    """Base of the scene sections: coerces and range-checks every field in ``__post_init__``."""

    _section: ClassVar[str] = ""

    def __post_init__(self) -> None:
        validate_fields(self, self._section)
        self._check()

    def _check(self) -> None:
        """Conditions between fields of one section beyond plain bounds (overridden)."""

    def _fail(self, key: str, why: str) -> None:
        raise SceneError(f"{self._section}.{key} = {getattr(self, key)!r}: {why}")

    @classmethod
    def keys(cls) -> list[str]:
        """The keys this section accepts."""
        return [f.name for f in fields(cls) if f.init]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Any:
        """Build the section from a mapping, rejecting unknown keys."""
        check_table(cls._section, values, cls.keys())
        return cls(**values)

    def raw(self) -> dict[str, Any]:
        """The keys and values as given (defaults that follow other fields unresolved)."""
        return {k: getattr(self, k) for k in self.keys()}


# --- Sections -------------------------------------------------------------------------------------


def enclosed_volume(R: float, Rout: float, geometry: str = "axisymmetric") -> float:
    """Undeformed (b = 1) volume of the gap inside radius ``R``, non-dimensional (pi -> 1/2).

    Args:
        R: Radius (axisymmetric) or distance from the centre line (planar).
        Rout: Cell radius; the planar cell is a strip of width Rout so that Q / Rout is the flux
            per unit width.
        geometry: ``"axisymmetric"`` (volume R**2 / 2) or ``"planar"`` (volume Rout * R).

    Returns:
        The enclosed volume.
    """
    if geometry == "axisymmetric":
        return R**2 / 2
    if geometry == "planar":
        return Rout * R
    raise SceneError(f"cell.geometry = {geometry!r}: must be one of {GEOMETRIES}")


def cell_volume(Rout: float, geometry: str = "axisymmetric") -> float:
    """Undeformed volume of the whole cell, ``enclosed_volume(Rout, Rout, geometry)``."""
    return enclosed_volume(Rout, Rout, geometry)


@dataclass(frozen=True)
class Cell(Section):
    """The cell: slab radius (aspect ratio) and geometry.

    Attributes:
        Rout: Slab radius over slab thickness.
        geometry: ``"axisymmetric"`` or ``"planar"`` (2-D Cartesian strip).
        r_inlet: Needle radius for single-phase injection; the pressure is uniform inside it.
        nu: Poisson's ratio of the slab; 0.5 (the paper's incompressible elastomer) or less
            (a compressible one, 0 <= nu <= 0.5).
    """

    _section: ClassVar[str] = "cell"
    Rout: float = setting(20.0, gt=1, le=500)
    geometry: str = setting("axisymmetric", str, choices=GEOMETRIES)
    r_inlet: float = setting(0.05, gt=0)
    nu: float = setting(0.5, ge=0, le=0.5)

    def _check(self) -> None:
        if self.r_inlet >= 0.5 * self.Rout:
            self._fail("r_inlet", f"must be < 0.5 * cell.Rout = {0.5 * self.Rout!r}")


@dataclass(frozen=True)
class Injection(Section):
    """How fluid is injected (paper eqs. flowrate_incomp, flowrate_comp, vinit).

    Attributes:
        law: ``"single-phase"`` (liquid), ``"incompressible"`` (gas, Q = Q0), ``"syringe"``
            or ``"bottle"`` (compressible isothermal gas).
        Q0: Nominal injection flux.
        p_a: Atmospheric pressure; must be finite for syringe and bottle, ignored otherwise.
        V0: Initial uncompressed gas volume; None selects the paper's default (see
            :attr:`Scene.V0`). Ignored by the incompressible laws.
    """

    _section: ClassVar[str] = "injection"
    law: str = setting("single-phase", str, choices=LAWS)
    Q0: float = setting(20.0, ge=0)
    p_a: float = setting(math.inf, gt=0, allow_inf=True)
    V0: float | None = setting(None, gt=0, optional=True)

    def _check(self) -> None:
        if self.law in ("syringe", "bottle") and math.isinf(self.p_a):
            self._fail("p_a", f"must be finite for injection.law = {self.law!r}")


@dataclass(frozen=True)
class Bubble(Section):
    """The gas bubble and its front conditions (ignored for single-phase injection).

    Attributes:
        Rinit: Initial bubble radius.
        Gamma: Static capillary pressure parameter (jump 2 Gamma (1 + f2) / b).
        C: Capillary-number factor, Ca = C * dR/dt.
        H: Azimuthal curvature term H / R.
    """

    _section: ClassVar[str] = "bubble"
    Rinit: float = setting(0.5, gt=0)
    Gamma: float = setting(0.0, ge=0)
    C: float = setting(0.0, ge=0)
    H: float = setting(0.0, ge=0)


H_RIM_FRACTION = 0.25  # default h_rim / h_surface: the bulge at the clamped rim needs it


def default_h_rim(h_surface: float) -> float:
    """The rim element size used when ``numerics.h_rim`` is not given."""
    return H_RIM_FRACTION * h_surface


PetscValue = str | int | float | bool
_PETSC_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")


def check_petsc_options(where: str, options: Any) -> dict[str, PetscValue]:
    """``options`` as a plain dict of PETSc option names (without the leading ``-``) mapped to
    scalars: strings, integers, finite floats or booleans."""
    if not isinstance(options, Mapping):
        raise SceneError(f"{where} = {options!r}: must be a table of PETSc options")
    checked: dict[str, PetscValue] = {}
    for name, value in options.items():
        key = f"{where}.{name}"
        if not isinstance(name, str) or not _PETSC_NAME.match(name):
            raise SceneError(
                f"{key}: not a PETSc option name (letters, digits and _, no leading '-')"
            )
        if not isinstance(value, (str, int, float, bool)):
            raise SceneError(f"{key} = {value!r}: must be a string, number or true/false")
        if isinstance(value, float) and not math.isfinite(value):
            raise SceneError(f"{key} = {value!r}: must be finite")
        checked[name] = value
    return checked


@dataclass(frozen=True)
class Numerics(Section):
    """Mesh sizes, time stepping and nonlinear-solver settings.

    Attributes:
        h_surface: Element size along the slab bottom.
        h_rim: Element size at the rim; None means h_surface / 4 (:func:`default_h_rim`,
            resolved on construction): the bulge next to the clamped rim narrows as the cell
            approaches choking.
        h_corner: Element size at the clamped rim corner (Rout, 0), graded geometrically away
            from it; None means the mesh's default, h_rim / 10. With a compressible gas in the
            near-choking regime the constriction sits at a distance ~2.5/p_b from the corner
            with b_min ~ 9/p_b, so large bubble pressures need it smaller.
        h_max: Largest element size (slab interior).
        growth: Size ratio of neighbouring elements in the graded mesh.
        dt_initial, dt_min, dt_max: Time-step bounds of the adaptive stepper.
        step_tol: Target relative change / error per step.
        solver: ``"condensed"`` (Newton on the film unknowns, the slab eliminated through
            its trace response: no back-substitution per iteration; the dense Schur LU kept),
            ``"schur-kept"`` (block elimination reusing the slab factors, the dense Schur
            LU kept across iterations and steps), ``"schur"`` (the Schur LU refactored every
            iteration), ``"schur-block"`` ("schur-kept" with the singular columns and the
            residual in one multi-column back-substitution; opt-in, agrees to round-off
            amplified by the step control) or ``"lu"`` (monolithic MUMPS); all give the same
            series to solver tolerance.
        integrator: ``"be"`` (backward Euler, first order) or ``"bdf2"`` (variable-step BDF2,
            second order; its first step is backward Euler), both with adaptive steps
            (:mod:`femcell.physics.integrator`, :mod:`femcell.stepping.error`).
        singular_subtraction: Subtract the local singular solution at the pressure jump.
        snes_rtol, snes_atol, snes_max_it: Newton tolerances and iteration limit.
        max_retries: Step cuts before giving up.
        petsc: Further PETSc options (the ``[numerics.petsc]`` table: name without the leading
            ``-`` -> value), passed to the coupled problem's SNES/KSP under its prefix.
        front_band: Surface tension with singular subtraction only: width (slab thicknesses)
            of the band around the front where the slab mesh keeps its surface layer, rebuilt
            when the front nears one of its ends (:func:`femcell.coupling.model.band_for`);
            0 or ``"off"``: the layer under the whole surface; else >= :data:`FRONT_BAND_MIN`
            (default :data:`FRONT_BAND_DEFAULT`).
        preset: ``"fast"``, ``"default"`` or ``"accurate"`` (:data:`PRESETS`, and
            :data:`BDF2_PRESETS` for the BDF2 integrator): mesh and tolerances in one word.
            Applied when the section is read from a mapping (scene files, overrides); keys
            given explicitly win over the preset.
    """

    _section: ClassVar[str] = "numerics"
    h_surface: float = setting(0.1, gt=0, le=(0.5, "h_max"))
    h_rim: float | None = setting(None, gt=0, le="h_surface", optional=True)
    h_corner: float | None = setting(None, gt=0, optional=True)
    h_max: float = setting(0.25, gt=0, le=1)
    growth: float = setting(1.25, gt=1, le=3)
    dt_initial: float = setting(1e-3, ge="dt_min", le="dt_max")
    dt_min: float = setting(1e-7, gt=0)
    dt_max: float = setting(0.1, gt=0)
    step_tol: float = setting(5e-3, gt=0)
    solver: str = setting("condensed", str, choices=SOLVERS)
    integrator: str = setting(DEFAULT_INTEGRATOR, str, choices=INTEGRATORS)
    singular_subtraction: bool = setting(True, bool)
    snes_rtol: float = setting(1e-9, gt=0, lt=1)
    snes_atol: float = setting(1e-10, ge=0)
    snes_max_it: int = setting(12, int, ge=1)
    max_retries: int = setting(8, int, ge=0)
    petsc: dict[str, PetscValue] = field(default_factory=dict)
    front_band: float = setting(FRONT_BAND_DEFAULT, ge=0)
    preset: str = setting("default", str, choices=tuple(PRESETS))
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
        if preset not in PRESETS:
            raise SceneError(f"numerics.preset = {preset!r}: must be one of {tuple(PRESETS)}")
        table = _PRESET_TABLES.get(values.get("integrator", DEFAULT_INTEGRATOR), PRESETS)
        filled = {k: v for k, v in table[preset].items() if k not in values}
        section = super().from_mapping({**filled, **values})
        preset_keys = {k for t in _PRESET_TABLES.values() for keys in t.values() for k in keys}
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


@dataclass(frozen=True)
class Stopping(Section):
    """When a run ends (paper section 2.3: escape and choke thresholds).

    Attributes:
        t_end: Final time.
        b_choke: With an imposed flux (single phase, incompressible gas) the cell chokes when
            min b drops below this. With compressible gas, min b below this only starts the
            collapse watch (:mod:`femcell.stepping.choke`).
        escape_gap: The bubble escapes when Rout - R drops below this.
        steady_tol: Outcome "steady" once max |db/dt| stays below this (single-phase runs
            only: a moving front is never steady); 0 disables.
        b_floor: Compressible gas: the cell chokes when min b drops below this, collapsing or
            not (the smallest gap the model and the rim mesh are trusted to resolve).
        collapse_ratio: Compressible gas, min b below b_choke: the cell chokes when ln(min b)
            falls by at least ln 2, and by more than ``collapse_ratio`` times as much as in the
            equally long interval before (b_min accelerating towards zero in finite time).
        diverge_factor, diverge_gap: Compressible gas: the run ends "diverged" when Q exceeds
            ``diverge_factor * Q0`` with p_b > 0 and Rout - R < ``diverge_gap`` (the flux
            diverging as the bubble reaches the rim with remaining overpressure).
    """

    _section: ClassVar[str] = "stopping"
    t_end: float = setting(20.0, gt=0)
    b_choke: float = setting(0.05, gt=0, lt=1)
    escape_gap: float = setting(0.1, gt=0)
    steady_tol: float = setting(1e-4, ge=0)
    b_floor: float = setting(1e-3, gt=0, lt=1, le="b_choke")
    collapse_ratio: float = setting(2.0, gt=1)
    diverge_factor: float = setting(2.0, gt=1)
    diverge_gap: float = setting(1.0, gt=0)


@dataclass(frozen=True)
class Output(Section):
    """How often results are written (counted in accepted steps).

    Attributes:
        profiles_every: Film profiles every n steps.
        fields_every: Slab fields every n steps; 0 writes only the final state.
        checkpoint_every: Checkpoints every n steps; 0 writes only the final one.
    """

    _section: ClassVar[str] = "output"
    profiles_every: int = setting(1, int, ge=1)
    fields_every: int = setting(10, int, ge=0)
    checkpoint_every: int = setting(20, int, ge=0)


SECTIONS: dict[str, type[Section]] = {
    c._section: c for c in (Cell, Injection, Bubble, Numerics, Stopping, Output)
}
_TOP = ("name", "description")


# --- The scene ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scene:
    """One run's complete, validated parameter set (non-dimensional).

    Sections may be given as section objects or as mappings of their keys.
    """

    name: str = ""
    description: str = ""
    cell: Cell = field(default_factory=Cell)
    injection: Injection = field(default_factory=Injection)
    bubble: Bubble = field(default_factory=Bubble)
    # Through from_mapping, so that a scene built in code gets the default integrator's preset
    # (BDF2's uncapped dt_max) as a loaded one does; Numerics(...) itself takes the plain
    # field defaults.
    numerics: Numerics = field(default_factory=lambda: Numerics.from_mapping({}))
    stopping: Stopping = field(default_factory=Stopping)
    output: Output = field(default_factory=Output)

    def __post_init__(self) -> None:
        for key in _TOP:
            if not isinstance(getattr(self, key), str):
                raise SceneError(f"{key} = {getattr(self, key)!r}: must be a string")
        for key, cls in SECTIONS.items():
            value = getattr(self, key)
            if isinstance(value, Mapping):
                object.__setattr__(self, key, cls.from_mapping(value))
            elif not isinstance(value, cls):
                raise SceneError(f"{key} = {value!r}: must be a {cls.__name__} or a mapping")
        if self.two_phase:
            limit = self.cell.Rout - self.stopping.escape_gap
            if not 0 < self.bubble.Rinit < limit:
                raise SceneError(
                    f"bubble.Rinit = {self.bubble.Rinit!r}: must be > 0 and"
                    f" < cell.Rout - stopping.escape_gap = {limit!r}"
                )

    @property
    def two_phase(self) -> bool:
        """Whether gas displaces the liquid (every law except single-phase)."""
        return self.injection.law != "single-phase"

    @property
    def compressible(self) -> bool:
        """Whether the gas is compressible (syringe or bottle)."""
        return self.injection.law in ("syringe", "bottle")

    @property
    def cell_volume(self) -> float:
        """Undeformed volume of the cell."""
        return cell_volume(self.cell.Rout, self.cell.geometry)

    @property
    def V0(self) -> float | None:
        """Initial uncompressed gas volume: as given, else the cell volume (syringe) or the
        initial bubble volume (bottle); None for the incompressible laws."""
        if not self.compressible:
            return None
        if self.injection.V0 is not None:
            return self.injection.V0
        if self.injection.law == "syringe":
            return self.cell_volume
        return enclosed_volume(self.bubble.Rinit, self.cell.Rout, self.cell.geometry)

    def _raw(self, resolved: bool) -> dict[str, Any]:
        d: dict[str, Any] = {key: getattr(self, key) for key in _TOP}
        for key in SECTIONS:
            d[key] = getattr(self, key).raw()
        if resolved:
            d["numerics"] = self.numerics.resolved_raw()
            d["injection"]["V0"] = self.V0
        return d

    def to_dict(self, resolved: bool = True) -> dict[str, Any]:
        """Plain nested dict of str, int, float, bool and None (``p_a`` may be ``inf``).

        JSON has no infinity: :func:`femcell.io.output.to_json` writes it as the number ``1e999``,
        which JSON parsers (Python's ``json``, JavaScript's ``JSON.parse``) read back as inf.

        Args:
            resolved: Fill defaults that depend on other fields (``numerics.h_rim``,
                ``injection.V0``). With False, unresolved values stay None and
                ``Scene.from_dict(s.to_dict(False)) == s`` exactly.
        """
        return self._raw(resolved)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Scene:
        """Build a scene from a nested mapping (missing keys take their defaults).

        Raises:
            SceneError: On unknown sections or keys (listing the allowed ones) or bad values.
        """
        if not isinstance(d, Mapping):
            raise SceneError(f"a scene must be a mapping, got {d!r}")
        if "physical" in d:  # SI inputs instead of non-dimensional values: see units.py
            from .units import physical_scene_from_dict

            return physical_scene_from_dict(d)
        allowed = (*_TOP, *SECTIONS)
        unknown = sorted(set(d) - set(allowed))
        if unknown:
            raise SceneError(
                f"unknown section(s) or key(s) {', '.join(map(repr, unknown))};"
                f" allowed: {', '.join(allowed)}"
            )
        kwargs: dict[str, Any] = {k: d[k] for k in _TOP if k in d}
        for key, section in SECTIONS.items():
            kwargs[key] = section.from_mapping(d.get(key, {}))
        return cls(**kwargs)

    def replace(self, overrides: Mapping[str, Any]) -> Scene:
        """A new validated scene with dotted-key overrides, e.g. ``{"injection.Q0": 29.0}``.

        Keys are ``section.key`` (or ``section__key``), ``numerics.petsc.OPTION`` for one PETSc
        option, or a top-level ``name`` / ``description``. Defaults that follow other fields
        (``h_rim``, ``V0``) keep following them unless set.
        """
        d = self._raw(resolved=False)
        for dotted, value in overrides.items():
            section, key = _split_key(dotted)
            if section is None:
                d[key] = value
            elif section == "numerics" and key.startswith("petsc."):
                d[section]["petsc"][key.removeprefix("petsc.")] = value
            else:
                d[section][key] = value
        return Scene.from_dict(d)

    def with_updates(self, **dotted: Any) -> Scene:
        """Keyword form of :meth:`replace`: ``s.with_updates(injection__Q0=29.0)``."""
        return self.replace(dotted)


def _split_key(dotted: str) -> tuple[str | None, str]:
    """Split ``section.key`` / ``section__key`` and check it names a real field."""
    text = dotted.strip()
    section, sep, key = text.partition(".")
    if not sep:
        section, sep, key = text.partition("__")
    if not sep:
        if text in _TOP:
            return None, text
        raise SceneError(
            f"unknown key {dotted!r}: use section.key with a section among "
            f"{', '.join(SECTIONS)}, or one of {', '.join(_TOP)}"
        )
    if section not in SECTIONS:
        raise SceneError(
            f"unknown section {section!r} in {dotted!r}; allowed: {', '.join(SECTIONS)}"
        )
    if section == "numerics" and key.startswith("petsc."):
        return section, key  # one PETSc option; its name is checked with the table
    if key not in SECTIONS[section].keys():
        allowed = ", ".join(SECTIONS[section].keys())
        raise SceneError(f"unknown key {dotted!r}; allowed in [{section}]: {allowed}")
    return section, key


# --- TOML -----------------------------------------------------------------------------------------


def bundled_scenes() -> list[str]:
    """Names of the scenes shipped in ``femcell/scenes/``."""
    folder = resources.files("femcell") / "scenes"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def parse_override(text: str) -> tuple[str, Any]:
    """Parse one CLI override ``section.key=value``; the value is TOML, else a bare string."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise SceneError(f"override {text!r}: expected section.key=value")
    raw = raw.strip()
    try:
        parsed = tomllib.loads(f"v = {raw}")
        value = parsed["v"] if len(parsed) == 1 and "\n" not in raw else raw
    except tomllib.TOMLDecodeError:
        value = raw  # e.g. numerics.solver=lu
    return key.strip(), value


def load_scene(name_or_path: str | Path, overrides: Sequence[str] = ()) -> Scene:
    """Load a scene from a TOML file or a bundled scene name, then apply CLI overrides.

    Args:
        name_or_path: Path to a ``.toml`` file, or the name of a bundled scene.
        overrides: Strings ``section.key=value``, values parsed as TOML (bare strings allowed).

    Returns:
        The validated scene. A file without ``name`` takes its file stem as name.

    Raises:
        SceneError: Unknown scene name (listing the bundled ones), a missing or malformed
            ``.toml`` file or one without ``injection.law``, bad keys or values.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.is_file():
        data = _read_toml(path)
        _require_injection(data, f"scene file {str(path)!r}")
    else:
        name = str(name_or_path)
        if name not in bundled_scenes():
            raise SceneError(
                f"unknown scene {name!r}: not a .toml file; bundled scenes: "
                + ", ".join(bundled_scenes())
            )
        data = tomllib.loads((resources.files("femcell") / "scenes" / f"{name}.toml").read_text())
    data.setdefault("name", path.stem)
    scene = Scene.from_dict(data)
    return scene.replace(dict(parse_override(o) for o in overrides)) if overrides else scene


def _require_injection(data: dict[str, Any], where: str) -> None:
    """A scene file must name at least its injection law: an empty (or truncated) file would
    otherwise silently run the defaults."""
    injection = data.get("injection")
    if not isinstance(injection, Mapping) or "law" not in injection:
        raise SceneError(
            f"{where}: a scene must set at least injection.law (one of {', '.join(LAWS)}),"
            ' e.g. [injection] law = "incompressible"'
        )


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise SceneError(f"scene file {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"scene file {str(path)!r} is not valid TOML: {exc}") from None


# TOML basic strings: escape quote, backslash and every control character.
_TOML_ESCAPES = {i: f"\\u{i:04x}" for i in (*range(0x20), 0x7F)} | {34: '\\"', 92: "\\\\"}


def _toml_string(s: str) -> str:
    return '"' + s.translate(_TOML_ESCAPES) + '"'


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)  # shortest repr round-trips exactly and is valid TOML
    if isinstance(v, str):
        return _toml_string(v)
    raise TypeError(f"cannot write {v!r} to TOML")


def scene_to_toml(scene: Scene) -> str:
    """The scene as TOML text; unresolved defaults (None) are omitted, inf is written ``inf``."""
    d = scene._raw(resolved=False)
    lines = [f"{k} = {_toml_value(d[k])}" for k in _TOP]
    for section in (*(["physical"] if "physical" in d else []), *SECTIONS):
        tables = {k: v for k, v in d[section].items() if isinstance(v, dict)}
        lines += ["", f"[{section}]"]
        lines += [
            f"{k} = {_toml_value(v)}"
            for k, v in d[section].items()
            if v is not None and k not in tables
        ]
        for name, table in tables.items():
            if table:
                lines += ["", f"[{section}.{name}]"]
                lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write the scene as TOML to ``path``; returns the path."""
    path = Path(path)
    path.write_text(scene_to_toml(scene), encoding="utf-8")
    return path
