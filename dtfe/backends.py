"""Delaunay tessellation backends: Qhull (scipy, the default and the reference) and CGAL.

Every backend returns a :class:`Triangulation`: vertex positions, simplices (vertex indices),
the neighbour table (``neighbors[s, k]`` is the simplex opposite vertex k of s, -1 on the hull),
the convex-hull vertices and the duplicate points it found.

CGAL (``pip install cgal``, the cgal-swig-bindings) inserts points about 5-8x faster than
Qhull, but its Python bindings expose the result only as Python iterators or as a text file
written with 5 significant digits and with the vertices in CGAL's own (spatially sorted) order.
We read that file with numpy and map CGAL's vertices back to ours with a k-d tree; if two input
points are too close for the 6-digit coordinates to tell them apart, the mapping is ambiguous
and we fall back to Qhull with a warning. The only Python-level loop is the construction of the
CGAL Point objects from the input array (the bindings accept nothing else).
"""
from __future__ import annotations

import os
import tempfile
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay, cKDTree

BACKENDS = ("qhull", "cgal")


@dataclass
class Triangulation:
    points: np.ndarray          # (n, D) float64 vertex positions
    simplices: np.ndarray       # (M, D+1) int64
    neighbors: np.ndarray       # (M, D+1) int64, -1 across the convex hull
    hull_vertices: np.ndarray   # indices of points on the convex hull
    duplicates: np.ndarray      # (K, 2) pairs (i, j) of coincident input points, i != j


def triangulate(points: np.ndarray, backend: str = "qhull") -> Triangulation:
    """Delaunay tessellation of ``points`` ((n, D), D = 2 or 3) with the chosen backend."""
    if backend == "qhull":
        return _qhull(points)
    if backend == "cgal":
        return _cgal(points)
    raise ValueError(f"unknown tessellation backend {backend!r}; valid names: {list(BACKENDS)}")


def _qhull(points: np.ndarray) -> Triangulation:
    tri = Delaunay(points)
    dup = np.empty((0, 2), dtype=np.int64)
    if len(tri.coplanar):
        # Qhull's option Qc lists points it could not add as vertices; in a Delaunay
        # tessellation those coincide (to round-off) with their nearest vertex.
        dup = tri.coplanar[:, [0, 2]].astype(np.int64)
    return Triangulation(
        points=points,
        simplices=tri.simplices.astype(np.int64),
        neighbors=tri.neighbors.astype(np.int64),
        hull_vertices=np.unique(tri.convex_hull),
        duplicates=dup,
    )


def cgal_available() -> bool:
    try:
        import CGAL  # noqa: F401
    except ImportError:
        return False
    return True


def _cgal(points: np.ndarray) -> Triangulation:
    if not cgal_available():
        raise ValueError("backend='cgal' needs the CGAL Python bindings: pip install cgal "
                         "(or use the default backend='qhull')")
    n, D = points.shape
    if D == 3:
        from CGAL.CGAL_Kernel import Point_3 as Pt
        from CGAL.CGAL_Triangulation_3 import Delaunay_triangulation_3 as DT
    else:
        from CGAL.CGAL_Kernel import Point_2 as Pt
        from CGAL.CGAL_Triangulation_2 import Delaunay_triangulation_2 as DT
    # CGAL writes coordinates with 5 significant digits. Map the points isotropically (the
    # Delaunay tessellation is invariant under translation and uniform scaling) into
    # [1, 9.99]^D, where 5 digits resolve 1e-4 absolute, i.e. 1.1e-5 of the bounding box.
    lo = points.min(axis=0)
    scale = float((points.max(axis=0) - lo).max()) or 1.0
    u = 1.0 + 8.99 * (points - lo) / scale
    t = DT()
    t.insert([Pt(*p) for p in u.tolist()])
    fd, fname = tempfile.mkstemp(suffix=".cgal", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
    os.close(fd)
    try:
        t.write_to_file(fname)
        with open(fname, "r") as fh:
            data = np.fromstring(fh.read(), dtype=np.float64, sep=" ")
    finally:
        os.unlink(fname)
    if D == 3:
        nv = int(data[1])
        pos = 2
        coords = data[pos:pos + 3 * nv].reshape(nv, 3)
        pos += 3 * nv
        m = int(data[pos])
        pos += 1
    else:
        nv = int(data[0]) - 1           # the count includes the infinite vertex
        m = int(data[1])
        pos = 3
        coords = data[pos:pos + 2 * nv].reshape(nv, 2)
        pos += 2 * nv
    cells = data[pos:pos + m * (D + 1)].reshape(m, D + 1).astype(np.int64)
    pos += m * (D + 1)
    nbrs = data[pos:pos + m * (D + 1)].reshape(m, D + 1).astype(np.int64)

    if nv < n:
        # CGAL merges coincident points silently; report them the way Qhull does.
        pairs = np.array(sorted(cKDTree(points).query_pairs(0.0)), dtype=np.int64).reshape(-1, 2)
        empty = np.empty((0, D + 1), dtype=np.int64)
        return Triangulation(points=points, simplices=empty, neighbors=empty,
                             hull_vertices=np.empty(0, dtype=np.int64), duplicates=pairs)

    # CGAL vertex k (1-based, 0 = infinite) -> our index, by nearest input point.
    dist, idx = cKDTree(u).query(coords, k=2)
    tol = 0.5e-4 * np.sqrt(D) * 1.01      # largest rounding error of a written point
    if (dist[:, 0] > tol).any() or (dist[:, 1] <= tol).any() or len(np.unique(idx[:, 0])) != nv:
        warnings.warn("CGAL backend: input points closer than the 5 digits of CGAL's output "
                      "can resolve; falling back to Qhull", RuntimeWarning, stacklevel=3)
        return _qhull(points)
    vmap = np.concatenate(([-1], idx[:, 0]))
    finite = (cells != 0).all(axis=1)
    cell_new = np.full(m, -1, dtype=np.int64)
    cell_new[finite] = np.arange(finite.sum())
    simplices = vmap[cells[finite]]
    neighbors = cell_new[nbrs[finite]]
    hull = np.unique(vmap[cells[~finite]])
    hull = hull[hull >= 0]
    dup = np.empty((0, 2), dtype=np.int64)
    return Triangulation(points=points, simplices=simplices, neighbors=neighbors,
                         hull_vertices=hull, duplicates=dup)
