"""SPH estimates at points that are not particles: zero-mass probes such as a star particle
or a supernova pressure particle (seed ch. 3.3, eqs. 3.9-3.10; Fi's density at the star).

At a point p the smoothing length solves the constraint of eq. 2.6 without a self term,

    c_D (2h)^D rho(p, h) = N_nb m_ref,        rho(p, h) = sum_j m_j W(|x_j - p|, h),

with m_ref the mean particle mass (the seed's form; the same for equal masses as the
particles' own constraint). Since m_ref does not depend on the positions, moving particle i
(with h solved again) changes the density at p by

    d rho(p) / d x_i = f m_i grad_i W(|x_i - p|, h),   f = (1 + h/(D rho) d rho/dh)^-1,

the grad-h factor of eq. 2.8, which is what the force of a pressure particle on the gas
needs to follow from a Lagrangian (hydro.stars.feedback).

In a periodic box the support may not exceed half the box (the minimum image would be
ambiguous): a point whose root lies beyond (a probe in a cavity the size of the box, e.g. a
star whose feedback has blown the gas away) takes h = h_max = L_min / 4 (times 1 - 1e-9),
with the particles inside that support, and f = 1 (h no longer depends on the positions:
d rho / d x_i = m_i grad_i W exactly), like the seed's density floor caps h of isolated
particles (eq. 2.6); ``PointEstimate.capped`` marks them.

Neighbours come from scipy's cKDTree (periodic through ``boxsize``): the k nearest particles
are the candidates, with k doubled for the points whose support 2h does not fit inside them;
h is then the root of the constraint within the candidates (sph.smoothing.solve_one, the
particles' own solver). The result lists, per point, the particles inside 2h, nearest first.

Units: those of the inputs (positions and h in one length unit, rho in mass / length^D).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from dtfe import validate

from .kernel import SUPPORT, W, dW_dh
from .smoothing import CONVERGED, solve_one, volume_constant


@dataclass
class PointEstimate:
    """h, rho, d rho/dh and f at each point, and the particles inside its support 2h as CSR
    rows: row k is index[offsets[k]:offsets[k+1]] (nearest first), with separations
    dx = x_j - p (minimum image) and distances r."""
    h: np.ndarray
    rho: np.ndarray
    drho_dh: np.ndarray
    f: np.ndarray
    offsets: np.ndarray
    index: np.ndarray
    dx: np.ndarray
    r: np.ndarray
    capped: np.ndarray = None

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.offsets)

    def owners(self) -> np.ndarray:
        """The point of each listed neighbour (the row index, repeated)."""
        return np.repeat(np.arange(self.h.size), self.counts)


@njit(cache=True)
def _solve_points(d, m, k, ndim, cvol, Mr, tol, max_iter, h, rho, drho, ok):
    """Constraint roots of the points whose rows of (d, m) hold k sorted candidates."""
    for p in range(d.shape[0]):
        h_top = 0.5 * d[p, k - 1]
        nb = min(k, 50)
        h0 = 0.5 * d[p, nb - 1] if d[p, nb - 1] > 0 else h_top
        hp, rp, dp, _, _, status = solve_one(d[p], m[p], k, h0, h_top, ndim, cvol, Mr, 0.0,
                                             tol, max_iter)
        h[p], rho[p], drho[p] = hp, rp, dp
        ok[p] = status == CONVERGED


class PointTree:
    """A cKDTree of particle positions (periodic box or open), for ``estimate_at`` and
    nearest-particle look-ups at arbitrary points; build once per time and reuse."""

    def __init__(self, positions, box=None):
        self.x = validate.as_positions(positions)
        self.box = validate.as_box(box, self.x.shape[1])
        if self.box is not None:
            validate.check_inside_box(self.x, self.box)
        # unbalanced, uncompacted: twice as fast to build (30 against 59 ms at 1e5 points),
        # queries as fast; the tree is rebuilt at every time it is needed
        self.tree = cKDTree(self.x, boxsize=self.box, balanced_tree=False, compact_nodes=False)

    @property
    def n(self) -> int:
        return self.x.shape[0]

    def nearest(self, points) -> np.ndarray:
        """Index of the particle nearest each point."""
        points = self._points(points)
        return self.tree.query(points, k=1)[1].astype(np.int64)

    def _points(self, points):
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        if p.shape[1] != self.x.shape[1] or not np.isfinite(p).all():
            raise ValueError(f"points must be finite with {self.x.shape[1]} coordinates")
        if self.box is not None:
            p = np.mod(p, self.box)
        return p


def estimate_at(points, tree: PointTree, masses, n_neighbours: float = 50.0,
                m_ref: float | None = None, tol: float = 1e-13, max_iter: int = 100
                ) -> PointEstimate:
    """SPH estimate at ``points`` (P, D) from the particles of ``tree`` with ``masses``
    (module docstring); ``m_ref`` defaults to the mean mass."""
    points = tree._points(points)
    n, ndim = tree.n, tree.x.shape[1]
    m = validate.as_masses(masses, n)
    if m_ref is None:
        m_ref = float(m.mean())
    if not (np.isfinite(n_neighbours) and n_neighbours > 0):
        raise ValueError(f"n_neighbours must be finite and positive; got {n_neighbours}")
    P = points.shape[0]
    h, rho, drho = np.zeros(P), np.zeros(P), np.zeros(P)
    owners, rows, dists = [], [], []
    todo = np.arange(P)
    k = int(min(n, np.ceil(1.5 * n_neighbours * m_ref / m.min()) + 8))
    cvol, Mr = volume_constant(ndim), n_neighbours * m_ref
    h_max = np.inf if tree.box is None else 0.25 * tree.box.min() * (1 - 1e-9)
    capped = np.zeros(P, dtype=bool)
    while todo.size:
        d, j = tree.tree.query(points[todo], k=k)
        d, j = d.reshape(todo.size, k), j.reshape(todo.size, k)
        hs, rs, ds = np.zeros(todo.size), np.zeros(todo.size), np.zeros(todo.size)
        ok = np.zeros(todo.size, dtype=np.bool_)
        _solve_points(np.ascontiguousarray(d), np.ascontiguousarray(m[j]), k, ndim, cvol, Mr,
                      tol, max_iter, hs, rs, ds, ok)
        # beyond the cap (solved, or all candidates inside the capped support): take h_max
        cap = (ok & (hs > h_max)) | (~ok & (d[:, -1] >= SUPPORT * h_max))
        if cap.any():
            capped[todo[cap]] = True
            hs[cap] = h_max
            ok |= cap
        done = todo[ok]
        h[done], rho[done], drho[done] = hs[ok], rs[ok], ds[ok]
        inside = d[ok] < SUPPORT * hs[ok][:, None]
        a, b = np.nonzero(inside)                 # row-major: nearest first within a row
        owners.append(done[a])
        rows.append(j[ok][a, b])
        dists.append(d[ok][a, b])
        todo = todo[~ok]
        if todo.size and k >= n:
            raise ValueError(f"{n} particles cannot give {n_neighbours} neighbours of mass "
                             f"{m_ref:.4g} to points {validate.indices_text(todo)}")
        k = min(n, 2 * k)
    owner = np.concatenate(owners) if owners else np.zeros(0, np.int64)
    order = np.argsort(owner, kind="stable")
    owner = owner[order]
    index = (np.concatenate(rows)[order] if rows else np.zeros(0)).astype(np.int64)
    r = np.concatenate(dists)[order] if dists else np.zeros(0)
    offsets = np.concatenate([[0], np.cumsum(np.bincount(owner, minlength=P))]).astype(np.int64)
    dx = tree.x[index] - points[owner]
    if tree.box is not None:
        dx -= tree.box * np.round(dx / tree.box)
    if capped.any():
        c = np.flatnonzero(capped)
        sel = capped[owner]
        rho[c] = np.bincount(owner[sel], weights=m[index[sel]] * W(r[sel], h_max, ndim),
                             minlength=P)[c]
        drho[c] = np.bincount(owner[sel], weights=m[index[sel]] * dW_dh(r[sel], h_max, ndim),
                              minlength=P)[c]
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(capped, 1.0, 1.0 / (1.0 + h * drho / (ndim * rho)))
    return PointEstimate(h, rho, drho, f, offsets, index, dx, r, capped)
