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

Neighbours: the k nearest particles are the candidates, with k doubled for the points whose
support 2h does not fit inside them; h is then the root of the constraint within the
candidates (sph.smoothing.solve_one, the particles' own solver). The result lists, per
point, the particles inside 2h, nearest first. ``estimate_at`` finds the k nearest with
scipy's cKDTree (periodic through ``boxsize``; the reference); ``estimate_in_tree`` with
ball searches in an sph.tree.Tree, such as the one the SPH density of the same positions
was computed on (the feedback's path: no tree of its own per substep).

Units: those of the inputs (positions and h in one length unit, rho in mass / length^D).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from dtfe import arrays, validate

from . import parallel
from . import tree as _tree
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
    reach: np.ndarray = None      # distance of the last candidate each solution used
    level: np.ndarray = None      # candidates used: k_0 2^level (see _estimate)

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.offsets)

    def neighbour_set(self):
        """(the distinct particles in the rows, each entry's position among them), computed
        once per estimate (its users call it at every force and step evaluation)."""
        if getattr(self, "_set", None) is None:
            self._set = arrays.unique_inverse(self.index)
        return self._set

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

    def nearest(todo, k):
        d, j = tree.tree.query(points[todo], k=k)
        return d.reshape(todo.size, k), j.reshape(todo.size, k)

    return _estimate(points, tree.x, tree.box, masses, n_neighbours, m_ref, tol, max_iter,
                     nearest)


def _estimate(points, x, box, masses, n_neighbours, m_ref, tol, max_iter, nearest,
              start=None):
    """The estimate of ``estimate_at`` from ``nearest(todo, k)``, the k nearest particles of
    the points ``todo`` as sorted (distances, indices), each (len(todo), k).

    Candidate numbers go k_0, 2 k_0, 4 k_0, ... (level 0, 1, 2, ...) and each point takes
    the solution at the lowest level whose candidates hold its root. ``start`` (P,) are
    levels to try first (e.g. those of the last call, ``PointEstimate.level``): a point
    solved there is tried again on prefixes of the same candidates at the levels below
    until one fails, so the result is the one from level 0 up, bit for bit, whatever the
    start (only the searches are saved)."""
    n, ndim = x.shape
    m = validate.as_masses(masses, n)
    if m_ref is None:
        m_ref = float(m.mean())
    if not (np.isfinite(n_neighbours) and n_neighbours > 0):
        raise ValueError(f"n_neighbours must be finite and positive; got {n_neighbours}")
    P = points.shape[0]
    h, rho, drho, reach = np.zeros(P), np.zeros(P), np.zeros(P), np.zeros(P)
    owners, rows, dists = [], [], []
    k0 = int(min(n, np.ceil(1.5 * n_neighbours * m_ref / m.min()) + 8))
    top = 0                                   # the level whose k reaches n
    while min(n, k0 << top) < n:
        top += 1
    cvol, Mr = volume_constant(ndim), n_neighbours * m_ref
    h_max = np.inf if box is None else 0.25 * box.min() * (1 - 1e-9)
    capped = np.zeros(P, dtype=bool)
    level = (np.zeros(P, np.int64) if start is None else
             np.clip(np.asarray(start, dtype=np.int64), 0, top))
    failed = np.full(P, -1, np.int64)          # highest level known to fail

    def solve(d, j):
        kk = d.shape[1]
        hs, rs, ds = np.zeros(d.shape[0]), np.zeros(d.shape[0]), np.zeros(d.shape[0])
        ok = np.zeros(d.shape[0], dtype=np.bool_)
        _solve_points(np.ascontiguousarray(d), np.ascontiguousarray(m[j]), kk, ndim, cvol,
                      Mr, tol, max_iter, hs, rs, ds, ok)
        # beyond the cap (solved, or all candidates inside the capped support): take h_max
        cap = (ok & (hs > h_max)) | (~ok & (d[:, -1] >= SUPPORT * h_max))
        hs[cap] = h_max
        return ok | cap, cap, hs, rs, ds

    solved = np.zeros(P, dtype=bool)
    todo = np.arange(P)
    while todo.size:
        for L in np.unique(level[todo]):
            q = todo[level[todo] == L]
            k = min(n, k0 << int(L))
            d, j = nearest(q, k)
            ok, cap, hs, rs, ds = solve(d, j)
            lv = np.full(q.size, int(L))
            # solved: walk down on prefixes while the level below is not known to fail
            down = ok & (lv > 0) & (failed[q] < lv - 1)
            while down.any():
                r = np.flatnonzero(down)
                kd = min(n, k0 << int(lv[r[0]] - 1))
                same = lv[r] == lv[r[0]]
                r = r[same]
                ok2, cap2, hs2, rs2, ds2 = solve(d[r, :kd], j[r, :kd])
                good = r[ok2]
                lv[good] -= 1
                cap[good], hs[good], rs[good], ds[good] = (cap2[ok2], hs2[ok2], rs2[ok2],
                                                           ds2[ok2])
                failed[q[r[~ok2]]] = lv[r[~ok2]] - 1
                down[r[~ok2]] = False
                down[good] = (lv[good] > 0) & (failed[q[good]] < lv[good] - 1)
            done = q[ok]
            kd = np.minimum(n, k0 << lv[ok])
            h[done], rho[done], drho[done] = hs[ok], rs[ok], ds[ok]
            capped[done] = cap[ok]
            dd, jj = d[ok], j[ok]
            reach[done] = dd[np.arange(done.size), kd - 1]
            inside = (dd < SUPPORT * hs[ok][:, None]) & (np.arange(k)[None, :] < kd[:, None])
            a, b = np.nonzero(inside)             # row-major: nearest first within a row
            owners.append(done[a])
            rows.append(jj[a, b])
            dists.append(dd[a, b])
            level[done] = lv[ok]
            failed[q[~ok]] = L
            level[q[~ok]] = L + 1
            if (~ok).any() and k >= n:
                bad = q[~ok]
                raise ValueError(f"{n} particles cannot give {n_neighbours} neighbours of mass "
                                 f"{m_ref:.4g} to points {validate.indices_text(bad)}")
            solved[done] = True
        todo = np.flatnonzero(~solved)
    owner = np.concatenate(owners) if owners else np.zeros(0, np.int64)
    order = np.argsort(owner, kind="stable")
    owner = owner[order]
    index = (np.concatenate(rows)[order] if rows else np.zeros(0)).astype(np.int64)
    r = np.concatenate(dists)[order] if dists else np.zeros(0)
    offsets = np.concatenate([[0], np.cumsum(np.bincount(owner, minlength=P))]).astype(np.int64)
    dx = x[index] - points[owner]
    if box is not None:
        dx -= box * np.round(dx / box)
    if capped.any():
        c = np.flatnonzero(capped)
        sel = capped[owner]
        rho[c] = np.bincount(owner[sel], weights=m[index[sel]] * W(r[sel], h_max, ndim),
                             minlength=P)[c]
        drho[c] = np.bincount(owner[sel], weights=m[index[sel]] * dW_dh(r[sel], h_max, ndim),
                              minlength=P)[c]
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(capped, 1.0, 1.0 / (1.0 + h * drho / (ndim * rho)))
    return PointEstimate(h, rho, drho, f, offsets, index, dx, r, capped, reach, level)


@njit(cache=True)
def _start_radius(tree, xq, k):
    """A first search radius at xq: the radius holding k particles at the mean density of
    the smallest tree node on the way down to xq that holds at least 4k particles (the
    caller doubles it while it holds fewer)."""
    start, end, child, center, half = tree.start, tree.end, tree.child, tree.center, tree.half
    ndim = xq.size
    node = 0
    while child[node] >= 0:
        c = child[node]
        best, bd = c, np.inf
        for cc in (c, c + 1):            # the child whose box is nearer xq
            d = 0.0
            for a in range(ndim):
                e = abs(xq[a] - center[cc, a]) - half[cc, a]
                if e > 0.0:
                    d += e * e
            if d < bd:
                best, bd = cc, d
        if end[best] - start[best] < 4 * k:
            break
        node = best
    vol, rmax = 1.0, 0.0
    for a in range(ndim):
        vol *= 2.0 * max(half[node, a], 1e-300)
        rmax = max(rmax, half[node, a])
    ball = vol * k / (end[node] - start[node])           # the volume that holds k
    r = (ball / np.pi) ** 0.5 if ndim == 2 else (3.0 * ball / (4.0 * np.pi)) ** (1.0 / 3.0)
    return min(r, 2.0 * rmax)


@njit(cache=True)
def _start_radii(tree, points, which, k, out):
    """out[i] = _start_radius at points[i] for each i in ``which`` (the points without a
    guess)."""
    for i in which:
        out[i] = _start_radius(tree, points[i], k)


@njit(cache=True, nogil=True)
def _nearest_in_tree(q0, q1, tree, points, radii, k, n_cap, out_d, out_j):
    """The k nearest particles of each point q0 <= q < q1, sorted by distance with ties by
    index, from a ball search (sph.tree.collect) of radius radii[q], widened while it holds
    fewer than k (by the count it lacks, up to n_cap, half the shortest periodic side);
    radii[q] is updated. Rows of a point that cannot be served within n_cap get NaN
    distances. Each point is independent (sph.parallel runs chunks on threads)."""
    stack = np.empty(_tree._STACK, dtype=np.int64)
    cap = 8 * k
    rows = np.empty(cap, np.int64)
    d2 = np.empty(cap)
    dummy = np.zeros(1)
    n = tree.pos.shape[0]
    ndim = points.shape[1]
    for q in range(q0, q1):
        R = radii[q]
        while True:
            cnt = _tree.collect(tree, points[q], R, dummy, dummy, False, stack, rows, d2)
            if cnt > rows.size:
                rows = np.empty(2 * cnt, np.int64)
                d2 = np.empty(2 * cnt)
                continue
            if cnt >= k or cnt >= n or R >= n_cap:
                break
            grow = 2.0 if cnt == 0 else 1.1 * (k / cnt) ** (1.0 / ndim)
            R = min(R * max(grow, 1.05), n_cap)
        radii[q] = R
        if cnt < k:
            out_d[q, :] = np.nan
            continue
        dd = d2[:cnt]
        # the k smallest (and any equal to the k-th), then sorted by distance and index
        kth = np.partition(dd.copy(), k - 1)[k - 1]
        sel = np.flatnonzero(dd <= kth)
        sd = dd[sel]
        so = tree.row_orig[rows[sel]]
        order = np.argsort(sd)
        sd, so = sd[order], so[order]
        # equal distances (lattices) in index order: the order never depends on the radius
        a = 0
        while a < k:
            e = a + 1
            while e < sd.size and sd[e] == sd[a]:
                e += 1
            if e - a > 1:
                so[a:e] = np.sort(so[a:e])
            a = e
        for c in range(k):
            out_d[q, c] = np.sqrt(sd[c])
            out_j[q, c] = so[c]


def estimate_in_tree(points, tree, masses, n_neighbours: float = 50.0,
                     m_ref: float | None = None, tol: float = 1e-13, max_iter: int = 100,
                     radius_guess=None, positions=None, start_level=None) -> PointEstimate:
    """``estimate_at`` from an sph.tree.Tree of the particles (the one the SPH density was
    computed on: ``sph.estimate(...).tree``), so a caller that has it builds no tree of
    its own. The k nearest particles come from ball searches, sorted by distance with ties
    by index, so the result does not depend on ``radius_guess`` (P,) (a first search
    radius per point, e.g. the last call's ``PointEstimate.reach``; default from the
    tree's nodes), only the cost. Agrees with estimate_at to round-off (the distances are
    computed as sph.tree does). ``masses`` in the caller's order (tree.row_orig);
    ``positions``, the same (the tree's, un-permuted, by default), saves that copy;
    ``start_level`` (P,), the candidate levels to try first (the last call's
    ``PointEstimate.level``; see _estimate), does not change the result either."""
    box = None if not np.isfinite(tree.box).all() else np.asarray(tree.box, dtype=np.float64)
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    ndim = tree.pos.shape[1]
    if pts.shape[1] != ndim or not np.isfinite(pts).all():
        raise ValueError(f"points must be finite with {ndim} coordinates")
    if box is not None:
        pts = np.mod(pts, box)
    if positions is None:
        x = np.empty_like(tree.pos)
        x[tree.row_orig] = tree.pos            # the caller's order, for separations
    else:
        x = np.asarray(positions, dtype=np.float64)
        if x.shape != tree.pos.shape:
            raise ValueError(f"positions {x.shape} do not match the tree's {tree.pos.shape}")
    n_cap = np.inf if box is None else 0.5 * box.min() * (1 - 1e-9)
    radii = np.empty(pts.shape[0])
    if radius_guess is not None:
        radii[:] = np.asarray(radius_guess, dtype=np.float64)
    ok_guess = np.isfinite(radii) & (radii > 0) if radius_guess is not None else None

    def nearest(todo, k):
        r = radii[todo]
        need = np.ones(todo.size, bool) if ok_guess is None else ~ok_guess[todo]
        p = pts[todo]
        _start_radii(tree, p, np.flatnonzero(need), k, r)
        d, j = np.empty((todo.size, k)), np.zeros((todo.size, k), np.int64)
        # one chunk per thread: a call serves a few hundred stars, where the pool's
        # per-chunk overhead would cost more than the searches gain
        parallel.run(_nearest_in_tree, todo.size, tree, p, r, k, n_cap, d, j,
                     chunks=parallel.threads() if todo.size >= 64 else 1)
        radii[todo] = r
        lost = np.isnan(d[:, -1])
        if lost.any():          # beyond half a periodic box: the minimum image cannot serve
            fall = PointTree(x, box)
            dl, jl = fall.tree.query(pts[todo[lost]], k=k)
            d[lost], j[lost] = dl.reshape(-1, k), jl.reshape(-1, k)
        return d, j

    return _estimate(pts, x, box, masses, n_neighbours, m_ref, tol, max_iter, nearest,
                     start=start_level)
