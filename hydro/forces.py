"""The one equation of motion, artificial viscosity and the signal velocity.

Equation of motion. For the Lagrangian L = sum_i m_i (v_i^2/2 - u_i(rho_i, A_i)) with
du/drho = P/rho^2 at fixed entropy (seed eqs. 7.6-7.8), for ANY density estimate

    a_i = -(1/m_i) sum_j m_j (P_j / rho_j^2) d rho_j / d x_i                       (eq. 7.7)

The estimator supplies rho and the Jacobian (hydro.estimators); this module owns the sum. With
the SPH Jacobian it is Springel & Hernquist's eq. 2.7, with the DTFE Jacobian the seed's eq. 7.9.
Since sum_i d rho_j/d x_i = 0, total momentum is conserved to round-off.

Artificial viscosity (seed eqs. 3.4-3.5) on the estimator's pairs, with pair vector B_ij
(= m_i m_j grad_i Wbar_ij for SPH):

    mu_ij = hbar v_ij.r_ij / (r_ij^2 + eta^2 hbar^2)  if v_ij.r_ij < 0, else 0
    Pi_ij = (-alpha mu_ij cbar_ij + beta mu_ij^2) / rhobar_ij
    a_i  -= (1/m_i) sum_j Pi_ij B_ij
    du_i/dt = (1/(2 m_i)) sum_j Pi_ij v_ij . B_ij,   dA_i/dt = (gamma-1) rho_i^(1-gamma) du_i/dt

Pairwise antisymmetric, so momentum is conserved to round-off, and the entropy gains exactly
the kinetic energy the viscosity removes (total energy conserved).

Shear switch (Balsara 1995, optional: ``Viscosity(balsara=True)``). Pi_ij is multiplied by
(f_i + f_j)/2 with

    f_i = |div v|_i / (|div v|_i + |curl v|_i + 1e-4 c_i / h_i),

so that the viscosity stays in compressions (f -> 1) and fades in shear (f -> 0). The velocity
gradient G_i = dv/dx at particle i is the matrix-corrected pair sum

    G_i = [sum_j v_ij (x) B_ij] [sum_j x_ij (x) B_ij]^-1,

exact for a linear velocity field on any pair set and for any estimator's pair vectors (the
normalisation of B cancels); div v = tr G, curl v from G's antisymmetric part. Where the
second matrix is singular (a particle with too few pairs to span D dimensions) f_i = 1, the
full viscosity. The factor is symmetric in the pair, so conservation is unchanged.

Signal velocity (Monaghan 1997): v_sig,ij = c_i + c_j - 3 min(0, v_ij . r_ij / r_ij); v_sig,i is
the largest over i's pairs (at least 2 c_i).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from sph import parallel

from .thermo import pressure, sound_speed


@dataclass
class Viscosity:
    """Seed eq. 3.4 parameters (alpha = 0.5, beta = 1 in the seed; eta prevents divergence)."""

    alpha: float = 0.5
    beta: float = 1.0
    eta: float = 0.1
    balsara: bool = False   # the shear switch of Balsara (1995), module docstring

    def __post_init__(self):
        if self.alpha < 0 or self.beta < 0 or self.eta <= 0:
            raise ValueError(f"viscosity needs alpha >= 0, beta >= 0, eta > 0; got {self}")


@dataclass
class Forces:
    acc: np.ndarray       # (N, D) hydrodynamic acceleration (pressure + viscosity)
    dAdt: np.ndarray      # (N,) entropy rate from viscous heating
    vsig: np.ndarray      # (N,) maximum signal velocity
    pressure: np.ndarray  # (N,)
    sound: np.ndarray     # (N,)


@njit(nogil=True, cache=True)
def _gradient_sums(p0, p1, I, J, DX, B, vel):
    """Partial sums over pairs p0..p1 of v_ij (x) B_ij and x_ij (x) B_ij, (N, D, D) each; both
    ends of a pair get the same terms (v_ji (x) B_ji = v_ij (x) B_ij)."""
    n, D = vel.shape
    VB = np.zeros((n, D, D))
    XB = np.zeros((n, D, D))
    for p in range(p0, p1):
        i, j = I[p], J[p]
        for a in range(D):
            va = vel[i, a] - vel[j, a]
            xa = DX[p, a]
            for b in range(D):
                VB[i, a, b] += va * B[p, b]
                VB[j, a, b] += va * B[p, b]
                XB[i, a, b] += xa * B[p, b]
                XB[j, a, b] += xa * B[p, b]
    return VB, XB


@njit(cache=True)
def _gradient(VB, XB):
    """G_i = VB_i XB_i^-1 (module docstring); NaN where XB_i is singular."""
    n, D = VB.shape[0], VB.shape[1]
    G = np.full((n, D, D), np.nan)
    for i in range(n):
        det = np.linalg.det(XB[i])
        scale = 1.0                     # Hadamard: |det| <= the product of the row norms
        for a in range(D):
            row = 0.0
            for b in range(D):
                row += XB[i, a, b] ** 2
            scale *= np.sqrt(row)
        if np.isfinite(det) and abs(det) > 1e-12 * scale:
            G[i] = VB[i] @ np.linalg.inv(XB[i])
    return G


def velocity_gradient(pairs, vel) -> np.ndarray:
    """(N, D, D) dv_a/dx_b at each particle from an estimator's PairSet, matrix-corrected
    (module docstring): exact for linear fields; NaN for a particle whose pairs do not span D
    dimensions."""
    parts = parallel.run(_gradient_sums, pairs.i.size, pairs.i, pairs.j, pairs.dx, pairs.vec,
                         vel, chunks=parallel.REDUCE_CHUNKS)
    VB, XB = parts[0]
    for vb, xb in parts[1:]:       # in chunk order: the same round-off for any thread count
        VB += vb
        XB += xb
    return _gradient(VB, XB)


def balsara_factor(pairs, vel, c, h) -> np.ndarray:
    """f_i = |div v| / (|div v| + |curl v| + 1e-4 c_i/h_i) of Balsara's shear switch (module
    docstring); 1 where the gradient is undefined."""
    G = velocity_gradient(pairs, vel)
    div = np.abs(np.trace(G, axis1=1, axis2=2))
    A = G - np.transpose(G, (0, 2, 1))
    curl = np.sqrt(0.5 * np.sum(A * A, axis=(1, 2)))   # |curl v|, 2D and 3D
    f = div / (div + curl + 1e-4 * c / h)
    return np.where(np.isfinite(f), f, 1.0)


@njit(nogil=True, cache=True)
def _viscosity(p0, p1, I, J, DX, B, vel, mass, rho, c, h, fsw, alpha, beta, eta):
    """Partial sums over pairs p0..p1 (acceleration, du/dt, signal velocity)."""
    n, D = vel.shape
    acc = np.zeros((n, D))
    dudt = np.zeros(n)
    vsig = np.zeros(n)
    for p in range(p0, p1):
        i, j = I[p], J[p]
        vr = 0.0
        r2 = 0.0
        vb = 0.0
        for d in range(D):
            vij = vel[i, d] - vel[j, d]
            vr += vij * DX[p, d]
            r2 += DX[p, d] * DX[p, d]
            vb += vij * B[p, d]
        r = np.sqrt(r2)
        w = vr / r
        vs = c[i] + c[j] - 3.0 * min(w, 0.0)
        if vs > vsig[i]:
            vsig[i] = vs
        if vs > vsig[j]:
            vsig[j] = vs
        if vr >= 0.0:
            continue
        hb = 0.5 * (h[i] + h[j])
        mu = hb * vr / (r2 + eta * eta * hb * hb)
        Pi = (-alpha * mu * 0.5 * (c[i] + c[j]) + beta * mu * mu) / (0.5 * (rho[i] + rho[j]))
        Pi *= 0.5 * (fsw[i] + fsw[j])
        for d in range(D):
            f = Pi * B[p, d]
            acc[i, d] -= f / mass[i]
            acc[j, d] += f / mass[j]
        heat = 0.5 * Pi * vb
        dudt[i] += heat / mass[i]
        dudt[j] += heat / mass[j]
    return acc, dudt, vsig


def pressure_acceleration(jacobian, mass, P, rho) -> np.ndarray:
    """a_i = -(1/m_i) sum_j m_j (P_j / rho_j^2) d rho_j / d x_i  (seed eq. 7.7)."""
    return -jacobian.transpose_dot(mass * P / rho**2) / mass[:, None]


def hydro_forces(dens, vel, mass, entropy, gamma, visc: Viscosity | None) -> Forces:
    """Pressure and viscous accelerations, viscous entropy rate and signal velocities."""
    rho = dens.rho
    P = pressure(entropy, rho, gamma)
    c = sound_speed(entropy, rho, gamma)
    acc = pressure_acceleration(dens.jacobian, mass, P, rho)
    pr = dens.pairs
    a, b, e = (0.0, 0.0, 1.0) if visc is None else (visc.alpha, visc.beta, visc.eta)
    fsw = (balsara_factor(pr, vel, c, dens.h) if visc is not None and visc.balsara
           else np.ones(len(rho)))
    parts = parallel.run(_viscosity, pr.i.size, pr.i, pr.j, pr.dx, pr.vec, vel, mass, rho, c,
                         dens.h, fsw, a, b, e, chunks=parallel.REDUCE_CHUNKS)
    dudt = np.zeros(len(rho))
    vsig = 2.0 * c
    for a_v, du, vs in parts:      # in chunk order: the same round-off for any thread count
        acc += a_v
        dudt += du
        np.maximum(vsig, vs, out=vsig)
    dAdt = (gamma - 1.0) * dudt / rho ** (gamma - 1.0)
    return Forces(acc=acc, dAdt=dAdt, vsig=vsig, pressure=P, sound=c)
