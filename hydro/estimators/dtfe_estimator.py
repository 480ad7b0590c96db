"""DTFE as a hydro estimator: density, Jacobian and viscosity pairs from the tessellation.

With W_j the contiguous Voronoi volume of particle j (seed eq. 7.3), rho_j = (D+1) m_j / W_j
(eq. 7.4), so

    d rho_j / d x_i = -(rho_j^2 / ((D+1) m_j)) dW_j/dx_i,
    dW_j/dx_i       = sum over simplices T containing i and j of dV_T/dx_i,

with dV_T/dx_i = (area of the face of T opposite i) / D times the unit normal pointing from that
face towards i (dtfe.geometry.volume_gradients). Inserted in the generic equation of motion
(hydro.forces) this is the seed's eq. 7.9 (whose printed form drops a factor 1/m_i), and a
uniform pressure gives exactly zero force (eq. 7.10): sum_j dW_j/dx_i = (D+1) dW_i/dx_i = 0
because the star of i does not depend on where i sits inside it.

Degenerate cells (dtfe.topology) give each of their k_P vertices the share (D+1) V_P / k_P, so
there dW_j/dx_i = (D+1)/k_P * sum_{T in P} dV_T/dx_i for i, j in the polytope P.

Periodic boxes: the tessellation's ghost vertices are images of particles; a ghost's
dV/dx is credited to the particle it is an image of, and only the particles' own rows W_j are
formed (a ghost's W is its original's, counted once).

Viscosity pairs are the Delaunay edges (i, j). The pair vector is built from the same
geometry. For SPH densities A_ij = (m_j d rho_j/dx_i - m_i d rho_i/dx_j) / 2 is exactly
m_i m_j grad_i Wbar_ij; for DTFE, m_j d rho_j/dx_i = -(rho_j^2/(D+1)) dW_j/dx_i carries the
square of the neighbour's density, which between a light diffuse particle and a heavy dense
one (1e4 contrast) makes the explicit viscous update unstable. We therefore use the
density-symmetric form A_ij = -(rho_i rho_j/(D+1)) (dW_j/dx_i - dW_i/dx_j) / 2 (the same for
equal densities, and rho_i rho_j ~ m_i m_j / h^6 like the SPH pair) and its central part
B_ij = -|A_ij . e_ij| e_ij with e_ij = (x_i - x_j)/|x_i - x_j|. Central and antisymmetric, it
conserves momentum and angular momentum, and B_ij . v_ij > 0 for approaching pairs, so
viscous heating is never negative.

The resolution length is h_i = W_i^(1/D).
"""
from __future__ import annotations

import time

import numba
import numpy as np
from numba import njit, prange

import dtfe

from ..jacobian import Jacobian
from .base import DensityResult, Estimator, PairSet


@njit(cache=True)
def _count_sort(keys, nkeys):
    """Stable counting sort: returns (order, ptr) with keys[order] ascending."""
    cnt = np.zeros(nkeys + 1, dtype=np.int64)
    for k in keys:
        cnt[k + 1] += 1
    for k in range(nkeys):
        cnt[k + 1] += cnt[k]
    ptr = cnt.copy()
    order = np.empty(keys.size, dtype=np.int64)
    for q in range(keys.size):
        k = keys[q]
        order[cnt[k]] = q
        cnt[k] += 1
    return order, ptr


@njit(cache=True, parallel=True)
def _rows(inc_ptr, inc_s, inc_w, S, origin, G, coef, fill, nchunk, ptr_out, col_out, vec_out):
    """Assemble each row j: d rho_j/dx_col = coef_j sum_{(T, w) in row j} w dV_T/dx_col.

    With fill False only count the distinct columns per row (into ptr_out[j + 1]). With fill
    True write the rows at the offsets ptr_out; a row whose count differs from its slot
    ptr_out[j + 1] - ptr_out[j] is not written, and the number of such rows is returned (the
    caller then counts exactly and fills again). The rows are split into ``nchunk`` blocks,
    each with its own column marks (the row that last saw a column, and its slot there), so
    finding a column's slot is O(1).
    """
    n = inc_ptr.size - 1
    D1 = S.shape[1]
    D = G.shape[2]
    ncol = 0
    for v in range(origin.size):
        ncol = max(ncol, origin[v] + 1)
    bad = np.zeros(nchunk, dtype=np.int64)
    for c in prange(nchunk):
        j0 = c * n // nchunk
        j1 = (c + 1) * n // nchunk
        mmax = 0
        for j in range(j0, j1):
            mmax = max(mmax, (inc_ptr[j + 1] - inc_ptr[j]) * D1)
        seen = np.full(ncol, -1, dtype=np.int64)
        slot_of = np.empty(ncol, dtype=np.int64)
        cols = np.empty(mmax, dtype=np.int64)
        acc = np.empty((mmax if fill else 0, D))
        for j in range(j0, j1):
            nc = 0
            for q in range(inc_ptr[j], inc_ptr[j + 1]):
                s = inc_s[q]
                w = inc_w[q]
                for a in range(D1):
                    col = origin[S[s, a]]
                    if seen[col] != j:
                        seen[col] = j
                        slot_of[col] = nc
                        cols[nc] = col
                        if fill:
                            for d in range(D):
                                acc[nc, d] = 0.0
                        nc += 1
                    if fill:
                        t = slot_of[col]
                        for d in range(D):
                            acc[t, d] += w * G[s, a, d]
            if not fill:
                ptr_out[j + 1] = nc
            elif nc != ptr_out[j + 1] - ptr_out[j]:
                bad[c] += 1
            else:
                base = ptr_out[j]
                for t in range(nc):
                    col_out[base + t] = cols[t]
                    for d in range(D):
                        vec_out[base + t, d] = coef[j] * acc[t, d]
    return bad.sum()


@njit(cache=True)
def _edge_pairs(ptr, col, vec, mass, rho, pos, box, periodic):
    """Viscosity pairs (i < j) from the Jacobian's off-diagonal pattern (Delaunay edges)."""
    n = ptr.size - 1
    D = vec.shape[1]
    cnt = 0
    for j in range(n):
        for k in range(ptr[j], ptr[j + 1]):
            if col[k] > j:
                cnt += 1
    I = np.empty(cnt, dtype=np.int64)
    J = np.empty(cnt, dtype=np.int64)
    DX = np.empty((cnt, D))
    B = np.empty((cnt, D))
    p = 0
    for a in range(n):
        for k in range(ptr[a], ptr[a + 1]):
            b = col[k]
            if b <= a:
                continue
            # J[a, b] = d rho_a / d x_b is vec[k]; find J[b, a] = d rho_b / d x_a in row b
            kb = -1
            for t in range(ptr[b], ptr[b + 1]):
                if col[t] == a:
                    kb = t
                    break
            r2 = 0.0
            for d in range(D):
                dx = pos[a, d] - pos[b, d]
                if periodic:
                    dx -= box[d] * np.rint(dx / box[d])
                DX[p, d] = dx
                r2 += dx * dx
            r = np.sqrt(r2)
            # A_ab = -(rho_a rho_b / (D+1)) (dW_b/dx_a - dW_a/dx_b) / 2, projected on e_ab
            # (m_b d rho_b/dx_a = -(rho_b^2/(D+1)) dW_b/dx_a: rescale rho_b^2 to rho_a rho_b)
            proj = 0.0
            for d in range(D):
                Aab = -0.5 * (rho[b] / rho[a]) * mass[a] * vec[k, d]
                if kb >= 0:
                    Aab += 0.5 * (rho[a] / rho[b]) * mass[b] * vec[kb, d]
                proj += Aab * DX[p, d] / r
            mag = -abs(proj)
            for d in range(D):
                B[p, d] = mag * DX[p, d] / r
            I[p] = a
            J[p] = b
            p += 1
    return I, J, DX, B


def dtfe_jacobian(tess, rho, mass) -> Jacobian:
    """d rho_j / d x_i for the DTFE density of a tessellation (see module docstring)."""
    n, D = tess.n, tess.ndim
    S = tess.simplices
    M, D1 = S.shape
    labels = tess.polytope
    size = np.bincount(labels, minlength=M)
    single = size[labels] == 1
    # incidences (row j, simplex T, weight w): j a particle vertex of T's polytope
    rows_s = np.broadcast_to(np.arange(M)[:, None], S.shape)[single[:, None] & (S < n)]
    rows_j = S[single[:, None] & (S < n)]
    rows_w = np.ones(rows_j.size)
    if not single.all():
        multi = np.flatnonzero(~single)
        lab = labels[multi]
        key = np.unique(np.repeat(lab, D1) * (S.max() + 1) + S[multi].ravel())
        plab, pv = key // (S.max() + 1), key % (S.max() + 1)
        keep = pv < n
        plab, pv = plab[keep], pv[keep]
        kP = np.bincount(key // (S.max() + 1), minlength=M)     # distinct vertices per polytope
        # pair each (polytope, particle vertex) with every simplex of that polytope
        order = np.argsort(lab, kind="stable")
        lab_sorted, simp_sorted = lab[order], multi[order]
        start = np.searchsorted(lab_sorted, plab, side="left")
        stop = np.searchsorted(lab_sorted, plab, side="right")
        reps = stop - start
        idx = np.repeat(start, reps) + (np.arange(reps.sum()) - np.repeat(np.cumsum(reps) - reps, reps))
        rows_s = np.concatenate([rows_s, simp_sorted[idx]])
        rows_j = np.concatenate([rows_j, np.repeat(pv, reps)])
        rows_w = np.concatenate([rows_w, np.repeat(D1 / kP[plab], reps)])
    order, inc_ptr = _count_sort(rows_j.astype(np.int64), n)
    inc_s = rows_s[order].astype(np.int64)
    inc_w = rows_w[order]
    G = tess.volume_gradients()
    coef = -rho**2 / (D1 * mass)
    nchunk = max(1, min(n, 4 * numba.get_num_threads()))
    ptr = np.zeros(n + 1, dtype=np.int64)
    if single.all():
        # The star of a particle is a closed ball (the periodic ghosts complete it), so its
        # link is a triangulated sphere: with F simplices around j it has F/2 + 2 vertices in
        # 3D (Euler) and F in 2D, and row j has one column more (j itself). Rows where that
        # fails (two link vertices images of one particle, in a box a few spacings wide) are
        # reported by the fill and counted exactly.
        F = np.diff(inc_ptr)
        ptr[1:] = F // 2 + 3 if D == 3 else F + 1
    else:
        _rows(inc_ptr, inc_s, inc_w, S, tess.origin, G, coef, False, nchunk, ptr,
              np.empty(0, dtype=np.int64), np.empty((0, D)))
    for attempt in range(2):
        ptr = np.cumsum(ptr)
        col = np.empty(ptr[-1], dtype=np.int64)
        vec = np.empty((ptr[-1], D))
        if _rows(inc_ptr, inc_s, inc_w, S, tess.origin, G, coef, True, nchunk, ptr, col,
                 vec) == 0:
            return Jacobian(ptr, col, vec)
        ptr = np.zeros(n + 1, dtype=np.int64)
        _rows(inc_ptr, inc_s, inc_w, S, tess.origin, G, coef, False, nchunk, ptr, col, vec)
    raise AssertionError("DTFE Jacobian rows: exact counts did not fill (bug)")


class DTFEEstimator(Estimator):
    """DTFE densities for the hydro core; periodic boxes only (see ValueError below)."""

    name = "dtfe"
    smooth = False
    restart_names = ("PeriodicImages",)

    def __init__(self, backend: str = "qhull"):
        if backend not in dtfe.BACKENDS:
            raise ValueError(f"unknown DTFE backend {backend!r}; valid names: {list(dtfe.BACKENDS)}")
        self.backend = backend
        self.last_tessellation = None
        # the ghost images the last tessellation used (dtfe.periodic image mask): the next one
        # starts from them, and the images the last one started from, for restarts (below)
        self._images = None
        self._images_used = None

    def compute(self, pos, mass, box) -> DensityResult:
        if box is None:
            raise ValueError("the DTFE estimator needs a periodic box: particles on the convex "
                             "hull of an open set have unbounded Voronoi cells and no DTFE "
                             "density; use estimator='sph' for open domains")
        t0 = time.perf_counter()
        n = len(pos)
        start = self._images if self._images is not None and self._images.size == n else None
        tess = dtfe.Tessellation(pos, box=box, backend=self.backend, images=start)
        self._images_used, self._images = start, tess.image_mask
        t1 = time.perf_counter()
        self.last_tessellation = tess
        rho = tess.density(mass)
        jac = dtfe_jacobian(tess, rho, mass)
        I, J, DX, B = _edge_pairs(jac.ptr, jac.col, jac.vec, mass, rho, pos,
                                  np.asarray(box, float), True)
        h = tess.contiguous_volumes ** (1.0 / tess.ndim)
        info = dict(tess.stats)
        info["time_neighbours"] = t1 - t0            # the tessellation (with periodic ghosts)
        info["time_jacobian"] = time.perf_counter() - t1
        return DensityResult(rho=rho, jacobian=jac, pairs=PairSet(I, J, DX, B), h=h, info=info)

    def restart_fields(self) -> dict:
        """The image mask the last tessellation started from (zeros: none), so that a resumed
        run recomputes that tessellation, and the next, bit for bit."""
        if self._images is None:
            return {}
        used = self._images_used
        return {"PeriodicImages": np.zeros_like(self._images) if used is None else used}

    def restore_fields(self, fields: dict):
        if "PeriodicImages" in fields:
            self._images = np.asarray(fields["PeriodicImages"], dtype=np.int32)

    def reindex(self, src):
        if self._images is not None:
            self._images = self._images[src]
        if self._images_used is not None:
            self._images_used = self._images_used[src]

    def densities_at(self, pos, mass, box, idx, dens, mass_before):
        """rho_i = (D + 1) m_i / W_i (eq. 7.3) depends on a particle's own mass only and the
        tessellation on the positions: rho_i scales with m_i."""
        idx = np.asarray(idx)
        return dens.rho[idx] * np.asarray(mass)[idx] / np.asarray(mass_before)[idx], \
            dens.h[idx], None

    def describe(self) -> dict:
        return {"estimator": self.name, "backend": self.backend}
