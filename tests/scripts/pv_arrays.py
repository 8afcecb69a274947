"""Run by pvpython: open each file with ParaView's own reader and print its arrays as JSON."""

import json
import sys

from paraview import servermanager
from paraview.simple import OpenDataFile

out = {}
for path in sys.argv[1:]:
    reader = OpenDataFile(path)
    if reader is None:
        out[path] = None
        continue
    reader.UpdatePipeline()
    data = servermanager.Fetch(reader)
    cells = data.GetCellData()
    points = data.GetPointData()
    fields = data.GetFieldData()
    out[path] = {
        "reader": reader.GetXMLName(),
        "cells": data.GetNumberOfCells(),
        "points": data.GetNumberOfPoints(),
        "cell_arrays": {cells.GetArrayName(i): cells.GetArray(i).GetNumberOfComponents()
                        for i in range(cells.GetNumberOfArrays())},
        "point_arrays": {points.GetArrayName(i): points.GetArray(i).GetNumberOfComponents()
                         for i in range(points.GetNumberOfArrays())},
        "field_arrays": [fields.GetAbstractArray(i).GetName() for i in range(fields.GetNumberOfArrays())],
        "cell_types": sorted({data.GetCellType(i) for i in range(data.GetNumberOfCells())}),
    }
    if path.endswith(".vtp") and "radius" in out[path]["point_arrays"]:
        # the yarn view is drawn as real yarn: Tube with the radius as absolute scalar
        from paraview.simple import Tube

        tube = Tube(Input=reader, Scalars=["POINTS", "radius"], VaryRadius="By Absolute Scalar")
        tube.UpdatePipeline()
        out[path]["tube_points"] = servermanager.Fetch(tube).GetNumberOfPoints()
print("JSON" + json.dumps(out))
