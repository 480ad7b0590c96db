"""Supernova energy of star particles (seed ch. 2.5.3, 3.3; galaxy-model.md 4.1).

Every solar mass of stars formed releases eps_sn n_sn E_sn (eq. 3.16 [L1034-L1036], ch. 2
and 6 form with eps_sn [L584-L586]): n_sn = 0.009 supernovae per Msun (all stars above
8 Msun of a Salpeter 0.1-100 Msun IMF, as the seed counts them), E_sn = 1e51 erg each,
eps_sn = 0.1 (the rest radiated away, Silich et al. 1996), at a constant rate over the
life of an 8 Msun star, Delta t_sn = 30 Myr, optionally only after a lag t_l (3 Myr in
ch. 5 [L1556]; none in ch. 2-4 and 6):

    E(age) = eps_sn n_sn E_sn m_* clip((age - t_l) / (Delta t_sn - t_l), 0, 1)      [erg]

The energy released in a step is E(age_end) - E(age_start) (Fi's form), so the total a star
gives does not depend on the step sizes. Mechanical luminosity while active:
eps_sn n_sn E_sn / (Delta t_sn - t_l) = 9.5e32 erg/s per Msun for the defaults (4.78 erg/g/s
without eps_sn: the seed's "5 erg g^-1 s^-1" [L862]).

How the energy reaches the gas (seed ch. 3.3; galaxy-model.md 4.2-4.4), for an energy E
that a star gives in one of its steps; the star's SPH estimate (sph.points: h_*, rho_*, f_*
and its neighbours i, the star itself having no mass) serves KF and PP:

- SP, thermal (eq. 3.6): the nearest gas particle's entropy rises by
  Delta A = (gamma - 1) E / (m rho^(gamma-1)), i.e. its thermal energy by exactly E.
- KF, kinetic (eq. 3.9 with the 1/rho the printed equation lacks): kicks of magnitude
  sqrt(2 E W(r_i, h_*) / rho_*) in random directions n_i; then the momentum they carry,
  P = sum m_i dv_i, is taken out kernel-weighted, dv_i -= P W_i / rho_* (the correction the
  seed calls "not difficult" [L954], Fi's); since sum_i m_i W_i = rho_* exactly, the kicks
  then carry no momentum. Before the correction they carry sum_i m_i E W_i / rho_* = E of
  kinetic energy; the kicks are scaled (one factor per star) so that the gas's kinetic energy
  rises by exactly E, whatever the gas velocities and the correction do to it.
- PP, pressure particle (eq. 3.10, zero mass, pinned to its star): with the energy
  E_PP = A_PP rho_*^(gamma-1) / (gamma - 1) of the Lagrangian's term -E_PP(rho_*) and
  d rho_* / d x_i = f_* m_i grad_i W(|x_i - x_*|, h_*) (sph.points), the force on gas is

      a_i = -f_* (gamma - 1) (E_PP / rho_*) grad_i W(|x_i - x_*|, h_*)
          = -f_* A_PP rho_*^(gamma-2) grad_i W,

  repulsive, Fi's form (the printed eq. 3.10 has h_i for h_* and drops the sign). Energy
  enters through A_PP (eq. 3.17: Delta A_PP = (gamma - 1) E / rho_*^(gamma-1)); otherwise
  A_PP is constant and gas plus E_PP conserve energy while the star is at rest. The gas gains
  momentum (the pinned PP does not recoil); ``correction_accelerations`` gives it back
  (kernel-weighted over the neighbours, Fi's default, or all to the most antipodal one, the
  seed's ch. 5 [L968]).

Units: masses in Msun, ages in Myr, energies in erg for the budget; the functions on gas
take any consistent units (the simulation's).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from sph.kernel import W, dW_dr

from ..units import MYR

N_SN = 0.009          # supernovae per Msun formed [L1036]
E_SN = 1e51           # erg per supernova [L579, L1036]
EPS_SN = 0.1          # fraction not radiated away [L584-L586]
DT_SN = 30.0          # Myr: lifetime of an 8 Msun star [L1036]


def released(mass, age_myr, eps_sn=EPS_SN, dt_sn=DT_SN, t_lag=0.0, n_sn=N_SN, e_sn=E_SN):
    """Energy a star of initial mass ``mass`` [Msun] has released by ``age_myr`` [erg]."""
    if not 0.0 <= t_lag < dt_sn:
        raise ValueError(f"the feedback lag must be in [0, dt_sn = {dt_sn}) Myr; got {t_lag}")
    age = np.asarray(age_myr, dtype=np.float64)
    frac = np.clip((age - t_lag) / (dt_sn - t_lag), 0.0, 1.0)
    return eps_sn * n_sn * e_sn * np.asarray(mass, dtype=np.float64) * frac


def released_between(mass, age0_myr, age1_myr, **kw):
    """Energy released between the ages age0 and age1 [erg] (exact, any step size)."""
    return released(mass, age1_myr, **kw) - released(mass, age0_myr, **kw)


def mechanical_luminosity(eps_sn=EPS_SN, dt_sn=DT_SN, t_lag=0.0, n_sn=N_SN, e_sn=E_SN):
    """eps_sn n_sn E_sn / (Delta t_sn - t_l) per Msun while a star is active [erg/s/Msun]."""
    return eps_sn * n_sn * e_sn / ((dt_sn - t_lag) * MYR)


# ------------------------------------------------------------------ SP, KF, PP on the gas
def thermal_entropy(energy, mass, rho, gamma):
    """Delta A of a gas particle of ``mass`` and density ``rho`` given ``energy`` (eq. 3.6)."""
    return (gamma - 1.0) * np.asarray(energy) / (np.asarray(mass) * np.asarray(rho) ** (gamma - 1.0))


def pp_entropy(energy, rho, gamma):
    """Delta A_PP of a pressure particle at density ``rho`` given ``energy`` (eq. 3.17; the
    Sedov test's A = 2/3 for E = rho = 1)."""
    return (gamma - 1.0) * np.asarray(energy) / np.asarray(rho) ** (gamma - 1.0)


def pp_energy(A, rho, gamma):
    """E_PP = A_PP rho^(gamma-1) / (gamma - 1): the energy a pressure particle holds."""
    return np.asarray(A) * np.asarray(rho) ** (gamma - 1.0) / (gamma - 1.0)


def pp_sound_speed(A, est, gamma) -> np.ndarray:
    """The signal speed a pressure particle gives its neighbours: the sound speed of its
    energy E_PP shared by the gas mass in its support, M = c_D (2 h)^D rho_PP (= N_nb m_ref
    where the constraint holds), c^2 = gamma (gamma - 1) E_PP / M. (A_PP rho^(gamma-1) alone
    is an energy, not a specific energy: the point has no mass.)"""
    from sph.smoothing import volume_constant
    ndim = est.dx.shape[1]
    M = volume_constant(ndim) * (2.0 * est.h) ** ndim * est.rho
    return np.sqrt(gamma * (gamma - 1.0) * pp_energy(A, est.rho, gamma) / M)


def neighbour_weights(est) -> np.ndarray:
    """W(r_i, h_*) of every listed neighbour of a sph.points.PointEstimate."""
    ndim = est.dx.shape[1] if est.dx.ndim == 2 else 3
    return W(est.r, np.repeat(est.h, est.counts), ndim)


def pp_accelerations(est, A, gamma) -> np.ndarray:
    """(n_listed, D) acceleration of every listed neighbour from its pressure particle
    (module docstring): -f A rho^(gamma-2) dW/dr(r, h) dx / r, dx = x_i - x_PP."""
    ndim = est.dx.shape[1]
    own = est.owners()
    coef = est.f * np.asarray(A, dtype=np.float64) * est.rho ** (gamma - 2.0)
    dwdr = dW_dr(est.r, est.h[own], ndim)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(est.r > 0, -coef[own] * dwdr / est.r, 0.0)
    return s[:, None] * est.dx


def correction_accelerations(est, momentum, masses, dt, mode, eligible=None) -> np.ndarray:
    """(n_listed, D) accelerations that give each point's gas neighbours the momentum
    ``momentum`` (P, D) over their steps ``dt`` (n_listed,): sum_i m_i a_i dt_i = momentum
    for every point exactly. ``mode`` "kernel": a_i = momentum W_i / (rho_e dt_i) with rho_e
    the kernel sum over the eligible neighbours (all of them: rho_*; Fi's mcorrect = 1);
    "antipodal": all to the eligible neighbour whose direction from the point is most
    antipodal to ``momentum``'s negative, i.e. most along it (the seed's ch. 5 [L968]).
    ``eligible`` (n_listed,) bool: the neighbours that can take a kick now (block steps:
    the active ones); a point without eligible neighbours gives nothing."""
    momentum = np.asarray(momentum, dtype=np.float64)
    n_l = est.index.size
    ok = np.ones(n_l, dtype=bool) if eligible is None else np.asarray(eligible, dtype=bool)
    own = est.owners()
    m = np.asarray(masses, dtype=np.float64)[est.index]
    out = np.zeros((n_l, est.dx.shape[1]))
    if mode == "kernel":
        w = np.where(ok, neighbour_weights(est), 0.0)
        rho_e = np.bincount(own, weights=m * w, minlength=est.h.size)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.where(ok & (rho_e[own] > 0), w / (rho_e[own] * dt), 0.0)
        out = s[:, None] * momentum[own]
    elif mode == "antipodal":
        pick = _antipodal(est.offsets, est.dx, est.r, momentum, ok)
        sel = pick >= 0
        k = pick[sel]
        out[k] = momentum[sel] / (m[k] * dt[k])[:, None]
    else:
        raise ValueError(f"momentum correction must be 'kernel' or 'antipodal'; got {mode!r}")
    return out


@njit(cache=True)
def _antipodal(offsets, dx, r, momentum, ok):
    """Per point, the listed neighbour (flat index) with the largest cos(dx, momentum): the
    one on the side the returned momentum pushes towards (-1: none eligible)."""
    P = offsets.size - 1
    pick = np.full(P, -1, dtype=np.int64)
    for p in range(P):
        pm = 0.0
        for a in range(dx.shape[1]):
            pm += momentum[p, a] * momentum[p, a]
        if pm == 0.0:
            continue
        best = -2.0
        for k in range(offsets[p], offsets[p + 1]):
            if not ok[k] or r[k] == 0.0:
                continue
            c = 0.0
            for a in range(dx.shape[1]):
                c += dx[k, a] * momentum[p, a]
            c /= r[k] * np.sqrt(pm)
            if c > best:
                best, pick[p] = c, k
    return pick


def kinetic_kicks(est, energy, masses, vel, directions) -> np.ndarray:
    """Velocity changes (n_listed, D) of KF feedback (module docstring) for points giving
    ``energy`` (P,) to gas of ``masses`` and velocities ``vel`` (gas arrays), with unit
    ``directions`` (n_listed, D). Points are taken one after the other, so a gas particle
    listed by two of them gets both kicks and each point's energy is exact. ``vel`` is not
    modified; the kicks are to be added per listed neighbour (np.add.at)."""
    w = neighbour_weights(est)
    m = np.asarray(masses, dtype=np.float64)
    v = np.array(vel, dtype=np.float64)
    return _kicks(est.offsets, est.index, w, est.rho, np.asarray(energy, dtype=np.float64),
                  np.ascontiguousarray(directions, dtype=np.float64), m, v)


@njit(cache=True)
def _kicks(offsets, index, w, rho, energy, dirs, m, v):
    D = dirs.shape[1]
    out = np.zeros((index.size, D))
    for p in range(offsets.size - 1):
        a, b = offsets[p], offsets[p + 1]
        if b == a or energy[p] <= 0.0:
            continue
        P = np.zeros(D)
        for k in range(a, b):
            s = np.sqrt(2.0 * energy[p] * w[k] / rho[p])
            for c in range(D):
                out[k, c] = s * dirs[k, c]
                P[c] += m[index[k]] * out[k, c]
        # take the momentum out, kernel-weighted (sum_k m_k w_k = rho_p)
        for k in range(a, b):
            for c in range(D):
                out[k, c] -= P[c] * w[k] / rho[p]
        # scale so that the kinetic energy rises by exactly energy[p]: s b + s^2 a = E
        qa, qb = 0.0, 0.0
        for k in range(a, b):
            i = index[k]
            for c in range(D):
                qa += 0.5 * m[i] * out[k, c] * out[k, c]
                qb += m[i] * v[i, c] * out[k, c]
        if qa <= 0.0:
            continue
        s = 2.0 * energy[p] / (qb + np.sqrt(qb * qb + 4.0 * qa * energy[p]))
        for k in range(a, b):
            i = index[k]
            for c in range(D):
                out[k, c] *= s
                v[i, c] += out[k, c]
    return out
