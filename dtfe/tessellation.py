"""The Delaunay tessellation of a particle set and the DTFE estimates built on it.

Seed ch. 7.2.2. With W_i the contiguous Voronoi volume of particle i (the summed volume of
the Delaunay simplices having i as a vertex, eq. 7.3), the DTFE density is

    rho_i = (D + 1) m_i / W_i                                           (eq. 7.4)

and any particle field f is interpolated linearly inside each simplex,

    f(x) = f(x_0) + (grad f)_simplex . (x - x_0)                        (eq. 7.5)

Boundaries. In a periodic box (``box`` given) there is no boundary: the tessellation is that
of all periodic images (see dtfe.periodic). For an open set the particles on the convex hull
have unbounded Voronoi cells, so their W_i and density are undefined: we return NaN for them
and flag them in ``on_hull`` (the convention of Schaap 2007 and of the DTFE public code, which
leave hull particles out); interpolation outside the convex hull gives NaN. Interior
particles next to the hull get their correct contiguous volume, but the density there is
still biased low where the sample itself ends.

Degenerate input (lattices; cospherical vertices) is handled by merging cospherical simplices
into Delaunay polytopes (dtfe.topology), so the result does not depend on Qhull's arbitrary
split of such cells, and a lattice gets the exact density. Input that has no tessellation is
refused with a ValueError before any is built: coincident positions (found exactly,
dtfe.validate.check_distinct) and sets spanning fewer than D dimensions (all points in a plane
in 3D or on a line in 2D; dtfe.validate.check_full_dimensional); so are points the backend
cannot resolve from their neighbours (dtfe.backends.raise_dropped).

Invariance: the estimates do not depend on where the set lies or on its length unit. Qhull
sees the points centred and scaled to unit extent (dtfe.backends.normalise) and circumcentres
are computed relative to the set, so translating an open set by up to 1e6 of its extents
changes densities by round-off only, and scaling lengths by k scales them by k^-D.

Units: whatever the positions and masses are in; rho in mass / length^D.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from . import backends, validate
from .geometry import flat_orientations, linear_gradients, simplex_geometry, volume_gradients
from .locate import UNKNOWN, locate, scan
from .periodic import image_mask, periodic_tessellation
from .topology import polytope_labels, polytope_vertex_shares


class Tessellation:
    """Delaunay tessellation of particle positions, open or periodic.

    Parameters
    ----------
    positions : (N, D) array, D = 2 or 3.
    box : None (open set) or the periodic box side lengths (scalar for a cube); particles
        must lie in [0, L).
    backend : "qhull" (scipy.spatial.Delaunay, default and reference) or "cgal".
    images : periodic only: an earlier tessellation's ``image_mask`` of the same particles,
        whose ghost images are added to the initial ones (after a small move this leaves
        (almost) nothing to repair; the simplices are the same, their order may differ).

    Attributes
    ----------
    n, ndim, box, backend
    vertices : (n_all, D) positions of the tessellation's vertices: the N particles first,
        then (periodic only) ghost images.
    origin : (n_all,) the particle each vertex is (an image of).
    simplices : (M, D+1) vertex indices of the simplices; for a periodic box, those touching a
        particle (each simplex across the seam appears once per particle it touches).
    neighbors : (M, D+1) simplex opposite each vertex, -1 on the hull / outside the kept set.
    volumes : (M,) simplex volumes.
    on_hull : (N,) True for particles on the convex hull (open sets only).
    contiguous_volumes : (N,) W_i (NaN on the hull).
    stats : dict of numbers describing the build (ghost counts, repairs, degeneracies).
    image_mask : (N,) int32, periodic only: bit c of particle i set if its image with shift
        code c (dtfe.periodic) is a vertex of a simplex; pass it as ``images`` next time.
    """

    def __init__(self, positions, box=None, backend: str = "qhull", images=None):
        if backend not in backends.BACKENDS:
            raise ValueError(f"unknown tessellation backend {backend!r}; valid names: "
                             f"{list(backends.BACKENDS)}")
        x, _, b = validate.particle_set(positions, None, box)
        validate.check_distinct(x)
        validate.check_full_dimensional(x, b)
        self.n, self.ndim = x.shape
        self.box = b
        self.backend = backend
        self.stats: dict = {}
        self.on_hull = np.zeros(self.n, dtype=bool)
        self.image_mask = None
        if b is None:
            if images is not None:
                raise ValueError("images (an image mask) is for periodic boxes; an open set "
                                 "has no ghost images: leave it out or give box")
            tri = backends.triangulate(x, backend)
            if len(tri.dropped):
                backends.raise_dropped(tri.dropped, x)
            self.vertices = x
            self.origin = np.arange(self.n)
            self.simplices = tri.simplices
            self.neighbors = tri.neighbors
            self.on_hull[tri.hull_vertices] = True
            # Circumcentres from positions relative to the bounding-box centre: absolute ones
            # at an offset s carry round-off ~1e-16 s, which would hide the cospherical cells
            # that polytope_labels merges (tolerance 5e-11 of an edge). Volumes and the other
            # geometry use edge vectors x_k - x_0 only, which need no shift.
            local = x - 0.5 * (x.min(axis=0) + x.max(axis=0))
            vol, cen, r2, flat = simplex_geometry(local, self.simplices)
            labels, _ = polytope_labels(local, self.simplices, self.neighbors, cen, r2, flat)
        else:
            res = periodic_tessellation(x, b, backend, images=images)
            self.image_mask = image_mask(res, self.n)
            self.vertices = res.vertices
            self.origin = res.origin
            self.simplices = res.simplices
            self.neighbors = res.neighbors
            self.stats.update(res.stats)
            vol, labels = res.volumes, res.labels
        self.volumes = vol
        self.polytope = labels
        self.stats["degenerate_simplices"] = int((np.bincount(labels) > 1).sum())
        v, share = polytope_vertex_shares(self.simplices, vol, labels)
        own = v < self.n
        W = np.bincount(v[own], weights=share[own], minlength=self.n)
        W[self.on_hull] = np.nan
        self.contiguous_volumes = W
        self._tree = None

    # ------------------------------------------------------------------ estimates
    def density(self, masses) -> np.ndarray:
        """DTFE density rho_i = (D+1) m_i / W_i (eq. 7.4); NaN on the convex hull."""
        m = validate.as_masses(masses, self.n)
        return (self.ndim + 1) * m / self.contiguous_volumes

    def write_vtu(self, path, point_data=None, cell_data=None):
        """Write the tessellation for ParaView (see dtfe.mesh.write_vtu)."""
        from .mesh import write_vtu
        return write_vtu(path, self, point_data, cell_data)

    def vertex_values(self, values) -> np.ndarray:
        """Per-particle values expanded to all vertices (ghosts take their original's)."""
        f = np.asarray(values, dtype=np.float64)
        if f.shape[0] != self.n:
            raise ValueError(f"need one value per particle ({self.n}); got shape {f.shape}")
        return f[self.origin]

    def simplex_gradients(self, values) -> np.ndarray:
        """Linear gradient of a particle field in every simplex, (M, D) (eq. 7.5)."""
        return linear_gradients(self.vertices, self.simplices, self.vertex_values(values))

    def volume_gradients(self) -> np.ndarray:
        """dV_s/dx_k for each vertex k of each simplex s, (M, D+1, D).

        Each vector has length (area of the face opposite k)/D and points from that face to k.
        Flat simplices (degenerate input) get the orientation consistent with their neighbours,
        so every star stays closed: sum over a particle's simplices of dV/dx = 0.
        """
        flat = self.volumes == 0.0
        sign = (flat_orientations(self.vertices, self.simplices, self.neighbors, flat)
                if flat.any() else np.zeros(len(flat)))
        return volume_gradients(self.vertices, self.simplices, sign)

    # ------------------------------------------------------------------ interpolation
    def locate(self, points):
        """Simplex index (-1 outside) and barycentric weights for each query point."""
        X = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, self.ndim)
        if not np.isfinite(X).all():
            raise ValueError("query points contain NaN or inf")
        if self.box is not None:
            X = np.mod(X, self.box)
        if self._tree is None:
            self._tree = cKDTree(self.vertices)
            v2s = np.zeros(len(self.vertices), dtype=np.int64)  # unused ghosts: any start
            v2s[self.simplices.ravel()] = np.repeat(np.arange(len(self.simplices)), self.ndim + 1)
            self._v2s = v2s
        _, near = self._tree.query(X)
        max_steps = 64 + 8 * int(len(self.simplices) ** (1.0 / self.ndim))
        s, bary = locate(self.vertices, self.simplices, self.neighbors, X,
                         self._v2s[near], max_steps)
        if self.box is not None:
            # In a periodic box the kept simplices (those touching a particle) do not cover
            # the box near its faces: a point there may lie only in a kept shifted copy of
            # its simplex, and its walk leaves the kept set (1-3 % of the points on clustered
            # sets). Walk again from the shifted positions first (cheap), so that only the
            # rare remaining points need the brute-force scan below.
            shifts = np.array(np.meshgrid(*[[-1, 0, 1]] * self.ndim)).reshape(self.ndim, -1).T
            for k in shifts[np.abs(shifts).sum(axis=1) > 0]:
                lost = np.flatnonzero(s < 0)
                if lost.size == 0:
                    break
                Xk = X[lost] + k * self.box
                _, nk = self._tree.query(Xk)
                sk, bk = locate(self.vertices, self.simplices, self.neighbors, Xk,
                                self._v2s[nk], max_steps)
                hit = sk >= 0
                s[lost[hit]], bary[lost[hit]] = sk[hit], bk[hit]
        # Undecided walks, and in a periodic box walks that left the kept simplices (their
        # union is not convex), are settled by testing every simplex; a point of the box that
        # lies in a simplex kept only as a shifted copy is found at its shifted position.
        lost = np.flatnonzero((s == UNKNOWN) | ((s < 0) & (self.box is not None)))
        if lost.size:
            s[lost], bary[lost] = scan(self.vertices, self.simplices, X[lost])
        if self.box is not None:
            for k in np.array(np.meshgrid(*[[-1, 0, 1]] * self.ndim)).reshape(self.ndim, -1).T:
                lost = np.flatnonzero(s < 0)
                if lost.size == 0:
                    break
                if k.any():
                    s[lost], bary[lost] = scan(self.vertices, self.simplices,
                                               X[lost] + k * self.box)
        return s, bary

    def interpolate(self, values, points) -> np.ndarray:
        """Linear DTFE interpolation (eq. 7.5) of a particle field at arbitrary points.

        ``values`` has shape (N,) or (N, k); NaN outside the convex hull (open sets).
        """
        f = self.vertex_values(values)
        s, bary = self.locate(points)
        idx = self.simplices[np.maximum(s, 0)]
        if f.ndim == 1:
            out = (f[idx] * bary).sum(axis=1)
        else:
            out = np.einsum("qk,qkc->qc", bary, f[idx])
        out[s < 0] = np.nan
        return out

    def integrate(self, values) -> float:
        """Exact integral of the linear interpolant of a particle field (eq. 7.5).

        Over the periodic box, or over the convex hull of an open set (where hull particles
        need finite values). Each periodic simplex is counted once: a copy kept for k of its
        D+1 particles carries weight k / (D+1).
        """
        f = self.vertex_values(values)
        mean = f[self.simplices].mean(axis=1)
        if self.box is None:
            return float((self.volumes * mean).sum())
        w = (self.simplices < self.n).sum(axis=1) / (self.ndim + 1)
        return float((self.volumes * mean * w).sum())

    def density_field(self, masses, points) -> np.ndarray:
        """DTFE density interpolated at arbitrary points."""
        return self.interpolate(self.density(masses), points)

    def grid(self, values, shape, lo=None, hi=None) -> np.ndarray:
        """Interpolate a particle field at the cell centres of a regular grid.

        ``shape`` gives the cells per axis; the grid spans [lo, hi] (default: the periodic box,
        or the bounding box of the particles). Returns an array of ``shape``.
        """
        lo, hi = self._extent(lo, hi)
        axes = [lo[d] + (np.arange(shape[d]) + 0.5) * (hi[d] - lo[d]) / shape[d]
                for d in range(self.ndim)]
        X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, self.ndim)
        return self.interpolate(values, X).reshape(tuple(shape))

    def slice(self, values, axis: int = 2, at: float | None = None, resolution=(256, 256),
              lo=None, hi=None):
        """Zero-thickness planar slice of a 3D field through x_axis = at.

        Returns (image, extent): image[i, j] at the centre of pixel (i, j) of the two remaining
        axes in increasing order; extent = (lo0, hi0, lo1, hi1) for matplotlib's imshow (use
        image.T with origin="lower").
        """
        if self.ndim != 3:
            raise ValueError("slice() is for 3D tessellations; use grid() in 2D")
        lo, hi = self._extent(lo, hi)
        if at is None:
            at = 0.5 * (lo[axis] + hi[axis])
        other = [a for a in range(3) if a != axis]
        X = validate.plane_points(lo, hi, axis, at, resolution)
        img = self.interpolate(values, X).reshape(resolution)
        return img, (lo[other[0]], hi[other[0]], lo[other[1]], hi[other[1]])

    def _extent(self, lo, hi):
        if lo is None:
            lo = np.zeros(self.ndim) if self.box is not None else self.vertices[:self.n].min(axis=0)
        if hi is None:
            hi = self.box if self.box is not None else self.vertices[:self.n].max(axis=0)
        return np.broadcast_to(np.asarray(lo, float), (self.ndim,)), \
            np.broadcast_to(np.asarray(hi, float), (self.ndim,))

    # ------------------------------------------------------------------ topology
    def edges(self) -> np.ndarray:
        """Unique Delaunay edges between particles, (E, 2) with i < j (periodic: by origin)."""
        D1 = self.ndim + 1
        a, b = np.triu_indices(D1, k=1)
        pa = self.origin[self.simplices[:, a]].ravel()
        pb = self.origin[self.simplices[:, b]].ravel()
        lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
        key = np.unique(lo * self.n + hi)
        return np.stack([key // self.n, key % self.n], axis=1)


def density(positions, masses, box=None, backend: str = "qhull") -> np.ndarray:
    """DTFE density at the particles, rho_i = (D+1) m_i / W_i (seed eq. 7.4).

    positions (N, D), masses (N,) or scalar, box None (open; NaN on the convex hull) or the
    periodic side lengths. Units: mass / length^D of the inputs.
    """
    m = validate.as_masses(masses, np.shape(positions)[0])
    return Tessellation(positions, box=box, backend=backend).density(m)
