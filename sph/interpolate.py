"""SPH interpolation of particle fields at arbitrary points.

    f(x) = sum_j (m_j / rho_j) f_j W(|x - x_j|, h_j)

summed over the particles whose kernel support 2 h_j contains x (the scatter form, which makes
the interpolated density sum_j m_j W(|x - x_j|, h_j) integrate exactly to the total mass).
It is not normalised by sum_j (m_j / rho_j) W: where particles end (the edge of an open set)
the interpolant falls off to zero over one support, and away from particles it is 0.

Periodic boxes are honoured (minimum image; query points are wrapped into the box). The grid
and slice helpers follow dtfe.Tessellation.grid / slice: cell-centred grids over the periodic
box or the particles' bounding box, and zero-thickness plane slices through a 3D set returning
(image, extent) for matplotlib's imshow (use image.T with origin="lower").
Units: those of the inputs; f(x) in the units of the field.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from dtfe import validate

from . import parallel
from . import tree as _tree
from .kernel import SUPPORT, kernel
from .neighbours import check_support, support_radii


@njit(nogil=True, cache=True)
def _scatter(p0, p1, tree, H, node_H, h, weight, values, points, out):
    ndim = tree.pos.shape[1]
    k = values.shape[1]
    stack = np.empty(_tree._STACK, dtype=np.int64)
    rows = np.empty(256, dtype=np.int64)
    d2 = np.empty(256)
    for p in range(p0, p1):
        xq = points[p]
        cnt = _tree.collect(tree, xq, 0.0, H, node_H, True, stack, rows, d2)
        if cnt > rows.size:
            rows = np.empty(2 * cnt, dtype=np.int64)
            d2 = np.empty(2 * cnt)
            cnt = _tree.collect(tree, xq, 0.0, H, node_H, True, stack, rows, d2)
        for i in range(cnt):
            j = rows[i]
            w = weight[j] * kernel(np.sqrt(d2[i]), h[j], ndim)
            for c in range(k):
                out[p, c] += w * values[j, c]


class Interpolator:
    """SPH interpolation of particle fields for one particle set.

    Parameters
    ----------
    positions : (N, D); masses : (N,) or scalar; rho : (N,) particle densities;
    h : (N,) or scalar smoothing lengths (kernel support 2h), e.g. from sph.estimate;
    box : None (open set) or the periodic side lengths.
    threads : worker threads (default: numba's thread count).
    """

    def __init__(self, positions, masses, rho, h, box=None, threads=None):
        x, m, b = validate.particle_set(positions, masses, box)
        if m is None:
            raise ValueError("masses are required for SPH interpolation")
        rho = np.asarray(rho, dtype=np.float64)
        if rho.shape != (len(x),):
            raise ValueError(f"rho must have shape ({len(x)},); got {rho.shape}")
        bad = ~(np.isfinite(rho) & (rho > 0))
        if bad.any():
            which = validate.indices_text(np.flatnonzero(bad))
            raise ValueError(f"densities of particles {which} are not finite and positive")
        H = support_radii(h, len(x))
        check_support(H, b)
        self.n, self.ndim = x.shape
        self.threads = threads
        self.box = b
        self._x = x
        self._rho = rho
        self._tree = _tree.build(x, b)
        o = self._tree.row_orig
        self._H = H[o]
        self._node_H = _tree.node_max(self._tree, self._H)
        self._h = self._H / SUPPORT
        self._weight = (m / rho)[o]

    def __call__(self, values, points) -> np.ndarray:
        """f at ``points`` (Q, D) for a particle field ``values`` of shape (N,) or (N, k)."""
        f = np.asarray(values, dtype=np.float64)
        if f.shape[:1] != (self.n,) or f.ndim > 2:
            raise ValueError(f"need one value (or row of values) per particle ({self.n}); "
                             f"got shape {f.shape}")
        X = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, self.ndim)
        if not np.isfinite(X).all():
            raise ValueError("query points contain NaN or inf")
        if self.box is not None:
            X = np.mod(X, self.box)
            X[X >= self.box] = 0.0
        cols = np.ascontiguousarray(f.reshape(self.n, -1)[self._tree.row_orig])
        out = np.zeros((len(X), cols.shape[1]))
        parallel.run(_scatter, len(X), self._tree, self._H, self._node_H, self._h, self._weight,
                     cols, X, out, n_threads=self.threads)
        return out[:, 0] if f.ndim == 1 else out

    at = __call__

    def density(self, points) -> np.ndarray:
        """Interpolated density sum_j m_j W(|x - x_j|, h_j) at ``points`` (f_j = rho_j)."""
        return self(self._rho, points)

    def grid(self, values, shape, lo=None, hi=None) -> np.ndarray:
        """Interpolate at the cell centres of a regular grid of ``shape`` cells spanning
        [lo, hi] (default: the periodic box, or the particles' bounding box)."""
        lo, hi = self._extent(lo, hi)
        shape = tuple(int(s) for s in shape)
        if len(shape) != self.ndim:
            raise ValueError(f"grid shape needs {self.ndim} entries; got {shape}")
        axes = [lo[d] + (np.arange(shape[d]) + 0.5) * (hi[d] - lo[d]) / shape[d]
                for d in range(self.ndim)]
        X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, self.ndim)
        out = self(values, X)
        return out.reshape(shape + out.shape[1:])

    def slice(self, values, axis: int = 2, at: float | None = None, resolution=(256, 256),
              lo=None, hi=None):
        """Zero-thickness planar slice of a 3D field through x_axis = at (default: the middle).

        Returns (image, extent): image[i, j] at the centre of pixel (i, j) of the two other
        axes in increasing order; extent = (lo0, hi0, lo1, hi1).
        """
        if self.ndim != 3:
            raise ValueError("slice() is for 3D particle sets; use grid() in 2D")
        lo, hi = self._extent(lo, hi)
        if at is None:
            at = 0.5 * (lo[axis] + hi[axis])
        o = [a for a in range(3) if a != axis]
        X = validate.plane_points(lo, hi, axis, at, resolution)
        out = self(values, X)
        img = out.reshape(tuple(resolution) + out.shape[1:])
        return img, (lo[o[0]], hi[o[0]], lo[o[1]], hi[o[1]])

    def _extent(self, lo, hi):
        if lo is None:
            lo = np.zeros(self.ndim) if self.box is not None else self._x.min(axis=0)
        if hi is None:
            hi = self.box if self.box is not None else self._x.max(axis=0)
        return (np.broadcast_to(np.asarray(lo, float), (self.ndim,)),
                np.broadcast_to(np.asarray(hi, float), (self.ndim,)))


def interpolate(positions, masses, rho, h, values, points, box=None) -> np.ndarray:
    """One-off SPH interpolation f(points) of a particle field (see :class:`Interpolator`)."""
    return Interpolator(positions, masses, rho, h, box=box)(values, points)
