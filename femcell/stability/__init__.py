"""Azimuthal stability of the bubble front (issue 23): growth rates of R + zeta cos(n theta).

* :mod:`~femcell.stability.api`: :func:`stability` (``femcell.stability(scene, modes, R=...,
  model=...)``), the three models' growth rates along a run;
* :mod:`~femcell.stability.rigid`: the rigid cell in closed form (Paterson 1981 with the outlet);
* :mod:`~femcell.stability.reduced`: the travelling-wave front laws, closed form, well-posedness;
* :mod:`~femcell.stability.linearised`: the soft cell's linearised operator of mode n (frozen
  base), :mod:`~femcell.stability.amplification` its exact step along the run,
  :mod:`~femcell.stability.eigen` the growth rate from it;
* :mod:`~femcell.stability.base`, :mod:`~femcell.stability.states`: the base states;
  :mod:`~femcell.stability.singular_mode`: the singular subtraction in mode n;
  :mod:`~femcell.stability.full`: the mode slabs of a base model;
* :mod:`~femcell.stability.result`, :mod:`~femcell.stability.plot`: results, CSV, picture.

The package and the function share the name ``femcell.stability``: once the package is
imported, Python binds the package to that attribute of ``femcell``; calling it calls
:func:`femcell.stability.api.stability`, so ``femcell.stability(scene, ...)`` works either way.
"""

from __future__ import annotations

import sys
import types

__all__ = ["stability"]


def stability(*args, **kwargs):
    """:func:`femcell.stability.api.stability` (imported on first use)."""
    from .api import stability as run

    return run(*args, **kwargs)


class _CallablePackage(types.ModuleType):
    """This package, callable as :func:`stability` (module docstring)."""

    def __call__(self, *args, **kwargs):
        return stability(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
