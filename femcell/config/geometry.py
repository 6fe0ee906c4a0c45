"""The cell's geometries and the undeformed volumes of its gap (pure Python).

Non-dimensional (paper section 2.3: pi -> 1/2 in volumes). Used by the schema (the choices of
``cell.geometry``) and the scene (the bubble's initial volume V0).
"""

from __future__ import annotations

from .validation import SceneError

__all__ = ["GEOMETRIES", "cell_volume", "enclosed_volume"]

GEOMETRIES = ("axisymmetric", "planar")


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
    raise SceneError(f"cell.geometry = {geometry!r}: must be one of {GEOMETRIES}")


def cell_volume(Rout: float, geometry: str = "axisymmetric") -> float:
    """Undeformed volume of the whole cell, ``enclosed_volume(Rout, Rout, geometry)``."""
    return enclosed_volume(Rout, Rout, geometry)
