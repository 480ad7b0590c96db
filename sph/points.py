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

    def nearest(todo, k):
        d, j = tree.tree.query(points[todo], k=k)
        return d.reshape(todo.size, k), j.reshape(todo.size, k)

    return _estimate(points, tree.x, tree.box, masses, n_neighbours, m_ref, tol, max_iter,
                     nearest)[0]


def _estimate(points, x, box, masses, n_neighbours, m_ref, tol, max_iter, nearest):
    """The estimate of ``estimate_at`` from ``nearest(todo, k)``, the k nearest particles of
    the points ``todo`` as sorted (distances, indices), each (len(todo), k); returns it and
    each point's reach, the distance of the last candidate its solution looked at. A
    ``nearest`` that cannot answer for some points returns None for them in ``d``'s rows
    (NaN); the estimate then stops and returns (None, those points)."""
    n, ndim = x.shape
    m = validate.as_masses(masses, n)
    if m_ref is None:
        m_ref = float(m.mean())
    if not (np.isfinite(n_neighbours) and n_neighbours > 0):
        raise ValueError(f"n_neighbours must be finite and positive; got {n_neighbours}")
    P = points.shape[0]
    h, rho, drho, reach = np.zeros(P), np.zeros(P), np.zeros(P), np.zeros(P)
    owners, rows, dists = [], [], []
    todo = np.arange(P)
    k = int(min(n, np.ceil(1.5 * n_neighbours * m_ref / m.min()) + 8))
    cvol, Mr = volume_constant(ndim), n_neighbours * m_ref
    h_max = np.inf if box is None else 0.25 * box.min() * (1 - 1e-9)
    capped = np.zeros(P, dtype=bool)
    while todo.size:
        d, j = nearest(todo, k)
        lost = np.isnan(d[:, -1])
        if lost.any():
            return None, todo[lost]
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
        reach[done] = d[ok, -1]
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
    return PointEstimate(h, rho, drho, f, offsets, index, dx, r, capped), reach


@njit(cache=True)
def _displacements(x, x0, box, periodic):
    """|x_i - x0_i| (minimum image in a periodic box)."""
    n, ndim = x.shape
    out = np.empty(n)
    for i in range(n):
        s = 0.0
        for c in range(ndim):
            d = x[i, c] - x0[i, c]
            if periodic:
                d -= box[c] * np.round(d / box[c])
            s += d * d
        out[i] = np.sqrt(s)
    return out


@njit(cache=True)
def _dist(x, j, p, box, periodic):
    s = 0.0
    for c in range(x.shape[1]):
        d = x[j, c] - p[c]
        if periodic:
            d -= box[c] * np.round(d / box[c])
        s += d * d
    return np.sqrt(s)


@njit(cache=True)
def _candidates(points, rows, ptr, idx, fast, x, box, periodic, limit):
    """Per point q: the particles of its list (row rows[q]) and the fast ones, at a current
    distance below limit[q], sorted by distance (ties by index): CSR (cptr, cidx, cd)."""
    P = points.shape[0]
    counts = np.zeros(P, np.int64)
    cap = 0
    for q in range(P):
        r = rows[q]
        cap += ptr[r + 1] - ptr[r] + fast.size
    cidx = np.empty(cap, np.int64)
    cd = np.empty(cap)
    cptr = np.zeros(P + 1, np.int64)
    pos = 0
    for q in range(P):
        r = rows[q]
        a, b = ptr[r], ptr[r + 1]
        i, f = a, 0
        start = pos
        # merge the sorted list and the sorted fast particles, each particle once
        while i < b or f < fast.size:
            if f >= fast.size or (i < b and idx[i] < fast[f]):
                j = idx[i]
                i += 1
            elif i >= b or fast[f] < idx[i]:
                j = fast[f]
                f += 1
            else:
                j = idx[i]
                i += 1
                f += 1
            d = _dist(x, j, points[q], box, periodic)
            if d < limit[q]:
                cidx[pos] = j
                cd[pos] = d
                pos += 1
        order = np.argsort(cd[start:pos], kind="mergesort")
        cidx[start:pos] = cidx[start:pos][order]
        cd[start:pos] = cd[start:pos][order]
        counts[q] = pos - start
        cptr[q + 1] = pos
    return cptr, cidx[:pos], cd[:pos]


class PointNeighbourhoods:
    """``estimate_at`` for a set of moving points (star particles, by key) evaluated again and
    again as the particles move: Verlet lists with a skin (Verlet 1967), exact at every call.

    At a build, point p (at p_0) keeps the particles within R_p = (1 + skin) r_p of it, r_p
    the reach of its estimate then (the distance of the last candidate its solution used),
    and the particle positions x_0 are kept. At a later call with positions x, a particle
    outside p's list is at least R_p - |p - p_0| - |x_j - x_0j| from p. Particles that moved
    more than delta_0 = skin/2 min_p r_p ("fast") join every list; the others moved at most
    delta, so every particle closer to p than T_p = R_p - |p - p_0| - delta is a candidate,
    and the k nearest candidates closer than T_p are the k nearest particles. A point with
    fewer than the k it needs, a key not seen yet, or more than ``max_fast`` fast particles
    make a new build (new keys alone, up to 32, get lists from their distances to x_0).
    The result does not depend on when the lists were built: the candidates' distances are
    computed one way (minimum image, summed over axes) and sorted with ties by index, so a
    run restarted with no lists gives the same numbers. Against ``estimate_at`` (cKDTree
    distances) they agree to round-off.

    ``stats``: builds (full), added (points added without a build), calls.
    """

    def __init__(self, box=None, skin: float = 0.5, max_fast: int | None = None):
        if not skin > 0:
            raise ValueError(f"skin must be positive; got {skin}")
        self.box_in, self.skin, self.max_fast = box, float(skin), max_fast
        self.stats = {"builds": 0, "added": 0, "calls": 0}
        self.reset()

    def reset(self):
        """Forget the lists."""
        self._keys = None

    def reindex(self, src):
        """The particles were renumbered: particle k is the former particle src[k]; those
        not in ``src`` are gone (the lists stay exact: a particle gone is no candidate)."""
        if self._keys is None:
            return
        src = np.asarray(src, dtype=np.int64)
        inv = np.full(self._x0.shape[0], -1, dtype=np.int64)
        inv[src] = np.arange(src.size)
        new = inv[self._idx]
        keep = new >= 0
        owner = np.repeat(np.arange(self._keys.size), np.diff(self._ptr))[keep]
        self._idx = new[keep]
        self._ptr = np.concatenate([[0], np.cumsum(np.bincount(owner, minlength=self._keys.size))]
                                   ).astype(np.int64)
        # renumbering can break the lists' index order, which the candidate merge needs
        order = np.lexsort((self._idx, owner))
        self._idx = self._idx[order]
        self._x0 = self._x0[src]

    def estimate(self, keys, points, positions, masses, n_neighbours: float = 50.0,
                 m_ref: float | None = None, tol: float = 1e-13, max_iter: int = 100
                 ) -> PointEstimate:
        """SPH estimate at ``points`` (P, D), whose unique integer ``keys`` name them across
        calls, from the particles at ``positions`` with ``masses`` (as estimate_at)."""
        x = validate.as_positions(positions)
        box = validate.as_box(self.box_in, x.shape[1])
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        if pts.shape != (keys.size, x.shape[1]) or not np.isfinite(pts).all():
            raise ValueError(f"points must be finite, one row of {x.shape[1]} per key")
        if box is not None:
            pts = np.mod(pts, box)
        self.stats["calls"] += 1
        args = (masses, n_neighbours, m_ref, tol, max_iter)
        if keys.size == 0:
            return _estimate(pts, x, box, masses, n_neighbours, m_ref, tol, max_iter,
                             None)[0]
        if self._keys is not None and self._x0.shape == x.shape:
            new = ~np.isin(keys, self._keys)
            if new.any() and new.sum() <= 32:
                self._add(keys[new], pts[new], x, box, *args)
            if not new.any() or new.sum() <= 32:
                est = self._from_lists(keys, pts, x, box, *args)
                if est is not None:
                    return est
        tree_est = self._build(keys, pts, x, box, *args)
        est = self._from_lists(keys, pts, x, box, *args)
        if est is None:         # a support beyond half a periodic box: no lists for these
            self.reset()
            return tree_est
        return est

    # ---------------------------------------------------------------- lists
    def _build(self, keys, pts, x, box, masses, n_nb, m_ref, tol, max_iter):
        tree = PointTree(x, box)

        def nearest(todo, k):
            d, j = tree.tree.query(pts[todo], k=k)
            return d.reshape(todo.size, k), j.reshape(todo.size, k)

        est, reach = _estimate(pts, x, box, masses, n_nb, m_ref, tol, max_iter, nearest)
        R = self._radii(reach, box)
        lists = tree.tree.query_ball_point(pts, R, return_sorted=True)
        self._store(keys, pts, R, lists, x, reach)
        self.stats["builds"] += 1
        return est

    def _radii(self, reach, box):
        R = (1.0 + self.skin) * reach
        return R if box is None else np.minimum(R, 0.5 * box.min() * (1 - 1e-9))

    def _store(self, keys, pts, R, lists, x, reach):
        order = np.argsort(keys)
        self._keys, self._p0, self._R = keys[order], pts[order].copy(), R[order]
        counts = np.array([len(lists[i]) for i in order], dtype=np.int64)
        self._ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self._idx = (np.concatenate([np.asarray(lists[i], dtype=np.int64) for i in order])
                     if len(order) else np.zeros(0, np.int64))
        self._x0 = x.copy()
        self._delta0 = 0.5 * self.skin * float(reach.min())

    def _add(self, keys, pts, x, box, masses, n_nb, m_ref, tol, max_iter):
        """Lists for new keys without a build: their distances to every particle."""
        periodic = box is not None
        b = box if periodic else np.ones(x.shape[1])
        d_now = np.stack([_point_distances(x, p, b, periodic) for p in pts])

        def nearest(todo, k):
            j = np.argsort(d_now[todo], axis=1, kind="stable")[:, :k]
            return np.take_along_axis(d_now[todo], j, axis=1), j

        _, reach = _estimate(pts, x, box, masses, n_nb, m_ref, tol, max_iter, nearest)
        R = self._radii(reach, box)
        lists = [np.flatnonzero(_point_distances(self._x0, p, b, periodic) <= r)
                 for p, r in zip(pts, R)]
        old = [self._idx[self._ptr[i]:self._ptr[i + 1]] for i in range(self._keys.size)]
        keys_all = np.concatenate([self._keys, keys])
        p0 = np.concatenate([self._p0, pts])
        R_all = np.concatenate([self._R, R])
        x0, delta0 = self._x0, min(self._delta0, 0.5 * self.skin * float(reach.min()))
        self._store(keys_all, p0, R_all, old + lists, x0, np.array([np.inf]))
        self._delta0 = delta0
        self.stats["added"] += keys.size

    def _from_lists(self, keys, pts, x, box, masses, n_nb, m_ref, tol, max_iter):
        rows = np.searchsorted(self._keys, keys)
        periodic = box is not None
        b = box if periodic else np.ones(x.shape[1])
        disp = _displacements(x, self._x0, b, periodic)
        fast = np.flatnonzero(disp > self._delta0)
        max_fast = self.max_fast if self.max_fast is not None else max(64, x.shape[0] // 50)
        if fast.size > max_fast:
            self.stats["fast"] = self.stats.get("fast", 0) + 1
            return None
        delta = float(disp[disp <= self._delta0].max()) if fast.size < disp.size else 0.0
        moved = _displacements(pts, self._p0[rows], b, periodic)
        limit = self._R[rows] - moved - delta
        cptr, cidx, cd = _candidates(pts, rows, self._ptr, self._idx, fast, x, b, periodic,
                                     limit)
        counts = np.diff(cptr)

        def nearest(todo, k):
            short = counts[todo] < k
            col = cptr[todo][:, None] + np.minimum(np.arange(k)[None, :],
                                                   np.maximum(counts[todo] - 1, 0)[:, None])
            d = cd[np.minimum(col, max(cd.size - 1, 0))] if cd.size else np.full(col.shape, np.nan)
            j = cidx[np.minimum(col, max(cidx.size - 1, 0))] if cidx.size else np.zeros(col.shape, np.int64)
            d = np.where(short[:, None], np.nan, d)
            return d, j

        est = _estimate(pts, x, box, masses, n_nb, m_ref, tol, max_iter, nearest)[0]
        if est is None:
            self.stats["short"] = self.stats.get("short", 0) + 1
        return est


@njit(cache=True)
def _point_distances(x, p, box, periodic):
    out = np.empty(x.shape[0])
    for j in range(x.shape[0]):
        out[j] = _dist(x, j, p, box, periodic)
    return out
