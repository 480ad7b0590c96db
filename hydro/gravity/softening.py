"""Cubic-spline (M4) gravitational softening of Hernquist & Katz (1989), as in Fi's gravsum.

A softened particle of mass m is the mass distribution rho(r) = m W(r, h) of the SPH M4 kernel
(sph.kernel, support 2h). For a pair (i, j) with softening lengths eps_i, eps_j the kernel is
taken with support

    H = eps_i + eps_j,        h = H / 2,

symmetric in i and j (so the pair forces are equal and opposite), and the interaction is exactly
Newtonian for r >= H. For equal softenings eps the support is 2 eps: a particle of softening eps
looks like an SPH particle of smoothing length h = eps (Fi's ``eps_is_h`` for gas). The central
potential -2.8 G m / H = -1.4 G m / eps equals that of a Plummer sphere of softening eps / 1.4.

With u = r / H, the force factor f(r) = M(<r) / (m r^3) (so that the acceleration of i due to j
is a_i = -G m_j f(r) (x_i - x_j)) and the potential factor p(r) = Phi(r) / (G m) are

    f H^3 = 32/3 + u^2 (32 u - 192/5)                                      0 <= u < 1/2
          = 64/3 - 48 u + 192/5 u^2 - 32/3 u^3 - 1 / (15 u^3)              1/2 <= u < 1
          = 1 / u^3                                                        u >= 1

    p H   = -14/5 + u^2 (16/3 + u^2 (32/5 u - 48/5))                         0 <= u < 1/2
          = -16/5 + 1 / (15 u) + u^2 (32/3 + u (-16 + u (48/5 - 32/15 u)))  1/2 <= u < 1
          = -1 / u                                                         u >= 1

These follow from M(<r) = 4 pi int_0^r s^2 m W(s, h) ds and Phi = -G M(<r)/r - 4 pi G
int_r^H s m W(s, h) ds; tests/test_gravity.py checks them against that quadrature and
checks f = (1/r) dp/dr (a = -grad Phi) by finite differences. Both are C1 at u = 1/2 and u = 1.

H = 0 gives the Newtonian 1/r^3 and -1/r (infinite at r = 0: coincident unsoftened particles
have an infinite force; direct.py and tree.py skip such pairs). Units: r and H in one length
unit; f in length^-3, p in length^-1.

The scalar functions are numba-compiled (inline) for the direct sum and the tree walk;
``force_factor`` and ``potential_factor`` are the broadcasting numpy versions.
"""
from __future__ import annotations

import numpy as np
from numba import njit, vectorize

# the central values: f(0) H^3 and p(0) H
F0 = 32.0 / 3.0
P0 = -2.8


@njit(cache=True, inline="always", error_model="numpy")
def spline_force(r, H):
    """Force factor f(r, H) = M(<r) / (m r^3) of the spline-softened point mass [length^-3]."""
    if r >= H:
        return 1.0 / (r * r * r)
    u = r / H
    h3 = 1.0 / (H * H * H)
    if u < 0.5:
        return h3 * (10.666666666666666 + u * u * (32.0 * u - 38.4))
    return h3 * (21.333333333333332 - 48.0 * u + 38.4 * u * u - 10.666666666666666 * u * u * u
                 - 0.06666666666666667 / (u * u * u))


@njit(cache=True, inline="always", error_model="numpy")
def spline_potential(r, H):
    """Potential factor p(r, H) = Phi(r) / (G m) of the spline-softened point mass [length^-1]."""
    if r >= H:
        return -1.0 / r
    u = r / H
    if u < 0.5:
        return (-2.8 + u * u * (5.333333333333333 + u * u * (6.4 * u - 9.6))) / H
    return (-3.2 + 0.06666666666666667 / u
            + u * u * (10.666666666666666 + u * (-16.0 + u * (9.6 - 2.1333333333333333 * u)))) / H


@vectorize(["float64(float64, float64)"], cache=True)
def _force_factor(r, H):
    return spline_force(r, H)


@vectorize(["float64(float64, float64)"], cache=True)
def _potential_factor(r, H):
    return spline_potential(r, H)


def force_factor(r, H):
    """f(r, H) for arrays that broadcast: a = -G m f(r, H) (x_i - x_j); H = eps_i + eps_j."""
    return _force_factor(np.asarray(r, dtype=np.float64), np.asarray(H, dtype=np.float64))


def potential_factor(r, H):
    """p(r, H) for arrays that broadcast: Phi = G m p(r, H); H = eps_i + eps_j."""
    return _potential_factor(np.asarray(r, dtype=np.float64), np.asarray(H, dtype=np.float64))


def self_potential(mass, softening, G):
    """The softened self-energy term G m_i p(0, 2 eps_i) = -1.4 G m_i / eps_i that the
    potentials returned by this package leave out (they sum over j != i only). Add it to get
    the potential of particle i in the field of all spline mass distributions including its
    own; the total potential energy 1/2 sum_i m_i Phi_i does not include it either."""
    eps = np.asarray(softening, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return G * np.asarray(mass, dtype=np.float64) * P0 / (2.0 * eps)
