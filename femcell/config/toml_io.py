"""Scenes as TOML: reading scene files and bundled scenes, command-line overrides, writing.

:func:`load_scene` reads a ``.toml`` file or a scene bundled in ``femcell/scenes/`` and applies
``section.key=value`` overrides (:func:`parse_override`); :func:`scene_to_toml` and
:func:`save_scene` write a scene back. The written text is canonical: run directories'
``scene.toml`` and the resume check's scene hash (:mod:`femcell.io.rundir`) are made from it.

Pure Python (no dolfinx, PETSc or numpy), so that it imports instantly.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from .scene import Scene
from .schema import LAWS, SECTIONS, TOP_KEYS
from .validation import SceneError

__all__ = ["bundled_scenes", "load_scene", "parse_override", "save_scene", "scene_to_toml"]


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
    d = scene.to_dict(resolved=False)
    lines = [f"{k} = {_toml_value(d[k])}" for k in TOP_KEYS]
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
