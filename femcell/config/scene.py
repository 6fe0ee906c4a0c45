"""The scene: every parameter of one femcell run, validated as a whole.

A :class:`Scene` is a frozen tree of the sections of :mod:`femcell.config.schema` (cell,
injection, bubble, numerics, stopping, output). Every section validates itself on construction;
the scene checks the conditions that span sections, builds itself from nested mappings
(:meth:`Scene.from_dict`) and takes dotted-key overrides (:meth:`Scene.replace`). A scene given
in SI units (a ``[physical]`` table, :mod:`femcell.config.units`) is a :class:`PhysicalScene`:
``Scene.from_dict`` builds one when the mapping holds that table. Reading and writing TOML is
:mod:`femcell.config.toml_io`.

Pure Python (no dolfinx, PETSc or numpy), so that it imports instantly.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .schema import (
    SECTIONS,
    TOP_KEYS,
    Bubble,
    Cell,
    Injection,
    Numerics,
    Output,
    Stopping,
    cell_volume,
    enclosed_volume,
)
from .units import DERIVED_KEYS, PhysicalParameters
from .validation import SceneError

__all__ = ["PhysicalScene", "Scene", "physical_scene_from_dict", "scene_from_physical"]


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
        for key in TOP_KEYS:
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
        d: dict[str, Any] = {key: getattr(self, key) for key in TOP_KEYS}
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
        if "physical" in d:  # SI inputs instead of non-dimensional values
            return physical_scene_from_dict(d)
        allowed = (*TOP_KEYS, *SECTIONS)
        unknown = sorted(set(d) - set(allowed))
        if unknown:
            raise SceneError(
                f"unknown section(s) or key(s) {', '.join(map(repr, unknown))};"
                f" allowed: {', '.join(allowed)}"
            )
        kwargs: dict[str, Any] = {k: d[k] for k in TOP_KEYS if k in d}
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
        if text in TOP_KEYS:
            return None, text
        raise SceneError(
            f"unknown key {dotted!r}: use section.key with a section among "
            f"{', '.join(SECTIONS)}, or one of {', '.join(TOP_KEYS)}"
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


@dataclass(frozen=True)
class PhysicalScene(Scene):
    """A scene given in SI units: the non-dimensional values follow from ``physical``.

    ``replace`` takes ``physical.KEY`` overrides (values as in the table: "300 ml/min");
    overriding a key that the physical table determines (``injection.Q0``) is refused, naming
    the physical key to change instead.
    """

    physical: PhysicalParameters | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.physical, PhysicalParameters):
            raise SceneError(f"physical = {self.physical!r}: must be a PhysicalParameters")

    def _raw(self, resolved: bool) -> dict[str, Any]:
        d = super()._raw(resolved)
        if not resolved:  # the table alone stands for the values it determines
            for dotted in self.physical.scene_values():
                section, key = dotted.split(".")
                d[section].pop(key, None)
        d["physical"] = self.physical.si() if resolved else self.physical.to_mapping()
        return d

    def replace(self, overrides: Mapping[str, Any]) -> Scene:
        d, determined = self._raw(resolved=False), self.physical.scene_values()
        for dotted, value in overrides.items():
            section, sep, key = dotted.strip().replace("__", ".", 1).partition(".")
            if not sep:
                d[section] = value  # name or description; Scene.from_dict rejects the rest
            elif f"{section}.{key}" in determined:
                raise SceneError(
                    f"{dotted} is set by the scene's [physical] table;"
                    f" override physical.{DERIVED_KEYS[f'{section}.{key}']} instead"
                )
            else:
                d.setdefault(section, {})[key] = value
        return Scene.from_dict(d)


def physical_scene_from_dict(d: Mapping[str, Any]) -> PhysicalScene:
    """The scene of a mapping holding a ``[physical]`` table (``Scene.from_dict`` calls this).

    Raises:
        SceneError: A bad physical value, or a section that also sets a value the table
            determines (``cell.Rout`` beside ``physical.Rout``).
    """
    d = dict(d)
    table = d.pop("physical")
    phys = PhysicalParameters.from_mapping(table)
    sections = {k: dict(v) if isinstance(v, Mapping) else v for k, v in d.items()}
    for dotted, value in phys.scene_values().items():
        section, key = dotted.split(".")
        given = sections.setdefault(section, {})
        if not isinstance(given, dict):
            continue  # Scene.from_dict reports the bad section
        old = given.get(key)
        if old is not None and not math.isclose(float(old), value, rel_tol=1e-12):
            raise SceneError(
                f"{dotted} = {old!r} is set by [physical] (physical.{DERIVED_KEYS[dotted]});"
                " give one or the other"
            )
        given[key] = value
    scene = Scene.from_dict(sections)
    values = {f.name: getattr(scene, f.name) for f in dataclasses.fields(Scene)}
    return PhysicalScene(**values, physical=phys)


def scene_from_physical(
    phys: PhysicalParameters, law: str = "syringe", **section_overrides: Any
) -> Scene:
    """A scene for the given SI parameters (Python counterpart of a ``[physical]`` table).

    Args:
        phys: The dimensional parameters.
        law: Injection law.
        **section_overrides: Further settings: a section name mapped to a dict of its keys
            (``numerics={"solver": "lu"}``), ``name`` / ``description``, or ``section__key``.

    Returns:
        The validated :class:`PhysicalScene`.
    """
    d: dict[str, Any] = {"injection": {"law": law}, "physical": phys.to_mapping()}
    for key, value in section_overrides.items():
        if isinstance(value, Mapping):
            d.setdefault(key, {}).update(value)
        elif "__" in key:
            section, name = key.split("__", 1)
            d.setdefault(section, {})[name] = value
        else:
            d[key] = value
    return physical_scene_from_dict(d)
