"""Delaunay tessellation backends: Qhull (scipy, the default and the reference), TetGen
and CGAL.

Every backend returns a :class:`Triangulation`: vertex positions, simplices (vertex indices),
the neighbour table (``neighbors[s, k]`` is the simplex opposite vertex k of s, -1 on the hull),
the convex-hull vertices and the duplicate points it found.

TetGen (``pip install tetgenpy``, Hang Si's TetGen 1.6 behind the tetgenpy bindings; AGPL-3)
tetrahedralises a 3D point set with exact predicates and returns tetrahedra and neighbours as
arrays (switches "zQn": zero-based, quiet, neighbours): measured here at 1e5 points, 0.13 of
Qhull's time on uniform and clustered sets with exactly Qhull's tetrahedra, and 0.22 on a
20^3 lattice, where any Delaunay split of the cubes is valid (TetGen's has no flat simplices,
Qhull's does; dtfe.topology merges cospherical cells, so the densities agree). It resolves
points that Qhull drops (a pair 1e-14 of the extent apart). 2D input goes to Qhull.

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
from functools import cached_property
from typing import Callable

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, cKDTree

try:
    from scipy.spatial import QhullError
except ImportError:  # scipy < 1.11
    from scipy.spatial.qhull import QhullError

BACKENDS = ("qhull", "tetgen", "cgal")


@dataclass
class Triangulation:
    points: np.ndarray          # (n, D) float64 vertex positions
    simplices: np.ndarray       # (M, D+1) int64
    neighbors: np.ndarray       # (M, D+1) int64, -1 across the convex hull
    dropped: np.ndarray         # (K, 2) pairs (i, j): point i left out, j its nearest vertex
    hull: Callable[[], np.ndarray]   # computes the hull vertices (see hull_vertices)

    @cached_property
    def hull_vertices(self) -> np.ndarray:
        """Indices of the points on the convex hull, computed on first use: only open sets
        need them, and the periodic ghost layer calls the backend on every step."""
        return self.hull()


def triangulate(points: np.ndarray, backend: str = "qhull") -> Triangulation:
    """Delaunay tessellation of ``points`` ((n, D), D = 2 or 3) with the chosen backend.

    The points must be distinct and span D dimensions (dtfe.validate checks both). A point
    the backend still cannot insert (closer to others than its precision resolves) is listed
    in ``dropped``; callers report it with :func:`raise_dropped`.
    """
    if backend == "qhull":
        return _qhull(points)
    if backend == "tetgen":
        return _tetgen(points)
    if backend == "cgal":
        return _cgal(points)
    raise ValueError(f"unknown tessellation backend {backend!r}; valid names: {list(BACKENDS)}")


def normalise(points: np.ndarray) -> np.ndarray:
    """Points moved to the centre c of their bounding box and scaled by 2^-e, (x - c) 2^-e.

    e is the binary exponent of the largest extent, so the result lies in [-1/2, 1/2]^D and
    the scaling is exact. The Delaunay tessellation is invariant under translation and
    uniform scaling, but Qhull's precision is relative to the largest coordinate (it lifts
    the points onto the paraboloid |x|^2, whose heights at an offset s carry round-off
    ~1e-16 s^2): 5000 uniform points at an offset of 1e4 extents got densities wrong by 40 %,
    and at 1e5 Qhull dropped points 0.02 apart. After this map only the differences x - c
    remain, computed once in float64 (exact when the offset exceeds the extent, by
    Sterbenz's lemma), so the input Qhull sees does not depend on where the set lies.
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    ext = float((hi - lo).max())
    e = np.frexp(ext)[1] if ext > 0 else 0
    return np.ldexp(points - 0.5 * (lo + hi), -e)


_QHULL_OPTIONS = "Qbb Qc Qz Q12"   # scipy's default for D <= 4 (plus Qt, always added)


def _qhull(points: np.ndarray) -> Triangulation:
    """Qhull on the normalised points (see :func:`normalise`).

    Qhull's option Qc lists the points it could not add as vertices (within round-off of a
    facet of the lifted hull). The points are distinct (dtfe.validate checks that exactly
    before), so these are points closer to others than Qhull resolves at the set's dynamic
    range; they are returned as ``dropped``, never read as duplicates. Measured (5000 uniform
    points, after normalising): a lone pair is resolved down to 1e-12 of the extent and
    dropped at 1e-13; a clump of 200 points 1e-6 of the extent across (nearest neighbours
    1e-8 apart) loses 40 of them, since the lifted heights inside the clump differ by only the
    square of its size. No other option set recovers them: without Qbb or Qz, or with Qx,
    the same points are dropped, and Q0 (no merging) fails or, by Qhull's manual, gives
    unchecked output; QJ would joggle the input. So they are reported (raise_dropped).
    """
    u = normalise(points)
    tri = _qhull_call(u, _QHULL_OPTIONS)
    dropped = tri.coplanar[:, [0, 2]].astype(np.int64) if len(tri.coplanar) else \
        np.empty((0, 2), dtype=np.int64)
    return Triangulation(
        points=points,
        simplices=tri.simplices.astype(np.int64),
        neighbors=tri.neighbors.astype(np.int64),
        dropped=dropped,
        hull=lambda: np.unique(tri.convex_hull),
    )


def _qhull_call(u, options):
    try:
        return Delaunay(u, qhull_options=options)
    except QhullError as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ValueError(f"Qhull could not tessellate the {len(u)} points ({first}); they are "
                         "distinct and span D dimensions, so this is a precision failure of "
                         "Qhull: please report it with the input") from None


def raise_dropped(dropped: np.ndarray, points: np.ndarray, names=None) -> None:
    """Raise ValueError for points the tessellation left out: (point, nearest vertex) pairs.

    ``names`` maps point indices to the particle indices of the message (periodic images to
    their originals). The message names the dropped points and their nearest vertices (which
    of a close pair Qhull drops is its choice) and gives the closest separation, also in units
    of the set's extent.
    """
    from .validate import indices_text
    dropped = np.asarray(dropped).reshape(-1, 2)
    r = np.sqrt(((points[dropped[:, 0]] - points[dropped[:, 1]]) ** 2).sum(axis=1))
    ext = float((points.max(axis=0) - points.min(axis=0)).max())
    who = dropped if names is None else np.asarray(names)[dropped]
    k = int(np.argmin(r))
    raise ValueError(f"particles {indices_text(np.unique(who))} are distinct but too close to "
                     f"one another for Qhull to resolve at this dynamic range, and some were left "
                     f"out of the tessellation (e.g. {int(who[k, 0])} is {r[k]:.2e} from "
                     f"{int(who[k, 1])},"
                     f" {r[k] / ext:.1e} of the set's extent); merge such close particles "
                     "(adding their masses) or move them apart")


def _importable(module: str) -> bool:
    import importlib.util
    return importlib.util.find_spec(module) is not None


def tetgen_available() -> bool:
    return _importable("tetgenpy")


def missing_package(backend: str) -> str | None:
    """The pip package a backend needs that is not installed (None if it can run)."""
    need = {"tetgen": ("tetgenpy", tetgen_available), "cgal": ("cgal", cgal_available)}
    if backend in need and not need[backend][1]():
        return need[backend][0]
    return None


def _tetgen(points: np.ndarray) -> Triangulation:
    """TetGen's Delaunay tetrahedralisation of the normalised points (3D; 2D goes to Qhull).

    A point TetGen leaves out (it merges points it sees as coincident) is returned in
    ``dropped`` with its nearest vertex, as Qhull's are."""
    if points.shape[1] != 3:
        return _qhull(points)
    if not tetgen_available():
        raise ValueError("backend='tetgen' needs the TetGen bindings: pip install tetgenpy "
                         "(or use the default backend='qhull')")
    import tetgenpy
    io = tetgenpy.TetgenIO()
    u = np.ascontiguousarray(normalise(points))
    io.setup_points(u)
    out = tetgenpy.tetrahedralize("zQn", io)
    S = np.asarray(out.tetrahedra(), dtype=np.int64)
    nbr = np.asarray(out.neighbors(), dtype=np.int64)
    nbr[nbr < 0] = -1
    used = np.zeros(len(points), bool)
    used[S.ravel()] = True
    dropped = np.empty((0, 2), dtype=np.int64)
    if not used.all():
        lost = np.flatnonzero(~used)
        keep = np.flatnonzero(used)
        _, j = cKDTree(points[keep]).query(points[lost])
        dropped = np.column_stack([lost, keep[j]]).astype(np.int64)
    def hull():
        s, k = np.nonzero(nbr < 0)                   # hull faces: opposite vertex k of s
        face = np.ones((len(s), 4), bool)
        face[np.arange(len(s)), k] = False
        # Points within round-off of a flat hull face (a rotated lattice's sides) are inside
        # the hull to TetGen's exact predicates, with a finite sliver cell; Qhull counts them
        # as on the hull (NaN density, unbounded cell). Qhull's convex hull (0.7 % of a
        # Delaunay call at 1e5 points) adds them, so both backends flag the same particles.
        ch = ConvexHull(u, qhull_options="Qc")
        return np.unique(np.concatenate([S[s][face], ch.vertices, ch.coplanar[:, 0]]))

    return Triangulation(points=points, simplices=S, neighbors=nbr, dropped=dropped, hull=hull)


def cgal_available() -> bool:
    return _importable("CGAL")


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
        # CGAL merges coincident points silently. The input points are distinct (checked
        # exactly before), so two of them became equal in the map to [1, 9.99]^D above: let
        # Qhull tessellate them, or report them as too close to resolve.
        warnings.warn("CGAL backend: input points closer than the map to CGAL's coordinates "
                      "resolves; falling back to Qhull", RuntimeWarning, stacklevel=3)
        return _qhull(points)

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
    return Triangulation(points=points, simplices=simplices, neighbors=neighbors,
                         dropped=np.empty((0, 2), dtype=np.int64), hull=lambda: hull)
