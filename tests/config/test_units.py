"""SI inputs: the [physical] table's units, the scales and non-dimensional numbers, and the SI
conversion of a run's summary and series."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from femcell.config.derived import compressibility_number
from femcell.config.scene import PhysicalScene
from femcell.config.toml_io import load_scene
from femcell.config.units import (
    PhysicalParameters,
    nondimensional,
    parse_quantity,
    si_series,
    si_summary,
)

# The paper's preliminary experiment (fig:exp), SI units.
EXPERIMENT = PhysicalParameters(
    Rout=60e-3, b0=2e-3, d=15e-3, G=1.36e3, mu=0.72, gamma=63e-3, Q0=450e-6 / 60
)


@pytest.fixture(scope="module")
def experiment() -> PhysicalScene:
    return load_scene("experiment")


def test_experiment_scene_gives_the_papers_numbers(experiment):
    s = experiment
    assert isinstance(s, PhysicalScene) and s.injection.law == "syringe"
    assert s.cell.Rout == pytest.approx(4.0, rel=1e-12)
    assert s.injection.Q0 == pytest.approx(7.11, rel=5e-4)
    assert s.bubble.Gamma == pytest.approx(0.174, rel=5e-3)
    assert s.bubble.C == pytest.approx(0.064, rel=5e-3)
    assert s.injection.p_a == pytest.approx(559, rel=5e-4)
    assert s.bubble.Rinit == pytest.approx(0.5, rel=1e-12)  # d/2
    assert s.V0 == pytest.approx(8.0)  # the syringe default pi b0 Rout^2 -> Rout^2 / 2
    # By hand from the caption: Q0* = 12 mu Q0 d / (2 pi G b0^4), t* = t G b0^3 / (12 mu d^3).
    Q0 = 450e-6 / 60
    assert s.injection.Q0 == pytest.approx(12 * 0.72 * Q0 * 0.015 / (2 * math.pi * 1360 * 2e-3**4))
    assert s.stopping.t_end == pytest.approx(60 * 1360 * 2e-3**3 / (12 * 0.72 * 0.015**3))
    # the two surface-tension numbers are tied: Gamma = (b0/d) / (12 C) = (d/b0)(4/pi) H
    assert s.bubble.Gamma == pytest.approx(2 / 15 / (12 * s.bubble.C), rel=1e-12)
    assert s.bubble.Gamma == pytest.approx(7.5 * 4 / math.pi * s.bubble.H, rel=1e-12)
    C = compressibility_number(s)
    assert C == pytest.approx(4 * s.injection.Q0 * 8.0 / (16 * s.injection.p_a), rel=1e-12)
    assert compressibility_number(load_scene("two-phase")) is None


@pytest.mark.parametrize(
    "text, dimension, si",
    [
        ("450 ml/min", "flux", 7.5e-6),
        ("7.5e-6", "flux", 7.5e-6),
        ("2 l/h", "flux", 2e-3 / 3600),
        ("60 mm", "length", 0.06),
        ("1 atm", "pressure", 101325.0),
        ("1.36 kPa", "pressure", 1360.0),
        ("720 cP", "viscosity", 0.72),
        ("63 mN/m", "tension", 0.063),
        ("22.6 ml", "volume", 22.6e-6),
        ("1 min", "time", 60.0),
        (0.015, "length", 0.015),
    ],
)
def test_quantities_are_read_with_their_units(text, dimension, si):
    assert parse_quantity("physical.x", text, dimension) == pytest.approx(si, rel=1e-14)


def test_bad_quantities_name_the_key():
    with pytest.raises(ValueError, match=r"physical.Q0 = '450 ml/day': unknown flux unit"):
        parse_quantity("physical.Q0", "450 ml/day", "flux")
    with pytest.raises(ValueError, match=r"physical.d = '15 kPa': unknown length unit 'kPa'"):
        parse_quantity("physical.d", "15 kPa", "length")
    with pytest.raises(ValueError, match=r"physical.G = 'soft'"):
        PhysicalParameters(Rout=1, b0=1, d=1, G="soft", mu=1, gamma=1, Q0=1)
    with pytest.raises(ValueError, match=r"physical.b0 = '-2 mm': must be > 0"):
        PhysicalParameters(Rout=1, b0="-2 mm", d=1, G=1, mu=1, gamma=1, Q0=1)


def test_nondimensional_numbers_of_the_preliminary_experiment():
    nd = nondimensional(EXPERIMENT)
    assert nd["Rout"] == pytest.approx(4.0, rel=1e-12)
    assert nd["Q0"] == pytest.approx(7.11, rel=5e-3)
    assert nd["Gamma"] == pytest.approx(0.174, rel=5e-3)
    assert nd["C"] == pytest.approx(0.064, rel=5e-3)
    assert nd["p_a"] == pytest.approx(559, rel=5e-3)
    assert nd["Rinit"] == 0.5 and nd["V0"] is None
    ratio = EXPERIMENT.b0 / EXPERIMENT.d
    assert nd["Gamma"] == pytest.approx(ratio / (12 * nd["C"]), rel=1e-12)
    assert nd["Gamma"] == pytest.approx(4 / math.pi / ratio * nd["H"], rel=1e-12)


def test_scales_are_consistent():
    p = EXPERIMENT
    assert p.length_scale == p.d and p.gap_scale == p.b0
    assert p.pressure_scale == pytest.approx(p.G * p.b0 / p.d)
    assert p.time_scale == pytest.approx(12 * p.mu * p.d**3 / (p.G * p.b0**3))
    # A flux times a time is a volume, and the volume scale is 2 pi b0 d^2.
    assert p.flux_scale * p.time_scale == pytest.approx(p.volume_scale, rel=1e-12)
    assert p.Q0 / p.flux_scale == pytest.approx(p.nondimensional()["Q0"], rel=1e-12)


def test_physical_parameters_are_validated():
    with pytest.raises(ValueError, match="physical.b0 = -0.002: must be > 0"):
        dataclasses.replace(EXPERIMENT, b0=-2e-3)
    with pytest.raises(TypeError):
        PhysicalParameters(Rout=1.0)  # the SI quantities have no defaults


def test_si_summary_and_series(experiment):
    d = {"scene": experiment.to_dict(), "t_final": 2.5}
    si = si_summary(d)["si"]
    phys = experiment.physical
    assert si["scales"]["time_s"] == pytest.approx(12 * 0.72 * 0.015**3 / (1360 * 0.002**3))
    assert si["t_final_s"] == pytest.approx(2.5 * si["scales"]["time_s"], rel=1e-14)
    assert si["nondimensional"]["Q0"] == experiment.injection.Q0
    assert si["scales"]["flux_m3_per_s"] * si["scales"]["time_s"] == pytest.approx(
        si["scales"]["volume_m3"], rel=1e-12
    )
    assert si_summary({"scene": load_scene("two-phase").to_dict()}) == {}
    cols = {"t": np.array([0.0, 1.0]), "Q": np.array([experiment.injection.Q0] * 2)}
    out = si_series(d["scene"]["physical"], cols)
    assert out["t"][0] == "t_s" and out["t"][1][1] == pytest.approx(phys.time_scale)
    assert out["Q"][0] == "Q_m3_per_s" and np.allclose(out["Q"][1], 7.5e-6, rtol=1e-12)


def test_summary_json_holds_the_si_conversion(experiment, tmp_path):
    from mpi4py import MPI

    from femcell.io.output import RunWriter, StepRecord
    from femcell.io.results import load_run

    with RunWriter(tmp_path, MPI.COMM_WORLD, experiment, np.linspace(0, 4, 5), True) as w:
        w.write_step(StepRecord(0.5, 1.0, 1.0, 2.0, 7.0, 0.9, 3.9, 0.1, 2, 0.0, 7.0))
        w.finish({"outcome": "escaped"})
    summary = load_run(tmp_path).summary
    si = summary["si"]
    assert si["t_final_s"] == pytest.approx(0.5 * experiment.physical.time_scale, rel=1e-14)
    assert si["inputs"]["Q0"] == pytest.approx(7.5e-6) and si["nondimensional"]["Rout"] == 4.0
    assert summary["scene"]["physical"]["Rout"] == 0.06
