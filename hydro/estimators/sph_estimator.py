"""SPH as a hydro estimator: Springel & Hernquist (2002) densities and their Jacobian.

With rho_j = sum_k m_k W(r_jk, h_j) and h_j fixed by the constraint of seed eq. 2.6
(sph.smoothing), differentiating at fixed constraint gives (seed eq. 2.8 for f_j)

    d rho_j / d x_i = f_j m_i grad_i W(r_ij, h_j)                 (i != j)
    d rho_j / d x_j = f_j sum_k m_k grad_j W(r_jk, h_j) = -sum_{i != j} d rho_j / d x_i

and the generic equation of motion (hydro.forces) becomes exactly seed eq. 2.7:

    a_i = -sum_j m_j [f_i P_i/rho_i^2 grad_i W_ij(h_i) + f_j P_j/rho_j^2 grad_i W_ij(h_j)].

Viscosity pairs are all pairs with r_ij < 2 max(h_i, h_j), with pair vector
B_ij = m_i m_j grad_i Wbar_ij, Wbar_ij = (W(r_ij, h_i) + W(r_ij, h_j)) / 2 (seed eq. 3.2).
The resolution length for the Courant condition is h_i (kernel support 2 h_i).
"""
from __future__ import annotations

import time

import numpy as np
from numba import njit

import sph
from sph import parallel
from sph.density import check_mass_form
from sph.kernel import kernel_dr

from ..blocks import TreeSchedule
from ..jacobian import Jacobian, JacobianEntries, JacobianSum
from .base import DensityResult, Estimator, PairSet


@njit(nogil=True, cache=True)
def _sph_rows(a0, a1, offsets, indices, dx, r, f, h, mass, ndim, ptr, col, vec):
    """CSR rows a0..a1 of d rho_a / d x_b from the gather lists (r_ab < 2 h_a), diagonal
    last (row a occupies ptr[a]..ptr[a+1], one more than its neighbours)."""
    D = dx.shape[1]
    diag = np.zeros(D)
    for a in range(a0, a1):
        out = ptr[a]
        diag[:] = 0.0
        for k in range(offsets[a], offsets[a + 1]):
            b = indices[k]
            # grad_b W(r_ab, h_a) = -W'(r_ab, h_a) (x_a - x_b) / r_ab
            c = -f[a] * mass[b] * kernel_dr(r[k], h[a], ndim) / r[k]
            col[out] = b
            for d in range(D):
                vec[out, d] = c * dx[k, d]
                diag[d] -= c * dx[k, d]
            out += 1
        col[out] = a
        for d in range(D):
            vec[out, d] = diag[d]


@njit(nogil=True, cache=True)
def _pair_vectors(p0, p1, I, J, dx, r, h, mass, ndim, B):
    """B_ij = m_i m_j grad_i Wbar_ij = m_i m_j (W'(r, h_i) + W'(r, h_j)) / 2 (x_i - x_j) / r."""
    for p in range(p0, p1):
        i, j = I[p], J[p]
        c = mass[i] * mass[j] * 0.5 * (kernel_dr(r[p], h[i], ndim) + kernel_dr(r[p], h[j], ndim)) / r[p]
        for d in range(dx.shape[1]):
            B[p, d] = c * dx[p, d]


def jacobian_rows(nb, f, h, mass, ndim) -> Jacobian:
    """The SPH Jacobian (module docstring) from the gather lists ``nb``."""
    n = nb.offsets.size - 1
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.diff(nb.offsets) + 1, out=ptr[1:])
    col = np.empty(ptr[-1], dtype=np.int64)
    vec = np.empty((ptr[-1], nb.dx.shape[1]))
    parallel.run(_sph_rows, n, nb.offsets, nb.indices, nb.dx, nb.r, f, h, mass, ndim, ptr,
                 col, vec)
    return Jacobian(ptr, col, vec)


@njit(nogil=True, cache=True)
def _scatter_entries(p0, p1, I, J, dx, r, h, f, mass, act, ndim, rows, cols, vec):
    """d rho_b / d x_a = f_b m_a grad_a W(r_ab, h_b) for pairs p0..p1 with a active, b
    inactive and r_ab < 2 h_b: the entries of inactive rows that forces on active particles
    need, written in the pair's slot; rows[p] = -1 for pairs that give none."""
    for p in range(p0, p1):
        i, j = I[p], J[p]
        rows[p] = -1
        if act[i] == act[j]:
            continue
        a, b, s = (i, j, 1.0) if act[i] else (j, i, -1.0)   # dx = x_i - x_j
        if r[p] >= 2.0 * h[b]:
            continue
        c = f[b] * mass[a] * kernel_dr(r[p], h[b], ndim) / r[p] * s
        rows[p] = b
        cols[p] = a
        for d in range(dx.shape[1]):
            vec[p, d] = c * dx[p, d]          # grad_a W = W' (x_a - x_b) / r


def active_jacobian(nb, pr, f, h, mass, ndim, act) -> Jacobian:
    """The SPH Jacobian entries that forces on the active particles need: the active rows
    (from their gather lists, diagonal included) and, in inactive rows, the entries of
    active columns (from the pairs touching the active set, as loose entries in pair
    order: hydro.jacobian.JacobianEntries)."""
    base = jacobian_rows(nb, f, h, mass, ndim)
    P = pr.i.size
    rows, cols, vec = np.empty(P, np.int64), np.empty(P, np.int64), np.empty((P, ndim))
    parallel.run(_scatter_entries, P, pr.i, pr.j, pr.dx, pr.r, h, f, mass, act, ndim, rows,
                 cols, vec)
    keep = rows >= 0
    if not keep.any():
        return base
    return JacobianSum(base, JacobianEntries(rows[keep], cols[keep], vec[keep], base.n))


def pair_vectors(pr, h, mass, ndim) -> np.ndarray:
    B = np.empty_like(pr.dx)
    parallel.run(_pair_vectors, pr.i.size, pr.i, pr.j, pr.dx, pr.r, h, mass, ndim, B)
    return B


class SPHEstimator(Estimator):
    """Adaptive-h SPH densities (seed eqs. 2.3, 2.6, 2.8) for the hydro core.

    n_neighbours: N_nb of eq. 2.6 (neighbours inside the support 2h); rho_floor: the seed's
    rho_tilde (mass / length^D), the floor that caps h for isolated particles; mass_form: the
    constraint's mass, "mean" (c_D (2h_i)^D (rho_i + rho_tilde) = N_nb m_bar, the seed's
    printed eq. 2.6, the default) or "own" (N_nb m_i); see sph.smoothing. Identical for equal
    masses; with unequal masses (e.g. gas that has spawned stars) "own" keeps each particle's
    support at N_nb of its own masses, independent of the masses elsewhere (sph.smoothing has
    the measured trade-off: "own" is right where masses differ region by region, "mean"
    settles better in a fine mixture).

    Block time steps keep the tree between substeps: it is built anew by the rule of
    hydro.blocks.TreeSchedule (rebuild_fraction f, as the gravity tree's), also where the
    particle count changed or the order did (reindex); on the other substeps its node
    boxes are refit at the drifted positions (sph.tree.refit). A substep with one active particle among 4e4 otherwise spent most
    of its density time sorting all of them (README, "Galaxy runs").
    """

    name = "sph"

    def __init__(self, n_neighbours: float = 50, rho_floor: float = 0.0,
                 mass_form: str = "mean", rebuild_fraction: float = 0.5):
        if not n_neighbours > 0:
            raise ValueError(f"n_neighbours must be positive; got {n_neighbours}")
        if not rho_floor >= 0:
            raise ValueError(f"rho_floor must be >= 0; got {rho_floor}")
        self.n_neighbours = float(n_neighbours)
        self.rho_floor = float(rho_floor)
        self.mass_form = check_mass_form(mass_form)
        if not rebuild_fraction >= 0:
            raise ValueError(f"rebuild_fraction must be >= 0; got {rebuild_fraction}")
        self._schedule = TreeSchedule(rebuild_fraction)
        self._h_prev = None
        self._rho = None
        self._f = None
        self._tree = None               # kept between substeps (see the class docstring)

    #: compute(..., active=A) solves only the particles A (block time steps)
    supports_active = True

    def compute(self, pos, mass, box, active=None) -> DensityResult:
        """Densities, Jacobian and pairs; with ``active`` (indices) only the active particles
        get new h, rho and f (sph.estimate's active subset): the inactive ones keep the
        values of their last computation (not predicted), the Jacobian holds what forces on
        the active particles need (active_jacobian) and the pairs are those touching them."""
        n = len(pos)
        guess = self._h_prev if (self._h_prev is not None and len(self._h_prev) == n) else None
        if active is not None and (guess is None or self._rho is None or len(self._rho) != n):
            active = None                     # nothing to keep yet: a full computation
        n_active = n if active is None else len(active)
        t = self._tree
        same = t is not None and t.pos.shape[0] == n
        reuse = None if self._schedule.build(n_active, n, same) else t
        t0 = time.perf_counter()
        est = sph.estimate(pos, mass, n_neighbours=self.n_neighbours, box=box,
                           rho_floor=self.rho_floor, h_guess=guess, neighbours=True, pairs=True,
                           active=active, mass_form=self.mass_form, reuse=reuse)
        t1 = time.perf_counter()
        self._tree = est.tree
        ndim = pos.shape[1]
        nb = est.neighbours
        pr = est.pairs
        if est.active is None:
            rho, h, f = est.rho, est.h, est.f
            jac = jacobian_rows(nb, f, h, mass, ndim)
        else:
            act = est.active
            rho, h, f = self._rho.copy(), est.h, self._f.copy()
            rho[act], f[act] = est.rho[act], est.f[act]
            jac = active_jacobian(nb, pr, f, h, mass, ndim, act)
        self._h_prev, self._rho, self._f = h, rho, f
        B = pair_vectors(pr, h, mass, ndim)
        info = {"max_residual": est.max_residual, "unconverged": est.n_unconverged,
                "mean_neighbours": float(nb.counts.mean()),
                "time_neighbours": t1 - t0,              # tree, neighbour search, h solve
                "time_jacobian": time.perf_counter() - t1}
        return DensityResult(rho=rho, jacobian=jac, pairs=PairSet(pr.i, pr.j, pr.dx, B), h=h,
                             info=info, f=f, tree=est.tree)

    def restore(self, rho, h, f):
        """The state a restart needs: the last densities, smoothing lengths and grad-h
        factors (inactive particles of block steps keep them)."""
        self._rho, self._h_prev, self._f = (np.array(a, dtype=np.float64) for a in (rho, h, f))

    def densities_at(self, pos, mass, box, idx, dens, mass_before):
        """The active-subset solve (sph.estimate's ``active``) of the particles idx: h,
        rho and f re-solved with the new masses, the others' kept values untouched; the
        tree of that solve is kept as ``last_tree``."""
        if self._rho is None or self._h_prev is None or len(self._rho) != len(pos):
            return super().densities_at(pos, mass, box, idx, dens, mass_before)
        est = sph.estimate(pos, mass, n_neighbours=self.n_neighbours, box=box,
                           rho_floor=self.rho_floor, h_guess=self._h_prev, neighbours=False,
                           active=idx, mass_form=self.mass_form)
        self._h_prev = est.h
        self._rho[idx], self._f[idx] = est.rho[idx], est.f[idx]
        self.last_tree = est.tree
        return est.rho[idx], est.h[idx], est.f[idx]

    @property
    def rebuild_fraction(self) -> float:
        return self._schedule.fraction

    @rebuild_fraction.setter
    def rebuild_fraction(self, f):
        self._schedule.fraction = float(f)

    @property
    def builds(self):
        return self._schedule.builds

    @property
    def refits(self):
        return self._schedule.refreshes

    def reindex(self, src):
        self._tree = None                 # the particles changed: the next call builds
        if self._h_prev is not None:
            self._h_prev = self._h_prev[src]
        if self._rho is not None:
            self._rho, self._f = self._rho[src], self._f[src]

    def describe(self) -> dict:
        return {"estimator": self.name, "n_neighbours": self.n_neighbours,
                "rho_floor": self.rho_floor, "mass_form": self.mass_form}
