"""Export tessellations for ParaView: a single mesh (.vtu via meshio) and a series (.xdmf).

The cells are the Delaunay simplices (tetra in 3D, triangle in 2D). In a periodic box each
simplex across the seam is kept once per particle it touches (see dtfe.periodic); the export
keeps one copy of each, the one in which its vertex of smallest particle index is that
particle itself (not a ghost image), so the cells tile the box exactly once and simplices
across the seam stick out of the box with their ghost vertices. Point data given per particle
is copied to the ghost vertices; two extra point fields say which particle a vertex belongs to
("particle") and whether it is a ghost image ("ghost").

A tessellation changes its connectivity every step, so a series cannot share one mesh: the
.xdmf file is an XDMF3 temporal collection of complete grids, with the arrays in an HDF5 file
next to it (ParaView reads it directly; ``read_xdmf_series`` reads it back through meshio).
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import meshio
import numpy as np

_CELL = {2: ("triangle", "Triangle"), 3: ("tetra", "Tetrahedron")}


def canonical_simplices(tess) -> np.ndarray:
    """Boolean mask over ``tess.simplices``: one copy of each simplex of the tessellation."""
    if tess.box is None:
        return np.ones(len(tess.simplices), dtype=bool)
    org = tess.origin[tess.simplices]
    k = np.argmin(org, axis=1)
    return tess.simplices[np.arange(len(org)), k] < tess.n


def _mesh_arrays(tess, point_data=None, cell_data=None):
    keep = canonical_simplices(tess)
    cells = tess.simplices[keep]
    used, inverse = np.unique(cells, return_inverse=True)
    cells = inverse.reshape(cells.shape).astype(np.int64)
    points = tess.vertices[used]
    if tess.ndim == 2:
        points = np.column_stack([points, np.zeros(len(points))])  # ParaView wants 3D points
    pdata = {"particle": tess.origin[used].astype(np.int64),
             "ghost": (used >= tess.n).astype(np.int8)}
    for name, v in (point_data or {}).items():
        v = np.asarray(v)
        if v.shape[0] != tess.n:
            raise ValueError(f"point data {name!r} needs one value per particle ({tess.n}); "
                             f"got shape {v.shape}")
        pdata[name] = v[tess.origin[used]]
    cdata = {"volume": tess.volumes[keep]}
    for name, v in (cell_data or {}).items():
        v = np.asarray(v)
        if v.shape[0] != len(tess.simplices):
            raise ValueError(f"cell data {name!r} needs one value per simplex "
                             f"({len(tess.simplices)}); got shape {v.shape}")
        cdata[name] = v[keep]
    return points, cells, pdata, cdata


def to_meshio(tess, point_data=None, cell_data=None) -> meshio.Mesh:
    """The tessellation as a meshio.Mesh with point data (per particle) and cell data."""
    points, cells, pdata, cdata = _mesh_arrays(tess, point_data, cell_data)
    kind = _CELL[tess.ndim][0]
    return meshio.Mesh(points, [(kind, cells)], point_data=pdata,
                       cell_data={k: [v] for k, v in cdata.items()})


def write_vtu(path, tess, point_data=None, cell_data=None) -> Path:
    """Write the tessellation to a VTK unstructured-grid file (.vtu) for ParaView."""
    path = Path(path)
    meshio.write(path, to_meshio(tess, point_data, cell_data), file_format="vtu")
    return path


def _data_item(parent, h5name, dataset, arr):
    dims = " ".join(str(d) for d in arr.shape)
    kind = "Int" if np.issubdtype(arr.dtype, np.integer) else "Float"
    item = ET.SubElement(parent, "DataItem", DataType=kind, Dimensions=dims, Format="HDF",
                         Precision=str(arr.dtype.itemsize))
    item.text = f"{h5name}:{dataset}"


class XdmfSeriesWriter:
    """Write a time series of tessellations as one .xdmf (XDMF3) plus one .h5 file.

    >>> with XdmfSeriesWriter("run.xdmf") as w:
    ...     w.add(t, tess, point_data={"density": rho})
    """

    def __init__(self, path):
        self.path = Path(path)
        self.h5path = self.path.with_suffix(".h5")
        self._h5 = h5py.File(self.h5path, "w")
        self._root = ET.Element("Xdmf", Version="3.0")
        dom = ET.SubElement(self._root, "Domain")
        self._coll = ET.SubElement(dom, "Grid", Name="tessellation", GridType="Collection",
                                   CollectionType="Temporal")
        self._k = 0

    def add(self, time, tess, point_data=None, cell_data=None):
        points, cells, pdata, cdata = _mesh_arrays(tess, point_data, cell_data)
        g = f"/step_{self._k:05d}"
        grp = self._h5.create_group(g)
        grp["points"], grp["cells"] = points, cells
        grid = ET.SubElement(self._coll, "Grid", Name=f"step_{self._k}", GridType="Uniform")
        ET.SubElement(grid, "Time", Value=repr(float(time)))
        top = ET.SubElement(grid, "Topology", TopologyType=_CELL[tess.ndim][1],
                            NumberOfElements=str(len(cells)))
        _data_item(top, self.h5path.name, f"{g}/cells", cells)
        geo = ET.SubElement(grid, "Geometry", GeometryType="XYZ")
        _data_item(geo, self.h5path.name, f"{g}/points", points)
        for center, data in (("Node", pdata), ("Cell", cdata)):
            for name, arr in data.items():
                ds = f"{g}/{center.lower()}/{name}"
                self._h5[ds] = arr
                kind = "Scalar" if arr.ndim == 1 else "Vector"
                att = ET.SubElement(grid, "Attribute", Name=name, AttributeType=kind,
                                    Center=center)
                _data_item(att, self.h5path.name, ds, arr)
        self._k += 1
        self._flush()

    def _flush(self):
        self._h5.flush()
        tmp = self.path.with_suffix(".xdmf.tmp")
        ET.ElementTree(self._root).write(tmp, xml_declaration=True, encoding="utf-8")
        os.replace(tmp, self.path)

    def close(self):
        self._h5.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_xdmf_series(path):
    """Read a series written by XdmfSeriesWriter back through meshio.

    Returns a list of (time, points, cells, point_data, cell_data), cells as a meshio CellBlock
    list; each step has its own mesh.
    """
    from meshio.xdmf import TimeSeriesReader
    out = []
    with TimeSeriesReader(path) as r:
        for k in range(r.num_steps):
            r.mesh_grid = r.collection[k]
            points, cells = r.read_points_cells()
            t, pd, cd = r.read_data(k)
            out.append((t, points, cells, pd, cd))
    return out
