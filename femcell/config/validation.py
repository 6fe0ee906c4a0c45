"""The validation engine of the scene: field specifications and the checks they drive.

A scene section is a frozen dataclass whose fields are made by :func:`setting`: each carries a
:class:`Spec` (type, bounds, choices, a one-line ``doc`` and, where a condition spans fields, the
``rule`` its section enforces). :class:`Section` checks every field on construction, and
:meth:`Section.describe` turns the same specs into :class:`KeyInfo` rows, so that what a key
accepts is written once and read both by the validation and by the documentation
(:func:`femcell.config.schema.describe_keys`).

Bad input raises a :class:`SceneError` (a ``ValueError``) naming ``section.key``, the value and
the allowed range. Pure Python, no numpy or dolfinx.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import Field, dataclass, field, fields
from typing import Any, ClassVar

__all__ = [
    "KeyInfo",
    "Section",
    "SceneError",
    "Spec",
    "allowed_text",
    "check_table",
    "check_value",
    "setting",
    "setting_like",
    "validate_fields",
    "with_attributes",
]

_NONE_WORDS = ("", "none", "null")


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
    """Type, allowed range and meaning of one field.

    A bound may name another field of the same section (``le="h_surface"``), and one operator
    may carry several bounds (``le=(0.5, "h_max")``); bounds naming fields are checked once
    every field has its type. ``rule`` states a further condition that the section (or the
    scene) checks in code, in the words of its error message; ``doc`` says what the key means.
    """

    kind: type
    gt: Bounds | None = None
    ge: Bounds | None = None
    lt: Bounds | None = None
    le: Bounds | None = None
    choices: tuple[str, ...] | None = None
    optional: bool = False
    allow_inf: bool = False
    doc: str = ""
    rule: str = ""

    def bounds(self) -> list[tuple[str, Bound]]:
        """The (operator, bound) pairs that are set, in the order gt, ge, lt, le."""
        pairs = [(">", self.gt), (">=", self.ge), ("<", self.lt), ("<=", self.le)]
        return [
            (op, b)
            for op, bs in pairs
            if bs is not None
            for b in (bs if isinstance(bs, tuple) else (bs,))
        ]


@dataclass(frozen=True)
class KeyInfo:
    """One key a scene file accepts, as the documentation lists it.

    Attributes:
        section: The TOML table (``"cell"``, ``"numerics.petsc"``, ``"physical"``), or ``""``
            for the top-level keys.
        key: The key within it (``"OPTION"`` stands for any PETSc option name).
        kind: ``"number"``, ``"integer"``, ``"boolean"``, ``"string"``, a physical dimension
            (``"length"``, ``"flux"``, ...) or ``"PETSc option value"``.
        default: The value a scene takes when the key is not given; None where the default
            follows other keys or the key is required (``allowed`` says which).
        allowed: The allowed values, in the words of the validation's messages.
        doc: What the key means.
    """

    section: str
    key: str
    kind: str
    default: Any
    allowed: str
    doc: str

    @property
    def dotted(self) -> str:
        """``section.key`` (the key alone at the top level), as overrides and errors name it."""
        return f"{self.section}.{self.key}" if self.section else self.key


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
_KIND_NAMES = {float: "number", int: "integer", bool: "boolean", str: "string"}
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


def with_attributes(docstring: str | None, documented: Sequence[tuple[str, str]]) -> str | None:
    """A class docstring with an ``Attributes`` section listing ``(name, doc)`` pairs."""
    lines = [f"        {name}: {doc}" for name, doc in documented if doc]
    if not docstring or not lines:
        return docstring
    return docstring.rstrip() + "\n\n    Attributes:\n" + "\n".join(lines) + "\n"


def allowed_text(spec: Spec, section: str) -> str:
    """The values ``spec`` allows, in the words of :func:`check_value`'s messages.

    Args:
        spec: The field's specification.
        section: Its section, to name bounds that are other fields (``numerics.h_max``).
    """
    if spec.choices is not None:
        text = "one of " + ", ".join(repr(c) for c in spec.choices)
    elif spec.kind in (bool, str):
        text = _KINDS[spec.kind]
    else:
        text = " and ".join(
            f"{op} {f'{section}.{b}' if isinstance(b, str) else repr(b)}" for op, b in spec.bounds()
        )
        text = text or _KINDS[spec.kind]
        if spec.allow_inf:
            text += " (inf allowed)"
    if spec.rule:
        text += f"; {spec.rule}"
    return f"{text}; or none" if spec.optional else text


class Section:
    """Base of the scene sections: coerces and range-checks every field in ``__post_init__``.

    A subclass's docstring gains an ``Attributes`` section made from the ``doc`` of its
    settings, so that the API reference and :meth:`describe` read the same text.
    """

    _section: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        documented = [
            (name, f.metadata["spec"].doc)
            for name, f in vars(cls).items()
            if isinstance(f, Field) and "spec" in f.metadata
        ]
        cls.__doc__ = with_attributes(cls.__doc__, documented)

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

    @classmethod
    def describe(cls) -> list[KeyInfo]:
        """One :class:`KeyInfo` per key with a :class:`Spec`, defaults as a scene that omits the
        section gets them (:meth:`from_mapping` of an empty table, so presets apply); a default
        that follows other keys (an optional key left None) is given as None."""
        plain = cls.from_mapping({})
        rows = []
        for f in fields(cls):
            if "spec" not in f.metadata:
                continue
            spec = f.metadata["spec"]
            default = None if spec.optional and f.default is None else getattr(plain, f.name)
            allowed = allowed_text(spec, cls._section)
            kind = _KIND_NAMES[spec.kind]
            rows.append(KeyInfo(cls._section, f.name, kind, default, allowed, spec.doc))
        return rows
