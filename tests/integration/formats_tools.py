"""What other tools make of drench's particle files, and files they write for drench (test_formats_tools.cpp).

  formats_tools.py write DIR   VTK 9 writes particle files into DIR, and DIR/positions.json (what it wrote)
  formats_tools.py read FILE.. meshio reads each file; prints {file: {"points": [[x, y, z], ...], "id": [...]}}
"""
import json
import sys

import numpy as np


def lattice():
    # A 6 x 6 x 6 block, spacing 0.01, jittered: a blob that reconstructs to one closed surface.
    rng = np.random.default_rng(16)
    g = np.mgrid[0:6, 0:6, 0:6].reshape(3, -1).T * 0.01 + 0.005
    return g + rng.uniform(-1e-3, 1e-3, g.shape)


def write(out):
    import vtk
    from vtk.util.numpy_support import numpy_to_vtk

    x = lattice()
    points = vtk.vtkPoints()
    points.SetData(numpy_to_vtk(x, deep=1))
    velocity = numpy_to_vtk(np.tile([0.0, -1.0, 0.5], (len(x), 1)), deep=1)
    velocity.SetName("velocity")
    ids = numpy_to_vtk(np.arange(len(x), dtype=np.int64) * 3 + 1, deep=1)
    ids.SetName("id")

    poly = vtk.vtkPolyData()
    poly.SetPoints(points)
    verts = vtk.vtkCellArray()
    for i in range(len(x)):
        verts.InsertNextCell(1)
        verts.InsertCellPoint(i)
    poly.SetVerts(verts)
    poly.GetPointData().AddArray(velocity)
    poly.GetPointData().AddArray(ids)

    def polydata(name, version=None, binary=False, data=poly):
        w = vtk.vtkPolyDataWriter()
        w.SetInputData(data)
        if version:
            w.SetFileVersion(version)
        if binary:
            w.SetFileTypeToBinary()
        w.SetFileName(f"{out}/{name}")
        w.Write()

    polydata("vtk9_polydata_51_ascii.vtk")
    polydata("vtk9_polydata_51_binary.vtk", binary=True)
    polydata("vtk9_polydata_42_binary.vtk", version=42, binary=True)
    bare = vtk.vtkPolyData()  # points only: no cells, no velocity
    bare.SetPoints(points)
    polydata("vtk9_points_only_42_ascii.vtk", version=42, data=bare)

    grid = vtk.vtkUnstructuredGrid()
    grid.SetPoints(points)
    for i in range(len(x)):
        cell = vtk.vtkIdList()
        cell.InsertNextId(i)
        grid.InsertNextCell(vtk.VTK_VERTEX, cell)
    grid.GetPointData().SetVectors(velocity)
    for version, binary in ((None, True), (42, False)):
        w = vtk.vtkUnstructuredGridWriter()
        w.SetInputData(grid)
        if version:
            w.SetFileVersion(version)
        if binary:
            w.SetFileTypeToBinary()
        w.SetFileName(f"{out}/vtk9_unstructured_{version or 51}_{'binary' if binary else 'ascii'}.vtk")
        w.Write()
    with open(f"{out}/positions.json", "w") as f:
        json.dump({"points": x.tolist()}, f)


def read(files):
    import meshio

    out = {}
    for name in files:
        m = meshio.read(name)
        ids = m.point_data.get("id")
        out[name] = {"points": m.points.astype(float).tolist(),
                     "id": [] if ids is None else [int(i) for i in np.asarray(ids).ravel()]}
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    if sys.argv[1] == "write":
        write(sys.argv[2])
    else:
        read(sys.argv[2:])
