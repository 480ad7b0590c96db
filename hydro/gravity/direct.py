"""Direct summation of softened gravity: the O(N^2) reference for the tree.

For every target particle i,

    a_i   = -G sum_{j != i} m_j f(r_ij, eps_i + eps_j) (x_i - x_j)
    Phi_i =  G sum_{j != i} m_j p(r_ij, eps_i + eps_j)

with the spline force and potential factors f, p of hydro.gravity.softening (Hernquist & Katz
cubic spline with support H = eps_i + eps_j: exactly Newtonian, -G m_j / r, for
r_ij >= eps_i + eps_j). The self term j = i is excluded; its softened value -1.4 G m_i / eps_i
is available as softening.self_potential. Pair forces are equal and opposite, so
sum_i m_i a_i = 0 up to round-off. Coincident particles without softening (r = 0 = eps_i + eps_j)
have no defined force and are skipped.

Per target the Newtonian pairs are summed in a branch-free loop that the compiler vectorises
(additions reassociated: deterministic, but not the serial order), and the softened pairs in a
second loop.

Each target sums over j = 0..N-1 in input order in its own serial loop; the targets are split
into chunks run on sph.parallel's thread pool, so the result is bit-identical for any thread
count. Units: those of pos, mass and G (code units: kpc, Msun, G = 4.30092e-6
kpc (km/s)^2/Msun give a in (km/s)^2/kpc and Phi in (km/s)^2).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from sph import parallel

from hydro.units import G_CODE

from . import _validate
from .softening import spline_force, spline_potential


@njit(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "nsz", "contract"})
def _newtonian_sum(xi, yi, zi, ei, x, y, z, m, eps):
    """Sum over the pairs with r >= eps_i + eps_j and r > 0 (Newtonian), branch-free so that
    it vectorises; the other pairs get weight 0 and are counted (the particle itself is one)."""
    ax = 0.0
    ay = 0.0
    az = 0.0
    ph = 0.0
    near = 0
    for j in range(x.size):
        dx = xi - x[j]
        dy = yi - y[j]
        dz = zi - z[j]
        r2 = dx * dx + dy * dy + dz * dz
        H = ei + eps[j]
        far = (r2 >= H * H) & (r2 > 0.0)
        w = m[j] if far else 0.0
        ir = 1.0 / np.sqrt(r2 if far else 1.0)
        f = w * ir * ir * ir
        ph -= w * ir
        ax -= f * dx
        ay -= f * dy
        az -= f * dz
        near += 0 if far else 1
    return ax, ay, az, ph, near


@njit(cache=True, nogil=True, error_model="numpy")
def _direct_range(start, stop, tgt, x, y, z, m, eps, G, acc, pot):
    n = x.size
    for k in range(start, stop):
        i = tgt[k]
        xi, yi, zi, ei = x[i], y[i], z[i], eps[i]
        ax, ay, az, ph, near = _newtonian_sum(xi, yi, zi, ei, x, y, z, m, eps)
        # the softened pairs (r < eps_i + eps_j), the particle itself excluded
        for j in range(n if near > 1 else 0):
            dx = xi - x[j]
            dy = yi - y[j]
            dz = zi - z[j]
            r2 = dx * dx + dy * dy + dz * dz
            H = ei + eps[j]
            if r2 < H * H and j != i:
                r = np.sqrt(r2)
                f = m[j] * spline_force(r, H)
                ph += m[j] * spline_potential(r, H)
                ax -= f * dx
                ay -= f * dy
                az -= f * dz
        acc[k, 0] = G * ax
        acc[k, 1] = G * ay
        acc[k, 2] = G * az
        pot[k] = G * ph
    return 0


def direct(pos, mass, softening, G: float = G_CODE, targets=None, n_threads=None):
    """Accelerations and potentials by direct summation (see the module docstring).

    pos (N, 3); mass scalar or (N,) >= 0; softening scalar or (N,) >= 0 (eps_i, the pair
    kernel has support eps_i + eps_j); G Newton's constant in the units of the inputs (code
    units by default, 1 for dimensionless tests); targets None (all particles), indices or a
    boolean mask of the particles whose acceleration is wanted (all particles are sources).
    Returns (acc (T, 3), potential (T,)) in target order.
    """
    x = _validate.positions(pos)
    n = x.shape[0]
    m = _validate.masses(mass, n)
    eps = _validate.softenings(softening, n)
    G = _validate.positive(G, "G")
    tgt = _validate.targets(targets, n)
    acc = np.empty((tgt.size, 3))
    pot = np.empty(tgt.size)
    xs, ys, zs = (np.ascontiguousarray(x[:, a]) for a in range(3))
    parallel.run(_direct_range, tgt.size, tgt, xs, ys, zs, m, eps, G, acc, pot,
                 n_threads=n_threads)
    return acc, pot
