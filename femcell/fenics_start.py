"""FEniCS start-up: ufl and ffcx imported without pkg_resources.

Debian 12's ufl (2022.2) and ffcx (0.5) read their own version when they are imported, with
``pkg_resources.get_distribution(NAME).version``. Importing pkg_resources scans every
distribution on ``sys.path`` and costs about as much as ufl itself (~0.25 s of a cached
``femcell run``'s ~1.5 s of imports, measured in benchmarks/startup_commands.py); nothing else a
run does needs it. :func:`import_ufl_ffcx` imports the two while ``pkg_resources`` is a stand-in
whose ``get_distribution`` reads the same version from :mod:`importlib.metadata` (any other
name it is asked for loads the real pkg_resources), then takes the stand-in away, so a later
``import pkg_resources`` gets the real one. Newer ufl and ffcx (Debian 13) read
importlib.metadata themselves: there the stand-in is never asked and costs nothing.

Call it before the first ``import dolfinx`` (which imports ufl and ffcx); afterwards, or with
pkg_resources already imported, it does nothing.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import sys
import types

__all__ = ["import_ufl_ffcx"]

_NAME = "pkg_resources"


class _Distribution:
    """What ufl and ffcx read of a pkg_resources Distribution: its version."""

    def __init__(self, version: str):
        self.version = version


class _StandIn(types.ModuleType):
    """``pkg_resources`` while ufl and ffcx import: get_distribution from importlib.metadata."""

    def get_distribution(self, name: str):
        try:
            return _Distribution(importlib.metadata.version(name))
        except importlib.metadata.PackageNotFoundError:  # the real one decides (and says why)
            return _real().get_distribution(name)

    def __getattr__(self, name: str):
        return getattr(_real(), name)


def _real() -> types.ModuleType:
    """The real pkg_resources, in place of the stand-in."""
    if isinstance(sys.modules.get(_NAME), _StandIn):
        del sys.modules[_NAME]
    return importlib.import_module(_NAME)


def import_ufl_ffcx() -> None:
    """Import ufl and ffcx without importing pkg_resources (see the module docstring)."""
    if _NAME in sys.modules or ("ufl" in sys.modules and "ffcx" in sys.modules):
        return
    sys.modules[_NAME] = _StandIn(_NAME)
    try:
        importlib.import_module("ufl")
        importlib.import_module("ffcx")
    finally:
        if isinstance(sys.modules.get(_NAME), _StandIn):
            del sys.modules[_NAME]
