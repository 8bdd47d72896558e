"""Run under ParaView's Python (pvpython or pvbatch): opens an XDMF file with
ParaView's "XDMF Reader" and prints, as JSON, for every time step the points, `type`
and `defect` of every block, by block name. Used by tests/io/export/xdmf.rs."""
import json
import sys

from paraview import servermanager as sm
from paraview.simple import XDMFReader
from vtkmodules.numpy_interface import dataset_adapter as dsa

reader = XDMFReader(FileNames=[sys.argv[1]])
reader.UpdatePipelineInformation()
times = list(reader.TimestepValues)
out = {"times": times, "at": []}
for t in times:
    reader.UpdatePipeline(t)
    data = sm.Fetch(reader)
    blocks = {}
    it = data.NewIterator()
    it.InitTraversal()
    while not it.IsDoneWithTraversal():
        b = it.GetCurrentDataObject()
        name = it.GetCurrentMetaData().Get(data.NAME())
        w = dsa.WrapDataObject(b)
        cells = b.GetCells() if hasattr(b, "GetCells") else None
        blocks[name] = {
            "points": [float(x) for x in w.Points.ravel()],
            "type": [int(x) for x in w.PointData["type"]],
            "defect": [int(x) for x in w.PointData["defect"]] if "defect" in w.PointData.keys() else None,
            "cells": int(b.GetNumberOfCells()),
        }
        it.GoToNextItem()
    out["at"].append({"time": t, "blocks": blocks})
print("JSON" + json.dumps(out))
