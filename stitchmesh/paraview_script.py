"""A pvpython script per scene that opens every stage's view in ParaView with sensible
colouring: ``paraview --script=build/<scene>/open-in-paraview.py`` (or ``pvpython`` it). Stitch
meshes are coloured by the cell array their stage declares (StageSpec.view_color: stitch type,
label by row, mesh-relax by area stretch), yarns are
drawn as tubes of their real radius (the ``radius`` point array) coloured by yarn; only the
last stage is shown at first, the others are in the pipeline browser to switch on. It uses
only what ParaView 5.11's Python reads: OpenDataFile, Tube, ColorBy, Show and Hide.

With the environment variable STITCHMESH_SCREENSHOT set to a PNG path, the script also saves a
screenshot there; with STITCHMESH_NO_RENDER set it opens and colours everything but renders
nothing (pvpython on a machine without a display, as in the tests)."""

from __future__ import annotations

import os

from stitchmesh import registry
from stitchmesh.formats.atomic import write_text

YARN_COLOUR = ("POINTS", "yarn_id")

TEMPLATE = '''# Opens the views of scene {scene!r} in ParaView (written by stitchmesh):
#   paraview --script={path}      or      pvpython {path}
import os
from paraview.simple import (ColorBy, GetActiveViewOrCreate, GetColorTransferFunction,
                             Hide, OpenDataFile, RenameSource, Render, ResetCamera,
                             SaveScreenshot, Show, Tube)

HERE = os.path.dirname(os.path.abspath(__file__))
VIEWS = {views!r}      # (file, colour by (association, array), is yarn)
view = GetActiveViewOrCreate("RenderView")
shown = []
for name, colour, yarn in VIEWS:
    path = os.path.join(HERE, name)
    if not os.path.exists(path):
        continue
    source = OpenDataFile(path)
    RenameSource(name, source)
    if yarn:                                  # yarns as tubes of their real radius
        source = Tube(Input=source)
        source.Scalars = ["POINTS", "radius"]
        source.VaryRadius = "By Absolute Scalar"
        source.NumberofSides = 8
        RenameSource(name + " (tubes)", source)
    display = Show(source, view)
    try:
        ColorBy(display, colour)
        GetColorTransferFunction(colour[1]).RescaleTransferFunction(
            *(source.PointData if colour[0] == "POINTS" else source.CellData)[colour[1]]
            .GetRange())
    except Exception:                         # an array a replaced stage did not write
        pass
    shown.append(source)
for source in shown[:-1]:                     # the last stage first; the rest one click away
    Hide(source, view)
print("stitchmesh: opened %d views of scene %s" % (len(shown), {scene!r}))
if not os.environ.get("STITCHMESH_NO_RENDER"):
    ResetCamera(view)
    Render(view)
    if os.environ.get("STITCHMESH_SCREENSHOT"):
        SaveScreenshot(os.environ["STITCHMESH_SCREENSHOT"], view, ImageResolution=[800, 600])
'''


def script(scene: str, folder: str, stages: list[str]) -> str:
    """The script's text for the views of ``stages`` found in ``folder``."""
    views = []
    for stage in stages:
        for suffix in (".vtu", ".vtp"):
            name = f"{stage}{suffix}"
            if os.path.exists(os.path.join(folder, name)):
                yarn = suffix == ".vtp"
                colour = YARN_COLOUR if yarn else ("CELLS", registry.get(stage).view_color)
                views.append((name, colour, yarn))
    path = os.path.join(folder, "open-in-paraview.py")
    return TEMPLATE.format(scene=scene, path=path, views=views)


def write_script(scene: str, folder: str, stages: list[str]) -> str | None:
    """Write ``folder``/open-in-paraview.py (None when the scene has no views)."""
    text = script(scene, folder, stages)
    if "VIEWS = []" in text:
        return None
    path = os.path.join(folder, "open-in-paraview.py")
    write_text(path, text)
    return path
