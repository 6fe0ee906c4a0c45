"""JSON that reads back to the same numbers: what ``summary.json`` and ``to_json()`` write.

JSON has no infinity, so ``inf`` (``injection.p_a`` of the incompressible laws) is written as the
number ``1e999`` and ``-inf`` as ``-1e999``, which JSON parsers (Python's ``json``, JavaScript's
``JSON.parse``) read back as infinities; NaN is ``null``. numpy scalars and arrays are unwrapped,
paths written as strings.

Pure Python (no numpy import of its own, no MPI), so readers stay light.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["jsonable", "to_json"]

_INF = "\u0000femcell:inf:{}\u0000"  # placeholders that to_json turns into +-1e999


def _plain(obj: Any) -> Any:
    """numpy scalars and arrays as Python numbers and lists (without importing numpy)."""
    if hasattr(obj, "tolist") and hasattr(obj, "dtype"):
        return obj.tolist()
    return obj


def jsonable(obj: Any) -> Any:
    """Plain JSON types: numpy unwrapped, paths as strings, NaN as None, inf as a placeholder
    that :func:`to_json` writes as ``1e999``."""
    obj = _plain(obj)
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else _INF.format("+" if obj > 0 else "-")
    return obj


def to_json(data: Any, indent: int | None = 2) -> str:
    """Standard JSON that reads back to the same numbers: inf as ``1e999`` (see the module
    docstring), NaN as ``null``."""
    text = json.dumps(jsonable(data), indent=indent, allow_nan=False)
    for sign, literal in (("+", "1e999"), ("-", "-1e999")):
        text = text.replace(json.dumps(_INF.format(sign)), literal)
    return text
