"""Every scene key with its type, default and allowed range, as Markdown, from the scene schema.

    .venv/bin/python tools/scene_keys.py            # prints the tables the book shows

The book's page of scene keys (docs/guide/scene-keys.md) is this output, rendered at build time
by the ``{scene-keys}`` directive, so it cannot drift from the code: the rows come from the
schema's own description (``femcell.config.schema.describe_keys()``) when femcell has it, and
otherwise from the section dataclasses of ``femcell.config.scene`` (their fields, the
:class:`Spec` of each and the ``Attributes:`` of each section's docstring). Pure Python: it
imports neither dolfinx nor PETSc.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import math
import re
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

KIND_NAMES = {float: "number", int: "integer", bool: "true/false", str: "string"}


@dataclasses.dataclass(frozen=True)
class KeyRow:
    """One scene key as the book lists it."""

    section: str
    key: str
    kind: str
    default: str
    allowed: str
    meaning: str


def docstring_attributes(doc: str) -> dict[str, str]:
    """The ``Attributes:`` block of a Google-style docstring: name -> text (joined lines).

    An entry may name several keys (``dt_initial, dt_min, dt_max: ...``); each gets the text.
    """
    out: dict[str, str] = {}
    match = re.search(r"^\s*Attributes:\s*\n(.*)", doc or "", re.S | re.M)
    if not match:
        return out
    names: list[str] = []
    indent = None
    for line in match.group(1).splitlines():
        if not line.strip():
            continue
        width = len(line) - len(line.lstrip())
        if indent is None:
            indent = width
        if width < indent:
            break
        entry = re.match(r"\s*([A-Za-z_][\w, ]*):\s*(.*)", line) if width == indent else None
        if entry:
            names = [n.strip() for n in entry.group(1).split(",")]
            for n in names:
                out[n] = entry.group(2).strip()
        else:
            for n in names:
                out[n] = f"{out[n]} {line.strip()}".strip()
    return out


def value_text(value: Any) -> str:
    """A default as TOML would spell it."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    if isinstance(value, float):
        text = repr(value)
        return text if len(text) <= 8 else format(value, "g")
    if isinstance(value, Mapping):
        return (
            "{}"
            if not value
            else "{" + ", ".join(f"{k} = {value_text(v)}" for k, v in value.items()) + "}"
        )
    return repr(value)


def allowed_text(spec: Any, section: str) -> str:
    """The range of a :class:`Spec` in words: choices, bounds (naming other keys), none/inf."""
    if spec.choices is not None:
        text = ", ".join(f'"{c}"' for c in spec.choices)
    else:
        bounds = [
            f"{op} {b if not isinstance(b, str) else f'{section}.{b}'}" for op, b in spec.bounds()
        ]
        text = " and ".join(bounds) if bounds else "any"
        if spec.kind is float and not spec.allow_inf:
            text += " (finite)" if bounds else ", finite"
    if spec.allow_inf:
        text += "; inf allowed"
    if spec.optional:
        text += "; or none"
    return text


def _introspected_rows() -> list[KeyRow]:
    """Rows from the section dataclasses, with the defaults a scene that names no key gets."""
    default_scene = importlib.import_module("femcell").Scene()
    rows = []
    for name, cls in _schema_module().SECTIONS.items():
        meanings = docstring_attributes(cls.__doc__ or "")
        given = getattr(default_scene, name).raw()
        resolved = getattr(default_scene, name)
        for f in dataclasses.fields(cls):
            if not f.init:
                continue
            spec = f.metadata.get("spec")
            default = given[f.name] if f.name in given else getattr(resolved, f.name)
            rows.append(
                KeyRow(
                    section=name,
                    key=f.name,
                    kind=KIND_NAMES.get(spec.kind, spec.kind.__name__) if spec else "table",
                    default=value_text(default),
                    allowed=allowed_text(spec, name) if spec else "PETSc option names -> values",
                    meaning=meanings.get(f.name, ""),
                )
            )
    return rows


def _described_rows(described: Iterable[Any]) -> list[KeyRow]:
    """Rows from ``femcell.config.schema.describe_keys()`` (``KeyInfo``: section, key, kind,
    default, allowed, doc; a mapping with those keys works too)."""
    rows = []
    for item in described:
        get = item.get if isinstance(item, Mapping) else lambda k, d="", i=item: getattr(i, k, d)
        section, key = str(get("section", "")), str(get("key"))
        if not section and "." in key:  # a dotted key without its section
            section, _, key = key.rpartition(".")
        rows.append(
            KeyRow(
                section=section,
                key=key,
                kind=str(get("kind", "")),
                default=value_text(get("default", None)),
                allowed=str(get("allowed", "")),
                meaning=str(get("doc", "")),
            )
        )
    return rows


def _describe_keys():
    """``femcell.config.schema.describe_keys`` if femcell has it, else None."""
    try:
        schema = importlib.import_module("femcell.config.schema")
    except ModuleNotFoundError:
        return None
    return getattr(schema, "describe_keys", None)


def key_rows() -> list[KeyRow]:
    """Every scene key: from ``describe_keys()`` when the schema module has it (the
    ``[physical]`` rows included), else from the section dataclasses (without them)."""
    describe = _describe_keys()
    return _described_rows(describe()) if describe else _introspected_rows()


def _md(text: str) -> str:
    """Docstring text as a Markdown table cell: reST roles and literals as code, pipes escaped."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", lambda m: f"`{m.group(1).split('.')[-1]}`", text)
    text = re.sub(r"``([^`]+)``", r"`\1`", text)
    return text.replace("|", "\\|").replace("\n", " ")


def keys_markdown() -> str:
    """One table per section: key, type, default, allowed, meaning."""
    out: list[str] = []
    sections: dict[str, list[KeyRow]] = {}
    for row in key_rows():
        sections.setdefault(row.section, []).append(row)
    for section, rows in sections.items():
        out += [
            f"### `[{section}]`" if section else "### The top level",
            "",
            "| key | type | default | allowed | meaning |",
            "|---|---|---|---|---|",
        ]
        prefix = f"{section}." if section else ""
        out += [
            f"| `{prefix}{r.key}` | {r.kind} | `{_md(r.default)}` | {_md(r.allowed)}"
            f" | {_md(r.meaning)} |"
            for r in rows
        ]
        out.append("")
    return "\n".join(out)


def _schema_module():
    """Where the sections and presets live: ``femcell.config.schema`` (since the config split),
    before it ``femcell.config.scene``."""
    try:
        return importlib.import_module("femcell.config.schema")
    except ModuleNotFoundError:
        return importlib.import_module("femcell.config.scene")


def presets_markdown() -> str:
    """The presets of each integrator: the numerics keys each sets."""
    schema = _schema_module()
    tables = {"bdf2": schema.BDF2_PRESETS, "be": schema.PRESETS}
    keys = sorted({k for t in tables.values() for p in t.values() for k in p})
    out = ["| integrator | preset | " + " | ".join(f"`{k}`" for k in keys) + " |"]
    out.append("|---|---|" + "---|" * len(keys))
    for integrator, table in tables.items():
        for preset, values in table.items():
            cells = [value_text(values[k]) if k in values else "(field default)" for k in keys]
            out.append(f"| `{integrator}` | `{preset}` | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def physical_markdown() -> str:
    """The keys of a ``[physical]`` table (SI inputs), their units and defaults."""
    describe = _describe_keys()
    if describe:
        rows = [r for r in _described_rows(describe()) if r.section == "physical"]
        out = ["| key | kind | default | allowed | meaning |", "|---|---|---|---|---|"]
        out += [
            f"| `physical.{r.key}` | {r.kind} | `{_md(r.default)}` | {_md(r.allowed)}"
            f" | {_md(r.meaning)} |"
            for r in rows
        ]
        return "\n".join(out) + "\n"
    units = importlib.import_module("femcell.config.units")
    meanings = {}
    doc = " ".join((units.PhysicalParameters.__doc__ or "").split()).partition("Attributes:")[2]
    for chunk in re.split(r"(?<=[.)])\s+(?=\w+: )", doc):
        m = re.match(r"(\w+): (.*)", chunk.strip())
        if m:
            meanings[m.group(1)] = m.group(2).rstrip(".")
    out = ["| key | meaning | units accepted | default |", "|---|---|---|---|"]
    for f in dataclasses.fields(units.PhysicalParameters):
        dimension = f.metadata.get("dimension")
        if not dimension:
            continue
        if dimension == "flux":  # every volume unit over every time unit
            accepted = "volume/time, e.g. `ml/min`, `l/h`, `m^3/s`"
        else:
            accepted = ", ".join(f"`{u}`" for u in units.UNITS[dimension])
        default = f.default if f.default is not dataclasses.MISSING else None
        shown = "required" if f.default is dataclasses.MISSING else value_text(default)
        out.append(
            f"| `physical.{f.name}` | {_md(meanings.get(f.name, ''))} | {accepted} | {shown} |"
        )
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("keys", "presets", "physical"), default="keys")
    args = ap.parse_args(argv)
    print(
        {"keys": keys_markdown, "presets": presets_markdown, "physical": physical_markdown}[
            args.part
        ]()
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
