"""The plots: non-empty, non-uniform PNGs from a synthetic run, without a display."""

from __future__ import annotations

import matplotlib.image
import numpy as np
import pytest
from mpi4py import MPI

from femcell.config.scene import Scene
from femcell.io.output import Profile, RunWriter, StepRecord
from femcell.io.plotting import plot_profiles, plot_series, plot_slab_field, save_run_plots
from femcell.io.results import load_run


def synthetic_run(path, slab_fields, two_phase: bool, n: int = 20, name: str = "demo"):
    """A run whose front advances and whose gap narrows near the rim, like a choking cell."""
    r, u, p_s = slab_fields
    law = "syringe" if two_phase else "single-phase"
    scene = Scene.from_dict({"name": name, "injection": {"law": law, "p_a": 559.0}})
    with RunWriter(path, MPI.COMM_WORLD, scene, r, two_phase) as w:
        for k in range(n):
            t = 0.1 * (k + 1)
            R = 0.5 + 2.0 * t / (0.1 * n) if two_phase else 0.0
            w_r = 0.3 * np.exp(-r) - 0.4 * t * np.exp(-((r - 2.6) ** 2) / 0.05)
            b, p = 1 + w_r, (1 + t) * np.log1p(3.0 - r)
            w.write_step(StepRecord(t, R, 2.0 * two_phase, p[0], 5 - t, b.min(), 2.6, 0.1, 3, 0, 5))
            m = np.where(r < R, 0.2, 0.0) if two_phase else None
            w.write_profile(Profile(t, b, p, w_r, R if two_phase else None, m))
        w.write_fields(t, u, p_s)
        w.write_final_fields(u, p_s)
        w.finish({"outcome": "t_end"})
    return load_run(path)


def assert_image(path, min_bytes: int = 5000) -> None:
    assert path.is_file() and path.stat().st_size > min_bytes, path
    img = matplotlib.image.imread(path)
    flat = img.reshape(-1, img.shape[-1])[:, :3]
    assert np.unique(flat, axis=0).shape[0] > 20, f"{path} is (nearly) a single colour"


def test_save_run_plots(tmp_path, slab_fields):
    synthetic_run(tmp_path, slab_fields, two_phase=True)
    paths = save_run_plots(tmp_path)
    names = ["series.png", "profiles_b.png", "profiles_p.png", "slab_displacement.png"]
    assert [p.name for p in paths] == names
    for path in paths:
        assert_image(path)


def test_single_phase_plots(tmp_path, slab_fields):
    run = synthetic_run(tmp_path, slab_fields, two_phase=False)
    paths = save_run_plots(tmp_path, slab=False)
    assert [p.name for p in paths] == ["series.png", "profiles_b.png", "profiles_p.png"]
    fig = plot_profiles(run, "w", times=[0.5, 1.0], r_range=(1.0, 3.0))
    assert fig.axes[0].get_xlim() == (1.0, 3.0) and len(fig.axes[0].lines) == 2
    with pytest.raises(ValueError, match="two-phase"):
        plot_series(run, x="R")
    with pytest.raises(ValueError, match="no column"):
        plot_series(run, quantities=("nope",))


def test_series_of_several_runs_against_R(tmp_path, slab_fields):
    runs = [
        synthetic_run(tmp_path / n, slab_fields, True, n=k, name=n)
        for n, k in (("a", 8), ("b", 12))
    ]
    fig = plot_series(runs, quantities=("b_min", "newton_its"), x="R", labels=["A", "B"])
    assert len(fig.axes) == 2 and len(fig.axes[0].get_lines()) >= 2
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["A", "B"]
    fig.savefig(tmp_path / "s.png")
    assert_image(tmp_path / "s.png")


def test_profiles_into_given_axes(tmp_path, slab_fields):
    from matplotlib.figure import Figure

    run = synthetic_run(tmp_path, slab_fields, True)
    fig = Figure()
    ax = fig.subplots()
    assert plot_profiles(run, "b", ax=ax) is fig
    # 6 profiles, each with its film lines (m/2 and b - m/2); fronts are vertical lines
    assert len(ax.lines) == 6 * 4
    fig.savefig(tmp_path / "p.png")
    assert_image(tmp_path / "p.png")


def test_slab_field_from_functions_and_xdmf(tmp_path, slab_fields):
    pytest.importorskip("pyvista")
    r, u, p_s = slab_fields
    out = plot_slab_field((u, p_s), "solid_pressure", filename=tmp_path / "ps.png", warp=5.0)
    assert out == tmp_path / "ps.png"
    assert_image(out)
    synthetic_run(tmp_path / "run", slab_fields, True)
    out = plot_slab_field(tmp_path / "run", "displacement", t=2.0, warp=False)
    assert out == tmp_path / "run" / "slab_displacement.png"
    assert_image(out)


def test_import_is_light():
    import subprocess
    import sys

    code = (
        "import sys, femcell.io.plotting; print('pyvista' in sys.modules, 'dolfinx' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


@pytest.mark.parametrize("two_phase", [True, False])
def test_animations_of_gap_and_slab(tmp_path, slab_fields, two_phase):
    from PIL import Image

    from femcell.io.plotting import save_run_animations

    synthetic_run(tmp_path, slab_fields, two_phase, n=6)
    paths = save_run_animations(tmp_path, "gif", slab=two_phase)
    assert [p.name for p in paths] == ["animation_gap.gif", "animation_slab.gif"][: 1 + two_phase]
    with Image.open(paths[0]) as gif:
        assert gif.n_frames == 6  # one frame per stored profile
        first = np.asarray(gif.convert("RGB"))
        gif.seek(5)
        assert not np.array_equal(first, np.asarray(gif.convert("RGB")))  # the gap moves
    with pytest.raises(ValueError, match="gif"):
        save_run_animations(tmp_path, "avi")


def test_warp_shows_the_largest_displacement_as_a_fifth_of_the_thickness():
    pv = pytest.importorskip("pyvista")
    from femcell.io.plotting import WARP_SHOWN, warp_factor

    grid = pv.PolyData(np.zeros((3, 3)))
    grid.point_data["displacement"] = np.array([[0, 0, 0], [0.3, 0.4, 0], [0, 1.0, 0]])
    assert warp_factor(grid, True) == pytest.approx(WARP_SHOWN / 1.0)
    assert warp_factor(grid, 2.5) == 2.5 and warp_factor(grid, False) == 0.0
    grid.point_data["displacement"] *= 0.1  # small displacements are drawn 1:1
    assert warp_factor(grid, True) == 1.0
