"""SI inputs: the paper's dimensional parameters, their scales and the scene they make.

Non-dimensionalisation of the paper (section 2.3, eq. params): lengths with the slab thickness
d, gaps and displacements with the relaxed gap b0, pressures with G b0/d, time with
12 mu d^3/(G b0^3), fluxes with 2 pi G b0^4/(12 mu d).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass
from typing import Any, ClassVar

from .scene import SECTIONS, Scene, Section, setting

__all__ = ["PhysicalParameters", "nondimensional", "scene_from_physical"]


@dataclass(frozen=True)
class PhysicalParameters(Section):
    """Dimensional (SI) inputs of the paper's experiments; converts to a scene.

    Attributes:
        Rout: Slab radius [m]. b0: relaxed gap [m]. d: slab thickness [m].
        G: shear modulus [Pa]. mu: liquid viscosity [Pa s]. gamma: surface tension [N/m].
        Q0: nominal injection rate [m^3/s]. p_a: atmospheric pressure [Pa].
        Rinit: initial bubble radius [m] (None: d/2). V0: initial gas volume [m^3] (None:
        the law's default).
    """

    _section: ClassVar[str] = "physical"
    Rout: float = setting(MISSING, gt=0)
    b0: float = setting(MISSING, gt=0)
    d: float = setting(MISSING, gt=0)
    G: float = setting(MISSING, gt=0)
    mu: float = setting(MISSING, gt=0)
    gamma: float = setting(MISSING, gt=0)
    Q0: float = setting(MISSING, ge=0)
    p_a: float = setting(101325.0, gt=0, allow_inf=True)
    Rinit: float | None = setting(None, gt=0, optional=True)
    V0: float | None = setting(None, gt=0, optional=True)

    @property
    def length_scale(self) -> float:
        """Lengths scale with d [m]."""
        return self.d

    @property
    def gap_scale(self) -> float:
        """Gaps and slab displacements scale with b0 [m]."""
        return self.b0

    @property
    def pressure_scale(self) -> float:
        """Pressures and stresses scale with G b0 / d [Pa]."""
        return self.G * self.b0 / self.d

    @property
    def time_scale(self) -> float:
        """Time scales with 12 mu d^3 / (G b0^3) [s]."""
        return 12 * self.mu * self.d**3 / (self.G * self.b0**3)

    @property
    def flux_scale(self) -> float:
        """Fluxes scale with 2 pi G b0^4 / (12 mu d) [m^3/s]."""
        return 2 * math.pi * self.G * self.b0**4 / (12 * self.mu * self.d)

    @property
    def volume_scale(self) -> float:
        """Volumes scale with 2 pi b0 d^2 [m^3] (flux scale times time scale)."""
        return 2 * math.pi * self.b0 * self.d**2

    def nondimensional(self) -> dict[str, float | None]:
        """Non-dimensional parameters (paper eq. params).

        Returns:
            Dict with keys Rout, Q0, Gamma, C, H, p_a, Rinit (0.5 if not given) and V0 (None if
            not given).
        """
        gamma_nd = self.d * self.gamma / (self.G * self.b0**2)
        return {
            "Rout": self.Rout / self.d,
            "Q0": self.Q0 / self.flux_scale,
            "Gamma": gamma_nd,
            "C": self.G * self.b0**3 / (12 * self.d**2 * self.gamma),
            "H": math.pi / 4 * self.b0 / self.d * gamma_nd,
            "p_a": self.p_a / self.pressure_scale,
            "Rinit": 0.5 if self.Rinit is None else self.Rinit / self.d,
            "V0": None if self.V0 is None else self.V0 / self.volume_scale,
        }


def nondimensional(phys: PhysicalParameters) -> dict[str, float | None]:
    """Function form of :meth:`PhysicalParameters.nondimensional`."""
    return phys.nondimensional()


def scene_from_physical(
    phys: PhysicalParameters, law: str = "syringe", **section_overrides: Any
) -> Scene:
    """A scene for the given SI parameters.

    Args:
        phys: The dimensional parameters.
        law: Injection law.
        **section_overrides: Further settings: a section name mapped to a dict of its keys
            (``numerics={"solver": "lu"}``), ``name`` / ``description``, or ``section__key``.

    Returns:
        The validated scene.
    """
    nd = phys.nondimensional()
    overrides: dict[str, Any] = {
        "cell.Rout": nd["Rout"],
        "injection.law": law,
        "injection.Q0": nd["Q0"],
        "injection.p_a": nd["p_a"],
        "bubble.Rinit": nd["Rinit"],
        "bubble.Gamma": nd["Gamma"],
        "bubble.C": nd["C"],
        "bubble.H": nd["H"],
    }
    if nd["V0"] is not None:
        overrides["injection.V0"] = nd["V0"]
    for key, value in section_overrides.items():
        if key in SECTIONS and isinstance(value, Mapping):
            overrides.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            overrides[key] = value
    return Scene().replace(overrides)
