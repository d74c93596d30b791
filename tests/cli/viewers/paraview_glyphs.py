"""A pvbatch script (ParaView's Python, not pytest): open an edem trajectory.xdmf, step
through every frame, draw the particles as Tensor Glyphs of the shape tensor and save a
picture looking down the z axis. Writes JSON with the frame times, the point count of every
frame, the glyphs' bounds at the last frame and the picture's path.

    xvfb-run -a pvbatch paraview_glyphs.py TRAJECTORY.xdmf OUT.png OUT.json
"""

import json
import sys

from paraview.simple import (
    CreateRenderView,
    Render,
    SaveScreenshot,
    Show,
    TensorGlyph,
    XDMFReader,
)

xdmf, picture, report = sys.argv[1:4]
reader = XDMFReader(FileNames=[xdmf])
reader.UpdatePipelineInformation()
times = list(reader.TimestepValues)
points = []
for time in times:
    reader.UpdatePipeline(time)
    points.append(reader.GetDataInformation().GetNumberOfPoints())
arrays = sorted(reader.PointData.keys())

glyphs = TensorGlyph(Input=reader, GlyphType="Sphere")
glyphs.Tensors = ["POINTS", "shape"]
glyphs.ExtractEigenvalues = 1
glyphs.ColorGlyphs = 0
glyphs.ScaleFactor = 1.0  # the glyph is the unit sphere scaled by the eigenvalues alone
glyphs.GlyphType.Radius = 1.0
glyphs.GlyphType.ThetaResolution = 64
glyphs.GlyphType.PhiResolution = 64
glyphs.UpdatePipeline(times[-1])
bounds = list(glyphs.GetDataInformation().GetBounds())

view = CreateRenderView()
view.ViewSize = [400, 400]
view.OrientationAxesVisibility = 0
view.UseColorPaletteForBackground = 0
view.Background = [0.0, 0.0, 0.0]
view.ViewTime = times[-1]
display = Show(glyphs, view)
display.AmbientColor = display.DiffuseColor = [1.0, 1.0, 1.0]
view.CameraPosition = [(bounds[0] + bounds[1]) / 2, (bounds[2] + bounds[3]) / 2, 1.0]
view.CameraFocalPoint = [(bounds[0] + bounds[1]) / 2, (bounds[2] + bounds[3]) / 2, 0.0]
view.CameraViewUp = [0.0, 1.0, 0.0]
view.CameraParallelProjection = 1
view.CameraParallelScale = 0.6 * max(bounds[1] - bounds[0], bounds[3] - bounds[2])
Render(view)
SaveScreenshot(picture, view)
with open(report, "w") as out:
    json.dump({"times": times, "points": points, "arrays": arrays, "bounds": bounds}, out)
