"""Whether PETSc accepts a scene's ``[numerics.petsc]`` options, asked before any work.

The scene checks the table's names and value types (:mod:`femcell.config.petsc_options`);
only PETSc knows its types (``pc_type = "nonexistent"``) and how it parses a value
(``snes_max_it = "2.5"``). :func:`check_petsc_options` sets the options under a probe prefix on
a throw-away SNES with its KSP and PC, lets them read their options as the coupled problem's do,
and turns a refusal into a :class:`~femcell.config.validation.SceneError` (exit status 2)
naming the option and PETSc's reason. Nothing is left in PETSc's options database.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping

from petsc4py import PETSc

from ..config.validation import SceneError

__all__ = ["check_petsc_options"]

_PROBES = itertools.count()


def _refusal(options: Mapping[str, object]) -> str | None:
    """PETSc's reason for refusing ``options`` (its message's last line), or None."""
    prefix = f"femcell_probe{next(_PROBES)}_"
    database = PETSc.Options()
    for name, value in options.items():
        text = ("true" if value else "false") if isinstance(value, bool) else str(value)
        database.setValue(prefix + name, text)
    snes = PETSc.SNES().create(PETSc.COMM_SELF)
    try:
        snes.setOptionsPrefix(prefix)
        snes.setFromOptions()
        ksp = snes.getKSP()
        ksp.setFromOptions()
        ksp.getPC().setFromOptions()
        return None
    except PETSc.Error as exc:
        lines = [line.removeprefix("[0] ").strip() for line in str(exc).splitlines()]
        return lines[-1] if lines else f"PETSc error {exc.ierr}"
    finally:
        snes.destroy()
        for name in options:
            database.delValue(prefix + name)


def check_petsc_options(options: Mapping[str, object], where: str = "numerics.petsc") -> None:
    """Refuse options PETSc does not accept.

    Args:
        options: Option names (without the leading ``-``) and values, as in a scene.
        where: How the error names the table.

    Raises:
        SceneError: PETSc refused an option; the message names it, its value and PETSc's
            reason (``numerics.petsc.pc_type = 'nonexistent': PETSc refuses it (Unable to find
            requested PC type nonexistent)``).
    """
    if not options or _refusal(options) is None:
        return
    for name, value in options.items():  # name the culprit
        why = _refusal({name: value})
        if why is not None:
            raise SceneError(f"{where}.{name} = {value!r}: PETSc refuses it ({why})")
    raise SceneError(f"{where}: PETSc refuses these options together ({_refusal(options)})")
