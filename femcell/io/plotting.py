"""Figures of a run: time series and film profiles (matplotlib), slab fields (pyvista).

Figures are built as bare :class:`matplotlib.figure.Figure` objects (Agg canvas, no pyplot), so
nothing here needs a display or touches pyplot's global state; Jupyter still shows them.
pyvista is imported only inside :func:`plot_slab_field`, which renders off-screen.

Known crash: with dolfinx imported first, VTK 9.7.2 from PyPI aborts in ``vtkScalarBarActor``
(``std::bad_alloc`` while formatting the bar's labels, an ABI clash of the ``std::regex``
instantiations of the two libraries). So femcell never uses pyvista scalar bars or any VTK
text: pyvista only renders the coloured slab to an image, and its title and colour bar are
drawn with matplotlib.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from femcell.config.validation import SceneError
from femcell.io.results import RunData, load_run

__all__ = [
    "animate_gap",
    "animate_slab",
    "plot_profiles",
    "plot_series",
    "plot_slab_field",
    "save_plots",
    "save_run_animations",
    "save_run_plots",
]

#: What :func:`save_plots` draws: the series, the gap and pressure profiles, the final slab.
PLOTS = ("series", "profiles", "slab")

LABELS = {
    "t": "$t$",
    "R": "$R$",
    "Rdot": r"$\dot R$",
    "p_b": "$p_b$",
    "Q": "$Q$",
    "b_min": r"$b_\mathrm{min}$",
    "r_bmin": r"$r(b_\mathrm{min})$",
    "dt": r"$\Delta t$",
    "newton_its": "Newton its",
    "volume_error": "volume error",
    "Q_out": r"$Q_\mathrm{out}$",
    "b": "$b$",
    "p": "$p$",
    "w": "$w$",
    "r": "$r$",
}


def _runs(runs) -> list[RunData]:
    """RunData, RunResults, run directories, or sequences of them, as a list of RunData."""
    if isinstance(runs, RunData | str | Path) or hasattr(runs, "run_data"):
        runs = [runs]
    return [_run_data(run) for run in runs]


def _run_data(run) -> RunData:
    if isinstance(run, RunData):
        return run
    if hasattr(run, "run_data"):  # a RunResult (femcell.io.run_result)
        return run.run_data()
    return load_run(run)


def _column(run: RunData, name: str) -> np.ndarray:
    if name in run.series:
        return run.series[name]
    if name in run.diagnostics:
        return run.diagnostics[name]
    known = [*run.series, *(k for k in run.diagnostics if k not in run.series)]
    raise ValueError(f"{run.path}: no column {name!r}; available: {', '.join(known)}")


def plot_series(
    runs: Sequence[RunData] | RunData | str | Path,
    quantities: Sequence[str] = ("R", "p_b", "Q", "b_min"),
    x: str = "t",
    labels: Sequence[str] | None = None,
) -> Figure:
    """One panel per quantity against t (or R), one line per run.

    Args:
        runs: One or more runs (RunData or run directories).
        quantities: Columns of ``series.csv`` or ``diagnostics.csv``.
        x: The abscissa, "t" or "R" (e.g. b_min against R, for two-phase runs).
        labels: Legend labels, one per run (default: the scene names, shown for several runs).

    Returns:
        The figure.
    """
    runs = _runs(runs)
    if x not in ("t", "R"):
        raise ValueError(f"x = {x!r}: must be 't' or 'R'")
    if x == "R" and not all(run.two_phase for run in runs):
        raise ValueError("x = 'R' needs two-phase runs (single-phase runs have R = 0)")
    if labels is not None and len(labels) != len(runs):
        raise ValueError(f"{len(labels)} labels for {len(runs)} runs")
    quantities = list(quantities)
    fig = Figure(figsize=(6.4, 0.6 + 1.8 * len(quantities)), layout="constrained")
    axes = fig.subplots(len(quantities), 1, sharex=True, squeeze=False)[:, 0]
    for i, run in enumerate(runs):
        label = labels[i] if labels is not None else run.label
        for ax, q in zip(axes, quantities, strict=True):
            ax.plot(_column(run, x), _column(run, q), label=label, lw=1.2)
    for ax, q in zip(axes, quantities, strict=True):
        ax.set_ylabel(LABELS.get(q, q))
        ax.grid(alpha=0.3)
        if q == "b_min":  # the choke threshold, if all runs share one
            chokes = {run.scene.get("stopping", {}).get("b_choke") for run in runs}
            if len(chokes) == 1 and None not in chokes:
                ax.axhline(chokes.pop(), color="0.5", ls="--", lw=0.8)
    axes[-1].set_xlabel(LABELS[x])
    if len(runs) > 1 or labels is not None:
        axes[0].legend(fontsize="small")
    return fig


def _times(t: np.ndarray, times: Sequence[float] | None) -> np.ndarray:
    """Indices of the stored profiles nearest the requested times (default: ~6 even ones)."""
    targets = np.linspace(t[0], t[-1], min(6, t.size)) if times is None else np.asarray(times)
    return np.unique([int(np.argmin(np.abs(t - ti))) for ti in np.atleast_1d(targets)])


def plot_profiles(
    run: RunData | str | Path,
    quantity: str = "b",
    times: Sequence[float] | None = None,
    r_range: tuple[float, float] | None = None,
    ax=None,
) -> Figure:
    """Film profiles at several times, coloured by time (with a colour bar).

    Two-phase runs add the front r = R(t) as a dotted line and, for b, the residual film left
    behind the front: thin lines at m/2 and b - m/2 (a film of thickness m/2 on each wall).

    Args:
        run: The run (RunData or run directory) with profiles.
        quantity: "b" (gap), "p" (pressure) or "w" (surface deflection).
        times: The times to show (the nearest stored profiles); default ~6 evenly spaced.
        r_range: The radial range shown (default: all of [0, Rout]).
        ax: Axes to draw into (default: a new figure).

    Returns:
        The figure holding the axes.
    """
    run = _runs(run)[0]
    if quantity not in ("b", "p", "w"):
        raise ValueError(f"quantity = {quantity!r}: must be 'b', 'p' or 'w'")
    prof = run.profiles
    if not prof or prof["t"].size == 0:
        raise ValueError(f"{run.path}: no profiles stored")
    if ax is None:
        ax = Figure(figsize=(6.4, 3.6), layout="constrained").subplots()
    r, t = prof["r"], prof["t"]
    idx = _times(t, times)
    lo, hi = float(t[idx].min()), float(t[idx].max())
    norm = Normalize(lo, hi if hi > lo else lo + 1.0)
    mappable = ScalarMappable(norm=norm, cmap="viridis")
    for i in idx:
        color = mappable.to_rgba(t[i])
        ax.plot(r, prof[quantity][i], color=color, lw=1.3)
        if run.two_phase:
            ax.axvline(prof["R"][i], color=color, ls=":", lw=1.0)
            if quantity == "b":
                behind = prof["m"][i] > 0
                half = 0.5 * prof["m"][i][behind]
                ax.plot(r[behind], half, color=color, lw=0.5)
                ax.plot(r[behind], prof["b"][i][behind] - half, color=color, lw=0.5)
    ax.figure.colorbar(mappable, ax=ax, label=LABELS["t"])
    ax.set_xlim(r_range if r_range is not None else (r[0], r[-1]))
    ax.set_xlabel(LABELS["r"])
    ax.set_ylabel(LABELS[quantity])
    ax.grid(alpha=0.3)
    return ax.figure


def _grid_from_functions(pv, u, p_s):
    """A P2 UnstructuredGrid with point data "displacement" (3-vector) and "solid_pressure"."""
    from femcell.io.fields import gather_fields

    grid = gather_fields(u, p_s)
    if grid is None:
        raise ValueError("plot_slab_field of Functions is serial; under MPI pass the run directory")
    return _grid_from_fields(pv, grid)


def _grid_from_fields(pv, grid):
    """A :class:`~femcell.io.fields.FieldGrid` as a P2 UnstructuredGrid with its point data."""
    cells = np.hstack([np.full((grid.cells.shape[0], 1), 6), grid.cells]).ravel()
    types = np.full(grid.cells.shape[0], pv.CellType.QUADRATIC_TRIANGLE, dtype=np.uint8)
    out = pv.UnstructuredGrid(cells, types, grid.points)
    out.point_data.update(grid.point_data())
    return out


def _single(pv, data):
    return data.combine() if isinstance(data, pv.MultiBlock) else data


def _field_times(pv, out_dir: Path):
    """The reader of a run's ``fields.xdmf`` and its times."""
    path = out_dir / "fields.xdmf"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing (the run wrote no fields yet)")
    reader = pv.get_reader(path)
    return reader, np.asarray(reader.time_values)


def _grid_from_dir(pv, out_dir: Path, t: float | None):
    """The final fields (t None) or the fields of ``fields.xdmf`` nearest t (all P2)."""
    if t is None:
        path = out_dir / "fields_final.pvd"
        if not path.is_file():
            raise FileNotFoundError(f"{path} is missing (the run has not finished)")
        return _single(pv, pv.read(path))
    reader, times = _field_times(pv, out_dir)
    reader.set_active_time_value(float(times[np.argmin(np.abs(times - t))]))
    return _single(pv, reader.read())


def _render(pv, grid, scalars: str, clim, outline, width: int) -> np.ndarray:
    """An RGB image of ``grid`` seen along -z, filling the frame, with no VTK text in it.

    VTK's own text (scalar bar labels) is avoided on purpose: with dolfinx loaded first, the
    PyPI VTK wheel aborts (std::bad_alloc in vtkScalarBarActor's label formatting, an ABI clash
    of std::regex instantiations). The colour bar is drawn by matplotlib instead.
    """
    x0, x1, y0, y1 = grid.bounds[:4]
    aspect = min(1.0, max(0.1, (y1 - y0) / max(x1 - x0, 1e-12)))
    height = int(width * aspect * 1.08)
    plotter = pv.Plotter(off_screen=True, window_size=[width, height])
    try:
        plotter.set_background("white")
        plotter.add_mesh(grid, scalars=scalars, cmap="viridis", clim=clim, show_scalar_bar=False)
        if outline is not None:
            plotter.add_mesh(outline, color="grey", line_width=1)
        plotter.view_xy()
        plotter.enable_parallel_projection()
        camera, (cx, cy) = plotter.camera, (0.5 * (x0 + x1), 0.5 * (y0 + y1))
        camera.focal_point, camera.up = (cx, cy, 0.0), (0.0, 1.0, 0.0)
        camera.position = (cx, cy, 10.0 * (1.0 + x1 - x0))
        camera.parallel_scale = 0.52 * max(y1 - y0, (x1 - x0) * height / width)
        return plotter.screenshot(return_img=True)
    finally:
        plotter.close()


def plot_slab_field(
    source,
    field: str = "displacement",
    t: float | None = None,
    filename: str | Path | None = None,
    warp: bool | float = True,
    width: int = 1600,
) -> Path:
    """Render the slab coloured by |u| or p_s, optionally warped by u, off-screen to a PNG.

    Args:
        source: A run directory (its ``fields_final.pvd``, or ``fields.xdmf`` when ``t`` is
            given), a :class:`~femcell.io.fields.FieldGrid` (e.g. an in-memory run's final
            fields) or a pair (u, p_s) of dolfinx Functions (serial; under MPI each rank would
            render only its own part, so pass the directory instead).
        field: "displacement" (coloured by |u|) or "solid_pressure".
        t: For a directory: the time of the XDMF fields to show (nearest); None: the final state.
        filename: The PNG (default: ``slab_<field>.png`` in the directory, or the current one).
        warp: Deform the slab by the displacement (grey: the undeformed outline); a number
            scales the displacement; True scales it so that the largest shows as 0.2 slab
            thicknesses (displacements are in units of b0, lengths in d: drawn 1:1 they would
            be exaggerated d/b0 times and could fold the slab over).
        width: Width of the rendered slab image in pixels.

    Returns:
        The path of the PNG.
    """
    if field not in ("displacement", "solid_pressure"):
        raise ValueError(f"field = {field!r}: must be 'displacement' or 'solid_pressure'")
    import pyvista as pv

    pv.OFF_SCREEN = True
    from femcell.io.fields import FieldGrid

    from_dir = isinstance(source, str | Path)
    if filename is None:
        filename = (Path(source) if from_dir else Path.cwd()) / f"slab_{field}.png"
    filename = Path(filename)
    with _vtk_quiet(pv):
        if from_dir:
            grid = _grid_from_dir(pv, Path(source), t)
        elif isinstance(source, FieldGrid):
            grid = _grid_from_fields(pv, source)
        else:
            grid = _grid_from_functions(pv, *source)
        when = "final state" if t is None and from_dir else ("" if t is None else f"t = {t:.4g}")
        fig = _slab_figure(pv, grid, field, when, None, warp, width)
    filename.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(filename, dpi=160)
    return filename


def _vtk_quiet(pv):
    """Keeps VTK's "bad X server connection" notice off stderr (it renders off-screen anyway)."""
    quiet = getattr(pv, "vtk_verbosity", None)
    return quiet("off") if quiet else contextlib.nullcontext()


def _color_values(grid, field: str) -> tuple[str, str, np.ndarray]:
    """(array name, label, values) that colour the slab: |u| or p_s."""
    if field == "displacement":
        grid.point_data["|u|"] = np.linalg.norm(grid.point_data["displacement"], axis=1)
        return "|u|", r"$|\mathbf{u}|$", np.asarray(grid.point_data["|u|"])
    return "solid_pressure", "$p_s$", np.asarray(grid.point_data["solid_pressure"])


WARP_SHOWN = 0.2  # warp=True: the largest displacement drawn as this many slab thicknesses


def warp_factor(grid, warp: bool | float) -> float:
    """The scale of the drawn displacement: ``warp`` if a number, 0 if False, and for True the
    factor showing the largest |u| as WARP_SHOWN (at most 1; two significant digits)."""
    if warp is True:
        top = float(np.linalg.norm(grid.point_data["displacement"], axis=1).max())
        return 1.0 if top <= WARP_SHOWN else float(f"{WARP_SHOWN / top:.2g}")
    return float(warp)


def _slab_figure(pv, grid, field: str, title: str, clim, warp, width: int) -> Figure:
    """The rendered slab with a matplotlib title and colour bar (clim None: the data range)."""
    name, label, values = _color_values(grid, field)
    if clim is None:
        clim = (float(values.min()), float(values.max()))
    clim = clim if clim[1] > clim[0] else (clim[0] - 0.5, clim[0] + 0.5)
    factor = warp_factor(grid, warp)
    shown = grid.warp_by_vector("displacement", factor=factor) if factor else grid
    outline = grid.extract_feature_edges() if factor else None
    img = _render(pv, shown, name, clim, outline, width)
    height, px = img.shape[0], img.shape[1]
    fig = Figure(figsize=(10.0, max(2.0, 10.0 * height / px * 0.92 + 0.8)), layout="constrained")
    ax = fig.subplots()
    ax.imshow(img, interpolation="antialiased")
    ax.set_axis_off()
    warped = f"displacement shown x{factor:g}" if factor else ""
    ax.set_title(", ".join(filter(None, (title, warped))), fontsize="medium")
    fig.colorbar(ScalarMappable(Normalize(*clim), "viridis"), ax=ax, label=label, shrink=0.9)
    return fig


# --- animations ------------------------------------------------------------------------------


def _rgb(fig: Figure, dpi: int) -> np.ndarray:
    """The figure drawn by the Agg canvas, as an (h, w, 3) uint8 image."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _save_frames(frames: list[np.ndarray], path: Path, fps: float) -> Path:
    """Frames (same size) as an animated GIF (pillow) or an MP4 (matplotlib's ffmpeg writer)."""
    if not frames:
        raise ValueError(f"{path}: nothing to animate")
    if path.suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        duration = int(round(1000 / fps))
        images[0].save(path, save_all=True, append_images=images[1:], duration=duration, loop=0)
        return path
    from matplotlib import animation

    if not animation.writers.is_available("ffmpeg"):
        raise SceneError(f"{path}: MP4 needs ffmpeg (apt-get install ffmpeg); use --format gif")
    h, w = frames[0].shape[:2]
    fig = Figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    shown = ax.imshow(frames[0])
    writer = animation.FFMpegWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=100):
        for frame in frames:
            shown.set_data(frame)
            writer.grab_frame()
    return path


def _pick(n: int, max_frames: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, max_frames)).round().astype(int))


def animate_gap(run, path: str | Path, fps: float = 10, max_frames: int = 80) -> Path:
    """The gap profile b(r) over time (and the front, two-phase) as a GIF or MP4."""
    run = _runs(run)[0]
    prof = run.profiles
    if not prof or prof["t"].size == 0:
        raise ValueError(f"{run.path}: no profiles stored")
    r, t, b = prof["r"], prof["t"], prof["b"]
    frames = []
    for i in _pick(t.size, max_frames):
        fig = Figure(figsize=(6.4, 3.2), layout="constrained")
        ax = fig.subplots()
        ax.plot(r, b[i], color="C0", lw=1.5)
        ax.axhline(1.0, color="0.6", lw=0.8, ls="--")
        if run.two_phase:
            ax.axvline(prof["R"][i], color="C3", ls=":", lw=1.2, label="front R")
            ax.legend(loc="upper left", fontsize="small")
        ax.set(xlim=(r[0], r[-1]), ylim=(0, 1.05 * max(1.0, float(b.max()))))
        ax.set(xlabel=LABELS["r"], ylabel=LABELS["b"], title=f"gap b(r), t = {t[i]:.4g}")
        ax.grid(alpha=0.3)
        frames.append(_rgb(fig, 100))
    return _save_frames(frames, Path(path), fps)


def animate_slab(out_dir: str | Path, path: str | Path, fps: float = 5, max_frames: int = 40):
    """The slab warped by its displacement and coloured by |u| at every stored field time."""
    import pyvista as pv

    pv.OFF_SCREEN = True
    frames = []
    with _vtk_quiet(pv):
        reader, times = _field_times(pv, Path(out_dir))
        grids = []
        for i in _pick(times.size, max_frames):
            reader.set_active_time_value(float(times[i]))
            grids.append((times[i], _single(pv, reader.read()).copy()))
        top = max(float(np.linalg.norm(g["displacement"], axis=1).max()) for _, g in grids)
        scale = 1.0 if top <= WARP_SHOWN else float(f"{WARP_SHOWN / top:.2g}")  # one for all
        for ti, grid in grids:  # one colour scale for the whole film
            title = f"t = {ti:.4g}"
            fig = _slab_figure(pv, grid, "displacement", title, (0.0, top), scale, 1000)
            frames.append(_rgb(fig, 80))
    return _save_frames(frames, Path(path), fps)


def save_run_animations(out_dir: str | Path, fmt: str = "gif", slab: bool = True) -> list[Path]:
    """``animation_gap.FMT`` and (with fields and ``slab``) ``animation_slab.FMT`` in a run."""
    if fmt not in ("gif", "mp4"):
        raise SceneError(f"--format {fmt!r}: must be 'gif' or 'mp4'")
    out_dir = Path(out_dir)
    paths = [animate_gap(out_dir, out_dir / f"animation_gap.{fmt}")]
    if slab and (out_dir / "fields.xdmf").is_file():
        paths.append(animate_slab(out_dir, out_dir / f"animation_slab.{fmt}"))
    return paths


def save_run_plots(out_dir: str | Path, slab: bool = True, dpi: int = 150) -> list[Path]:
    """Write the standard PNGs of a run into its directory (:func:`save_plots`); the slab
    (imports pyvista) only with ``slab`` and if the final fields exist. Returns the paths."""
    out_dir = Path(out_dir)
    final = out_dir if (out_dir / "fields_final.pvd").is_file() else None
    what = PLOTS if slab else PLOTS[:2]
    return save_plots(load_run(out_dir), out_dir, what, dpi, final)


def save_plots(
    run: RunData,
    out_dir: str | Path,
    what: Sequence[str] = PLOTS,
    dpi: int = 150,
    slab_source=None,
) -> list[Path]:
    """Write the PNGs ``what`` (some of :data:`PLOTS`) asks for of ``run`` into ``out_dir``
    (created if missing); returns their paths: ``series.png``; ``profiles_b.png`` and
    ``profiles_p.png`` if profiles were stored; ``slab_displacement.png`` drawn from
    ``slab_source`` (a run directory or a FieldGrid, :func:`plot_slab_field`) if given."""
    unknown = sorted(set(what) - set(PLOTS))
    if unknown:
        raise ValueError(f"what = {unknown}: must be some of {', '.join(PLOTS)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    if "series" in what:
        quantities = ("R", "p_b", "Q", "b_min") if run.two_phase else ("p_b", "Q", "b_min")
        paths.append(out_dir / "series.png")
        plot_series(run, quantities).savefig(paths[-1], dpi=dpi)
    if "profiles" in what and run.profiles and run.profiles["t"].size:
        for q in ("b", "p"):
            paths.append(out_dir / f"profiles_{q}.png")
            plot_profiles(run, q).savefig(paths[-1], dpi=dpi)
    if "slab" in what and slab_source is not None:
        paths.append(plot_slab_field(slab_source, filename=out_dir / "slab_displacement.png"))
    return paths
