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
def _viscosity(p0, p1, I, J, DX, B, vel, mass, rho, c, h, alpha, beta, eta):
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
    parts = parallel.run(_viscosity, pr.i.size, pr.i, pr.j, pr.dx, pr.vec, vel, mass, rho, c,
                         dens.h, a, b, e, chunks=parallel.REDUCE_CHUNKS)
    dudt = np.zeros(len(rho))
    vsig = 2.0 * c
    for a_v, du, vs in parts:      # in chunk order: the same round-off for any thread count
        acc += a_v
        dudt += du
        np.maximum(vsig, vs, out=vsig)
    dAdt = (gamma - 1.0) * dudt / rho ** (gamma - 1.0)
    return Forces(acc=acc, dAdt=dAdt, vsig=vsig, pressure=P, sound=c)
