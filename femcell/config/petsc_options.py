"""The ``[numerics.petsc]`` table: PETSc option names and values, checked as text.

Pure Python: the names and value types are checked when the scene is read; whether PETSc
accepts them is checked before a solver is built (femcell.fem.compat.check_petsc_options).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

from .validation import SceneError

__all__ = ["PETSC_DOC", "PetscValue", "check_petsc_options"]

PetscValue = str | int | float | bool
_PETSC_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
PETSC_DOC = (
    "Further PETSc options (name without the leading '-' -> value), passed to the coupled"
    " problem's SNES/KSP under its prefix."
)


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
