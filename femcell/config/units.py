"""SI inputs: the paper's dimensional parameters, their scales and the scene they make.

Non-dimensionalisation of the paper (section 2.3, eq. params): lengths with the slab thickness
d, gaps and displacements with the relaxed gap b0, pressures with G b0/d, time with
12 mu d^3/(G b0^3), fluxes with 2 pi G b0^4/(12 mu d), volumes with 2 pi b0 d^2.

A scene file may give a ``[physical]`` table instead of the non-dimensional values it implies
(``cell.Rout``, ``injection.Q0``, ``injection.p_a``, ``injection.V0``, ``bubble.*``)::

    [physical]
    Rout = "60 mm"
    Q0 = "450 ml/min"      # a number alone is read in SI units (m^3/s)
    ...

:class:`PhysicalParameters` reads such a table and converts it to the non-dimensional numbers;
the scene that remembers its SI inputs is :class:`femcell.config.scene.PhysicalScene` (this
module knows no scene, so that the scene can import it). :func:`si_summary` is the conversion a
run writes into ``summary.json``, :func:`si_series` the one of an SI export.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field
from typing import Any

from .validation import KeyInfo, SceneError, check_table, with_attributes

__all__ = [
    "DERIVED_KEYS",
    "UNITS",
    "PhysicalParameters",
    "known_units",
    "nondimensional",
    "parse_quantity",
    "si_series",
    "si_summary",
]

# Units accepted after a number, by dimension, as factors to SI.
_LENGTH = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6}
_VOLUME = {"m^3": 1.0, "l": 1e-3, "L": 1e-3, "ml": 1e-6, "mL": 1e-6, "ul": 1e-9, "µl": 1e-9}
_VOLUME |= {"cm^3": 1e-6, "mm^3": 1e-9}
_PER = {"s": 1.0, "min": 60.0, "h": 3600.0}
UNITS: dict[str, dict[str, float]] = {
    "length": _LENGTH,
    "pressure": {"Pa": 1.0, "hPa": 1e2, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "atm": 101325.0},
    "viscosity": {"Pa s": 1.0, "Pa.s": 1.0, "mPa s": 1e-3, "mPa.s": 1e-3, "cP": 1e-3, "P": 0.1},
    "tension": {"N/m": 1.0, "mN/m": 1e-3, "dyn/cm": 1e-3},
    "volume": _VOLUME,
    "flux": {f"{v}/{t}": fv / ft for v, fv in _VOLUME.items() for t, ft in _PER.items()},
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0},
}
_NUMBER = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf)\s*(.*?)\s*\Z")


def known_units(dimension: str) -> str:
    """The units of ``dimension`` as messages list them (the fluxes by example: there are 48)."""
    if dimension == "flux":
        return "e.g. m^3/s, ml/min, l/h, ul/s"
    return ", ".join(UNITS[dimension])


def parse_quantity(where: str, value: Any, dimension: str) -> float:
    """An SI float from a number (already SI) or a string ``"<number> <unit>"``.

    Args:
        where: The key, for the error message (``physical.Q0``).
        value: e.g. ``7.5e-6``, ``"450 ml/min"``, ``"60 mm"``, ``"1 atm"``.
        dimension: A key of ``UNITS`` ("length", "flux", ...).

    Raises:
        SceneError: Not a number, or a unit not known for this dimension (the known are listed).
    """
    if isinstance(value, bool):
        raise SceneError(f"{where} = {value!r}: must be a number or a string like '60 mm'")
    if isinstance(value, int | float):
        return float(value)
    match = _NUMBER.match(value) if isinstance(value, str) else None
    if match is None:
        raise SceneError(f"{where} = {value!r}: must be a number or a string like '60 mm'")
    number, unit = float(match.group(1)), match.group(2)
    units = UNITS[dimension]
    if unit and unit not in units:
        known = known_units(dimension)
        raise SceneError(f"{where} = {value!r}: unknown {dimension} unit {unit!r}; use {known}")
    return number * (units[unit] if unit else 1.0)


def _quantity(dimension: str, default: Any = MISSING, *, positive: bool = True, **kw) -> Any:
    meta = {"dimension": dimension, "positive": positive, **kw}
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class PhysicalParameters:
    """Dimensional (SI) inputs of the paper's experiments; converts to a scene.

    Every field may be given as an SI number or a string with a unit ("450 ml/min"); it is
    stored in SI. ``given`` keeps the original text, so a scene is written back as it was read.
    """

    Rout: float = _quantity("length", doc="Slab radius [m].")
    b0: float = _quantity("length", doc="Relaxed gap between the slab and the base [m].")
    d: float = _quantity("length", doc="Slab thickness [m], the unit of length.")
    G: float = _quantity("pressure", doc="Shear modulus of the slab [Pa].")
    mu: float = _quantity("viscosity", doc="Viscosity of the liquid [Pa s].")
    gamma: float = _quantity("tension", doc="Surface tension of the gas-liquid interface [N/m].")
    Q0: float = _quantity("flux", positive=False, doc="Nominal injection rate [m^3/s].")
    p_a: float = _quantity("pressure", 101325.0, allow_inf=True, doc="Atmospheric pressure [Pa].")
    Rinit: float | None = _quantity(
        "length", None, optional=True, doc="Initial bubble radius [m]; none: d/2."
    )
    V0: float | None = _quantity(
        "volume", None, optional=True, doc="Initial gas volume [m^3]; none: the law's default."
    )
    t_end: float | None = _quantity(
        "time", None, optional=True, doc="Final time [s]; none: the scene's stopping.t_end."
    )
    given: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        given = dict(self.given)
        for f in dataclasses.fields(self):
            if "dimension" not in f.metadata:
                continue
            where, value, meta = f"physical.{f.name}", getattr(self, f.name), f.metadata
            if value is None and meta.get("optional"):
                continue
            if isinstance(value, str):
                given[f.name] = value
            si = parse_quantity(where, value, meta["dimension"])
            if si != si or (math.isinf(si) and not meta.get("allow_inf")):
                raise SceneError(f"{where} = {value!r}: must be finite")
            if (si <= 0) if meta["positive"] else (si < 0):
                op = ">" if meta["positive"] else ">="
                raise SceneError(f"{where} = {value!r}: must be {op} 0")
            object.__setattr__(self, f.name, si)
        object.__setattr__(self, "given", given)

    @classmethod
    def keys(cls) -> list[str]:
        """The keys a ``[physical]`` table accepts."""
        return [f.name for f in dataclasses.fields(cls) if "dimension" in f.metadata]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> PhysicalParameters:
        """Build from a ``[physical]`` table, rejecting unknown and missing keys."""
        check_table("physical", values, cls.keys())
        required = [f.name for f in dataclasses.fields(cls) if f.default is MISSING and f.init]
        required = [k for k in required if k in cls.keys()]
        missing = [k for k in required if k not in values]
        if missing:
            raise SceneError(f"[physical] needs {', '.join(f'physical.{k}' for k in missing)}")
        return cls(**values)

    @classmethod
    def describe(cls) -> list[KeyInfo]:
        """One :class:`~femcell.config.validation.KeyInfo` per key of a ``[physical]`` table."""
        rows = []
        for f in dataclasses.fields(cls):
            if "dimension" not in f.metadata:
                continue
            meta = f.metadata
            allowed = "> 0" if meta["positive"] else ">= 0"
            allowed += " (inf allowed)" if meta.get("allow_inf") else ""
            allowed += "; or none" if meta.get("optional") else ""
            allowed += "; required" if f.default is MISSING else ""
            allowed += f"; an SI number or '<number> <unit>' ({known_units(meta['dimension'])})"
            default = None if f.default is MISSING else f.default
            rows.append(
                KeyInfo("physical", f.name, meta["dimension"], default, allowed, meta["doc"])
            )
        return rows

    def to_mapping(self) -> dict[str, Any]:
        """The table as given: original strings where there were any, SI numbers otherwise."""
        out = {}
        for key in self.keys():
            value = getattr(self, key)
            if value is not None:
                out[key] = self.given.get(key, value)
        return out

    def si(self) -> dict[str, float | None]:
        """Every input in SI units (numbers only)."""
        return {key: getattr(self, key) for key in self.keys()}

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

    def scales(self) -> dict[str, float]:
        """The SI value of one non-dimensional unit of each kind of quantity."""
        return {
            "length_m": self.length_scale,
            "gap_m": self.gap_scale,
            "pressure_Pa": self.pressure_scale,
            "time_s": self.time_scale,
            "flux_m3_per_s": self.flux_scale,
            "volume_m3": self.volume_scale,
            "velocity_m_per_s": self.length_scale / self.time_scale,
        }

    def nondimensional(self) -> dict[str, float | None]:
        """Non-dimensional parameters (paper eq. params).

        Returns:
            Dict with keys Rout, Q0, Gamma, C, H, p_a, Rinit (0.5 if not given), V0 and t_end
            (None if not given).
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
            "t_end": None if self.t_end is None else self.t_end / self.time_scale,
        }

    def scene_values(self) -> dict[str, float]:
        """The non-dimensional scene values (``section.key``) these inputs determine."""
        nd = self.nondimensional()
        values = {dotted: nd[name] for dotted, name in DERIVED_KEYS.items()}
        return {k: v for k, v in values.items() if v is not None}


PhysicalParameters.__doc__ = with_attributes(
    PhysicalParameters.__doc__, [(row.key, row.doc) for row in PhysicalParameters.describe()]
)

# The scene keys a [physical] table determines, and the non-dimensional number each one takes.
DERIVED_KEYS = {
    "cell.Rout": "Rout",
    "injection.Q0": "Q0",
    "injection.p_a": "p_a",
    "injection.V0": "V0",
    "bubble.Rinit": "Rinit",
    "bubble.Gamma": "Gamma",
    "bubble.C": "C",
    "bubble.H": "H",
    "stopping.t_end": "t_end",
}


def nondimensional(phys: PhysicalParameters) -> dict[str, float | None]:
    """Function form of :meth:`PhysicalParameters.nondimensional`."""
    return phys.nondimensional()


# Non-dimensional series columns and the scale (a PhysicalParameters property) of each.
_SERIES_SCALES = {
    "t": ("time_scale", "s"),
    "R": ("length_scale", "m"),
    "Rdot": (None, "m/s"),
    "p_b": ("pressure_scale", "Pa"),
    "Q": ("flux_scale", "m^3/s"),
    "b_min": ("gap_scale", "m"),
    "r_bmin": ("length_scale", "m"),
    "dt": ("time_scale", "s"),
    "Q_out": ("flux_scale", "m^3/s"),
}


def si_series(physical: Mapping[str, Any], columns: Mapping[str, Any]) -> dict[str, tuple]:
    """Series columns converted to SI: ``name -> (name_unit, values)``; unknown columns kept.

    Args:
        physical: The SI inputs (a summary's ``scene["physical"]``).
        columns: Non-dimensional column name -> numpy array.
    """
    phys = PhysicalParameters(**{k: v for k, v in physical.items() if v is not None})
    out = {}
    for name, values in columns.items():
        if name not in _SERIES_SCALES:
            out[name] = (name, values)
            continue
        scale, unit = _SERIES_SCALES[name]
        factor = phys.length_scale / phys.time_scale if scale is None else getattr(phys, scale)
        out[name] = (f"{name}_{unit.replace('^3', '3').replace('/', '_per_')}", values * factor)
    return out


def si_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The SI conversion for ``summary.json``: empty unless the scene came from SI inputs.

    Args:
        summary: The summary being written (its ``scene`` and, once known, ``t_final``).

    Returns:
        ``{"si": {...}}`` with the inputs, the scales, the non-dimensional numbers and the final
        time in seconds, or ``{}``.
    """
    physical = summary.get("scene", {}).get("physical")
    if not physical:
        return {}
    phys = PhysicalParameters(**{k: v for k, v in physical.items() if v is not None})
    si: dict[str, Any] = {"inputs": phys.si(), "scales": phys.scales()}
    si["nondimensional"] = {k: v for k, v in phys.nondimensional().items() if v is not None}
    t_final = summary.get("t_final")
    if isinstance(t_final, int | float):
        si["t_final_s"] = t_final * phys.time_scale
    return {"si": si}
