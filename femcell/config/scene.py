"""Scenes: every parameter of one femcell run, validated, with TOML I/O and SI conversion.

A :class:`Scene` is a frozen tree of sections (cell, injection, bubble, numerics, stopping,
output). All values are non-dimensional (paper section 2.3: 12 mu = G = b0 = d = 1, pi -> 1/2
in fluxes and volumes). Every section validates itself on construction and the scene checks
the conditions that span sections; bad input raises a ``ValueError`` naming ``section.key``,
the value and the allowed range.

This module is pure Python (no dolfinx, PETSc or numpy) so that it imports instantly.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

__all__ = [
    "GEOMETRIES",
    "LAWS",
    "SOLVERS",
    "Bubble",
    "Cell",
    "Injection",
    "Numerics",
    "Output",
    "Scene",
    "Stopping",
    "bundled_scenes",
    "cell_volume",
    "enclosed_volume",
    "load_scene",
    "parse_override",
    "save_scene",
    "scene_to_toml",
]

GEOMETRIES = ("axisymmetric", "planar")
LAWS = ("single-phase", "incompressible", "syringe", "bottle")
SOLVERS = ("schur", "lu")
_NONE_WORDS = ("", "none", "null")


# --- Field specifications and the generic validation they drive -----------------------------------


@dataclass(frozen=True)
class _Spec:
    kind: type
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[str, ...] | None = None
    optional: bool = False
    allow_inf: bool = False


def _field(default: Any, kind: type = float, **spec: Any) -> Any:
    return field(default=default, metadata={"spec": _Spec(kind, **spec)})


_KINDS = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}


def _convert(value: Any, kind: type) -> Any:
    """``value`` as ``kind`` (int -> float, "inf" -> inf, 2.0 -> 2, "true" -> True), else None."""
    if kind is bool and isinstance(value, str) and value.strip().lower() in ("true", "false"):
        return value.strip().lower() == "true"
    if isinstance(value, bool) or kind in (bool, str):  # a bool is never a number
        return value if isinstance(value, kind) else None
    try:
        if kind is float and isinstance(value, (int, float, str)):
            return float(value)
        integral = isinstance(value, float) and value.is_integer()
        if kind is int and (isinstance(value, (int, str)) or integral):
            return int(value)
    except (TypeError, ValueError):
        pass
    return None


def _coerce(where: str, value: Any, spec: _Spec) -> Any:
    """Normalise ``value`` to the field's type and check it against the spec."""

    def bad(why: str) -> ValueError:
        return ValueError(f"{where} = {value!r}: {why}")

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
    bounds = [(">", spec.gt), (">=", spec.ge), ("<", spec.lt), ("<=", spec.le)]
    ops = {">": float.__gt__, ">=": float.__ge__, "<": float.__lt__, "<=": float.__le__}
    if any(b is not None and not ops[op](float(value), float(b)) for op, b in bounds):
        raise ValueError(
            f"{where} = {value!r}: must be "
            + " and ".join(f"{op} {b!r}" for op, b in bounds if b is not None)
        )
    return value


class _Section:
    """Base of the scene sections: coerces and range-checks every field in ``__post_init__``."""

    _section: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            spec = f.metadata.get("spec")
            if spec is not None:
                value = _coerce(f"{self._section}.{f.name}", getattr(self, f.name), spec)
                object.__setattr__(self, f.name, value)
        self._check()

    def _check(self) -> None:
        """Conditions between fields of one section (overridden where needed)."""

    def _fail(self, key: str, why: str) -> None:
        raise ValueError(f"{self._section}.{key} = {getattr(self, key)!r}: {why}")

    @classmethod
    def keys(cls) -> list[str]:
        """The keys this section accepts."""
        return [f.name for f in fields(cls) if f.init]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Any:
        """Build the section from a mapping, rejecting unknown keys."""
        if not isinstance(values, Mapping):
            raise ValueError(f"[{cls._section}] must be a table of keys, got {values!r}")
        unknown = sorted(set(values) - set(cls.keys()))
        if unknown:
            raise ValueError(
                f"unknown key(s) {', '.join(f'{cls._section}.{k}' for k in unknown)}; "
                f"allowed in [{cls._section}]: {', '.join(cls.keys())}"
            )
        return cls(**values)

    def _raw(self) -> dict[str, Any]:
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
    raise ValueError(f"cell.geometry = {geometry!r}: must be one of {GEOMETRIES}")


def cell_volume(Rout: float, geometry: str = "axisymmetric") -> float:
    """Undeformed volume of the whole cell, ``enclosed_volume(Rout, Rout, geometry)``."""
    return enclosed_volume(Rout, Rout, geometry)


@dataclass(frozen=True)
class Cell(_Section):
    """The cell: slab radius (aspect ratio) and geometry.

    Attributes:
        Rout: Slab radius over slab thickness.
        geometry: ``"axisymmetric"`` or ``"planar"`` (2-D Cartesian strip).
        r_inlet: Needle radius for single-phase injection; the pressure is uniform inside it.
    """

    _section: ClassVar[str] = "cell"
    Rout: float = _field(20.0, gt=1, le=500)
    geometry: str = _field("axisymmetric", str, choices=GEOMETRIES)
    r_inlet: float = _field(0.05, gt=0)

    def _check(self) -> None:
        if self.r_inlet >= 0.5 * self.Rout:
            self._fail("r_inlet", f"must be < 0.5 * cell.Rout = {0.5 * self.Rout!r}")


@dataclass(frozen=True)
class Injection(_Section):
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
    law: str = _field("single-phase", str, choices=LAWS)
    Q0: float = _field(20.0, ge=0)
    p_a: float = _field(math.inf, gt=0, allow_inf=True)
    V0: float | None = _field(None, gt=0, optional=True)

    def _check(self) -> None:
        if self.law in ("syringe", "bottle") and math.isinf(self.p_a):
            self._fail("p_a", f"must be finite for injection.law = {self.law!r}")


@dataclass(frozen=True)
class Bubble(_Section):
    """The gas bubble and its front conditions (ignored for single-phase injection).

    Attributes:
        Rinit: Initial bubble radius.
        Gamma: Static capillary pressure parameter (jump 2 Gamma (1 + f2) / b).
        C: Capillary-number factor, Ca = C * dR/dt.
        H: Azimuthal curvature term H / R.
    """

    _section: ClassVar[str] = "bubble"
    Rinit: float = _field(0.5, gt=0)
    Gamma: float = _field(0.0, ge=0)
    C: float = _field(0.0, ge=0)
    H: float = _field(0.0, ge=0)


@dataclass(frozen=True)
class Numerics(_Section):
    """Mesh sizes, time stepping and nonlinear-solver settings.

    Attributes:
        h_surface: Element size along the slab bottom.
        h_rim: Element size at the rim; None means h_surface / 4 (resolved on construction): the
            bulge next to the clamped rim narrows as the cell approaches choking.
        h_max: Largest element size (slab interior).
        growth: Size ratio of neighbouring elements in the graded mesh.
        dt_initial, dt_min, dt_max: Time-step bounds of the adaptive stepper.
        step_tol: Target relative change / error per step.
        solver: ``"schur"`` (block elimination reusing the slab factors) or ``"lu"``.
        singular_subtraction: Subtract the local singular solution at the pressure jump.
        snes_rtol, snes_atol, snes_max_it: Newton tolerances and iteration limit.
        max_retries: Step cuts before giving up.
    """

    _section: ClassVar[str] = "numerics"
    h_surface: float = _field(0.1, gt=0)
    h_rim: float | None = _field(None, gt=0, optional=True)
    h_max: float = _field(0.25, gt=0)
    growth: float = _field(1.25, ge=1)
    dt_initial: float = _field(1e-3, gt=0)
    dt_min: float = _field(1e-7, gt=0)
    dt_max: float = _field(0.1, gt=0)
    step_tol: float = _field(5e-3, gt=0)
    solver: str = _field("schur", str, choices=SOLVERS)
    singular_subtraction: bool = _field(True, bool)
    snes_rtol: float = _field(1e-9, gt=0, lt=1)
    snes_atol: float = _field(1e-10, ge=0)
    snes_max_it: int = _field(12, int, ge=1)
    max_retries: int = _field(8, int, ge=0)
    # Remembers that h_rim followed h_surface, so that overriding h_surface keeps it following.
    _h_rim_auto: bool = field(default=False, init=False, repr=False, compare=False)

    def _check(self) -> None:
        if self.h_rim is None:
            object.__setattr__(self, "h_rim", self.h_surface / 4)
            object.__setattr__(self, "_h_rim_auto", True)
        if not self.dt_min <= self.dt_initial <= self.dt_max:
            self._fail(
                "dt_initial",
                f"must satisfy numerics.dt_min ({self.dt_min!r}) <= dt_initial"
                f" <= numerics.dt_max ({self.dt_max!r})",
            )
        if self.h_rim > self.h_surface:
            self._fail("h_rim", f"must be <= numerics.h_surface = {self.h_surface!r}")
        if self.h_surface > self.h_max:
            self._fail("h_surface", f"must be <= numerics.h_max = {self.h_max!r}")

    def _raw(self) -> dict[str, Any]:
        raw = super()._raw()
        if self._h_rim_auto:
            raw["h_rim"] = None
        return raw


@dataclass(frozen=True)
class Stopping(_Section):
    """When a run ends (paper section 2.3: escape and choke thresholds).

    Attributes:
        t_end: Final time.
        b_choke: The cell chokes when min b drops below this.
        escape_gap: The bubble escapes when Rout - R drops below this.
        steady_tol: Outcome "steady" once max |db/dt| stays below this (single-phase runs
            only: a moving front is never steady); 0 disables.
    """

    _section: ClassVar[str] = "stopping"
    t_end: float = _field(20.0, gt=0)
    b_choke: float = _field(0.05, gt=0, lt=1)
    escape_gap: float = _field(0.1, gt=0)
    steady_tol: float = _field(1e-4, ge=0)


@dataclass(frozen=True)
class Output(_Section):
    """How often results are written (counted in accepted steps).

    Attributes:
        profiles_every: Film profiles every n steps.
        fields_every: Slab fields every n steps; 0 writes only the final state.
        checkpoint_every: Checkpoints every n steps; 0 writes only the final one.
    """

    _section: ClassVar[str] = "output"
    profiles_every: int = _field(1, int, ge=1)
    fields_every: int = _field(10, int, ge=0)
    checkpoint_every: int = _field(20, int, ge=0)


_SECTIONS: dict[str, type[_Section]] = {
    c._section: c for c in (Cell, Injection, Bubble, Numerics, Stopping, Output)
}
_TOP = ("name", "description")


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return "inf" if value > 0 else "-inf"
    return value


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
    numerics: Numerics = field(default_factory=Numerics)
    stopping: Stopping = field(default_factory=Stopping)
    output: Output = field(default_factory=Output)

    def __post_init__(self) -> None:
        for key in _TOP:
            if not isinstance(getattr(self, key), str):
                raise ValueError(f"{key} = {getattr(self, key)!r}: must be a string")
        for key, cls in _SECTIONS.items():
            value = getattr(self, key)
            if isinstance(value, Mapping):
                object.__setattr__(self, key, cls.from_mapping(value))
            elif not isinstance(value, cls):
                raise ValueError(f"{key} = {value!r}: must be a {cls.__name__} or a mapping")
        if self.two_phase:
            limit = self.cell.Rout - self.stopping.escape_gap
            if not 0 < self.bubble.Rinit < limit:
                raise ValueError(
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
        for key in _SECTIONS:
            d[key] = getattr(self, key)._raw()
        if resolved:
            d["numerics"]["h_rim"] = self.numerics.h_rim
            d["injection"]["V0"] = self.V0
        return d

    def to_dict(self, resolved: bool = True) -> dict[str, Any]:
        """Plain, JSON-able nested dict; infinities become the strings "inf" / "-inf".

        Args:
            resolved: Fill defaults that depend on other fields (``numerics.h_rim``,
                ``injection.V0``). With False, unresolved values stay None and
                ``Scene.from_dict(s.to_dict(False)) == s`` exactly.
        """
        d = self._raw(resolved)
        return {
            k: {kk: _jsonable(vv) for kk, vv in v.items()} if isinstance(v, dict) else v
            for k, v in d.items()
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Scene:
        """Build a scene from a nested mapping (missing keys take their defaults).

        Raises:
            ValueError: On unknown sections or keys (listing the allowed ones) or bad values.
        """
        if not isinstance(d, Mapping):
            raise ValueError(f"a scene must be a mapping, got {d!r}")
        allowed = (*_TOP, *_SECTIONS)
        unknown = sorted(set(d) - set(allowed))
        if unknown:
            raise ValueError(
                f"unknown section(s) or key(s) {', '.join(map(repr, unknown))};"
                f" allowed: {', '.join(allowed)}"
            )
        kwargs: dict[str, Any] = {k: d[k] for k in _TOP if k in d}
        for key, section in _SECTIONS.items():
            kwargs[key] = section.from_mapping(d.get(key, {}))
        return cls(**kwargs)

    def replace(self, overrides: Mapping[str, Any]) -> Scene:
        """A new validated scene with dotted-key overrides, e.g. ``{"injection.Q0": 29.0}``.

        Keys are ``section.key`` (or ``section__key``) or a top-level ``name`` / ``description``.
        Defaults that follow other fields (``h_rim``, ``V0``) keep following them unless set.
        """
        d = self._raw(resolved=False)
        for dotted, value in overrides.items():
            section, key = _split_key(dotted)
            if section is None:
                d[key] = value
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
        raise ValueError(
            f"unknown key {dotted!r}: use section.key with a section among "
            f"{', '.join(_SECTIONS)}, or one of {', '.join(_TOP)}"
        )
    if section not in _SECTIONS:
        raise ValueError(
            f"unknown section {section!r} in {dotted!r}; allowed: {', '.join(_SECTIONS)}"
        )
    if key not in _SECTIONS[section].keys():
        allowed = ", ".join(_SECTIONS[section].keys())
        raise ValueError(f"unknown key {dotted!r}; allowed in [{section}]: {allowed}")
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
        raise ValueError(f"override {text!r}: expected section.key=value")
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
        ValueError: Unknown scene name (listing the bundled ones), bad keys or values.
        FileNotFoundError: A ``.toml`` path that does not exist.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.is_file():
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    else:
        name = str(name_or_path)
        if name not in bundled_scenes():
            raise ValueError(
                f"unknown scene {name!r}: not a .toml file; bundled scenes: "
                + ", ".join(bundled_scenes())
            )
        data = tomllib.loads((resources.files("femcell") / "scenes" / f"{name}.toml").read_text())
    data.setdefault("name", path.stem)
    scene = Scene.from_dict(data)
    return scene.replace(dict(parse_override(o) for o in overrides)) if overrides else scene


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
    for section in _SECTIONS:
        lines += ["", f"[{section}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in d[section].items() if v is not None]
    return "\n".join(lines) + "\n"


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write the scene as TOML to ``path``; returns the path."""
    path = Path(path)
    path.write_text(scene_to_toml(scene), encoding="utf-8")
    return path
