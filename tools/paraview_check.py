"""Open a femcell run in ParaView, warp the slab by its displacement, colour by |u|, save a PNG.

Run with ParaView's Python (Debian's ``paraview`` package ships ``pvbatch``), under a virtual X
server when there is no display (``make check-paraview`` does this)::

    xvfb-run -a pvbatch tools/paraview_check.py RUN_DIR [PNG]

It checks what a user would see: the default reader of ``fields.xdmf`` reports the mesh once
(the number of points of ``fields_final.vtu``), its times are those of the file, both point
arrays are there, and |u| has a non-zero range. It exits 1 with a message otherwise.
"""

import sys
from pathlib import Path

from paraview import simple as pv  # noqa: N813 (ParaView's own module)


def fail(message):
    print(f"check-paraview: {message}", file=sys.stderr)
    sys.exit(1)


def open_series(run):
    reader = pv.OpenDataFile(str(run / "fields.xdmf"))
    if reader is None:
        fail(f"ParaView cannot open {run / 'fields.xdmf'}")
    reader.UpdatePipelineInformation()
    times = list(reader.TimestepValues) if reader.TimestepValues else []
    if not times:
        fail("no time steps in fields.xdmf")
    reader.UpdatePipeline(times[-1])
    return reader, times


def check_reader(reader, times, run):
    final = pv.OpenDataFile(str(run / "fields_final.vtu"))
    final.UpdatePipeline()
    n_final = final.GetDataInformation().GetNumberOfPoints()
    info = reader.GetDataInformation()
    n_points = info.GetNumberOfPoints()
    if n_points != n_final:
        fail(f"the XDMF reader reports {n_points} points, the final mesh has {n_final}")
    names = [reader.PointData.GetArray(i).GetName() for i in range(len(reader.PointData))]
    if sorted(names) != ["displacement", "solid_pressure"]:
        fail(f"point arrays {names}, expected displacement and solid_pressure")
    reader_name = reader.GetXMLName()
    print(f"reader {reader_name}: {n_points} points, {len(times)} times {times[0]}..{times[-1]}")
    return n_points


def warp_scale(reader):
    """Displacements are in units of b0, lengths in d (the paper's scales), so a warp by 1
    exaggerates them d/b0 times and can fold the slab; show the largest one as 0.2 d."""
    lo, hi = reader.PointData["displacement"].GetRange(-1)  # the magnitude
    return 1.0 if hi <= 0.2 else float(f"{0.2 / hi:.2g}")


def render(reader, png, t):
    scale = warp_scale(reader)
    warp = pv.WarpByVector(Input=reader, Vectors=["POINTS", "displacement"], ScaleFactor=scale)
    view = pv.CreateView("RenderView")
    width, height = 1600, 560
    view.ViewSize = [width, height]
    view.ViewTime = t
    if hasattr(view, "UseColorPaletteForBackground"):  # ParaView >= 5.10
        view.UseColorPaletteForBackground = 0
    view.Background = [1, 1, 1]
    view.OrientationAxesVisibility = 0
    shown = pv.Show(warp, view)
    pv.ColorBy(shown, ("POINTS", "displacement", "Magnitude"))
    lut = pv.GetColorTransferFunction("displacement")
    lut.ApplyPreset("Viridis (matplotlib)", True)
    shown.RescaleTransferFunctionToDataRange(True, False)
    lo, hi = lut.RGBPoints[0], lut.RGBPoints[-4]
    if not hi > lo:
        fail(f"|u| has no range ({lo}, {hi}): the colouring would be uniform")
    shown.SetScalarBarVisibility(view, True)
    bar = pv.GetScalarBar(lut, view)
    bar.Title, bar.ComponentTitle = "|u| (displacement magnitude)", ""
    bar.Orientation, bar.WindowLocation = "Horizontal", "Lower Center"
    bar.TitleColor = bar.LabelColor = [0, 0, 0]
    edges = pv.FeatureEdges(Input=pv.ExtractSurface(Input=reader))  # the undeformed boundary
    edges.FeatureEdges = edges.NonManifoldEdges = edges.ManifoldEdges = 0
    outline = pv.Show(edges, view)
    outline.ColorArrayName = ["POINTS", ""]
    outline.DiffuseColor = outline.AmbientColor = [0.5, 0.5, 0.5]
    x0, x1, y0, y1 = reader.GetDataInformation().GetBounds()[:4]
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1) - 0.12 * (x1 - x0) * height / width  # bar below
    view.CameraPosition, view.CameraFocalPoint = [cx, cy, 10 * (x1 - x0)], [cx, cy, 0]
    view.CameraViewUp, view.CameraParallelProjection = [0, 1, 0], 1
    view.CameraParallelScale = 0.55 * max((x1 - x0) * height / width, 2.5 * (y1 - y0))
    pv.SaveScreenshot(str(png), view, ImageResolution=[width, height])
    print(f"|u| range {lo:.4g} .. {hi:.4g} at t = {t}; warped x{scale:g}; wrote {png}")


def main():
    if len(sys.argv) < 2:
        fail("usage: pvbatch tools/paraview_check.py RUN_DIR [PNG]")
    run = Path(sys.argv[1])
    png = Path(sys.argv[2]) if len(sys.argv) > 2 else run / "paraview_warp.png"
    reader, times = open_series(run)
    check_reader(reader, times, run)
    render(reader, png, times[-1])


main()
